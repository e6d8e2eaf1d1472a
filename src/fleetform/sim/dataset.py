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

Values are stored as float64 without loss (deflate after byte shuffle, no fill value), so
``load_netcdf(p)[name].values`` equals the SimResult array bit for bit, NaNs of a faulted run
included. The file holds each value once: the packed ``raw_*`` arrays that rebuild the
SimResult are stored without the columns a variable repeats (:func:`compact`), and
:func:`packed_arrays` restores them bit for bit. The variables computed from the packed arrays
(:data:`DERIVED`: ``att_err``, ``shape_err``, the coupling metrics, the safety records), which
the lossless reload does not read but computes again, are stored as float32 (attribute
``stored_as``): 7 significant digits for plotting and analysis at half the bytes.

Adding a variable: a :class:`VariableGroup` in :data:`VARIABLE_GROUPS` (one place; see there).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import write_netcdf
from .._version import __version__
from ..analysis.metrics import shape_error
from ..control.safety import pair_clearance
from ..vehicles import layout as L
from .record import REC_OFFSETS

__all__ = [
    "COMPONENTS",
    "COUPLED_VARIABLES",
    "VARIABLES",
    "VARIABLE_GROUPS",
    "VariableGroup",
    "load_netcdf",
    "packed_arrays",
    "save_netcdf",
    "scenario_repr",
    "scenario_sha256",
    "shape_error",
    "to_dataset",
    "write_dataset",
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
    "f": (SCA, "N", "thrust magnitude f_i along -e3 of B, f = |f_r e3 + R_r^T R_f m u| ((4.19) corrected, docs/thesis-errata.md)"),
    "tau": (VEC, "N m", "control torque tau_i, in B ((4.32) corrected, docs/thesis-errata.md)"),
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
    "omega_d": (VEC, "rad s-1", "angular velocity omega_id of the desired attitude R_d relative to R, in D ((4.27) corrected, docs/thesis-errata.md)"),
    "f_d": (VEC, "1", "desired thrust direction f_id (unit vector), in R ((4.20) corrected, docs/thesis-errata.md)"),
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


@dataclass(frozen=True)
class VariableGroup:
    """Result variables that a feature or a vehicle adds: the one place to change.

    ``variables``: name → (dims, units, description), dims from ``time``, ``agent``,
    ``component`` (x, y, z), ``row``/``col`` (3 × 3) or a new dimension of the group's own (its
    size is read from the values, e.g. ``rotor``); ``when(result)``: whether a run has them
    (e.g. ``result.X.shape[1] >= L.NX_HW``); ``value(result, name)``: the array (time, agent, …),
    e.g. a slice of the packed state. The dataset, its netCDF file, CSV/MAT export and attribute
    access on the result (``result.rotor_thrust``) then follow; variables computed from the
    packed arrays need nothing else for the lossless reload (the packed arrays hold the run)."""

    variables: dict[str, tuple[tuple[str, ...], str, str]]
    when: Callable[[object], bool]
    value: Callable[[object, str], np.ndarray] | None = None


def _coupled(result) -> bool:
    return str(getattr(result.scenario, "law", "none")) != "none"


#: the safety filter's records (issue 13, control/safety.py)
SAFETY_VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "clearance": (("time",), "m", "smallest pairwise clearance to the protected (downwash) regions; < 0 inside"),
    "filter_active": (SCA, "1", "1 where the safety filter changed the agent's virtual input u"),
    "filter_set": (SCA, "1", "index of the agent's active constraint set (0: filter inactive); it changes at every "
                   "active-set switch, where omega_d jumps"),
}  # fmt: skip


def _safety(result) -> bool:
    return getattr(result.scenario, "safety", None) is not None


def _safety_value(result, name: str) -> np.ndarray:
    if name == "filter_active":
        return (result.A[:, :, L.A_FILTER] != 0.0).astype(float)
    if name == "filter_set":
        return result.A[:, :, L.A_FILTER]
    sf = result.scenario.safety
    return pair_clearance(result.X[:, :, L.RHO : L.RHO + 3], sf.radius, sf.height)[0]


#: the optional variables of a quadrotor result, in dataset order (append a VariableGroup here)
VARIABLE_GROUPS: list[VariableGroup] = [
    VariableGroup(COUPLED_VARIABLES, when=_coupled),  # values: SimResult properties
    VariableGroup(SAFETY_VARIABLES, when=_safety, value=_safety_value),
]


def group_value(result, name: str) -> np.ndarray:
    """The value of the group variable ``name`` of ``result``; AttributeError if none has it."""
    for g in VARIABLE_GROUPS:
        if name in g.variables and g.value is not None:
            if not g.when(result):
                raise AttributeError(
                    f"{type(result).__name__}: this run has no {name!r} (its feature is off)"
                )
            return g.value(result, name)
    raise AttributeError(f"{type(result).__name__} has no attribute {name!r}")


#: packed-array columns that a dataset variable repeats exactly: raw name → (first column, variable)
#: (the variable's values are these columns, reshaped). :func:`write_dataset` stores only the other
#: columns and :func:`packed_arrays` puts the repeated ones back, bit for bit.
RAW_COVERED: dict[str, tuple[tuple[int, str], ...]] = {
    "raw_X": ((L.RHO, "rho"), (L.NU, "nu"), (L.ROT, "R"), (L.OMEGA, "omega"), (L.WDISS, "dissipated")),
    "raw_U": ((L.U_F, "f"), (L.U_TAU, "tau")),
    "raw_A": ((L.A_FD, "f_d"), (L.A_OMD, "omega_d"), (L.A_RE, "R_e"), (L.A_OME, "omega_e"), (L.A_VATT, "V_att")),
    "raw_S": tuple((REC_OFFSETS[k][0], k) for k in ("rho_r", "R_r", "omega_r", "f_r", "rho_e", "nu_e", "u", "u_cmd")),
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


#: how :func:`json_text` writes a non-finite number (strict JSON has no Infinity or NaN)
NONFINITE_TEXT = {math.inf: "inf", -math.inf: "-inf"}


def _plain(obj):
    """``obj`` with arrays as lists, numpy scalars as Python numbers, ±∞ as ``"inf"``/``"-inf"``,
    NaN as ``"nan"`` and anything else unknown as its str."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else NONFINITE_TEXT.get(obj, "nan")
    if hasattr(obj, "tolist"):
        return _plain(obj.tolist())
    return str(obj)


def json_text(obj, **kw) -> str:
    """Strict JSON (RFC 8259, no ``Infinity``/``NaN`` tokens) for dataset attributes and
    ``fleetform check --json``: arrays as lists, a non-finite number as the string ``"inf"``,
    ``"-inf"`` or ``"nan"``, anything else unknown as its str; ``kw`` go to :func:`json.dumps`.
    :func:`json_read` reads the numbers back."""
    return json.dumps(_plain(obj), allow_nan=False, **kw)


def _numbers_back(obj):
    if isinstance(obj, dict):
        return {k: _numbers_back(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_numbers_back(v) for v in obj]
    if obj in ("inf", "-inf", "nan"):
        return float(obj)
    return obj


def json_read(text: str):
    """The value of :func:`json_text` (``"inf"``, ``"-inf"``, ``"nan"`` read as floats; a file
    written before, with ``Infinity``/``NaN`` tokens, reads too)."""
    return _numbers_back(json.loads(text))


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
    sizes = {"time": nt, "agent": n, "component": 3, "row": 3, "col": 3}
    items = [(name, spec, None) for name, spec in VARIABLES.items()]
    for g in VARIABLE_GROUPS:
        if g.when(result):
            items += [(name, spec, g.value) for name, spec in g.variables.items()]
    for name, (dims, units, desc), value in items:
        if name == "shape_err":
            values = shape_error(result.rho, result.rho_r)
        else:
            values = getattr(result, name) if value is None else value(result, name)
        values = np.ascontiguousarray(values, dtype=np.float64)
        expect = tuple(sizes.get(d, values.shape[k] if k < values.ndim else -1) for k, d in enumerate(dims))
        if values.shape != expect:
            raise ValueError(f"{name}: expected shape {expect}, got {values.shape}")
        data_vars[name] = (dims, values, {"units": units, "description": desc})
    for name, (dims, values, units, desc) in getattr(result, "extra", {}).items():
        data_vars[name] = (dims, np.asarray(values), {"units": units, "description": desc, "extra": 1})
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
        attrs = {"units": "mixed", "description": desc}
        covered = [[c, v] for c, v in RAW_COVERED.get(name, ()) if v in data_vars]
        if covered:
            attrs["covered_by"] = json.dumps(covered)
        data_vars[name] = (dims, np.ascontiguousarray(values, dtype=np.float64), attrs)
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
    sensing = getattr(sc, "sensing", None)
    if sensing is not None:  # the seed a measured run's noise was drawn from (the top-level seed: a label)
        attrs["sensing_seed"] = int(sensing.seed)
    if integ is not None:
        attrs.update(
            dt=float(integ.dt), duration=float(integ.duration), control=str(integ.control),
            hold=int(integ.hold), record_every=int(integ.record_every), integrator="RK4 (fixed step)",
        )  # fmt: skip
    attrs["vehicle"] = "quadrotor"
    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def _scenario_toml(sc) -> str:
    """The scenario as a scenario file (lossless), or "" where the writer refuses it (a
    ParameterError: e.g. printed (negative-control) forms, a test switch; a TypeError: not a
    scenario). Any other error is a bug and is raised. The command line refuses such a scenario
    before the run (:func:`fleetform.cli.common.require_storable`)."""
    from ..errors import ParameterError
    from ..scenarios.files import dumps

    try:
        return dumps(sc)
    except (ParameterError, TypeError):
        return ""


def _width(ds, name: str) -> int:
    return int(np.prod([ds.sizes[d] for d in ds[name].dims[2:]], dtype=int))


def _unpacked(ds, name: str) -> np.ndarray:
    """The packed array ``name`` (time, agent, column), its repeated columns put back from the
    variables that hold them (see :data:`RAW_COVERED`)."""
    da = ds[name]
    stored = np.asarray(da.values)
    if "stored_columns" not in da.attrs:  # written whole (in memory, or by an older fleetform)
        return stored.copy()
    ncol = int(da.attrs["columns"])
    out = np.empty((*stored.shape[:2], ncol), dtype=np.float64)
    out[..., json.loads(da.attrs["stored_columns"])] = stored
    for col, var in json.loads(da.attrs["covered_by"]):
        v = np.asarray(ds[var].values, dtype=np.float64)
        out[..., col : col + _width(ds, var)] = v.reshape(*v.shape[:2], -1)
    return out


def packed_arrays(ds, source: str = "dataset") -> dict:
    """The fields of the :class:`~fleetform.sim.result.SimResult` stored in a dataset of
    :func:`to_dataset` (or its netCDF file): the packed arrays bit for bit, the scenario from its
    stored scenario file, the fault and the analysis. Raises ParameterError for a dataset without them."""
    from ..errors import ParameterError

    missing = [k for k in ("raw_X", "raw_U", "raw_A", "raw_S", "raw_P") if k not in ds]
    if missing:
        raise ParameterError(f"{source}: not a fleetform result file (missing {', '.join(missing)})")
    text = str(ds.attrs.get("scenario_toml", ""))
    if text:
        from ..scenarios.files import loads

        scenario = loads(text, source=f"{source} (stored scenario)")
    else:
        raise ParameterError(
            f"{source}: the scenario was not stored (it cannot be written as a scenario file)"
        )
    fault = ds.attrs.get("fault", "none")
    return dict(
        scenario=scenario, t=ds["time"].values.copy(), X=_unpacked(ds, "raw_X"), U=_unpacked(ds, "raw_U"),
        A=_unpacked(ds, "raw_A"), S=_unpacked(ds, "raw_S"), P=ds["raw_P"].values.copy(),
        fault=None if fault == "none" else json_read(fault), analysis=json_read(ds.attrs.get("analysis", "{}")),
        extra={k: (v.dims, v.values.copy(), v.attrs["units"], v.attrs["description"])
               for k, v in ds.data_vars.items() if v.attrs.get("extra")},
    )  # fmt: skip


def compact(ds):
    """The dataset as :func:`write_dataset` stores it: each packed ``raw_*`` array without the
    columns that a variable of the dataset repeats exactly (attribute ``covered_by``; their
    indices are kept in ``stored_columns``, the total in ``columns``). Lossless:
    :func:`packed_arrays` restores them bit for bit from those float64 variables."""
    out = ds.copy()
    for name in list(ds.data_vars):
        da = ds[name]
        if "covered_by" not in da.attrs or "stored_columns" in da.attrs:
            continue
        ncol = da.shape[-1]
        keep = np.ones(ncol, dtype=bool)
        for col, var in json.loads(da.attrs["covered_by"]):
            keep[col : col + _width(ds, var)] = False
        cols = np.flatnonzero(keep)
        dim = da.dims[-1]
        attrs = dict(da.attrs, stored_columns=json.dumps(cols.tolist()), columns=int(ncol))
        out = out.drop_vars(name)
        out[name] = (
            (*da.dims[:-1], f"{dim}_stored"),
            np.ascontiguousarray(da.values[..., cols]),
            attrs,
        )
    return out


#: the variables of a quadrotor file that the packed arrays determine and :func:`packed_arrays`
#: does not read (their values are computed again from them on reload): those no ``raw_*`` column
#: repeats (:data:`RAW_COVERED`). Stored as float32; an ``extra`` is stored as given.
DERIVED = frozenset(
    {*VARIABLES, *(v for g in VARIABLE_GROUPS for v in g.variables)}
    - {v for cols in RAW_COVERED.values() for _, v in cols}
)

#: HDF5 filters of every variable: deflate (zlib) after byte shuffle, both lossless
COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}


#: samples per HDF5 chunk along time (a chunk is one component's time series: smooth, so the
#: shuffled bytes compress better than rows of mixed components)
TIME_CHUNK = 8192
#: values a chunk holds at least: a short run's chunk spans ⌈CHUNK_VALUES / samples⌉ agents (one
#: component each), so that a 200-agent run of 201 samples is not 20 000 chunks of 1.6 kB, each with
#: its index entry and a deflate stream too short to compress well (−10 % of the demo's results)
CHUNK_VALUES = 4096


def _chunks(da) -> dict:
    if "time" not in da.dims or da.size == 0:
        return {}
    T = da.sizes["time"]
    agents = -(-CHUNK_VALUES // max(T, 1))

    def size(d, n):
        return min(n, TIME_CHUNK) if d == "time" else min(n, agents) if d == "agent" else 1

    return {"chunksizes": tuple(size(d, n) for d, n in zip(da.dims, da.shape, strict=True))}


def write_dataset(ds, path) -> Path:
    """Write a result's dataset to ``path`` (netCDF4/HDF5 via h5netcdf) atomically: a temporary
    file in the same directory, then :func:`os.replace`, so readers never see a partial file.
    Compressed (:data:`COMPRESSION`, chunks of one component's time series) and
    :func:`compact`: lossless for everything the reload reads; the :data:`DERIVED` variables as
    float32. Creates the parent directory.
    Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = compact(ds)
    encoding = {name: {**COMPRESSION, "_FillValue": None, **_chunks(ds[name])} for name in ds.data_vars}
    quadrotor = ds.attrs.get("vehicle") == "quadrotor"  # (another kind's variables are its own)
    for name in ds.data_vars:
        if quadrotor and name in DERIVED and not ds[name].attrs.get("extra") and ds[name].dtype == np.float64:
            encoding[name]["dtype"] = "float32"
            ds[name].attrs["stored_as"] = (
                "float32 (computed from the packed raw_* arrays; load_result computes it again)"
            )
    encoding["time"] = {"_FillValue": None}
    return write_netcdf(path, ds, encoding=encoding)  # in memory, then an atomic write (fleetform._atomic)


def save_netcdf(result, path) -> Path:
    """Write ``result.to_dataset()`` with :func:`write_dataset`; returns the path."""
    return write_dataset(result.to_dataset(), path)


def load_netcdf(path):
    """Read a file written by :func:`save_netcdf` fully into memory (the file is closed again)."""
    import xarray as xr

    return xr.load_dataset(Path(path), engine="h5netcdf", decode_timedelta=False)
