"""The results of a sweep on disk, inside its output directory DIR:

- ``DIR/spec.json``: the canonical spec (:meth:`SweepSpec.canonical`) and its digest, written
  when the store is created; ``--resume`` compares it and refuses a different spec, naming the
  first difference.
- ``DIR/runs.zarr``: the live store, a zarr group with one array per summary over ``slot``, where
  batch b owns the slots ``b·B … b·B + size_b − 1`` (B = ``batch_runs``) and exactly one zarr chunk,
  so writing a batch touches no other batch's data; ``run`` maps a slot to its run (−1: padding).
- ``DIR/batches/NNNNNN.json``: the marker of a stored batch, written atomically after its data.
  A batch is present iff its marker is: a batch killed half-written has no marker, and its slots
  are rewritten when it is computed again. ``--resume`` computes only the batches without marker.
- ``DIR/results.zarr``: when the sweep is complete, the dataset indexed by the sweep axes
  (:func:`to_dataset`), written to a temporary directory and renamed into place.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .._atomic import write_text
from .._version import __version__
from ..errors import ParameterError
from .plan import Plan
from .spec import difference, digest
from .summary import UNITS

_INT = {"converged": np.int8, "fault_code": np.int64}


def _fill(name: str):
    return -1 if name in _INT else np.nan


class Store:
    """The on-disk store of one sweep (see the module docstring); ``computed`` counts the batches
    this process wrote."""

    def __init__(self, root: Path, plan: Plan):
        self.root = Path(root)
        self.plan = plan
        self.size = plan.spec.batch_runs
        self.computed = 0

    @property
    def zarr_path(self) -> Path:
        return self.root / "runs.zarr"

    def marker(self, b: int) -> Path:
        return self.root / "batches" / f"{b:06d}.json"

    @classmethod
    def open(cls, root, plan: Plan, resume: bool) -> Store:
        """Create the store in ``root``, or with ``resume`` reopen the one there (refused if it
        holds another spec). Without ``resume`` an existing sweep in ``root`` is refused."""
        store = cls(root, plan)
        meta = store.root / "spec.json"
        want = plan.spec.canonical()
        if meta.is_file():
            if not resume:
                raise ParameterError(
                    f"--out {root}: holds a sweep already; pass --resume to continue it or choose another directory"
                )
            have = json.loads(meta.read_text(encoding="utf-8"))
            diff = difference(have.get("spec"), json.loads(json.dumps(want)))
            if diff is not None:
                raise ParameterError(f"--resume {root}: the store holds a different sweep: {diff}")
            return store
        store.root.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(store.root / "batches", ignore_errors=True)
        store._create()
        write_text(meta, json.dumps({"spec": want, "digest": digest(plan.spec), "fleetform": __version__},
                                    indent=1, sort_keys=True))  # fmt: skip
        return store

    def _create(self) -> None:
        nslot = len(self.plan.batches) * self.size
        slot_run = np.full(nslot, -1, dtype=np.int64)
        for b, runs in enumerate(self.plan.batches):
            slot_run[b * self.size : b * self.size + runs.size] = runs
        data = {"run": ("slot", slot_run)}
        for name in self.plan.spec.summary.keep:
            data[name] = ("slot", np.full(nslot, _fill(name), dtype=_INT.get(name, np.float64)))
        ds = xr.Dataset(data)
        enc = {v: {"chunks": (self.size,)} for v in ds.data_vars}
        ds.to_zarr(self.zarr_path, mode="w", encoding=enc, consolidated=False)

    def done(self) -> set[int]:
        """Indices of the stored batches (those with a marker)."""
        d = self.root / "batches"
        return {int(p.stem) for p in d.glob("*.json")} if d.is_dir() else set()

    def write(self, b: int, result: dict) -> None:
        """Store batch b: its slots, then its marker (the batch is present from then on)."""
        import zarr

        group = zarr.open_group(str(self.zarr_path), mode="r+")
        lo = b * self.size
        n = self.plan.batches[b].size
        for name in self.plan.spec.summary.keep:
            group[name][lo : lo + n] = np.asarray(result[name]).astype(_INT.get(name, np.float64))
        info = {"batch": b, "runs": int(n), "seconds": float(result.get("_seconds", 0.0)),
                "agent_steps": int(result.get("_agent_steps", 0)), "pid": os.getpid(), "written": time.time()}  # fmt: skip
        write_text(self.marker(b), json.dumps(info))
        self.computed += 1

    def summaries(self) -> dict[str, np.ndarray]:
        """Per run (in run order) every kept summary; runs of batches without marker are missing
        (NaN, or −1 for the integer ones)."""
        ds = xr.open_zarr(self.zarr_path, consolidated=False).load()
        present = np.zeros(ds.sizes["slot"], dtype=bool)
        for b in self.done():
            present[b * self.size : b * self.size + self.plan.batches[b].size] = True
        runs = ds["run"].values
        out = {}
        for name in self.plan.spec.summary.keep:
            arr = np.full(self.plan.nruns, _fill(name), dtype=_INT.get(name, np.float64))
            arr[runs[present]] = ds[name].values[present]
            out[name] = arr
        return out


def to_dataset(plan: Plan, summaries: dict[str, np.ndarray], attrs: dict | None = None) -> xr.Dataset:
    """The sweep's dataset: every kept summary over the sweep's dimensions, each axis's values as
    a coordinate (the index of its dimension when it is the only scalar axis of it), units and the
    canonical spec in the attributes."""
    shape = [s for _, s in plan.dims]
    dims = [d for d, _ in plan.dims]
    data = {}
    for name, v in summaries.items():
        if name == "converged" and np.all(v >= 0):
            v = v.astype(bool)
        data[name] = xr.Variable(dims, np.asarray(v).reshape(shape), attrs={"units": UNITS[name]})
    coords = {}
    index_axis = {}
    for j, a in enumerate(plan.spec.axes):  # a dimension is indexed by its first axis when scalar
        vals = np.asarray(plan.values[j])
        if vals.dtype.kind == "U":
            vals = vals.astype(object)  # variable-length strings (zarr v3 has no fixed-width UTF-32)
        if a.dim not in coords:
            scalar = vals.ndim == 1
            coords[a.dim] = vals if scalar else np.arange(len(vals))
            index_axis[a.dim] = a if scalar else None
            if scalar:
                continue
        name = a.field if a.field != a.dim else f"{a.field}:value"
        coords[name] = ([a.dim, *[f"{name}[{k}]" for k in range(1, vals.ndim)]], vals)
    ds = xr.Dataset(data, coords=coords)
    for d in dims:
        first = index_axis[d]
        ds[d].attrs.update({"field": first.field if first else "", "kind": first.kind if first else "index",
                            "fields": ", ".join(a.field for a in plan.spec.axes if a.dim == d)})  # fmt: skip
    ds.attrs.update({"sweep": plan.spec.name, "spec": json.dumps(plan.spec.canonical(), sort_keys=True),
                     "digest": digest(plan.spec), "fleetform": __version__, "runs": plan.nruns,
                     "batches": len(plan.batches), **(attrs or {})})  # fmt: skip
    return ds


def write_results(root, ds: xr.Dataset) -> Path:
    """Write ``DIR/results.zarr`` (replacing an older one only once the new one is complete)."""
    root = Path(root)
    final = root / "results.zarr"
    tmp = root / f".results.zarr.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    ds.to_zarr(tmp, mode="w", consolidated=False)
    old = root / f".results.zarr.{os.getpid()}.old"
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    return final
