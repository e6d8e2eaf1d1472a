"""A sweep spec expanded into runs and batches, validated as a whole before any work.

Runs are numbered in C order over the dimensions (the last dimension varies fastest). Each run is
its list of ``--set`` assignments. :func:`make_plan` applies them to the base scenario, one at a
time (so an error names the assignment), and validates every run with
:func:`fleetform.sim.run.check`; runs that differ only in their agents' initial states share one
full check (the check does not read initial states besides validating them, which is done per
run). The first invalid run stops the sweep before any simulation with one line naming the axis,
the index and the field.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..scenarios.registry import _element, override, set_field
from ..sim.loop import check as check_kind
from ..sim.model import Scenario
from ..sim.run import check
from .batch import batch_key, own_loop
from .spec import SweepSpec, axis_values, literal, value_of
from .summary import SummarySettings

#: assignments to these keys can change the batch key (batch.batch_key)
_KEYED = ("formation", "integration", "coupling.law", "coupling")


@dataclass(frozen=True)
class Plan:
    """runs: each run's assignments (fixed set first); values[j]: the values of axis j;
    batches: run indices per batch, in the order the sweep submits them."""

    spec: SweepSpec
    base: Scenario
    dims: tuple[tuple[str, int], ...]
    values: tuple[tuple, ...]
    runs: tuple[tuple[str, ...], ...]
    batches: tuple[np.ndarray, ...]

    @property
    def nruns(self) -> int:
        return len(self.runs)

    def index(self, run: int) -> tuple[int, ...]:
        """The run's index along every dimension."""
        return tuple(int(i) for i in np.unravel_index(run, [s for _, s in self.dims]))

    def coordinates(self, run: int) -> str:
        """``axis DIM index I field F=VALUE, …`` of a run, for messages."""
        return describe_run(self.spec, self.dims, self.values, self.index(run))

    def command(self, run: int) -> str:
        """The exact command that re-runs a run as a normal scenario."""
        sets = " ".join(f"--set {shlex.quote(a)}" for a in self.runs[run])
        return f"fleetform run {shlex.quote(self.spec.base)} {sets}"


def load_base(spec: SweepSpec) -> Scenario:
    """The base scenario with the spec's fixed assignments (each error names ``sweep.set[i]``);
    it must itself be a valid scenario."""
    from ..scenarios.catalog import resolve

    sc = resolve(spec.base)
    if not isinstance(sc, Scenario):
        raise ParameterError(
            f"sweep.base: {spec.base!r} is a {type(sc).__name__}; sweeps take quadrotor scenarios"
        )
    for i, a in enumerate(spec.fixed):
        try:
            sc = override(sc, [a])
        except ParameterError as exc:
            raise ParameterError(f"sweep.set[{i}] ({a}): {exc}") from None
    try:
        check(sc)
    except ParameterError as exc:
        raise ParameterError(
            f"sweep.set (the base {spec.base!r} with the fixed assignments): {exc}"
        ) from None
    return sc


def make_plan(spec: SweepSpec, progress=None) -> Plan:
    """Expand and validate ``spec``; ``progress(done, total)`` is called while validating."""
    base = load_base(spec)
    timed = [a for a in spec.axes if a.field == "integration" or a.field.startswith("integration.")]
    if not timed:  # every run has the base's duration; else each run's is checked below
        check_window(spec, base)
    dims = tuple(spec.dims())
    dim_pos = {d: i for i, (d, _) in enumerate(dims)}
    values, strings, texts = [], [], []
    for j, a in enumerate(spec.axes):
        try:  # the base value: the centre of a ball, the shape of a uniform or normal draw
            probe = ".".join("0" if p == "*" else p for p in a.field.split("."))
            centre = value_of(base, probe) if a.kind in ("ball", "uniform", "normal") else None
        except ParameterError as exc:
            raise ParameterError(f"sweep: axis {a.dim} (axis[{j}]) field {a.field}: {exc}") from None
        vals = axis_values(spec, j, centre)
        values.append(tuple(vals))
        texts.append([literal(v) for v in vals])
        strings.append([f"{a.field}={x}" for x in texts[-1]])
    nruns = int(np.prod([s for _, s in dims]))
    idx = np.unravel_index(np.arange(nruns), [s for _, s in dims])
    runs = []
    for r in range(nruns):
        runs.append(spec.fixed + tuple(strings[j][idx[dim_pos[a.dim]][r]] for j, a in enumerate(spec.axes)))
    keyed = any(a.field == k or a.field.startswith(k + ".") for a in spec.axes for k in _KEYED)
    base_key = batch_key(base)
    checked: dict[tuple, None] = {}
    groups: dict[bytes, list[int]] = {}
    initial_only = _initial_targets(spec, base)
    for r in range(nruns):
        if (
            initial_only is not None
            and checked
            and _initial_run(base, spec, initial_only, texts, idx, dim_pos, r)
        ):
            groups.setdefault(base_key, []).append(r)  # (the slow path below raises the error, if any)
            if progress is not None and (r % 1000 == 999 or r == nruns - 1):
                progress(r + 1, nruns)
            continue
        sc = base
        for j, a in enumerate(spec.axes):
            i = int(idx[dim_pos[a.dim]][r])
            try:
                sc = override(sc, [strings[j][i]])
            except ParameterError as exc:
                raise ParameterError(
                    f"sweep: axis {a.dim} index {i} (axis[{j}]) field {a.field}: {exc}"
                ) from None
        own = own_loop(sc)  # a measured or filtered run: a batch of its own (batch.simulate_own)
        key = tuple(s for s in runs[r] if ".initial." not in s)
        try:
            if timed:
                check_window(spec, sc)
            if own:
                check_kind(sc)  # with its own checks (sensing rates and delays, safety regions)
            elif key not in checked:
                check(sc)
                checked[key] = None
            else:
                for ag in sc.agents:
                    ag.initial.validate(ag.name)
        except ParameterError as exc:
            where = describe_run(spec, dims, values, tuple(int(i[r]) for i in idx))
            raise ParameterError(f"sweep: run {r} ({where}): {exc}") from None
        if own:
            groups[b"own:%d" % r] = [r]
        else:
            groups.setdefault(batch_key(sc) if keyed else base_key, []).append(r)
        if progress is not None and (r % 1000 == 999 or r == nruns - 1):
            progress(r + 1, nruns)
    batches = []
    for members in groups.values():
        m = np.asarray(members, dtype=np.int64)
        batches += [m[i : i + spec.batch_runs] for i in range(0, m.size, spec.batch_runs)]
    return Plan(spec, base, dims, tuple(values), tuple(runs), tuple(batches))


def check_window(spec: SweepSpec, sc: Scenario) -> None:
    """Refuse ``summary.window`` longer than the run's horizon T (its steps times dt, as the
    batch's accumulator takes it): ``converged`` asks for ``time_to_eps ≤ T − window``, which no
    run could meet."""
    c = sc.integration
    horizon = int(round(c.duration / c.dt)) * c.dt
    window = spec.summary.window
    if window > horizon + 1e-9 * max(horizon, 1.0):
        steps = (
            "" if abs(horizon - c.duration) <= 1e-9 * max(horizon, 1.0) else f", {horizon:g} s in steps of dt"
        )
        raise ParameterError(
            f"sweep.summary.window: {window:g} s is longer than the runs' duration, integration.duration = "
            f"{c.duration:g} s{steps}, so no run could count as converged; give a window ≤ {horizon:g} s "
            f"(the default is {SummarySettings.window:g} s)"
        )


def _initial_targets(spec: SweepSpec, base: Scenario):
    """Where every axis sets a field of agents' initial states (``agents.<agent>.initial.<field>``,
    ``*`` for every agent) of a base that runs in the batch loop: per axis the agents' indices and
    the field; else None. Such runs differ from the base only in initial states, so after the
    first run's full check each run needs only its initial states built and validated
    (:func:`_initial_run`), not the whole scenario (the same values: the same parser)."""
    if own_loop(base):
        return None
    out = []
    for a in spec.axes:
        parts = a.field.split(".")
        if len(parts) != 4 or parts[0] != "agents" or parts[2] != "initial":
            return None
        if parts[1] == "*":
            out.append((tuple(range(len(base.agents))), parts[3]))
            continue
        try:  # an agent by name or index, as --set resolves it
            out.append(((_element(base.agents, parts[1], "agents", a.field),), parts[3]))
        except ParameterError:
            return None
    return out


def _initial_run(base: Scenario, spec: SweepSpec, targets, texts, idx, dim_pos, r: int) -> bool:
    """Build and validate run r's initial states from the base's (:func:`_initial_targets`);
    False if any value fails (the caller then builds the whole run, which names the error)."""
    states = {}
    try:
        for j, (agents, name) in enumerate(targets):
            a = spec.axes[j]
            raw = texts[j][int(idx[dim_pos[a.dim]][r])]
            for k in agents:
                states[k] = set_field(states.get(k, base.agents[k].initial), name, raw, a.field)
        for k, state in states.items():
            state.validate(base.agents[k].name)
    except ParameterError:
        return False
    return True


def describe_run(spec: SweepSpec, dims, values, index: tuple[int, ...]) -> str:
    """``axis DIM index I field F=VALUE, …`` of the run at ``index`` (one entry per axis)."""
    at = dict(zip([d for d, _ in dims], index, strict=True))
    return ", ".join(f"axis {a.dim} index {at[a.dim]} field {a.field}={literal(values[j][at[a.dim]])}"
                     for j, a in enumerate(spec.axes))  # fmt: skip
