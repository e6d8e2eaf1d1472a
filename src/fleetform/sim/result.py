"""SimResult: time, states, inputs, references, errors and diagnostics of a run, with the thesis
names as properties (arrays time × agent × component)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..analysis.metrics import agent_coupling_errors, generalized_coordinates, shape_error
from ..geometry.rotations import angle_so3
from ..vehicles import layout as L

#: scratch columns of the controller that a run records, by name (offset, width)
REC_S = {
    "rho_r": (L.S_RHO_R, 3),
    "rho_r_dot": (L.S_RHO_R + 3, 3),
    "R_r": (L.S_R_R, 9),
    "omega_r": (L.S_OM_R, 3),
    "f_r": (L.S_F_R, 1),
    "rho_e": (L.S_RHO_E, 3),
    "nu_e": (L.S_NU_E, 3),
    "u": (L.S_U, 3),
    "u_cmd": (L.S_UT, 3),
    "a": (L.S_A, 3),
}
REC_S_COLS = np.concatenate([np.arange(o, o + w) for o, w in REC_S.values()]).astype(np.int64)
_OFF = {}
_c = 0
for _k, (_o, _w) in REC_S.items():
    _OFF[_k] = (_c, _w)
    _c += _w


@dataclass
class SimResult:
    """Recorded run. Arrays have shape (time, agent, …). ``fault`` is None for a complete run, else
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
    #: further recorded variables, name → (dims, values, units, description) (safety filter: clearance, filter_active)
    extra: dict = field(default_factory=dict)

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

    @property
    def ok(self) -> bool:
        return self.fault is None

    def error_norms(self) -> dict:
        """‖ρ_e‖, ‖ν_e‖, angle(R_e), ‖ω_e‖ per time and agent."""
        return {
            "rho_e": np.linalg.norm(self.rho_e, axis=-1),
            "nu_e": np.linalg.norm(self.nu_e, axis=-1),
            "att_err": self.att_err,
            "omega_e": np.linalg.norm(self.omega_e, axis=-1),
        }

    # --- output (python-control style: the result plots and exports itself) ---
    def plot(self, outdir) -> list:
        """Write the figures of this run into ``outdir`` (PNG + PDF; atomic): error norms and paths,
        and for a fleet the thesis's Figures 4.3–4.7 (error magnitudes with the generalized
        coordinates, spatial paths, tracking vs coupling errors). Returns the paths."""
        from pathlib import Path

        from ..viz.fleet import fleet_figures
        from ..viz.plots import plot_errors, plot_paths

        out = Path(outdir)
        out.mkdir(parents=True, exist_ok=True)
        files = plot_errors(self, out / "errors") + plot_paths(self, out / "paths")
        if self.X.shape[1] > 1:
            files += fleet_figures(self, out, prefix="fleet")
        return files

    def to_dataset(self):
        """The run as an xarray Dataset (time × agent × component), :func:`fleetform.sim.dataset.to_dataset`."""
        from .dataset import to_dataset

        return to_dataset(self)

    def to_netcdf(self, path):
        """Write the run to a netCDF file atomically (:func:`fleetform.sim.dataset.save_netcdf`)."""
        from .dataset import save_netcdf

        return save_netcdf(self, path)

    @classmethod
    def from_netcdf(cls, path) -> SimResult:
        """Load a result written by :meth:`to_netcdf` back, losslessly (:func:`fleetform.sim.dataset.load_result`)."""
        from .dataset import load_result

        return load_result(path)

    def to_csv(self, path):
        """Write the run as one long CSV table (:func:`fleetform.sim.export.to_csv`)."""
        from .export import to_csv

        return to_csv(self, path)

    def to_mat(self, path):
        """Write the run as a MATLAB .mat file (:func:`fleetform.sim.export.to_mat`)."""
        from .export import to_mat

        return to_mat(self, path)

    def animate(self, path, **kw):
        """Write a 3D animation (GIF, or MP4 with ffmpeg) (:func:`fleetform.viz.animate.animate`)."""
        from ..viz.animate import animate

        return animate(self, path, **kw)
