"""The message mapping of the station's links (MAVLink 2 common dialect, NED inertial / FRD body
as in the thesis and PX4; docs/station.md has the table).

- both ways, 1 Hz and on every mode change: HEARTBEAT (vehicle: MAV_TYPE_QUADROTOR, system_status
  ACTIVE / CRITICAL (watchdog hold) / EMERGENCY (landing) / STANDBY (on the ground, motors off);
  station: MAV_TYPE_GCS) and STATUSTEXT ``scenario <hash>`` (the handshake: both sides compare
  the first 16 hex digits of the SHA-256 of the canonical scenario file);
- vehicle → station at the vehicle rate: LOCAL_POSITION_NED (ρ, ρ̇ in I) and ATTITUDE_QUATERNION
  (q = (w, x, y, z) body→inertial, ω in B), both stamped with ``time_boot_ms`` = flight time;
- station → vehicle at the control rate, ``central`` mode: SET_ACTUATOR_CONTROL_TARGET, group 0,
  controls = (τ_x / τ_full, τ_y / τ_full, τ_z / τ_full, f / f_full, 0, 0, 0, k mod 2²⁴)
  normalised through the vehicle's calibration (f_full = thrust_full_scale · m g, τ_full =
  torque_full_scale), ``time_usec`` = flight time of the state the command was computed from.
MAVLink carries float32: positions lose nothing above 1 µm at the scales flown.
"""

from __future__ import annotations

import hashlib

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from ..geometry.rotations import matrix_from_quaternion, quaternion_from_matrix

__all__ = [
    "MODE_STATUS",
    "STATION_SYSTEM",
    "command_message",
    "read_command",
    "scenario_hash",
    "state_messages",
]

STATION_SYSTEM, STATION_COMPONENT = 255, mavlink2.MAV_COMP_ID_MISSIONPLANNER
LOCATE_SYSTEM, LOCATE_COMPONENT = 254, mavlink2.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
VEHICLE_COMPONENT = mavlink2.MAV_COMP_ID_AUTOPILOT1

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
