"""The message mapping of the station's links (MAVLink 2 common dialect, NED inertial / FRD body
as in the thesis and PX4; docs/station.md has the table).

- both ways, 1 Hz and on every mode change: HEARTBEAT (vehicle: MAV_TYPE_QUADROTOR, system_status
  ACTIVE / CRITICAL (watchdog hold) / EMERGENCY (landing) / STANDBY (on the ground, motors off);
  station: MAV_TYPE_GCS) and STATUSTEXT ``scenario <hash>`` (the handshake: both sides compare
  the first 16 hex digits of the SHA-256 of the canonical scenario file);
- vehicle → station at the vehicle rate: LOCAL_POSITION_NED (ρ, ρ̇ in I) and ATTITUDE_QUATERNION
  (q = (w, x, y, z) body→inertial, ω in B), both stamped with ``time_boot_ms`` = flight time;
- vehicle → station at every vehicle tick, with ``[sensing]``: HIGHRES_IMU (``time_usec`` =
  flight time, xacc..zacc = specific force a_B (m/s², FRD), xgyro..zgyro = ω (rad/s, FRD));
- locate → station: ATT_POS_MOCAP, one per detection (station/locate.py);
- station → vehicle at the control rate, ``central`` mode: SET_ACTUATOR_CONTROL_TARGET, group 0,
  controls = (τ_x / τ_full, τ_y / τ_full, τ_z / τ_full, f / f_full, 0, 0, 0, k mod 2²⁴)
  normalised through the vehicle's calibration (f_full = thrust_full_scale · m g, τ_full =
  torque_full_scale), ``time_usec`` = flight time of the state the command was computed from;
- station → vehicle at the control rate, ``split`` mode: SET_ATTITUDE_TARGET (``time_boot_ms`` =
  flight time of the state, type_mask 0, q = R_D = R_r R_d body→inertial (w, x, y, z), body rates
  = ω_D (rad/s, in the desired frame), thrust = f / f_full) and, for ω̇_D (no field of the common
  dialect carries it), DEBUG_VECT named ``omega_dotD`` (:data:`OMEGA_DOT_NAME`; ``time_usec`` =
  the same instant, x, y, z = ω̇_D in rad/s², desired frame); the vehicle pairs them by instant
  and keeps the previous ω̇_D for a setpoint whose DEBUG_VECT was lost (docs/station.md).
MAVLink carries float32: positions lose nothing above 1 µm at the scales flown.
"""

from __future__ import annotations

import hashlib

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from ..geometry.rotations import matrix_from_quaternion, quaternion_from_matrix
from .network import LOCATE_SYSTEM, STATION_SYSTEM  # noqa: F401 (re-exported: wire's ids)

__all__ = [
    "OMEGA_DOT_NAME",
    "MODE_STATUS",
    "attitude_target_messages",
    "STATION_SYSTEM",
    "command_message",
    "read_command",
    "scenario_hash",
    "state_messages",
]

STATION_COMPONENT = mavlink2.MAV_COMP_ID_MISSIONPLANNER
LOCATE_COMPONENT = mavlink2.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
VEHICLE_COMPONENT = mavlink2.MAV_COMP_ID_AUTOPILOT1
#: the DEBUG_VECT name that carries ω̇_D in split mode (at most 10 characters)
OMEGA_DOT_NAME = "omega_dotD"

#: vehicle mode → HEARTBEAT system_status
MODE_STATUS = {
    "fly": mavlink2.MAV_STATE_ACTIVE,
    "hold": mavlink2.MAV_STATE_CRITICAL,
    "land": mavlink2.MAV_STATE_EMERGENCY,
    "landed": mavlink2.MAV_STATE_STANDBY,
}
STATUS_MODE = {v: k for k, v in MODE_STATUS.items()}


def scenario_hash(scenario) -> str:
    """16 hex digits of the SHA-256 of the canonical scenario file (:func:`files.dumps`)."""
    from ..scenarios.files import dumps

    return hashlib.sha256(dumps(scenario).encode()).hexdigest()[:16]


def heartbeat(mav, vehicle: bool, mode: str = "fly"):
    if vehicle:
        return mav.heartbeat_encode(
            mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_GENERIC, 0, 0, MODE_STATUS[mode]
        )
    return mav.heartbeat_encode(
        mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE
    )


def hash_text(mav, digest: str):
    return mav.statustext_encode(mavlink2.MAV_SEVERITY_INFO, f"scenario {digest}".encode())


def text_hash(msg) -> str | None:
    text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
    return text.split()[1] if text.startswith("scenario ") and len(text.split()) == 2 else None


def check_hash(msg, own: str, mismatch) -> bool:
    """The handshake's comparison: True if the STATUSTEXT ``msg`` carries a scenario hash, which must
    be ``own``; a different one raises ParameterError(``mismatch(theirs)``), one line naming both."""
    h = text_hash(msg)
    if h is not None and h != own:
        from ..errors import ParameterError

        raise ParameterError(mismatch(h))
    return h is not None


def state_messages(mav, t: float, rho, v, R, omega) -> tuple:
    """LOCAL_POSITION_NED and ATTITUDE_QUATERNION of one vehicle at flight time t (s)."""
    ms = int(round(t * 1000))
    q = quaternion_from_matrix(np.asarray(R))
    return (
        mav.local_position_ned_encode(ms, *(float(x) for x in rho), *(float(x) for x in v)),
        mav.attitude_quaternion_encode(ms, *(float(x) for x in q), *(float(x) for x in omega)),
    )


def read_position(msg) -> tuple[int, np.ndarray, np.ndarray]:
    return msg.time_boot_ms, np.array([msg.x, msg.y, msg.z]), np.array([msg.vx, msg.vy, msg.vz])


def read_attitude(msg) -> tuple[int, np.ndarray, np.ndarray]:
    q = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
    q /= np.linalg.norm(q)
    return (
        msg.time_boot_ms,
        matrix_from_quaternion(q),
        np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed]),
    )


def command_message(mav, target: int, t: float, k: int, f: float, tau, f_full: float, tau_full: float):
    """SET_ACTUATOR_CONTROL_TARGET of central mode (module docstring)."""
    controls = [
        float(tau[0]) / tau_full,
        float(tau[1]) / tau_full,
        float(tau[2]) / tau_full,
        float(f) / f_full,
    ]
    controls += [0.0, 0.0, 0.0, float(k % (1 << 24))]
    return mav.set_actuator_control_target_encode(int(round(t * 1e6)), 0, target, VEHICLE_COMPONENT, controls)


def read_command(msg, f_full: float, tau_full: float) -> tuple[float, float, np.ndarray, int]:
    """(t of the state it was computed from, f, τ, k) with the vehicle's saturation: the
    normalised thrust clipped to [0, 1], each torque to [−1, 1]."""
    c = msg.controls
    f = min(max(c[3], 0.0), 1.0) * f_full
    tau = np.clip(np.array(c[:3], dtype=float), -1.0, 1.0) * tau_full
    return msg.time_usec * 1e-6, f, tau, int(c[7])


def attitude_target_messages(mav, target: int, t: float, f: float, R_D, omega_D, omega_dot_D, f_full: float):
    """The DEBUG_VECT of ω̇_D and the SET_ATTITUDE_TARGET of split mode (module docstring)."""
    ms = int(round(t * 1000))
    q = quaternion_from_matrix(np.asarray(R_D))
    w = [float(x) for x in omega_D]
    return (  # ω̇_D first: on an ordered link it is there when the setpoint comes
        mav.debug_vect_encode(OMEGA_DOT_NAME.encode(), ms * 1000, *(float(x) for x in omega_dot_D)),
        mav.set_attitude_target_encode(
            ms, target, VEHICLE_COMPONENT, 0, [float(x) for x in q], *w, float(f) / f_full
        ),
    )


def read_attitude_target(msg, f_full: float) -> tuple[int, float, np.ndarray, np.ndarray]:
    """(ms of the state it was computed from, f, R_D (3, 3), ω_D (3,)) with the vehicle's thrust
    saturation: the normalised thrust clipped to [0, 1]."""
    q = np.array(msg.q, dtype=float)
    q /= np.linalg.norm(q)
    f = min(max(msg.thrust, 0.0), 1.0) * f_full
    w = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate])
    return msg.time_boot_ms, f, matrix_from_quaternion(q), w


def read_omega_dot(msg) -> tuple[int, np.ndarray] | None:
    """(ms, ω̇_D) of a DEBUG_VECT carrying ω̇_D, else None."""
    name = msg.name if isinstance(msg.name, str) else msg.name.decode(errors="replace")
    if name.rstrip("\x00") != OMEGA_DOT_NAME:
        return None
    return int(round(msg.time_usec / 1000)), np.array([msg.x, msg.y, msg.z])


def imu_message(mav, t: float, gyro, accel):
    """HIGHRES_IMU of one IMU sample at flight time t (s): accel a_B (m/s²), gyro (rad/s), FRD."""
    a = [float(x) for x in accel]
    g = [float(x) for x in gyro]
    return mav.highres_imu_encode(int(round(t * 1e6)), *a, *g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0b111111)


def read_imu(msg) -> tuple[float, np.ndarray, np.ndarray]:
    """(t (s), gyro (3,), accel (3,)) of a HIGHRES_IMU."""
    return (
        msg.time_usec * 1e-6,
        np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
        np.array([msg.xacc, msg.yacc, msg.zacc]),
    )
