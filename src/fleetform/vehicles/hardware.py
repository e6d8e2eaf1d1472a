"""The vehicle's hardware (optional per agent, off by default): rotors and mixer, rotor limits, a
first-order motor lag, the PWM calibration and the on-board saturation (vehicles/mixer.py).

``HardwareConfig`` is validated on construction (ParameterError naming ``hardware.<field>``, the
agent and the value); ``vehicle_set(name)`` loads a shipped set (vehicles/sets/*.toml: ``unit``,
``ardrone2``, ``crazyflie2``, every value with its source); ``pack_hardware`` writes the P block
(layout.P_HW …) and ``attitude_margin`` is the linearised check of the attitude loop with the
motor lag and the zero-order hold (about roll and pitch together with the position loop and the
controller's exact ω_d, ω̇_d feed-forward).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import ParameterError
from . import layout as L
from .mixer import SATURATIONS, mixer_matrix, rotor_geometry

SETS = ("unit", "ardrone2", "crazyflie2")


def _w(agent, field) -> str:
    return f"agent '{agent}': hardware.{field}" if agent else f"hardware.{field}"


@dataclass(frozen=True)
class HardwareConfig:
    """Rotors of one quadrotor. layout ``x`` | ``+``; arm (m); c_tau: drag torque / thrust (m);
    thrust_min, thrust_max: per-rotor thrust limits (N) (also from rotor speed limits: with
    k_thrust (N s²) and omega_max (rad/s) T_max = min(thrust_max, k_thrust ω_max²));
    motor_time_constant τ_m (s, 0: instant); saturation ``clip`` | ``keep-torque`` | ``none``;
    pwm, pwm_thrust: the calibrated PWM → per-rotor thrust map (strictly increasing, piecewise
    linear; optional), whose range also bounds the thrust."""

    layout: str = "x"
    arm: float = 0.2
    c_tau: float = 0.01
    thrust_min: float = 0.0
    thrust_max: float = 5.0
    motor_time_constant: float = 0.0
    saturation: str = "clip"
    k_thrust: float | None = None
    omega_min: float | None = None
    omega_max: float | None = None
    pwm: tuple | None = None
    pwm_thrust: tuple | None = None
    spin: tuple = (1.0, -1.0, 1.0, -1.0)
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        if self.layout not in ("x", "+"):
            raise ParameterError(f"{_w(a, 'layout')}: must be 'x' or '+', got {self.layout!r}")
        if self.saturation not in SATURATIONS:
            raise ParameterError(
                f"{_w(a, 'saturation')}: must be one of {list(SATURATIONS)}, got {self.saturation!r}"
            )
        for name, lo_ok in (("arm", False), ("c_tau", False), ("thrust_max", False), ("thrust_min", True),
                            ("motor_time_constant", True)):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and (v >= 0 if lo_ok else v > 0)):
                raise ParameterError(
                    f"{_w(a, name)}: must be finite and {'≥' if lo_ok else '>'} 0, got {v!r}"
                )
        for name in ("k_thrust", "omega_min", "omega_max"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"{_w(a, name)}: must be finite and ≥ 0, got {v!r}")
        if (self.omega_max is not None or self.omega_min is not None) and not self.k_thrust:
            raise ParameterError(
                f"{_w(a, 'k_thrust')}: rotor-speed limits need k_thrust > 0, got {self.k_thrust!r}"
            )
        s = np.asarray(self.spin, dtype=float)
        if s.shape != (4,) or not np.all(np.abs(s) == 1) or s.sum() != 0:
            raise ParameterError(f"{_w(a, 'spin')}: four ±1 with two of each sign, got {self.spin!r}")
        if (self.pwm is None) != (self.pwm_thrust is None):
            raise ParameterError(f"{_w(a, 'pwm')}: pwm and pwm_thrust go together, got one of them")
        if self.pwm is not None:
            p = np.asarray(self.pwm, dtype=float)
            T = np.asarray(self.pwm_thrust, dtype=float)
            if (
                p.ndim != 1
                or p.shape != T.shape
                or p.size < 2
                or not np.all(np.isfinite(p))
                or not np.all(np.isfinite(T))
            ):
                raise ParameterError(f"{_w(a, 'pwm')}: pwm and pwm_thrust must be two finite lists of the same length ≥ 2, got {self.pwm!r}, {self.pwm_thrust!r}")  # fmt: skip
            for name, v in (("pwm", p), ("pwm_thrust", T)):
                k = np.flatnonzero(np.diff(v) <= 0)
                if k.size:
                    raise ParameterError(
                        f"{_w(a, name)}: the PWM calibration must be strictly increasing (monotonic), got "
                        f"{float(v[k[0]]):g} then {float(v[k[0] + 1]):g} at entries {k[0]}, {k[0] + 1}"
                    )
        lo, hi = self.limits()
        if not lo < hi:
            raise ParameterError(
                f"{_w(a, 'thrust_max')}: the rotor thrust range is empty: [{lo:.6g}, {hi:.6g}] N"
            )

    def limits(self) -> tuple[float, float]:
        """Per-rotor thrust limits (N) from thrust_min/max, rotor speed limits and the PWM range."""
        lo, hi = float(self.thrust_min), float(self.thrust_max)
        if self.k_thrust:
            if self.omega_max is not None:
                hi = min(hi, self.k_thrust * self.omega_max**2)
            if self.omega_min is not None:
                lo = max(lo, self.k_thrust * self.omega_min**2)
        if self.pwm_thrust is not None:
            lo, hi = max(lo, float(self.pwm_thrust[0])), min(hi, float(self.pwm_thrust[-1]))
        return lo, hi

    def mixer(self) -> np.ndarray:
        """M (4×4): (f, τ) = M T."""
        x, y, _ = rotor_geometry(self.layout, self.arm)
        return mixer_matrix(x, y, np.asarray(self.spin, float), self.c_tau)

    def pwm_from_thrust(self, T) -> np.ndarray:
        """PWM commands of rotor thrusts T (N) by the inverse calibration (clipped to its range)."""
        return np.interp(T, self.pwm_thrust, self.pwm)

    def thrust_from_pwm(self, pwm) -> np.ndarray:
        """Rotor thrusts (N) of PWM commands by the calibration (clipped to its range)."""
        return np.interp(pwm, self.pwm, self.pwm_thrust)

    def check_hover(self, mass: float, g: float, plant: bool = False) -> None:
        """Reject rotor limits that cannot hover the vehicle: m g/4 must lie inside [T_min, T_max).
        mass: the simulated vehicle's (``plant``: it is robust.plant_mass, not params.mass)."""
        lo, hi = self.limits()
        need = mass * g / 4.0
        m = "m_plant" if plant else "m"
        if not hi > need:
            raise ParameterError(
                f"{_w(self.agent, 'thrust_max')}: the rotors cannot hover the vehicle: T_max = {hi:.6g} N per rotor "
                f"≤ {m} g / 4 = {need:.6g} N"
            )
        if not lo < need:
            raise ParameterError(
                f"{_w(self.agent, 'thrust_min')}: the rotors cannot hover the vehicle: T_min = {lo:.6g} N per rotor "
                f"≥ {m} g / 4 = {need:.6g} N"
            )


def vehicle_set(name: str, agent: str | None = None) -> tuple[dict, HardwareConfig]:
    """A shipped vehicle set: ({"mass", "inertia"}, HardwareConfig)."""
    if name not in SETS:
        raise ParameterError(f"{_w(agent, 'set')}: unknown vehicle set {name!r}; known: {list(SETS)}")
    text = resources.files("fleetform.vehicles").joinpath("sets", f"{name}.toml").read_text(encoding="utf-8")
    d = tomllib.loads(text)
    body = {"mass": d.pop("mass"), "inertia": np.asarray(d.pop("inertia"), dtype=float)}
    d.pop("description", None)
    for k in ("pwm", "pwm_thrust"):
        if k in d:
            d[k] = tuple(d[k])
    return body, HardwareConfig(agent=agent, **d)


def pack_hardware(P: np.ndarray, hardware: list[HardwareConfig | None]) -> np.ndarray:
    """P widened to layout.NP_HW with each agent's hardware block (zeros: off)."""
    n = P.shape[0]
    out = np.zeros((n, L.NP_HW))
    out[:, : P.shape[1]] = P
    for i, hw in enumerate(hardware):
        if hw is None:
            continue
        M = hw.mixer()
        lo, hi = hw.limits()
        out[i, L.P_HW] = 1.0
        out[i, L.P_HW_SAT] = SATURATIONS[hw.saturation]
        out[i, L.P_HW_TAU] = hw.motor_time_constant
        out[i, L.P_HW_TMIN] = lo
        out[i, L.P_HW_TMAX] = hi
        out[i, L.P_HW_MIX : L.P_HW_MIX + 16] = M.ravel()
        out[i, L.P_HW_ALLOC : L.P_HW_ALLOC + 16] = np.linalg.inv(M).ravel()
    return out


def hover_rotor_state(hw: HardwareConfig, mass: float, g: float) -> np.ndarray:
    """Rotor thrusts (4,) N of hover (f = m g, τ = 0): the initial rotor state."""
    return np.linalg.solve(hw.mixer(), np.array([mass * g, 0.0, 0.0, 0.0]))


def _sampled_plant(J_axis: float, tau_m: float, T: float, position: bool, g: float):
    """(Φ, Γ) of one axis's plant over a hold of T s (exact, by the matrix exponential).
    States (θ, ω[, τ_a]), or with ``position`` (e, v, θ, ω[, τ_a]) where ė = v, v̇ = g θ."""
    n = 4 if position else 2
    m = n + (1 if tau_m > 0 else 0)
    A = np.zeros((m, m))
    B = np.zeros((m, 1))
    o = n - 2  # index of θ
    if position:
        A[0, 1], A[1, 2] = 1.0, g
    A[o, o + 1] = 1.0
    if tau_m > 0:
        A[o + 1, o + 2], A[o + 2, o + 2], B[o + 2, 0] = 1.0 / J_axis, -1.0 / tau_m, 1.0 / tau_m
    else:
        B[o + 1, 0] = 1.0 / J_axis
    import scipy.linalg  # on use (slow to import)

    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, m + 1))]]) * T)
    return E[:m, :m], E[:m, m:]


def attitude_margin(
    J_axis: float,
    stiffness: float,
    damping: float,
    tau_m: float,
    T: float,
    k_rho: float | None = None,
    K_nu: float | None = None,
    g: float = 9.81,
) -> dict:
    """Linearised loop of one axis at hover with the motor lag and the zero-order hold.

    Plant: θ̇ = ω, J ω̇ = τ_a, τ̇_a = (τ_c − τ_a)/τ_m (τ_m = 0: τ_a = τ_c); the controller is
    sampled every T s and held. k = κ(k_j + k_k) (the stiffness of κ Σ k_s e_s × R_eᵀe_s about
    axis i), d = K_ω,ii.

    Without ``k_rho``/``K_nu`` (yaw): the attitude loop alone, τ_c = −k θ − d ω.

    With them (a tilt axis): the position loop of the axis that the tilt accelerates and the exact
    feed-forward of the controller, ė = v, v̇ = g θ, θ_d = u/g with u = −k_ρ e − K_ν v,
    ω_d = θ̇_d = −(k_ρ v + K_ν g θ)/g (û̇ from the actual acceleration g θ),
    ω̇_d = −(k_ρ g θ + K_ν g ω)/g (û̈ from the actual jerk g ω), and
    τ_c = J ω̇_d − k(θ − θ_d) − d(ω − ω_d), i.e.
    τ_c = −(k k_ρ/g) e − ((k K_ν + d k_ρ)/g) v − (k + d K_ν + J k_ρ) θ − (d + J K_ν) ω:
    the feed-forward stiffens the tilt loop to k + d K_ν + J k_ρ and damps it with d + J K_ν.

    Returns {"rho": spectral radius of the sampled closed loop, "gain_margin": the factor γ on the
    attitude gains (k, d) (the feed-forward J ω̇_d and k_ρ, K_ν kept) at which it turns unstable
    (inf if none up to 100; 0 if unstable at γ = 1)}."""
    position = k_rho is not None and K_nu is not None
    Phi, Gam = _sampled_plant(J_axis, tau_m, T, position, g)
    m = Phi.shape[0]
    K_ff = np.zeros((1, m))  # from J ω̇_d, not scaled by γ
    K_fb = np.zeros((1, m))  # from k(θ − θ_d) + d(ω − ω_d), scaled by γ
    if position:
        k, d = stiffness, damping
        K_ff[0, 2], K_ff[0, 3] = J_axis * k_rho, J_axis * K_nu
        K_fb[0, :4] = (k * k_rho / g, (k * K_nu + d * k_rho) / g, k + d * K_nu, d)
    else:
        K_fb[0, :2] = (stiffness, damping)

    def radius(gain: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(Phi - Gam @ (K_ff + gain * K_fb)))))

    rho = radius(1.0)
    gm = math.inf
    if rho >= 1.0:
        gm = 0.0
    else:
        # the first γ > 1 on a geometric grid to 100 that is unstable, then bisection
        grid = np.geomspace(1.0, 100.0, 41)
        lo = 1.0
        for hi in grid[1:]:
            if radius(float(hi)) >= 1.0:
                for _ in range(40):
                    mid = math.sqrt(lo * hi)
                    lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
                gm = lo
                break
            lo = float(hi)
    return {"rho": rho, "gain_margin": gm}


def with_agent(hw: HardwareConfig, agent: str) -> HardwareConfig:
    return dataclasses.replace(hw, agent=agent)


def hardware_analysis(scenario) -> dict:
    """Checks of every agent's hardware before a run: the rotors must hover the vehicle
    (ParameterError otherwise), and each axis's loop linearised at hover with the motor lag and
    the control period's hold (:func:`attitude_margin`) must keep a gain margin of 2; a warning
    per axis otherwise. Roll (axis x) tilts toward the y position error and pitch (axis y) toward
    x, so these carry the position loop and the exact feed-forward with k_ρ and K_ν,yy resp.
    K_ν,xx; yaw is the attitude loop alone. Returns {"warnings": [...], "attitude_margin":
    {agent: [per axis]}}."""
    warnings: list[str] = []
    margins: dict = {}
    integ = scenario.integration
    T = integ.dt * integ.hold if integ.control == "zoh" else integ.dt
    sensing = getattr(scenario, "sensing", None)
    if sensing is not None:  # a measured run holds the controller for its own period (sim/measured.py)
        T = 1.0 / sensing.control_rate_hz
    for a in scenario.agents:
        hw = a.hardware
        if hw is None:
            continue
        hw.check_hover(
            a.plant_mass, a.params.g, plant=a.robust is not None and a.robust.plant_mass is not None
        )
        J = np.asarray(a.params.inertia)
        Kw = np.asarray(a.gains.K_omega)
        Kn = np.asarray(a.gains.K_nu)
        k_rho = float(a.gains.k_rho)
        ks = a.gains.k_s
        rows = []
        for ax in range(3):
            k = a.gains.kappa * (sum(ks) - ks[ax])
            pos = (1, 0, None)[ax]  # the position axis that the tilt about axis ax accelerates
            K_nu = None if pos is None else float(Kn[pos, pos])
            r = attitude_margin(float(J[ax, ax]), k, float(Kw[ax, ax]), hw.motor_time_constant, T,
                                k_rho=None if pos is None else k_rho, K_nu=K_nu, g=float(a.params.g))  # fmt: skip
            rows.append(r)
            if not r["gain_margin"] >= 2.0:
                what = "is unstable" if r["rho"] >= 1.0 else f"has gain margin {r['gain_margin']:.3g} < 2"
                if pos is None:
                    loop, fields = f"the attitude loop about axis {'xyz'[ax]}", "gains.K_omega/kappa"
                else:
                    loop = (
                        f"the tilt loop about axis {'xyz'[ax]} with the {'xy'[pos]} position loop's feed-forward "
                        f"(gains.k_rho = {k_rho:g}, gains.K_nu[{pos},{pos}] = {K_nu:g}: effective stiffness "
                        f"k + d K_ν + J k_ρ = {k + float(Kw[ax, ax]) * K_nu + float(J[ax, ax]) * k_rho:.3g} N m/rad "
                        f"for k = {k:.3g}, d = {float(Kw[ax, ax]):.3g})"
                    )
                    fields = "gains.K_omega/kappa/K_nu"
                warnings.append(
                    f"agent '{a.name}': {fields}: {loop} {what} with "
                    f"the motor lag hardware.motor_time_constant = {hw.motor_time_constant:g} s and the control period "
                    f"{T:g} s (linearised at hover: spectral radius {r['rho']:.4f}); lower the attitude gains"
                    + ("" if pos is None else " or K_ν")
                )
        margins[a.name] = rows
    return {"warnings": warnings, "attitude_margin": margins} if margins else {}
