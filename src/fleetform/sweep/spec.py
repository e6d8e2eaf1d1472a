"""The sweep spec: a base scenario, fixed ``--set`` assignments and axes over any field by its
dotted path (exactly the keys of ``--set``, :func:`fleetform.scenarios.registry.override`).

A spec is a TOML file (or the same dict in Python)::

    name = "basin-so3"
    base = "thesis-4.3-single"           # a shipped scenario or a scenario file (relative to the spec)
    set = ["integration.duration=150"]   # applied to the base before the axes
    seed = 2019                          # the sweep seed of every random draw
    batch_runs = 1000                    # runs per batch (one compiled call, one Dask task)

    [summary]                            # see fleetform.sweep.summary
    keep = ["converged", "time_to_eps", "final_tracking_error"]

    [[axis]]
    field = "agents.0.initial.R"         # any --set key
    draw = "so3"                         # or values = [...], grid = [start, stop, num], draw = ...
    num = 1000
    dim = "start"                        # axes with the same dim are zipped, different dims crossed

Axis kinds: ``values`` (a list), ``grid = [start, stop, num]`` (numpy.linspace), and seeded random
draws ``draw = "uniform"`` (``low``, ``high``: scalars or per-component lists), ``"normal"``
(``mean``, ``std``), ``"so3"`` (a rotation matrix uniform on SO(3), for ``initial.R``) and
``"ball"`` (the base value plus an offset uniform in the ball of ``radius`` m, for a position).

Random draws are reproducible across processes and machines: sample k of axis j is drawn from its
own generator ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(j, k)))``, so it depends only
on the sweep seed, the axis and the index (a longer axis keeps the earlier draws).

Every run is a list of ``KEY=VALUE`` strings (the fixed ``set`` then one per axis, the value
written as an exact Python literal): the same strings re-run it with ``fleetform run BASE --set …``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..geometry.rotations import matrix_from_quaternion
from ..scenarios.registry import nested_tuples
from .summary import SummarySettings

SPECS_DIR = Path(__file__).with_name("specs")
DRAWS = ("uniform", "normal", "so3", "ball")
_AXIS_KEYS = {"field", "dim", "values", "grid", "draw", "num", "low", "high", "mean", "std", "radius"}
_TOP_KEYS = {"name", "description", "base", "set", "seed", "batch_runs", "summary", "axis"}


@dataclass(frozen=True)
class Axis:
    """One axis: a field (a ``--set`` key), its dimension and how its values are made."""

    field: str
    dim: str
    kind: str  # "values", "grid" or one of DRAWS
    values: tuple = ()
    num: int = 0
    params: tuple = ()  # (key, value) pairs of the draw (low/high, mean/std, radius)

    def size(self) -> int:
        return len(self.values) if self.kind == "values" else self.num


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec. ``base`` is a shipped scenario name or an absolute file path."""

    name: str
    base: str
    axes: tuple[Axis, ...]
    fixed: tuple[str, ...] = ()
    seed: int = 0
    batch_runs: int = 256
    summary: SummarySettings = field(default_factory=SummarySettings)
    description: str = ""

    def dims(self) -> list[tuple[str, int]]:
        """(name, size) of every dimension, in order of first appearance."""
        out: dict[str, int] = {}
        for a in self.axes:
            out.setdefault(a.dim, a.size())
        return list(out.items())

    def canonical(self) -> dict:
        """A JSON-able description of everything that determines the results (the store keeps it;
        ``--resume`` compares it). A base file enters with the SHA-256 of its text."""
        d = dataclasses.asdict(self)
        d.pop("description")
        d["axes"] = [{**a, "values": [_jsonable(v) for v in a["values"]], "params": dict(a["params"])}
                     for a in d["axes"]]  # fmt: skip
        d["summary"] = self.summary.canonical()
        p = Path(self.base)
        if p.is_file():
            d["base_sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()
        return d


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    return v


def shipped() -> dict[str, str]:
    """The shipped sweeps: name → description."""
    return {p.stem: parse(tomllib.loads(p.read_text(encoding="utf-8")), p.parent).description
            for p in sorted(SPECS_DIR.glob("*.toml"))}  # fmt: skip


def load(name_or_path, overrides: dict | None = None) -> SweepSpec:
    """A shipped sweep by name or a spec file (.toml); ``overrides`` replace top-level keys or
    summary keys of the file before validation (e.g. ``{"seed": 3}``; ``{"num": 100}`` sets
    ``num`` of every random axis)."""
    if isinstance(name_or_path, SweepSpec):
        return name_or_path
    if isinstance(name_or_path, dict):
        return parse(_apply(dict(name_or_path), overrides), Path.cwd())
    s = str(name_or_path)
    path = Path(s)
    if not (s.endswith(".toml") or path.is_file()):
        path = SPECS_DIR / f"{s}.toml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in SPECS_DIR.glob("*.toml")))
            raise ParameterError(f"sweep: unknown sweep {s!r} (known: {known}) and not a spec file")
    if not path.is_file():
        raise ParameterError(f"sweep: spec file {s!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"sweep: {path}: not valid TOML: {exc}") from None
    return parse(_apply(raw, overrides), path.resolve().parent)


def _apply(raw: dict, overrides: dict | None) -> dict:
    for k, v in (overrides or {}).items():
        if k == "num":
            raw["axis"] = [{**a, "num": v} if "num" in a else a for a in raw.get("axis", [])]
        elif k in _TOP_KEYS:
            raw[k] = v
        else:
            raw.setdefault("summary", {})[k] = v
    return raw


def parse(raw: dict, root: Path) -> SweepSpec:
    """Validate a spec dict (relative base paths are taken from ``root``)."""
    if not isinstance(raw, dict):
        raise ParameterError(f"sweep: a spec is a table, got {type(raw).__name__}")
    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise ParameterError(f"sweep: unknown key {unknown[0]!r}; known: {', '.join(sorted(_TOP_KEYS))}")
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise ParameterError(f"sweep.base: a scenario name or file is required, got {base!r}")
    if base.endswith(".toml") or "/" in base:
        p = Path(base) if Path(base).is_absolute() else root / base
        base = str(p.resolve())
    fixed = raw.get("set", [])
    if not isinstance(fixed, list) or not all(isinstance(x, str) and "=" in x for x in fixed):
        raise ParameterError(f"sweep.set: a list of 'KEY=VALUE' strings, got {fixed!r}")
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ParameterError(f"sweep.seed: an integer ≥ 0, got {seed!r}")
    batch = raw.get("batch_runs", 256)
    if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
        raise ParameterError(f"sweep.batch_runs: an integer ≥ 1, got {batch!r}")
    items = raw.get("axis", [])
    if not isinstance(items, list) or not items:
        raise ParameterError("sweep.axis: at least one [[axis]] is required")
    axes: list[Axis] = []
    for j, a in enumerate(items):  # a draw zipped with an earlier axis may leave out num
        dim = str(a.get("dim", a.get("field"))) if isinstance(a, dict) else None
        earlier = [x.size() for x in axes if x.dim == dim]
        axes.append(_axis(j, a, earlier[0] if earlier else None))
    axes = tuple(axes)
    sizes: dict[str, tuple[int, int]] = {}
    for j, a in enumerate(axes):
        if a.dim in sizes and sizes[a.dim][1] != a.size():
            k = sizes[a.dim][0]
            raise ParameterError(
                f"sweep.axis[{j}] ({a.field}): zipped with axis[{k}] in dim {a.dim!r} but has {a.size()} "
                f"values, not {sizes[a.dim][1]}"
            )
        sizes.setdefault(a.dim, (j, a.size()))
    fields = [a.field for a in axes]
    dup = sorted({f for f in fields if fields.count(f) > 1})
    if dup:
        raise ParameterError(f"sweep.axis: field {dup[0]!r} appears on more than one axis")
    return SweepSpec(
        name=str(raw.get("name", "sweep")), base=base, axes=axes, fixed=tuple(fixed), seed=seed,
        batch_runs=batch, summary=SummarySettings.parse(raw.get("summary", {})),
        description=str(raw.get("description", "")),
    )  # fmt: skip


def _axis(j: int, a, num_default: int | None = None) -> Axis:
    where = f"sweep.axis[{j}]"
    if not isinstance(a, dict):
        raise ParameterError(f"{where}: a table, got {a!r}")
    f = a.get("field")
    if not isinstance(f, str) or not f or "=" in f:
        raise ParameterError(f"{where}.field: a --set key such as 'agents.0.initial.rho', got {f!r}")
    where = f"{where} ({f})"
    unknown = sorted(set(a) - _AXIS_KEYS)
    if unknown:
        raise ParameterError(f"{where}: unknown key {unknown[0]!r}; known: {', '.join(sorted(_AXIS_KEYS))}")
    dim = str(a.get("dim", f))
    kinds = [k for k in ("values", "grid", "draw") if k in a]
    if len(kinds) != 1:
        raise ParameterError(f"{where}: give exactly one of values, grid or draw, got {kinds or 'none'}")
    if "values" in a:
        v = a["values"]
        if not isinstance(v, list) or not v:
            raise ParameterError(f"{where}.values: a non-empty list, got {v!r}")
        return Axis(f, dim, "values", values=tuple(_tuple(x) for x in v))
    if "grid" in a:
        g = a["grid"]
        ok = isinstance(g, list) and len(g) == 3 and all(_is_num(x) for x in g[:2])
        if not ok or not isinstance(g[2], int) or isinstance(g[2], bool) or g[2] < 1:
            raise ParameterError(
                f"{where}.grid: expected [start, stop, num] with num an integer ≥ 1, got {g!r}"
            )
        vals = np.linspace(float(g[0]), float(g[1]), g[2])
        return Axis(f, dim, "values", values=tuple(float(x) for x in vals))
    draw = a["draw"]
    if draw not in DRAWS:
        raise ParameterError(f"{where}.draw: one of {', '.join(DRAWS)}, got {draw!r}")
    num = a.get("num", num_default)
    if not isinstance(num, int) or isinstance(num, bool) or num < 1:
        raise ParameterError(f"{where}.num: the number of draws, an integer ≥ 1, got {num!r}")
    need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "so3": (), "ball": ("radius",)}[draw]
    extra = sorted(set(a) & {"low", "high", "mean", "std", "radius"} - set(need))
    if extra:
        raise ParameterError(f"{where}: {extra[0]!r} does not apply to draw = {draw!r}")
    params = []
    for k in need:
        v = a.get(k)
        arr = np.asarray(v, dtype=object)
        if v is None or not all(_is_num(x) for x in np.ravel(arr)):
            raise ParameterError(f"{where}.{k}: a number or a list of numbers, got {v!r}")
        params.append((k, _tuple(v)))
    p = dict(params)
    _check_shapes(j, f, draw, p)  # low/high, mean/std of one shape (the field's: axis_values)
    if draw == "uniform" and not np.all(np.asarray(p["low"], float) <= np.asarray(p["high"], float)):
        raise ParameterError(f"{where}: low ≤ high required, got low = {p['low']!r}, high = {p['high']!r}")
    if draw == "normal" and not np.all(np.asarray(p["std"], float) >= 0):
        raise ParameterError(f"{where}.std: must be ≥ 0, got {p['std']!r}")
    if draw == "ball" and not (np.ndim(p["radius"]) == 0 and p["radius"] >= 0):
        raise ParameterError(f"{where}.radius: a number ≥ 0 (m), got {p['radius']!r}")
    if draw == "ball" and "*" in f.split("."):
        raise ParameterError(f"{where}: a ball offset needs one agent's field (an index or a name), not '*'")
    return Axis(f, dim, draw, num=num, params=tuple(params))


def _is_num(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _tuple(v):
    return tuple(_tuple(x) for x in v) if isinstance(v, list | tuple) else v


# --- values and assignments -----------------------------------------------------------------------


def axis_values(spec: SweepSpec, j: int, base_value=None) -> list:
    """The values of axis j (a list of Python scalars, strings or nested tuples), drawn with the
    per-sample generators of the module docstring for a random axis; ``base_value`` is the base
    scenario's value of the field: the centre of a ball, and the shape of a uniform or normal
    draw (scalar bounds then apply to every component)."""
    a = spec.axes[j]
    if a.kind == "values":
        return list(a.values)
    p = dict(a.params)
    shape = () if base_value is None else np.shape(base_value)
    _check_shapes(j, a.field, a.kind, p, base_value, shape)
    out = []
    quaternions = []
    for k in range(a.num):
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(j, k)))
        if a.kind == "uniform":
            lo, hi = np.asarray(p["low"], float), np.asarray(p["high"], float)
            v = lo + (hi - lo) * rng.random(np.broadcast_shapes(lo.shape, hi.shape, shape))
        elif a.kind == "normal":
            mu, sd = np.asarray(p["mean"], float), np.asarray(p["std"], float)
            v = mu + sd * rng.standard_normal(np.broadcast_shapes(mu.shape, sd.shape, shape))
        elif a.kind == "so3":
            q = rng.standard_normal(4)  # isotropic in R^4 → uniform on S^3 → Haar measure on SO(3)
            quaternions.append(q / np.linalg.norm(q))
            continue
        else:  # ball: direction uniform on S^2, radius r u^(1/3)
            d = rng.standard_normal(3)
            c = np.zeros(3) if base_value is None else np.asarray(base_value, dtype=float)
            v = c + d / np.linalg.norm(d) * (p["radius"] * rng.random() ** (1.0 / 3.0))
        out.append(_pyvalue(v))
    if quaternions:  # the matrices at once: (2.50)-(2.52) is elementwise, the same bits as one by one
        out = [_pyvalue(m) for m in matrix_from_quaternion(np.array(quaternions))]
    return out


def _check_shapes(j: int, field: str, kind: str, p: dict, base_value=None, shape: tuple = ()) -> None:
    """Refuse, naming the axis, draw parameters whose shapes do not fit the field: the bounds of a
    uniform draw and the mean and std of a normal one broadcast to one shape, with a base value
    its shape (a scalar applies to every component), and a ball's centre is a 3-vector."""
    where = f"sweep.axis[{j}] ({field})"
    names = {"uniform": ("low", "high"), "normal": ("mean", "std")}.get(kind)
    if names is not None:
        s0, s1 = (np.shape(np.asarray(p[k], float)) for k in names)
        try:
            drawn = np.broadcast_shapes(s0, s1, shape)
        except ValueError:
            drawn = None
        if drawn is None or (base_value is not None and drawn != shape):
            fits = (f"the field's shape {shape} (its base value); give a number or a list of that shape"
                    if base_value is not None else "one shape")  # fmt: skip
            raise ParameterError(
                f"{where}: draw = {kind!r}: {names[0]} has shape {s0} and {names[1]} shape {s1}, "
                f"which do not broadcast to {fits}"
            )
    elif kind == "ball" and base_value is not None and shape != (3,):
        raise ParameterError(
            f"{where}: draw = 'ball' offsets a 3-vector (a position or a velocity); the field's base value "
            f"has shape {shape}"
        )


def _pyvalue(v):
    if isinstance(v, np.ndarray):
        return float(v) if v.ndim == 0 else nested_tuples(v.tolist())
    if isinstance(v, np.floating | np.integer):
        return v.item()
    return v


def literal(v) -> str:
    """``v`` as the value of a ``--set`` assignment: exact (``repr`` of a float round-trips)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    if isinstance(v, tuple | list):
        return "(" + ", ".join(literal(x) for x in v) + ("," if len(v) == 1 else "") + ")"
    return repr(float(v)) if isinstance(v, float) else repr(v)


def value_of(scenario, key: str):
    """The value of the dotted ``--set`` key in a scenario (agents by name or index)."""
    obj = scenario
    for part in key.split("."):
        if isinstance(obj, tuple) and obj and all(dataclasses.is_dataclass(x) for x in obj):
            named = [x for x in obj if getattr(x, "name", None) == part]
            if named:
                obj = named[0]
                continue
            try:
                obj = obj[int(part)]
            except (ValueError, IndexError):
                raise ParameterError(f"--set {key}: unknown key '{part}'") from None
        elif dataclasses.is_dataclass(obj) and hasattr(obj, part):
            obj = getattr(obj, part)
        else:
            raise ParameterError(f"--set {key}: unknown key '{part}'")
    return obj


def digest(spec: SweepSpec) -> str:
    """A short hash of the canonical spec (names Dask keys and the store)."""
    text = json.dumps(spec.canonical(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def difference(a, b, path: str = "") -> str | None:
    """The first difference of two canonical specs as a readable line, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            where = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                return f"{where} is {'absent' if k not in a else repr(a[k])} in the store, " \
                       f"{'absent' if k not in b else repr(b[k])} here"  # fmt: skip
            d = difference(a[k], b[k], where)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path} has {len(a)} entries in the store, {len(b)} here"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path} is {a!r} in the store, {b!r} here"
