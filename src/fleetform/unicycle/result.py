"""UnicycleResult: the recorded run with thesis names, and its self-describing xarray Dataset /
netCDF file (the conventions of :mod:`fleetform.sim.dataset`: time × agent × component, ``units``
and ``description`` on every variable, float64 without loss, atomic write).

Planar quantities: ``component`` = ("x", "y") in the frame named by the description. Frames:
I inertial plane (the x–y plane of NED: x north, y east; headings are yaws about +z, from x towards
y); B_i body (x forward along the wheels' rolling direction); F formation (R_f maps F to I);
R_i reference robot (R_r = R(φ_r) maps R_i to I); D_i desired heading (R_d maps D_i to R_i).
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from .._atomic import atomic_path
from ..analysis import metrics
from ..sim.dataset import scenario_sha256
from .control import X_OMEGA, X_PHI, X_RHO, X_THD, X_V, X_W
from .flatness import as_real

__all__ = ["COMPONENTS", "UnicycleResult", "VARIABLES", "pad3"]

COMPONENTS = ("x", "y")
FRAMES = (
    "I inertial plane (x-y plane of NED; headings are yaws about +z from x towards y); B body (x forward); "
    "F formation (R_f maps F to I); R reference robot (R_r maps R to I); D desired heading (R_d maps D to R)"
)

VEC = ("time", "agent", "component")
SCA = ("time", "agent")
TIM = ("time",)
TVEC = ("time", "component")
EDGE = ("time", "edge", "component")

#: name → (dims, units, description); values come from the UnicycleResult property of that name
VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "rho": (VEC, "m", "position rho_i = (x, y) of the centre of mass (axle centre), in I (3.9a)"),
    "phi": (SCA, "rad", "heading phi_i, R_i = R(phi_i) maps B to I (3.1); unwrapped"),
    "v": (SCA, "m s-1", "forward speed v_i, rho_dot = R_i v_i e1 (3.9a); no side slip (3.4)"),
    "omega": (SCA, "rad s-1", "angular rate omega_i (3.9c)"),
    "f": (SCA, "N", "realised forward force f_i = F_L + F_R (3.9b), (3.10a)"),
    "tau": (SCA, "N m", "realised torque tau_i = (F_R - F_L) b (3.9d), (3.10b)"),
    "f_cmd": (SCA, "N", "commanded forward force before wheel-force limits"),
    "tau_cmd": (SCA, "N m", "commanded torque (3.59) before wheel-force limits"),
    "F_L": (SCA, "N", "realised left wheel force, |F_L| <= wheel_force_max (3.11)"),
    "F_R": (SCA, "N", "realised right wheel force, |F_R| <= wheel_force_max (3.11)"),
    "F_L_cmd": (SCA, "N", "demanded left wheel force 1/2 (f - tau/b) (3.11)"),
    "F_R_cmd": (SCA, "N", "demanded right wheel force 1/2 (f + tau/b) (3.11)"),
    "wheel_saturated": (SCA, "1", "1 where a demanded wheel force exceeded wheel_force_max and was clipped"),
    "wheel_speed_L": (SCA, "rad s-1", "left wheel speed (v - b omega) / r_w"),
    "wheel_speed_R": (SCA, "rad s-1", "right wheel speed (v + b omega) / r_w"),
    "rho_f": (TVEC, "m", "formation centre rho_f, in I (3.20)"),
    "phi_f": (TIM, "rad", "formation heading phi_f, R_f = R(phi_f) maps F to I (3.19)"),
    "rho_r": (VEC, "m", "reference position rho_ir = rho_f + R_f p_i, in I (3.20)"),
    "phi_r": (SCA, "rad", "reference heading phi_ir = atan2(y_r', x_r') (3.13b), in (-pi, pi]"),
    "v_r": (SCA, "m s-1", "reference speed v_ir = |rho_r'| (3.14a)"),
    "omega_r": (SCA, "rad s-1", "reference rate omega_ir = (x'y'' - y'x'')/v^2 ((3.13c) corrected, ERRATA.md)"),
    "f_r": (SCA, "N", "reference force f_ir = m v_r' (3.12b)"),
    "tau_r": (SCA, "N m", "reference torque tau_ir = J omega_r' ((3.12d), (3.15b) corrected)"),
    "rho_e": (VEC, "m", "position error rho_ie = R_f^T (rho_ir - rho_i) of the centre, in F (3.23a)"),
    "nu_e": (VEC, "m s-1", "velocity error nu_ie = R_f^T (rho_ir' - R_i v_i e1) of the centre, in F (3.23b)"),
    "rho_e_point": (VEC, "m", "position error of the tracked point in F (backstepping: the centre, = rho_e; offaxle: p = rho + d R e1)"),
    "nu_e_point": (VEC, "m s-1", "velocity error of the tracked point in F"),
    "rho_t": (VEC, "m", "generalized coordinates rho~_i = [K~_rho rho_e]_i of the tracked point, in F (3.68a)"),
    "nu_t": (VEC, "m s-1", "generalized coordinates nu~_i = [K~_nu nu_e]_i of the tracked point, in F (3.68b)"),
    "u": (VEC, "m s-2", "virtual input u_i (acceleration error the robot realises), in F (3.25), (3.72)"),
    "U_t": (VEC, "m s-2", "generalized input U~_i of the coupling law (= u for laws none, consensus), in F (3.72)"),
    "phi_e": (SCA, "rad", "heading error angle of R_ie = R_d^T R_r^T R (3.44a) (offaxle: R_r^T R (3.16c)), in (-pi, pi]"),
    "omega_e": (SCA, "rad s-1", "heading rate error omega_ie = omega - omega_r - omega_d (3.44b) (offaxle: (3.16d))"),
    "omega_d": (SCA, "rad s-1", "rate of the desired heading R_d relative to R_i, R_d' = R_d S(omega_d) (3.53a) (backstepping: e2^T R^T a_d / v - omega_r)"),
    "theta_d": (SCA, "rad", "angle of the desired heading R_d (D to R), a controller state (backstepping)"),
    "V_heading": (SCA, "J", "heading Lyapunov function V = 1/2 c_R Tr(I - R_e) + 1/2 J omega_e^2 (2.58); non-increasing for backstepping without wheel saturation"),
    "dissipated": (SCA, "J", "integral of c_omega omega_e^2 dt carried by the integrator (backstepping)"),
    "shape_err": (SCA, "m", "formation-shape error |mean_{j != i} ((rho_i - rho_j) - (rho_ir - rho_jr))| (fleetform.analysis.metrics.shape_error), independent of where the fleet is; 0 for one robot"),
    "shape_err_rms": (TIM, "m", "RMS over agents of shape_err (metrics.shape_error_rms)"),
    "rho_eps": (VEC, "m", "agent coupling errors sum_{j in N_i} (rho_je - rho_ie), in F (4.89)-analogue of (3.68)"),
    "nu_eps": (VEC, "m s-1", "agent velocity coupling errors sum_{j in N_i} (nu_je - nu_ie), in F"),
    "rho_ij_eps": (EDGE, "m", "pair coupling errors rho_je - rho_ie for every coupled edge (i, j), in F"),
}  # fmt: skip


def pad3(z: np.ndarray) -> np.ndarray:
    """Planar complex (…) → (…, 3) real with z = 0 (for the metrics of fleetform.analysis)."""
    z = np.asarray(z)
    return np.stack([z.real, z.imag, np.zeros(z.shape)], axis=-1)


def _json(obj) -> str:
    return json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


@dataclass
class UnicycleResult:
    """A recorded unicycle run: arrays (time, agent, …) under thesis names (see :data:`VARIABLES`).

    ``fault`` is None for a complete run, else a dict with code, what, agent, time, step, value;
    the arrays then hold everything up to the fault. ``analysis``: the check's analysis plus the
    wheel-force report."""

    scenario: object
    trace: object
    fault: dict | None = None
    analysis: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.fault is None

    @property
    def t(self) -> np.ndarray:
        return self.trace.t

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.scenario.agents]

    def _r(self, name):
        return self.trace.rec[name]

    # --- state (3.9) ---
    @property
    def rho(self):
        X = self.trace.X
        return np.stack([X[:, :, X_RHO], X[:, :, X_RHO + 1]], axis=-1)

    @property
    def phi(self):
        return self.trace.X[:, :, X_PHI]

    @property
    def v(self):
        return self.trace.X[:, :, X_V]

    @property
    def omega(self):
        return self.trace.X[:, :, X_OMEGA]

    @property
    def theta_d(self):
        return self.trace.X[:, :, X_THD]

    @property
    def dissipated(self):
        return self.trace.X[:, :, X_W]

    @property
    def rho_f(self):
        return as_real(self.trace.rho_f)

    @property
    def phi_f(self):
        return self.trace.phi_f

    @property
    def wheel_saturated(self):
        return self._r("saturated").astype(float)

    def _wheel_speed(self, sign):
        b = np.array([a.params.wheel_base for a in self.scenario.agents])
        r = np.array([a.params.wheel_radius for a in self.scenario.agents])
        return (self.v + sign * b * self.omega) / r

    @property
    def wheel_speed_L(self):
        return self._wheel_speed(-1.0)

    @property
    def wheel_speed_R(self):
        return self._wheel_speed(1.0)

    def _gen(self):
        c, names = self.scenario.coupling, self.names
        return metrics.generalized_coordinates(
            pad3(self._r("rho_e_point")), pad3(self._r("nu_e_point")), c, names
        )

    @property
    def rho_t(self):
        return self._gen()[0][..., :2]

    @property
    def nu_t(self):
        return self._gen()[1][..., :2]

    @property
    def shape_err(self):
        return metrics.shape_error(pad3(self._r("rho_e")), 0.0)

    @property
    def shape_err_rms(self):
        return metrics.shape_error_rms(pad3(self._r("rho_e")), 0.0)

    @property
    def rho_eps(self):
        return metrics.agent_coupling_errors(pad3(self._r("rho_e")), self.scenario.coupling, self.names)[
            ..., :2
        ]

    @property
    def nu_eps(self):
        return metrics.agent_coupling_errors(pad3(self._r("nu_e")), self.scenario.coupling, self.names)[
            ..., :2
        ]

    @property
    def rho_ij_eps(self):
        return metrics.pair_coupling_errors(pad3(self._r("rho_e")), self.scenario.coupling, self.names)[
            ..., :2
        ]

    def __getattr__(self, name):
        # recorded controller quantities by their thesis names (planar vectors as (…, 2) arrays)
        if name in ("trace", "scenario") or name.startswith("__"):
            raise AttributeError(name)
        rec = self.trace.rec
        if name in rec:
            a = rec[name]
            return as_real(a) if np.iscomplexobj(a) else a
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def error_norms(self) -> dict:
        """‖ρ_e‖, ‖ν_e‖, |φ_e|, |ω_e| (time, agent) and the shape error."""
        return {
            "rho_e": np.abs(self._r("rho_e")),
            "nu_e": np.abs(self._r("nu_e")),
            "phi_e": np.abs(self._r("phi_e")),
            "omega_e": np.abs(self._r("omega_e")),
            "shape_err": self.shape_err,
        }

    # --- export --------------------------------------------------------------------------------------

    def to_dataset(self):
        """The run as an :class:`xarray.Dataset` (time × agent × component; see :data:`VARIABLES`)."""
        import xarray as xr

        sc = self.scenario
        t = np.asarray(self.t, dtype=float)
        nt, n = t.shape[0], len(sc.agents)
        edges = [f"{sc.agents[i].name}-{sc.agents[j].name}" for i, j in self._edge_index()]
        data_vars = {}
        for name, (dims, units, desc) in VARIABLES.items():
            values = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            sizes = {"time": nt, "agent": n, "component": 2, "edge": len(edges)}
            expect = tuple(sizes[d] for d in dims)
            if values.shape != expect:
                raise ValueError(f"{name}: expected shape {expect}, got {values.shape}")
            data_vars[name] = (dims, values, {"units": units, "description": desc})
        coords = {
            "time": ("time", t.copy(), {"units": "s", "description": "simulation time t"}),
            "agent": ("agent", np.array(self.names, dtype=object), {"description": "robot name"}),
            "component": ("component", list(COMPONENTS), {"description": "planar vector component, in the frame of the variable"}),
            "edge": ("edge", np.array(edges, dtype=object), {"description": "coupled pair (i, j) of the graph"}),
        }  # fmt: skip
        integ = sc.integration
        attrs = {
            "title": f"fleetform unicycle simulation: {sc.name}",
            "vehicle": "unicycle",
            "scenario": str(sc.name),
            "scenario_description": str(sc.description),
            "fleetform_version": __version__,
            "seed": int(sc.seed),
            "scenario_sha256": scenario_sha256(sc),
            "law": str(sc.law),
            "realisation": str(sc.controller.realisation),
            "n_agents": int(n),
            "complete": int(self.fault is None),
            "fault": _json(self.fault) if self.fault is not None else "none",
            "analysis": _json(self.analysis or {}),
            "frames": FRAMES,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "dt": float(integ.dt),
            "duration": float(integ.duration),
            "record_every": int(integ.record_every),
            "integrator": "RK4 (fixed step, controller at every stage)",
        }
        return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)

    def _edge_index(self):
        from .control import plan

        return [(i, j) for i, j, *_ in plan(self.scenario).edges]

    def to_netcdf(self, path) -> Path:
        """Write :meth:`to_dataset` to ``path`` (netCDF4/HDF5 via h5netcdf) atomically (a temporary file
        in the same directory, then os.replace: readers never see a partial file). Creates the parent
        directory; returns the path."""
        path = Path(path)
        ds = self.to_dataset()
        enc = {
            name: {"zlib": True, "complevel": 4, "shuffle": True, "_FillValue": None} for name in ds.data_vars
        }
        enc["time"] = {"_FillValue": None}
        with atomic_path(path) as tmp:  # fleetform._atomic: temporary file beside it, fsync, os.replace
            ds.to_netcdf(tmp, engine="h5netcdf", encoding=enc)
        return path
