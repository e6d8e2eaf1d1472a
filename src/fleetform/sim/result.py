"""SimResult: time, states, inputs, references, errors and diagnostics of a quadrotor run, with the
thesis names as properties (arrays time × agent × component).

Results are data: this module and :mod:`fleetform.sim.dataset` import nothing from viz; figures,
animation and report are outputs found by name (:mod:`fleetform.outputs`). The behaviour shared by
every vehicle kind's result (``plot``, ``animate``, ``report``, ``to_netcdf``, ``to_csv``,
``to_mat``, ``from_netcdf``) is in :class:`fleetform.sim.base.Result`.

Adding a result variable is a one-place change: a :class:`~fleetform.sim.dataset.VariableGroup`
appended to :data:`fleetform.sim.dataset.VARIABLE_GROUPS` names it, its dims, units and
description, when a run has it and how its values are read from the result; the dataset, the
netCDF file, CSV/MAT export and attribute access (``result.rotor_thrust``) then follow."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np

from ..analysis.metrics import agent_coupling_errors, generalized_coordinates, shape_error
from ..geometry.rotations import angle_so3
from ..vehicles import layout as L
from .base import Result
from .record import _OFF, REC_S, REC_S_COLS  # noqa: F401  (REC_S*: re-exported for sim.run)


@dataclass
class SimResult(Result):
    """Recorded quadrotor run. Arrays have shape (time, agent, …). ``fault`` is None for a complete run, else
    a dict with code, what, agent, time and step; the arrays then hold everything up to the fault."""

    scenario: object
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    A: np.ndarray
    S: np.ndarray
    P: np.ndarray
    fault: dict | None = None
    analysis: dict = field(default_factory=dict)
    #: further result variables, name → (dims, values, units, description) (hardware, measured runs)
    extra: dict = field(default_factory=dict)

    vehicle: ClassVar[str] = "quadrotor"

    def _s(self, name):
        o, w = _OFF[name]
        v = self.S[:, :, o : o + w]
        return v[..., 0] if w == 1 else v

    # --- state (4.1) ---
    @property
    def rho(self):
        return self.X[:, :, L.RHO : L.RHO + 3]

    @property
    def nu(self):
        return self.X[:, :, L.NU : L.NU + 3]

    @property
    def R(self):
        return self.X[:, :, L.ROT : L.ROT + 9].reshape(*self.X.shape[:2], 3, 3)

    @property
    def omega(self):
        return self.X[:, :, L.OMEGA : L.OMEGA + 3]

    @property
    def dissipated(self):
        """∫ ω_eᵀ K_ω ω_e dt (J) accumulated by the integrator."""
        return self.X[:, :, L.WDISS]

    # --- inputs ---
    @property
    def f(self):
        return self.U[:, :, L.U_F]

    @property
    def tau(self):
        return self.U[:, :, L.U_TAU : L.U_TAU + 3]

    # --- references and errors ---
    @property
    def rho_r(self):
        return self._s("rho_r")

    @property
    def R_r(self):
        return self._s("R_r").reshape(*self.S.shape[:2], 3, 3)

    @property
    def omega_r(self):
        return self._s("omega_r")

    @property
    def f_r(self):
        return self._s("f_r")

    @property
    def rho_e(self):
        return self._s("rho_e")

    @property
    def nu_e(self):
        return self._s("nu_e")

    @property
    def u(self):
        return self._s("u")

    @property
    def u_cmd(self):
        """The commanded input before the solve: Ũ (4.66) for the thesis law, u for consensus (F)."""
        return self._s("u_cmd")

    @property
    def a(self):
        """Acceleration error realised by the thrust the controller commands, R_fᵀ(ρ̈_r − ρ̈) with
        ρ̈ = g e3 − R e3 f/m (the vehicle model without external forces), in F."""
        return self._s("a")

    # --- the formation frame's origin (4.41) ---
    @cached_property
    def rho_f(self) -> np.ndarray | None:
        """The formation centre ρ_f(t) (m, in I) at the recorded times, shape (time, 3), from the
        scenario's formation; None if it has none (or it cannot be evaluated). Cached: the process
        that ran the scenario computes it with the compiled signal already loaded, and a figure
        process that gets the result pickled needs no numba of its own (fleetform.cli.common)."""
        rho_f = getattr(getattr(self.scenario, "formation", None), "rho_f", None)
        if rho_f is None or not callable(rho_f):
            return None
        try:
            return np.array([rho_f(float(tk)) for tk in self.t], dtype=float).reshape(len(self.t), 3)
        except Exception:
            return None

    # --- fleet metrics (4.88)–(4.89), (4.62), shape error ---
    def _coupling(self):
        return self.scenario.coupling, [a.name for a in self.scenario.agents]

    @cached_property
    def _generalized(self):
        return generalized_coordinates(self.rho_e, self.nu_e, *self._coupling())

    @property
    def rho_tilde(self):
        """Generalized coordinates ρ̃ = (K̃_ρ ⊗ I₃) ρ_e (4.62), in F."""
        return self._generalized[0]

    @property
    def nu_tilde(self):
        """Generalized coordinates ν̃ = (K̃_ν ⊗ I₃) ν_e (4.62), in F."""
        return self._generalized[1]

    @property
    def rho_eps(self):
        """Coupling errors ρ_i,ε = Σ_{j∈N_i} (ρ_j,e − ρ_i,e) (4.89a), in F."""
        return agent_coupling_errors(self.rho_e, *self._coupling())

    @property
    def nu_eps(self):
        """Coupling errors ν_i,ε (4.89b), in F."""
        return agent_coupling_errors(self.nu_e, *self._coupling())

    @property
    def shape_err(self):
        """Per-agent formation-shape error (m), :func:`fleetform.analysis.metrics.shape_error`."""
        return shape_error(self.rho, self.rho_r)

    @property
    def R_e(self):
        return self.A[:, :, L.A_RE : L.A_RE + 9].reshape(*self.A.shape[:2], 3, 3)

    @property
    def att_err(self):
        """Angle of R_e (rad)."""
        return angle_so3(self.R_e)

    @property
    def omega_e(self):
        return self.A[:, :, L.A_OME : L.A_OME + 3]

    @property
    def omega_d(self):
        return self.A[:, :, L.A_OMD : L.A_OMD + 3]

    @property
    def f_d(self):
        return self.A[:, :, L.A_FD : L.A_FD + 3]

    @property
    def V_att(self):
        """Attitude Lyapunov function V = ½ω_eᵀJω_e + κΣk_s(1 − e_sᵀR_e e_s) (2.65)."""
        return self.A[:, :, L.A_VATT]

    def error_norms(self) -> dict:
        """‖ρ_e‖, ‖ν_e‖, angle(R_e), ‖ω_e‖ per time and agent."""
        return {
            "rho_e": np.linalg.norm(self.rho_e, axis=-1),
            "nu_e": np.linalg.norm(self.nu_e, axis=-1),
            "att_err": self.att_err,
            "omega_e": np.linalg.norm(self.omega_e, axis=-1),
        }

    # --- extension variables (fleetform.sim.dataset.VARIABLE_GROUPS) ---
    def __getattr__(self, name):
        # variables added by a feature or a vehicle kind in one place (a VariableGroup) read as
        # attributes too; dataclass fields and the properties above are found before this
        if name.startswith("_"):
            raise AttributeError(name)
        from .dataset import group_value

        return group_value(self, name)

    def to_dataset(self):
        """The run as an xarray Dataset (time × agent × component), :func:`fleetform.sim.dataset.to_dataset`."""
        from .dataset import to_dataset

        return to_dataset(self)

    @classmethod
    def from_dataset(cls, ds, source: str = "dataset") -> SimResult:
        """The SimResult of a dataset of :func:`fleetform.sim.dataset.to_dataset` (e.g. read back
        from its netCDF file), rebuilt losslessly (:func:`fleetform.sim.dataset.packed_arrays`)."""
        from .dataset import packed_arrays

        return cls(**packed_arrays(ds, source))


def load_result(path) -> SimResult:
    """The :class:`SimResult` saved in ``path`` by :meth:`SimResult.to_netcdf` (or ``fleetform
    run``), rebuilt losslessly; any vehicle kind's file: :func:`fleetform.vehicles.kind.load_result`."""
    from .dataset import load_netcdf

    return SimResult.from_dataset(load_netcdf(path), str(path))
