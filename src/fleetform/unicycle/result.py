"""UnicycleResult: the recorded run with thesis names, and its self-describing xarray Dataset /
netCDF file (the conventions of :mod:`fleetform.sim.dataset`: time × agent × component, ``units``
and ``description`` on every variable, float64 without loss, atomic write).

Planar quantities: ``component`` = ("x", "y") in the frame named by the description. Frames:
I inertial plane (the x–y plane of NED: x north, y east; headings are yaws about +z, from x towards
y); B_i body (x forward along the wheels' rolling direction); F formation (R_f maps F to I);
R_i reference robot (R_r = R(φ_r) maps R_i to I); D_i desired heading (R_d maps D_i to R_i).

Lossless reload: the dataset also holds the recorded trace as packed ``raw_*`` arrays (the state
X, every controller record, ρ_f, φ_f and the saturation bookkeeping, float64/int64 as recorded,
complex values as (real, imag) pairs) and the scenario, so :func:`load_unicycle_result` rebuilds
the :class:`UnicycleResult` bit for bit. The scenario is stored twice: as a scenario file
(attribute ``scenario_toml``, where :func:`fleetform.scenarios.files.dumps` can write a unicycle
scenario; "" otherwise) and as a canonical JSON tree of its dataclasses (``scenario_json``: every
init field, floats by their shortest exact repr, arrays with dtype and shape, tuples kept as
tuples), which needs nothing but this module. Loading takes the first of the scenario file, the
JSON tree, and the shipped scenario of the same name (with the file's seed and integration
settings) whose :func:`~fleetform.sim.dataset.scenario_sha256` equals the file's.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib
import json
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .._version import __version__
from ..analysis import metrics
from ..sim.base import Result
from ..sim.dataset import json_read, json_text, scenario_sha256
from .control import X_OMEGA, X_PHI, X_RHO, X_THD, X_V, X_W
from .flatness import as_real

__all__ = [
    "COMPONENTS",
    "UnicycleResult",
    "VARIABLES",
    "load_unicycle_result",
    "pad3",
    "scenario_from_json",
    "scenario_json",
    "unicycle_result_from_dataset",
]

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
    "omega_r": (SCA, "rad s-1", "reference rate omega_ir = (x'y'' - y'x'')/v^2 ((3.13c) corrected, docs/thesis-errata.md)"),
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


# --- the scenario as canonical JSON --------------------------------------------------------------


def _encode(obj):
    """A JSON-able tree that :func:`_decode` turns back into an equal object."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        fields = {f.name: _encode(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.dtype.str, "shape": list(obj.shape), "data": obj.ravel().tolist()}
    if isinstance(obj, np.generic):
        return {"__npscalar__": obj.dtype.str, "value": obj.item()}
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(x) for x in obj]}
    if isinstance(obj, list):
        return [_encode(x) for x in obj]
    if isinstance(obj, dict):
        return {"__dict__": [[_encode(k), _encode(v)] for k, v in obj.items()]}
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise TypeError(f"scenario_json: cannot store a {type(obj).__name__} ({obj!r})")


def _decode(tree):
    if isinstance(tree, list):
        return [_decode(x) for x in tree]
    if not isinstance(tree, dict):
        return tree
    if "__dataclass__" in tree:
        module, _, qualname = str(tree["__dataclass__"]).partition(":")
        if not (module == "fleetform" or module.startswith("fleetform.")):
            raise ValueError(f"scenario_json: class {tree['__dataclass__']!r} is not a fleetform class")
        cls = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise ValueError(f"scenario_json: {tree['__dataclass__']!r} is not a dataclass")
        return cls(**{k: _decode(v) for k, v in tree["fields"].items()})
    if "__ndarray__" in tree:
        return np.array(tree["data"], dtype=np.dtype(tree["__ndarray__"])).reshape(tree["shape"])
    if "__npscalar__" in tree:
        return np.dtype(tree["__npscalar__"]).type(tree["value"])
    if "__tuple__" in tree:
        return tuple(_decode(x) for x in tree["__tuple__"])
    if "__dict__" in tree:
        return {_decode(k): _decode(v) for k, v in tree["__dict__"]}
    raise ValueError(f"scenario_json: unknown node {sorted(tree)!r}")


def scenario_json(scenario) -> str:
    """The scenario as canonical JSON (see the module doc); :func:`scenario_from_json` rebuilds it."""
    return json.dumps(_encode(scenario), separators=(",", ":"))


def scenario_from_json(text: str):
    """The scenario of :func:`scenario_json` (its dataclasses rebuilt and validated again)."""
    return _decode(json.loads(text))


def _scenario_toml(sc) -> str:
    """The scenario as a scenario file, or "" while the file format cannot hold it."""
    try:
        from ..scenarios.files import dumps

        return dumps(sc)
    except Exception:  # a scenario that a file cannot represent (the JSON copy below then serves)
        return ""


@dataclass
class UnicycleResult(Result):
    """A recorded unicycle run: arrays (time, agent, …) under thesis names (see :data:`VARIABLES`).

    ``fault`` is None for a complete run, else a dict with code, what, agent, time, step, value;
    the arrays then hold everything up to the fault. ``analysis``: the check's analysis plus the
    wheel-force report."""

    scenario: object
    trace: object
    fault: dict | None = None
    analysis: dict = field(default_factory=dict)

    vehicle: ClassVar[str] = "unicycle"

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
        data_vars.update(self._raw_vars())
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
            "fault": json_text(self.fault) if self.fault is not None else "none",
            "analysis": json_text(self.analysis or {}),
            "frames": FRAMES,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "dt": float(integ.dt),
            "duration": float(integ.duration),
            "record_every": int(integ.record_every),
            "integrator": "RK4 (fixed step, controller at every stage)",
            "scenario_toml": _scenario_toml(sc),
            "scenario_json": scenario_json(sc),
            "trace_steps": int(self.trace.steps),
            "trace_fault": json_text(self.trace.fault) if self.trace.fault is not None else "none",
        }
        return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)

    def _raw_vars(self) -> dict:
        """The packed trace (``raw_*``) that :func:`unicycle_result_from_dataset` rebuilds it from."""
        tr = self.trace
        out = {"raw_X": (("time", "agent"), tr.X, "packed state X (columns: fleetform.unicycle.control X_*)")}
        for name, a in tr.rec.items():
            out[f"raw_rec_{name}"] = (("time", "agent"), a, f"recorded controller quantity {name}")
        out["raw_rho_f"] = (("time",), tr.rho_f, "formation centre rho_f")
        out["raw_phi_f"] = (("time",), tr.phi_f, "formation heading phi_f")
        for name in ("sat_steps", "sat_first", "peak_cmd", "peak_cmd_time"):
            out[f"raw_{name}"] = (
                ("agent",),
                getattr(tr, name),
                f"saturation bookkeeping {name} of the trace",
            )
        data_vars = {}
        for name, (dims, values, desc) in out.items():
            values = np.asarray(values)
            if name == "raw_X":
                dims = (*dims, "x_col")
            if np.iscomplexobj(values):  # netCDF has no complex type: (real, imag), both float64 exact
                stored, dims, desc = _ri(values), (*dims, "re_im"), desc + " (complex as real, imag)"
            elif values.dtype == bool:
                stored = values.astype(np.int8)
            else:
                stored = np.ascontiguousarray(values)
            data_vars[name] = (
                dims,
                stored,
                {"units": "mixed", "description": desc, "dtype": values.dtype.str},
            )
        return data_vars

    def _edge_index(self):
        from .control import plan

        return [(i, j) for i, j, *_ in plan(self.scenario).edges]

    @classmethod
    def from_dataset(cls, ds, source: str = "dataset") -> UnicycleResult:
        """The result of a dataset of :meth:`to_dataset` (:func:`unicycle_result_from_dataset`)."""
        return unicycle_result_from_dataset(ds, source)


def _ri(z) -> np.ndarray:
    z = np.asarray(z)
    return np.stack([z.real, z.imag], axis=-1)


# --- reload ----------------------------------------------------------------------------------------


def _scenario_of(ds, source: str):
    """The scenario of the dataset (see the module doc); ParameterError if none matches its sha256."""
    from ..errors import ParameterError
    from .model import UnicycleScenario

    attrs = ds.attrs
    sha = str(attrs.get("scenario_sha256", ""))
    tried = []

    def ok(sc) -> bool:
        return isinstance(sc, UnicycleScenario) and scenario_sha256(sc) == sha

    text = str(attrs.get("scenario_toml", "") or "")
    if text:
        try:
            from ..scenarios.files import loads

            sc = loads(text, source=f"{source} (stored scenario)")
            if ok(sc):
                return sc
            tried.append("the stored scenario file differs from the run's scenario")
        except Exception as exc:
            tried.append(f"stored scenario file: {type(exc).__name__}: {exc}")
    text = str(attrs.get("scenario_json", "") or "")
    if text:
        try:
            sc = scenario_from_json(text)
            if ok(sc):
                return sc
            tried.append("the stored scenario (JSON) does not match its sha256")
        except Exception as exc:
            tried.append(f"stored scenario (JSON): {type(exc).__name__}: {exc}")
    name = str(attrs.get("scenario", ""))
    try:
        from ..scenarios import registry

        sc = registry.get(name)
        if not ok(sc):
            sets = [f"seed={int(attrs['seed'])}"] if "seed" in attrs else []
            for key, conv in (("dt", float), ("duration", float), ("record_every", int)):
                if key in attrs:
                    sets.append(f"integration.{key}={conv(attrs[key])!r}")
            sc = registry.override(sc, sets)
        if ok(sc):
            return sc
        tried.append(f"the shipped scenario {name!r} differs")
    except Exception as exc:
        tried.append(f"no shipped scenario {name!r} ({type(exc).__name__})")
    raise ParameterError(f"{source}: cannot rebuild the run's scenario: " + "; ".join(tried))


def unicycle_result_from_dataset(ds, source: str = "dataset") -> UnicycleResult:
    """The :class:`UnicycleResult` of a dataset of :meth:`UnicycleResult.to_dataset` (e.g. read
    back from its netCDF file): the packed trace bit for bit, the scenario, fault and analysis.
    Raises ParameterError for a dataset without them."""
    from ..errors import ParameterError
    from .simulate import Trace

    if ds.attrs.get("vehicle") != "unicycle":
        raise ParameterError(
            f"{source}: not a fleetform unicycle result (attribute vehicle = 'unicycle' missing)"
        )
    need = [
        "raw_X",
        "raw_rho_f",
        "raw_phi_f",
        "raw_sat_steps",
        "raw_sat_first",
        "raw_peak_cmd",
        "raw_peak_cmd_time",
    ]
    missing = [k for k in need if k not in ds]
    rec_names = [str(k)[len("raw_rec_") :] for k in ds.data_vars if str(k).startswith("raw_rec_")]
    if missing or not rec_names:
        raise ParameterError(
            f"{source}: a unicycle result without its packed trace ({', '.join(missing) or 'raw_rec_*'} "
            "missing; written by an older fleetform): run the scenario again to get a reloadable file"
        )

    def raw(name):
        da = ds[name]
        a = np.array(da.values, copy=True)
        dtype = np.dtype(da.attrs.get("dtype", a.dtype.str))
        if "re_im" in da.dims:
            return (a[..., 0] + 1j * a[..., 1]).astype(dtype) if dtype.kind == "c" else a
        return a.astype(dtype)

    def loads(key):
        v = ds.attrs.get(key, "none")
        return None if v in (None, "", "none") else json_read(v)  # "inf" etc. as floats again

    trace = Trace(
        t=np.array(ds["time"].values, dtype=float, copy=True), X=raw("raw_X"),
        rec={name: raw(f"raw_rec_{name}") for name in rec_names}, rho_f=raw("raw_rho_f"),
        phi_f=raw("raw_phi_f"), fault=loads("trace_fault"), steps=int(ds.attrs.get("trace_steps", 0)),
        sat_steps=raw("raw_sat_steps"), sat_first=raw("raw_sat_first"), peak_cmd=raw("raw_peak_cmd"),
        peak_cmd_time=raw("raw_peak_cmd_time"),
    )  # fmt: skip
    return UnicycleResult(
        scenario=_scenario_of(ds, source), trace=trace, fault=loads("fault"), analysis=loads("analysis") or {}
    )


def load_unicycle_result(path) -> UnicycleResult:
    """The :class:`UnicycleResult` saved in ``path`` by :meth:`UnicycleResult.to_netcdf`, rebuilt
    losslessly (see :func:`unicycle_result_from_dataset`)."""
    return UnicycleResult.from_netcdf(path)
