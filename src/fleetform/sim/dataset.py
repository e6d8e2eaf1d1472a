"""A :class:`~fleetform.sim.result.SimResult` as a self-describing :class:`xarray.Dataset`, and
its netCDF file (HDF5, engine ``h5netcdf``).

Layout: dimensions ``time`` × ``agent`` × ``component`` (coordinates ``"x", "y", "z"``: the axes
of the frame named in each variable's description); 3 × 3 matrices use ``row`` × ``col`` instead
of ``component``; scalars per agent are ``time`` × ``agent``. Variables carry the thesis names
(``rho``, ``nu``, ``R``, ``omega``, ``f``, ``tau``, ``rho_r``, ``R_r``, ``omega_r``, ``f_r``,
``rho_e``, ``nu_e``, ``u``, ``R_e``, ``att_err``, ``omega_e``, ``omega_d``, ``f_d``, ``V_att``,
``dissipated``, ``shape_err``), each with ``units`` and ``description`` attributes.

Frames: I inertial NED (z down, gravity +g e3); B body (thrust along −e3 of B); F formation
(R_f maps F to I); R reference body (R_r maps R to I); D desired (R_d maps D to R).

Values are stored as float64 without loss (gzip is lossless, no fill value), so
``load_netcdf(p)[name].values`` equals the SimResult array bit for bit, NaNs of a faulted run
included.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
from pathlib import Path

import numpy as np

from .. import __version__
from .._atomic import atomic_path
from ..analysis.metrics import shape_error

__all__ = [
    "COMPONENTS",
    "COUPLED_VARIABLES",
    "VARIABLES",
    "load_netcdf",
    "load_result",
    "save_netcdf",
    "scenario_repr",
    "scenario_sha256",
    "shape_error",
    "to_dataset",
]

COMPONENTS = ("x", "y", "z")

#: frames named in the descriptions
FRAMES = (
    "I inertial NED (z down, gravity +g e3); B body (thrust along -e3 of B); F formation (R_f maps F to I); "
    "R reference body (R_r maps R to I); D desired (R_d maps D to R)"
)

VEC = ("time", "agent", "component")
MAT = ("time", "agent", "row", "col")
SCA = ("time", "agent")

#: name → (dims, units, description). Values come from the SimResult property of the same name,
#: except ``shape_err`` (:func:`shape_error`).
VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "rho": (VEC, "m", "position rho_i of the centre of mass, in I (4.1)"),
    "nu": (VEC, "m s-1", "velocity nu_i, in B (rho_dot = R nu) (4.1)"),
    "R": (MAT, "1", "attitude R_i, rotation matrix from B to I, R[row, col] (4.1)"),
    "omega": (VEC, "rad s-1", "angular velocity omega_i of B relative to I, in B (4.1)"),
    "f": (SCA, "N", "thrust magnitude f_i along -e3 of B, f = |f_r e3 + R_r^T R_f m u| ((4.19) corrected, ERRATA.md)"),
    "tau": (VEC, "N m", "control torque tau_i, in B ((4.32) corrected, ERRATA.md)"),
    "rho_r": (VEC, "m", "reference position rho_ir = rho_f + R_f p_i, in I (4.41)"),
    "R_r": (MAT, "1", "reference attitude R_ir from flatness, rotation matrix from R to I, R_r[row, col] (4.2)"),
    "omega_r": (VEC, "rad s-1", "reference angular velocity omega_ir, in R (4.2)"),
    "f_r": (SCA, "N", "reference thrust f_ir (4.2)"),
    "rho_e": (VEC, "m", "position error rho_ie = R_f^T (rho_ir - rho_i), in F (4.7a)"),
    "nu_e": (VEC, "m s-1", "velocity error nu_ie = R_f^T (rho_dot_ir - R_i nu_i), in F (4.7b)"),
    "u": (VEC, "m s-2", "virtual input u_i of the position loop (saturated PD plus coupling), in F (4.11)"),
    "R_e": (MAT, "1", "attitude error R_ie = R_d^T R_r^T R, rotation matrix from B to D (4.29a)"),
    "att_err": (SCA, "rad", "attitude error angle of R_ie, in [0, pi]"),
    "omega_e": (VEC, "rad s-1", "angular velocity error omega_ie = omega - R^T R_r omega_r - R_e^T omega_d, in B (4.29b)"),
    "omega_d": (VEC, "rad s-1", "angular velocity omega_id of the desired attitude R_d relative to R, in D ((4.27) corrected, ERRATA.md)"),
    "f_d": (VEC, "1", "desired thrust direction f_id (unit vector), in R ((4.20) corrected, ERRATA.md)"),
    "V_att": (SCA, "J", "attitude Lyapunov function V = 1/2 omega_e^T J omega_e + kappa sum_s k_s (1 - e_s^T R_e e_s) (2.65)"),
    "dissipated": (SCA, "J", "integral of omega_e^T K_omega omega_e dt accumulated by the integrator"),
    "shape_err": (SCA, "m", "formation-shape error |mean_{j != i} ((rho_i - rho_j) - (rho_ir - rho_jr))|, independent of where the fleet is (frame-invariant norm); 0 for one agent"),
}  # fmt: skip

#: variables written for coupled runs (law thesis or consensus) in addition to VARIABLES
COUPLED_VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "rho_tilde": (VEC, "m", "generalized coordinate rho~_i = sum_j [K~_rho]_ij rho_je, K~ = I - L, in F (4.62a)"),
    "nu_tilde": (VEC, "m s-1", "generalized coordinate nu~_i = sum_j [K~_nu]_ij nu_je, in F (4.62b)"),
    "rho_eps": (VEC, "m", "coupling error rho_i,eps = sum_{j in N_i} (rho_je - rho_ie), in F (4.89a)"),
    "nu_eps": (VEC, "m s-1", "coupling error nu_i,eps = sum_{j in N_i} (nu_je - nu_ie), in F (4.89b)"),
    "u_cmd": (VEC, "m s-2", "commanded input before the solve: U~_i (4.66) (thesis law) or u_i (consensus), in F"),
}  # fmt: skip


# --- scenario identity ---------------------------------------------------------------------------


def scenario_repr(obj) -> str:
    """A canonical, complete repr of a scenario: every dataclass field (also those hidden from the
    default repr, such as a signal's ``params``), floats at full precision, arrays in full.

    The default ``repr(Scenario)`` omits signal parameters and rounds arrays, so two different
    scenarios could share it; this one does not."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        inner = ", ".join(f"{f.name}={scenario_repr(getattr(obj, f.name))}" for f in dataclasses.fields(obj))
        return f"{type(obj).__name__}({inner})"
    if isinstance(obj, np.ndarray):
        return f"array({obj.dtype.str}, {list(obj.shape)}, {scenario_repr(obj.tolist())})"
    if isinstance(obj, np.generic):
        return scenario_repr(obj.item())
    if isinstance(obj, tuple | list):
        items = ", ".join(scenario_repr(x) for x in obj)
        return f"({items},)" if isinstance(obj, tuple) else f"[{items}]"
    if isinstance(obj, dict):
        return "{" + ", ".join(f"{scenario_repr(k)}: {scenario_repr(v)}" for k, v in obj.items()) + "}"
    return repr(obj)  # float repr round-trips exactly


def scenario_sha256(scenario) -> str:
    """sha256 (hex) of :func:`scenario_repr`: equal for equal scenarios, different otherwise."""
    return hashlib.sha256(scenario_repr(scenario).encode("utf-8")).hexdigest()


# --- dataset -------------------------------------------------------------------------------------


def json_text(obj) -> str:
    """JSON for dataset attributes: arrays as lists, anything else unknown as its str."""
    return json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def to_dataset(result):
    """The result as an :class:`xarray.Dataset` (time × agent × component, see the module doc)."""
    import xarray as xr

    sc = result.scenario
    t = np.asarray(result.t, dtype=float)
    nt = t.shape[0]
    n = result.X.shape[1]
    agents = getattr(sc, "agents", None)
    names = [a.name for a in agents] if agents else [f"agent{i}" for i in range(n)]
    data_vars = {}
    law = str(getattr(sc, "law", "none"))
    variables = VARIABLES | (COUPLED_VARIABLES if law != "none" else {})
    for name, (dims, units, desc) in variables.items():
        if name == "shape_err":
            values = shape_error(result.rho, result.rho_r)
        else:
            values = getattr(result, name)
        values = np.ascontiguousarray(values, dtype=np.float64)
        expect = {VEC: (nt, n, 3), MAT: (nt, n, 3, 3), SCA: (nt, n)}[dims]
        if values.shape != expect:
            raise ValueError(f"{name}: expected shape {expect}, got {values.shape}")
        data_vars[name] = (dims, values, {"units": units, "description": desc})
    for name, (dims, values, units, desc) in getattr(result, "extra", {}).items():  # e.g. the safety filter's
        data_vars[name] = (dims, np.asarray(values, dtype=np.float64), {"units": units, "description": desc})
    coords = {
        "time": ("time", t.copy(), {"units": "s", "description": "simulation time t"}),
        "agent": ("agent", np.array(names, dtype=object), {"description": "agent name"}),
        "component": ("component", list(COMPONENTS), {"description": "vector component, in the frame of the variable"}),
        "row": ("row", list(COMPONENTS), {"description": "matrix row (axis of the target frame)"}),
        "col": ("col", list(COMPONENTS), {"description": "matrix column (axis of the source frame)"}),
    }  # fmt: skip
    raw = {  # the packed arrays, so that load_result rebuilds the SimResult bit for bit
        "raw_X": (("time", "agent", "x_col"), result.X, "packed state X (layout: fleetform.vehicles.layout)"),
        "raw_U": (("time", "agent", "u_col"), result.U, "packed input U = (f, tau)"),
        "raw_A": (("time", "agent", "a_col"), result.A, "packed diagnostics A"),
        "raw_S": (("time", "agent", "s_col"), result.S, "recorded controller scratch columns (fleetform.sim.result.REC_S)"),
        "raw_P": (("agent", "p_col"), result.P, "packed parameters P"),
    }  # fmt: skip
    for name, (dims, values, desc) in raw.items():
        data_vars[name] = (
            dims,
            np.ascontiguousarray(values, dtype=np.float64),
            {"units": "mixed", "description": desc},
        )
    integ = getattr(sc, "integration", None)
    attrs = {
        "title": f"fleetform simulation: {getattr(sc, 'name', 'custom')}",
        "scenario": str(getattr(sc, "name", "custom")),
        "scenario_description": str(getattr(sc, "description", "")),
        "fleetform_version": __version__,
        "seed": int(getattr(sc, "seed", 0)),
        "scenario_sha256": scenario_sha256(sc),
        "law": law,
        "n_agents": int(n),
        "complete": int(result.fault is None),
        "fault": json_text(result.fault) if result.fault is not None else "none",
        "analysis": json_text(result.analysis or {}),
        "frames": FRAMES,
        "scenario_toml": _scenario_toml(sc),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    if integ is not None:
        attrs.update(
            dt=float(integ.dt), duration=float(integ.duration), control=str(integ.control),
            hold=int(integ.hold), record_every=int(integ.record_every), integrator="RK4 (fixed step)",
        )  # fmt: skip
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def _scenario_toml(sc) -> str:
    """The scenario as a scenario file (lossless), or "" where it cannot be written as one."""
    try:
        from ..scenarios.files import dumps

        return dumps(sc)
    except Exception:  # e.g. printed (negative-control) forms, or not a quadrotor scenario
        return ""


def load_result(path):
    """The :class:`~fleetform.sim.result.SimResult` saved in ``path`` by :func:`save_netcdf`, rebuilt
    losslessly: the packed arrays bit for bit, the scenario from its stored scenario file, the
    fault and the analysis. Raises ParameterError for a file without them."""
    from ..errors import ParameterError
    from .result import SimResult

    ds = load_netcdf(path)
    missing = [k for k in ("raw_X", "raw_U", "raw_A", "raw_S", "raw_P") if k not in ds]
    if missing:
        raise ParameterError(f"{path}: not a fleetform result file (missing {', '.join(missing)})")
    text = str(ds.attrs.get("scenario_toml", ""))
    if text:
        from ..scenarios.files import loads

        scenario = loads(text, source=f"{path} (stored scenario)")
    else:
        raise ParameterError(f"{path}: the scenario was not stored (it cannot be written as a scenario file)")
    fault = ds.attrs.get("fault", "none")
    return SimResult(
        scenario=scenario,
        t=ds["time"].values.copy(),
        X=ds["raw_X"].values.copy(),
        U=ds["raw_U"].values.copy(),
        A=ds["raw_A"].values.copy(),
        S=ds["raw_S"].values.copy(),
        P=ds["raw_P"].values.copy(),
        fault=None if fault == "none" else json.loads(fault),
        analysis=json.loads(ds.attrs.get("analysis", "{}")),
    )


def save_netcdf(result, path) -> Path:
    """Write the result's dataset to ``path`` (netCDF4/HDF5 via h5netcdf) atomically: a temporary
    file in the same directory, then :func:`os.replace`, so readers never see a partial file.
    Creates the parent directory. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = to_dataset(result)
    encoding = {
        name: {"zlib": True, "complevel": 4, "shuffle": True, "_FillValue": None} for name in ds.data_vars
    }
    encoding["time"] = {"_FillValue": None}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
    return path


def load_netcdf(path):
    """Read a file written by :func:`save_netcdf` fully into memory (the file is closed again)."""
    import xarray as xr

    return xr.load_dataset(Path(path), engine="h5netcdf", decode_timedelta=False)
