"""The fleet controller as an object: ``Controller.update(t, state) -> Commands``.

The same compiled function as :func:`fleetform.run` evaluates every agent's controller
(:func:`fleetform.sim.integrate.control`: reference by flatness, coupling law, position loop,
attitude loop (4.32) corrected, docs/thesis-errata.md); this module only moves plain arrays in
and out and turns fault codes into typed exceptions (:mod:`fleetform.errors`).

Frames and units (NED, SI, thesis (4.1)):

- state: ρ (n, 3) m, inertial I (NED); ν (n, 3) m/s, body B (FRD); R (n, 3, 3) body→inertial;
  ω (n, 3) rad/s, body B.
- commands: f (n,) N, the thrust along −e3 of B; τ (n, 3) N m, body B; R_d (n, 3, 3) the desired
  attitude body→inertial (R_r R_d of the thesis: the reference rotation times the desired rotation
  relative to it, (4.26)); ω_d (n, 3) rad/s and ω̇_d (n, 3) rad/s² the angular velocity of that
  desired frame and its derivative, *expressed in the desired frame*:
  ω_d = R_dᵀ ω_r + ω_d^thesis and ω̇_d = R_dᵀ ω̇_r − ω_d^thesis × R_dᵀ ω_r + ω̇_d^thesis, so that
  d/dt (R_r R_d) = (R_r R_d) S(ω_d). An on-board attitude loop with R_e = R_dᵀR and
  ω_e = ω − R_eᵀ ω_d reproduces (4.29) exactly (R_eᵀ ω_d = RᵀR_r ω_r + R_eᵀ ω_d^thesis).

A zero-order hold with period T is the caller's: ``update`` is a pure evaluation at (t, state),
and ``run`` with ``integration.hold = h`` calls the same function every h steps with the state at
the start of the step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..errors import (
    AttitudeSingularityFault,
    ControllerFault,
    DivergenceFault,
    NonFiniteFault,
    ParameterError,
    ReferenceFault,
    ThrustFault,
    TrackLostFault,
)
from ..geometry.so3 import minimal_tilt
from ..geometry.vec import cross, load3, load9, matmul, matTvec, store3, store9, sub
from ..reference.external import E_PSI, E_RHO, E_YAW, NE, ExternalReference
from ..sim.integrate import control, control_after_reference, make_workspace
from ..vehicles import layout as L
from .quadrotor import reference_errors

__all__ = ["Commands", "Controller", "FleetState", "fault_error"]

#: the typed exception of every fault code
FAULT_ERRORS: dict[int, type[ControllerFault]] = {
    L.FAULT_NAN: NonFiniteFault,
    L.FAULT_THRUST: ThrustFault,
    L.FAULT_FD3: AttitudeSingularityFault,
    L.FAULT_DIVERGED: DivergenceFault,
    L.FAULT_REFERENCE: ReferenceFault,
    L.FAULT_TRACK_LOST: TrackLostFault,
}


def fault_error(code: int, agent: str | None, time: float) -> ControllerFault:
    """The typed exception of fault ``code`` (layout.FAULT_*) of ``agent`` at ``time`` (s)."""
    cls = FAULT_ERRORS.get(int(code), ControllerFault)
    what = L.FAULT_NAMES.get(int(code), f"fault code {code}")
    return cls(f"agent {agent!r} at t = {time:.6g} s: {what}", agent=agent, time=float(time), code=int(code))


def _array(name: str, value, shape: tuple) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise ParameterError(f"state.{name}: must have shape {shape}, got {a.shape}")
    return a


@dataclass(frozen=True)
class FleetState:
    """The state of n quadrotors: ρ (n, 3) m in I (NED); ν (n, 3) m/s in B (FRD); R (n, 3, 3)
    body→inertial; ω (n, 3) rad/s in B."""

    rho: np.ndarray
    nu: np.ndarray
    R: np.ndarray
    omega: np.ndarray

    def __post_init__(self):
        rho = np.atleast_2d(np.asarray(self.rho, dtype=float))
        n = rho.shape[0]
        object.__setattr__(self, "rho", _array("rho", rho, (n, 3)))
        object.__setattr__(self, "nu", _array("nu", np.atleast_2d(self.nu), (n, 3)))
        R = np.asarray(self.R, dtype=float)
        object.__setattr__(self, "R", _array("R", R[None] if R.ndim == 2 else R, (n, 3, 3)))
        object.__setattr__(self, "omega", _array("omega", np.atleast_2d(self.omega), (n, 3)))

    @property
    def n(self) -> int:
        return self.rho.shape[0]

    @classmethod
    def from_inertial_velocity(cls, rho, v, R, omega) -> FleetState:
        """From the inertial velocity v = ρ̇ (n, 3) m/s in I: ν = Rᵀ v."""
        R = np.asarray(R, dtype=float)
        R = R[None] if R.ndim == 2 else R
        nu = np.einsum("nji,nj->ni", R, np.atleast_2d(np.asarray(v, dtype=float)))
        return cls(rho, nu, R, omega)

    @classmethod
    def from_quaternion(cls, rho, v, q_wxyz, omega) -> FleetState:
        """From Hamilton unit quaternions (w, x, y, z) (n, 4) of body→inertial and v = ρ̇ in I."""
        from ..geometry.rotations import matrix_from_quaternion

        return cls.from_inertial_velocity(rho, v, matrix_from_quaternion(np.atleast_2d(q_wxyz)), omega)

    @classmethod
    def from_packed(cls, X: np.ndarray) -> FleetState:
        """From packed rows X (n, ≥ NX) of :mod:`fleetform.vehicles.layout`."""
        X = np.atleast_2d(X)
        n = X.shape[0]
        return cls(
            X[:, L.RHO : L.RHO + 3], X[:, L.NU : L.NU + 3], X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3),
            X[:, L.OMEGA : L.OMEGA + 3],
        )  # fmt: skip

    def packed(self, nx: int = L.NX) -> np.ndarray:
        """The packed state (n, nx) of the compiled loop (other columns zero)."""
        X = np.zeros((self.n, nx))
        self.pack_into(X)
        return X

    def pack_into(self, X: np.ndarray) -> None:
        """Write ρ, ν, R, ω into the packed rows X (n, ≥ NX) in place."""
        X[:, L.RHO : L.RHO + 3] = self.rho
        X[:, L.NU : L.NU + 3] = self.nu
        X[:, L.ROT : L.ROT + 9] = self.R.reshape(self.n, 9)
        X[:, L.OMEGA : L.OMEGA + 3] = self.omega


@dataclass(frozen=True)
class Commands:
    """What the controller commands at one time, per agent (leading axis).

    f (n,) N; tau (n, 3) N m in B; R_d (n, 3, 3) desired attitude body→inertial (= R_r R_d);
    omega_d, omega_dot_d (n, 3) rad/s, rad/s² of the desired frame, in the desired frame (module
    docstring). Diagnostics: f_d (n, 3) the desired thrust direction in the reference frame; R_e
    (n, 3, 3) (4.29a); omega_e (n, 3) (4.29b); V_att (n,) the attitude Lyapunov function (J);
    rho_e (n, 3) the position error R_fᵀ(ρ_r − ρ) (m, F); rho_r, rho_r_dot (n, 3) the reference
    position and velocity (I); U (n, 4) = (f, τ) as packed for the plant."""

    f: np.ndarray
    tau: np.ndarray
    R_d: np.ndarray
    omega_d: np.ndarray
    omega_dot_d: np.ndarray
    f_d: np.ndarray
    R_e: np.ndarray
    omega_e: np.ndarray
    V_att: np.ndarray
    rho_e: np.ndarray
    rho_r: np.ndarray
    rho_r_dot: np.ndarray
    U: np.ndarray


@njit
def desired_frame(S, A, Rd_out, omd_out, omdd_out):
    """Per agent, the desired attitude R_r R_d and its angular velocity and acceleration in the
    desired frame (module docstring) from the scratch S and diagnostics A of one evaluation."""
    n = S.shape[0]
    for i in range(n):
        fd = load3(A[i], L.A_FD)
        R_d = minimal_tilt(fd)  # (4.26)
        R_r = load9(S[i], L.S_R_R)
        store9(Rd_out[i], 0, matmul(R_r, R_d))
        wr = matTvec(R_d, load3(S[i], L.S_OM_R))  # R_dᵀ ω_r
        wrd = matTvec(R_d, load3(S[i], L.S_OMD_R))  # R_dᵀ ω̇_r
        wd = load3(A[i], L.A_OMD)
        wdd = load3(A[i], L.A_OMDD)
        store3(omd_out[i], 0, (wr[0] + wd[0], wr[1] + wd[1], wr[2] + wd[2]))
        c = sub(wrd, cross(wd, wr))
        store3(omdd_out[i], 0, (c[0] + wdd[0], c[1] + wdd[1], c[2] + wdd[2]))


@njit
def control_external(law_code, X, P, E, Rf_jet, wf_jet, law, S, U, A):
    """:func:`fleetform.sim.integrate.control` with an external reference: the position jets and
    yaw of rows E (n, NE) (:mod:`fleetform.reference.external`) instead of the formation; the
    formation frame jets Rf_jet (identity), wf_jet (zero) are the caller's. Same returns."""
    for i in range(X.shape[0]):
        for k in range(15):
            S[i, L.S_RHO_R + k] = E[i, E_RHO + k]
        yaw = E[i, E_YAW] != 0.0
        code = reference_errors(
            i, X, P, load9(Rf_jet[0], 0), S, yaw, E[i, E_PSI], E[i, E_PSI + 1], E[i, E_PSI + 2]
        )
        if code != 0:
            A[i, L.A_STATUS] = code
            return code, i
    return control_after_reference(law_code, X, P, Rf_jet, wf_jet, law, S, U, A)


class Controller:
    """The controller of a fleet, evaluated on demand.

    Build it with :meth:`from_scenario` (a validated :class:`fleetform.sim.model.Scenario`) or
    :meth:`from_parts`. ``update(t, state)`` evaluates every agent at time t (s) from a
    :class:`FleetState` (or packed rows X (n, ≥ NX)) and returns :class:`Commands`; a fault raises
    the typed :class:`fleetform.errors.ControllerFault` subclass naming the agent and the time.
    """

    def __init__(self, scenario, analysis: dict | None = None, nx: int | None = None):
        from ..coupling.pack import LAW_CODES
        from ..sim.run import law_tuple, pack

        self.scenario = scenario
        self.analysis = analysis or {}
        X0, P, form, shapes, _ = pack(scenario)
        self.names = list(scenario.names)
        self.n = len(self.names)
        self.nx = X0.shape[1] if nx is None else nx
        self.law_code = LAW_CODES[scenario.law]
        self.P = P
        self.form = form
        self.shapes = shapes
        self.law = law_tuple(scenario)
        self._ws = make_workspace()
        self._X = np.zeros((self.n, self.nx))
        self._S = np.zeros((self.n, L.NS))
        self._U = np.zeros((self.n, L.NU_OUT))
        self._A = np.zeros((self.n, L.NA))
        self._E = np.zeros((self.n, NE))
        self._Rf_id = np.zeros((5, 9))  # the formation frame of an external reference: R_f = I
        self._Rf_id[0] = np.eye(3).ravel()
        self._wf_id = np.zeros((4, 3))
        #: time of the last evaluation: the integral action's ξ (X_XI, issue 13) is the
        #: controller's own state, advanced between calls (:meth:`_advance_integrators`)
        self._t_last: float | None = None

    # ---- construction ----
    @classmethod
    def from_scenario(cls, scenario, check: bool = True) -> Controller:
        """The controller of a scenario; ``check`` runs :func:`fleetform.check` first (raises
        :class:`ParameterError` naming the field, agent and value)."""
        from ..sim.run import check as check_scenario

        analysis = check_scenario(scenario) if check else {}
        return cls(scenario, analysis)

    @classmethod
    def from_parts(cls, params, gains, names=None, coupling=None, formation=None, shapes=None,
                   integration=None, check: bool = True) -> Controller:  # fmt: skip
        """From per-agent :class:`QuadrotorParams` and :class:`QuadrotorGains` (lists, or one of
        each for all agents), agent names, a :class:`Coupling` (default: none), a
        :class:`Formation` and per-agent shape signals p_i(t) (default: constant 0)."""
        from ..reference import signals as sig
        from ..sim.model import Agent, Formation, Integration, Scenario

        lists = [x for x in (names, params, gains, shapes) if isinstance(x, list | tuple)]
        n = len(lists[0]) if lists else 1
        names = list(names) if names is not None else [f"q{i + 1}" for i in range(n)]
        params = list(params) if isinstance(params, list | tuple) else [params] * n
        gains = list(gains) if isinstance(gains, list | tuple) else [gains] * n
        shapes = list(shapes) if shapes is not None else [sig.constant((0.0, 0.0, 0.0))] * n
        agents = tuple(
            Agent(name=nm, params=q, gains=k, shape=s)
            for nm, q, k, s in zip(names, params, gains, shapes, strict=True)
        )
        kw = {
            "agents": agents,
            "formation": formation or Formation(),
            "integration": integration or Integration(),
        }
        if coupling is not None:
            kw["coupling"] = coupling
        return cls.from_scenario(Scenario(**kw), check=check)

    def without(self, names: Iterable[str]) -> Controller:
        """The controller of the remaining fleet after removing agents ``names``: the edges to them
        dropped, K̃ refactored, the checks re-run (ParameterError if they fail)."""
        gone = set(names)
        unknown = sorted(gone - set(self.names))
        if unknown:
            raise ParameterError(f"without: unknown agents {unknown}; known: {self.names}")
        sc = self.scenario
        agents = tuple(a for a in sc.agents if a.name not in gone)
        if not agents:
            raise ParameterError(f"without: removing {sorted(gone)} leaves no agent")
        edges = tuple(e for e in sc.coupling.edges if e.a not in gone and e.b not in gone)
        coupling = dataclasses.replace(sc.coupling, edges=edges)
        return Controller.from_scenario(dataclasses.replace(sc, agents=agents, coupling=coupling))

    # ---- evaluation ----
    def evaluate(
        self, t: float, X: np.ndarray, reference: ExternalReference | None = None
    ) -> tuple[int, int]:
        """Low-level: evaluate at packed rows X (n, nx) (not copied); the outputs stay in the
        scratch arrays ``S``, ``U``, ``A``. Returns (fault code, agent index) without raising."""
        if reference is not None:
            if reference.n != self.n:
                raise ParameterError(f"reference: has {reference.n} agents, the controller {self.n}")
            reference.pack_into(self._E)
            return control_external(self.law_code, X, self.P, self._E, self._Rf_id, self._wf_id, self.law,
                                    self._S, self._U, self._A)  # fmt: skip
        return control(self.law_code, float(t), X, self.P, self.form, self.shapes, self.law, self._ws,
                       self._S, self._U, self._A)  # fmt: skip

    def update(self, t: float, state, reference: ExternalReference | None = None) -> Commands:
        """Commands of every agent at time t (s) from ``state`` (:class:`FleetState` or packed
        rows (n, ≥ NX)). Raises a :class:`ControllerFault` subclass on a fault.

        reference: an :class:`~fleetform.reference.external.ExternalReference` (position jets up
        to snap per agent, optional yaw) replacing the scenario's formation at this call; the
        errors are then taken in the inertial frame (R_f = I)."""
        X = self._X
        if isinstance(state, FleetState):
            if state.n != self.n:
                raise ParameterError(f"state: has {state.n} agents, the controller {self.n}")
            self._advance_integrators(t)
            state.pack_into(X)
        else:
            Xs = np.asarray(state, dtype=float)
            if Xs.ndim != 2 or Xs.shape[0] != self.n or Xs.shape[1] < L.NX:
                raise ParameterError(
                    f"state: packed rows must have shape ({self.n}, ≥{L.NX}), got {Xs.shape}"
                )
            if Xs.shape[1] < min(self.nx, L.NX_ROBUST):  # rows without the integrator columns
                self._advance_integrators(t)
            X[:, : min(self.nx, Xs.shape[1])] = Xs[:, : self.nx]
        self._check_state(t, X)
        code, agent = self.evaluate(t, X, reference)
        self._t_last = float(t)
        if code != 0:
            raise fault_error(code, self.names[agent] if agent >= 0 else None, t)
        return self.commands()

    def _check_state(self, t, X) -> None:
        """Refuse a non-finite time (ParameterError), stop on a non-finite state (NonFiniteFault
        naming the first such agent: an estimate gone bad is a fault of the run, not a thrust or
        divergence fault) and refuse attitudes that are not rotations (‖RᵀR − I‖ or |det R − 1|
        above 1e-6: the controller's formulas assume R ∈ SO(3))."""
        if not np.isfinite(t):
            raise ParameterError(f"t: must be finite, got {t!r}")
        bad = ~np.isfinite(X[:, : L.NX]).all(axis=1)
        if bad.any():
            raise fault_error(L.FAULT_NAN, self.names[int(np.argmax(bad))], t)
        R = X[:, L.ROT : L.ROT + 9].reshape(-1, 3, 3)
        off = np.linalg.norm(np.swapaxes(R, 1, 2) @ R - np.eye(3), axis=(1, 2)) + np.abs(
            np.linalg.det(R) - 1.0
        )
        if off.max() > 1e-6:
            i = int(np.argmax(off))
            raise ParameterError(
                f"state.R of agent '{self.names[i]}': not a rotation matrix (‖RᵀR − I‖ + |det R − 1| = "
                f"{off[i]:.3g} > 1e-6), got {R[i].tolist()}"
            )

    def _advance_integrators(self, t: float) -> None:
        """Advance the integral action's ξ (X_XI, control/integral.py) from the last evaluation to
        t with its rate held, in the integrator steps dt of the scenario, with the arithmetic of
        run's RK4 (a held rate d gives ξ += dt/6 (d + 2d + 2d + d) per step): the commands then
        equal those of ``run`` bit for bit. Packed rows that carry the ξ columns override it."""
        if self.nx <= L.NX or self._t_last is None:
            return
        dt = self.scenario.integration.dt
        steps = int(round((float(t) - self._t_last) / dt))
        xi = self._X[:, L.X_XI : L.X_XI + 3]
        d = self._A[:, L.A_XI_DOT : L.A_XI_DOT + 3].copy()
        for _ in range(max(steps, 0)):
            xi += dt / 6.0 * (d + 2.0 * d + 2.0 * d + d)

    def commands(self) -> Commands:
        """The :class:`Commands` of the last evaluation (copies)."""
        n = self.n
        S, U, A = self._S, self._U, self._A
        R_d = np.empty((n, 3, 3))
        omd = np.empty((n, 3))
        omdd = np.empty((n, 3))
        desired_frame(S, A, R_d.reshape(n, 9), omd, omdd)
        return Commands(
            f=U[:, L.U_F].copy(), tau=U[:, L.U_TAU : L.U_TAU + 3].copy(), R_d=R_d, omega_d=omd, omega_dot_d=omdd,
            f_d=A[:, L.A_FD : L.A_FD + 3].copy(), R_e=A[:, L.A_RE : L.A_RE + 9].reshape(n, 3, 3).copy(),
            omega_e=A[:, L.A_OME : L.A_OME + 3].copy(), V_att=A[:, L.A_VATT].copy(),
            rho_e=S[:, L.S_RHO_E : L.S_RHO_E + 3].copy(), rho_r=S[:, L.S_RHO_R : L.S_RHO_R + 3].copy(),
            rho_r_dot=S[:, L.S_RHO_R + 3 : L.S_RHO_R + 6].copy(), U=U.copy(),
        )  # fmt: skip

    def hover_thrust(self) -> np.ndarray:
        """m g per agent (N)."""
        return self.P[:, L.P_M] * self.P[:, L.P_G]

    def __repr__(self) -> str:
        return f"Controller(n={self.n}, law={self.scenario.law!r}, agents={self.names[:4]}{'…' if self.n > 4 else ''})"
