"""Export a run to CSV and to MATLAB ``.mat``, from the one list of variables of
:func:`fleetform.sim.dataset.to_dataset` (a :class:`SimResult` or a Dataset, e.g. from
:func:`~fleetform.sim.dataset.load_netcdf`, may be passed).

CSV (:func:`to_csv`): one tidy, long-format table, one row per value::

    time,agent,variable,component,value,units
    0,uav1,rho,x,0.5,m
    0,uav1,rho,y,0.5,m
    …
    0,uav1,R,xy,0,1
    …
    0,uav1,f,scalar,9.81,N

- ``time`` (s) and ``value`` are written with the shortest repr that reads back to the same
  float64 (exact round trip with Python's ``float``, numpy, and pandas ≥ 3 ``read_csv``; with
  older pandas pass ``float_precision="round_trip"``); NaN is ``NaN``, ±∞ ``inf``/``-inf``.
- ``agent`` is the agent's name; ``variable`` the dataset variable (thesis names: ``rho``, ``nu``,
  ``R``, ``rho_e``, …, see :data:`fleetform.sim.dataset.VARIABLES`); ``units`` its units.
- ``component``: ``x``/``y``/``z`` for a vector (in the frame its description names), ``row`` then
  ``col`` letter for a 3 × 3 matrix (``xy`` is ``R[x, y]``, row x, column y), ``scalar`` for a
  scalar per agent.
- Rows are grouped by variable (dataset order), then time, agent, component; a variable without
  an ``agent`` dimension (none yet) has an empty ``agent``.
- A measured run's per-detection variables (``meas_t_capture``, ``meas_position``, …, dimension
  ``detection``, not ``time``) go to a second, wide table beside it, :func:`detections_path`:
  ``FILE`` with ``-detections`` before its suffix (``run.csv`` → ``run-detections.csv``), one row
  per detection, columns ``detection`` (its index) then one per variable and component
  (``meas_t_capture``, ``meas_t_arrival``, ``meas_position_x``/``_y``/``_z``, ``meas_yaw``,
  ``meas_id``, ``meas_truth``; units as in the dataset: s, s, m, rad, index, index). A run
  without sensing writes no second table.
- Size: about 18 bytes per value plus the labels, ~70 MB for 5 agents × 4001 samples; the
  ``.mat`` (compressed) and netCDF files are ~10× smaller.

A long table needs no column-name mangling and reads into both tools in one line:
pandas ``df = pd.read_csv(p)``, then e.g.
``df[df.variable == "rho"].pivot_table(index=["time", "agent"], columns="component", values="value")``;
MATLAB ``T = readtable(p, "TextType", "string")``, then ``T(T.variable == "rho", :)``.

MAT (:func:`to_mat`, MATLAB 5 format, compressed, via :func:`scipy.io.savemat`): every dataset
variable under its own name as a double array ``time × agent × component`` (matrices
``time × agent × row × col``, scalars ``time × agent``), so ``rho(k, i, :)`` in MATLAB is
``rho[k-1, i-1, :]`` here; ``time`` (column, s); ``agent`` and ``component`` (cell arrays of char,
``cellstr``); and structs ``units`` and ``description`` (one field per variable and ``time``),
``dims`` (one cell array of dimension names per variable) and ``attributes`` (the dataset's global
attributes: scenario, its sha256, law, version, integration settings, fault, …).

Both writers are atomic: a temporary file in the target directory, flushed to disk, then
:func:`os.replace`; after an error or a crash the target is either absent or the previous
complete file. Both create the parent directory and return the path.
"""

from __future__ import annotations

import errno
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._atomic import atomic_path

__all__ = [
    "CSV_COLUMNS",
    "DETECTION_DIM",
    "SCALAR_COMPONENT",
    "csv_tables",
    "dataset_of",
    "detections_path",
    "mat_dict",
    "to_csv",
    "to_mat",
]

#: header of the CSV
CSV_COLUMNS = ("time", "agent", "variable", "component", "value", "units")
#: ``component`` of a scalar per agent
SCALAR_COMPONENT = "scalar"
#: the dimension of a measured run's per-detection variables (their own CSV table)
DETECTION_DIM = "detection"
#: variables the .mat file reserves for itself
MAT_RESERVED = ("time", "agent", "component", "units", "description", "dims", "attributes")

_MATLAB_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}\Z")


def dataset_of(result_or_dataset):
    """The :class:`xarray.Dataset` of a result (its ``to_dataset()``), or the Dataset itself (a
    file's: its derived variables are the float32 it stores; ``fleetform export`` reloads the
    result first, which computes them again), without the packed ``raw_*`` arrays (internal to
    the netCDF round trip)."""
    import xarray as xr

    ds = result_or_dataset if isinstance(result_or_dataset, xr.Dataset) else result_or_dataset.to_dataset()
    raw = [name for name in ds.data_vars if str(name).startswith("raw_")]
    ds = ds.drop_vars(raw)
    return ds.drop_dims([d for d in ("x_col", "u_col", "a_col", "s_col", "p_col") if d in ds.dims])


def _atomic_write(path, write: Callable[[object], None], binary: bool) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then replace ``path`` (atomic)."""
    path = Path(path)
    if path.is_dir():  # else os.replace fails naming the temporary file
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file to write", str(path))
    with atomic_path(path) as tmp, open(tmp, *(("wb",) if binary else ("w",)),
                                        **({} if binary else {"newline": "", "encoding": "utf-8"})) as fh:  # fmt: skip
        write(fh)
    return path


# --- CSV -----------------------------------------------------------------------------------------


def _component_labels(da, skip=("time", "agent")) -> np.ndarray:
    """One label per combination of the dimensions not in ``skip`` (row-major)."""
    rest = [d for d in da.dims if d not in skip]
    if not rest:
        return np.array([SCALAR_COMPONENT], dtype=object)
    labels = np.array([""], dtype=object)
    for d in rest:
        coord = da[d].values if d in da.coords else np.arange(da.sizes[d])
        labels = np.array([a + str(b) for a in labels for b in coord], dtype=object)
    return labels


def _variable_frame(ds, name: str, times: np.ndarray, agents: np.ndarray):
    """Long-format rows of one variable: a pandas DataFrame with :data:`CSV_COLUMNS`."""
    import pandas as pd

    da = ds[name]
    if da.dims[:1] != ("time",):
        raise ValueError(f"to_csv: variable {name!r} has dims {da.dims}; the first must be 'time'")
    has_agent = len(da.dims) > 1 and da.dims[1] == "agent"
    if "agent" in da.dims and not has_agent:
        raise ValueError(f"to_csv: variable {name!r} has dims {da.dims}; 'agent' must come second")
    nt = da.sizes["time"]
    agent_names = agents if has_agent else np.array([""], dtype=object)
    na = len(agent_names)
    comps = _component_labels(da)
    nc = len(comps)
    values = np.asarray(da.values, dtype=np.float64).reshape(nt, na, nc)
    return pd.DataFrame(
        {
            "time": np.repeat(times, na * nc),
            "agent": np.tile(np.repeat(agent_names, nc), nt),
            "variable": name,
            "component": np.tile(comps, nt * na),
            "value": values.reshape(-1),
            "units": str(da.attrs.get("units", "")),
        },
        columns=list(CSV_COLUMNS),
    )


def _time_variables(ds) -> list[str]:
    return [str(n) for n in ds.data_vars if DETECTION_DIM not in ds[n].dims]


def _detection_variables(ds) -> list[str]:
    return [str(n) for n in ds.data_vars if ds[n].dims[:1] == (DETECTION_DIM,)]


def _write_csv(fh, ds) -> None:
    times = np.asarray(ds["time"].values, dtype=np.float64)
    agents = np.array([str(a) for a in ds["agent"].values], dtype=object)
    fh.write(",".join(CSV_COLUMNS) + "\n")
    for name in _time_variables(ds):
        frame = _variable_frame(ds, name, times, agents)
        frame.to_csv(fh, header=False, index=False, na_rep="NaN", lineterminator="\n")


def _detections_frame(ds, names: list[str]):
    """The wide per-detection table: ``detection`` then one column per variable and component."""
    import pandas as pd

    n = ds.sizes[DETECTION_DIM]
    columns: dict = {DETECTION_DIM: np.arange(n, dtype=np.int64)}
    for name in names:
        da = ds[name]
        values = np.asarray(da.values)
        if len(da.dims) == 1:
            columns[name] = values
            continue
        labels = _component_labels(da, skip=(DETECTION_DIM,))
        for k, label in enumerate(labels):
            columns[f"{name}_{label}"] = values.reshape(n, -1)[:, k]
    return pd.DataFrame(columns)


def _write_detections(fh, ds, names: list[str]) -> None:
    _detections_frame(ds, names).to_csv(fh, index=False, na_rep="NaN", lineterminator="\n")


def detections_path(path) -> Path:
    """Where :func:`to_csv` writes a measured run's per-detection table: ``path`` with
    ``-detections`` before its suffix (``run.csv`` → ``run-detections.csv``)."""
    path = Path(path)
    return path.with_name(f"{path.stem}-detections{path.suffix}")


def csv_tables(result_or_dataset, path) -> list[Path]:
    """Write the long CSV to ``path`` and, for a measured run, the per-detection table to
    :func:`detections_path` (see the module doc). Atomic each; returns the paths written."""
    ds = dataset_of(result_or_dataset)
    for name in ds.data_vars:
        dims = ds[name].dims
        if dims[:1] != ("time",) and dims[:1] != (DETECTION_DIM,):
            raise ValueError(
                f"to_csv: variable {name!r} has dims {dims}; the first must be 'time' or 'detection'"
            )
    out = [_atomic_write(path, lambda fh: _write_csv(fh, ds), binary=False)]
    names = _detection_variables(ds)
    if names:
        out.append(
            _atomic_write(detections_path(path), lambda fh: _write_detections(fh, ds, names), binary=False)
        )
    return out


def to_csv(result_or_dataset, path) -> Path:
    """Write every time-indexed variable of the run's dataset to one long-format CSV (see the
    module doc): columns ``time, agent, variable, component, value, units``; a measured run's
    per-detection variables to :func:`detections_path`. Atomic; returns ``path``."""
    return csv_tables(result_or_dataset, path)[0]


# --- MAT -----------------------------------------------------------------------------------------


def _cellstr(items) -> np.ndarray:
    """A column cell array of char (MATLAB ``cellstr``)."""
    out = np.empty((len(items), 1), dtype=object)
    for k, s in enumerate(items):
        out[k, 0] = str(s)
    return out


def _attr_value(v):
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, str | int | float | np.integer | np.floating | np.ndarray):
        return v
    return str(v)


def _field(name: str, what: str) -> str:
    if not _MATLAB_NAME.match(name):
        raise ValueError(
            f"to_mat: {what} {name!r} is not a valid MATLAB name (letter, then letters, digits, _; ≤ 63)"
        )
    return name


def mat_dict(result_or_dataset) -> dict:
    """The dictionary that :func:`to_mat` writes (see the module doc)."""
    ds = dataset_of(result_or_dataset)
    out: dict = {
        "time": np.asarray(ds["time"].values, dtype=np.float64).reshape(-1, 1),
        "agent": _cellstr(ds["agent"].values),
        "component": _cellstr(ds["component"].values if "component" in ds.coords else ("x", "y", "z")),
    }
    units = {"time": str(ds["time"].attrs.get("units", "s"))}
    description = {"time": str(ds["time"].attrs.get("description", "time"))}
    dims = {}
    for name in ds.data_vars:
        name = _field(str(name), "variable")
        if name in MAT_RESERVED:
            raise ValueError(
                f"to_mat: variable {name!r} clashes with a name the .mat file reserves ({', '.join(MAT_RESERVED)})"
            )
        da = ds[name]
        out[name] = np.ascontiguousarray(da.values, dtype=np.float64)
        units[name] = str(da.attrs.get("units", ""))
        description[name] = str(da.attrs.get("description", ""))
        dims[name] = _cellstr(da.dims).reshape(1, -1)
    out["units"] = units
    out["description"] = description
    out["dims"] = dims
    out["attributes"] = {_field(str(k), "attribute"): _attr_value(v) for k, v in ds.attrs.items()}
    return out


def to_mat(result_or_dataset, path) -> Path:
    """Write the run's dataset to a MATLAB 5 ``.mat`` file (see the module doc). Atomic; returns
    ``path`` (no ``.mat`` is appended to it)."""
    import scipy.io

    data = mat_dict(result_or_dataset)

    def write(fh) -> None:
        scipy.io.savemat(fh, data, do_compression=True, oned_as="column", long_field_names=True)

    return _atomic_write(path, write, binary=True)
