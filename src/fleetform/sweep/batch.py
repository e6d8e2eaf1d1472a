"""One batch of a sweep: many runs as the agents of one compiled call of
:func:`fleetform.sim.integrate.simulate`, with the summaries reduced between chunks of steps.

Runs that share the batch key (:func:`batch_key`: the coupling law, the formation and the
integration settings dt, duration, control, hold) are packed side by side: their agents are the
rows of one X, P, shapes, dist (so every per-agent field may differ: parameters, gains, shape,
disturbance, initial state), and a coupled run's graph becomes one connected component of the
batch's graph (its agents renamed ``r<run>:<name>``), so K̃ is block diagonal and factored once.
Without coupling an agent's arithmetic does not depend on the other rows, so a run's summaries
are bitwise those of the run alone.

A fault stops only its run: the compiled loop returns the faulted agent, its run is recorded
(code, time) and removed from the arrays, and the loop continues from the fault step with the
others (from the chunk's start when a held control period would otherwise be cut).
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Sequence

import numpy as np

from ..coupling.graph import Coupling, Edge
from ..coupling.pack import LAW_CODES, pack_law
from ..sim import simd_continuous
from ..sim.integrate import simulate
from ..sim.run import pack
from ..vehicles import layout as L
from .summary import Accumulator, SummarySettings

#: scratch columns sampled for the summaries: ρ_e (F) and ρ_r (I)
S_COLS = np.r_[np.arange(L.S_RHO_E, L.S_RHO_E + 3), np.arange(L.S_RHO_R, L.S_RHO_R + 3)].astype(np.int64)
#: about this many float64 values of samples are held per chunk (bounded memory per batch)
CHUNK_VALUES = 4_000_000


def batch_key(scenario) -> bytes:
    """What runs of one batch must share: the coupling law (one compiled law per call), the
    formation (one reference frame per call) and the integration settings that fix the steps
    (dt, duration, control, hold). Everything else is per agent."""
    c = scenario.integration
    return pickle.dumps((scenario.coupling.law, scenario.formation, c.dt, c.duration, c.control, c.hold))


def _pad(a: np.ndarray, width: int) -> np.ndarray:
    return a if a.shape[1] == width else np.pad(a, ((0, 0), (0, width - a.shape[1])))


class _Fleet:
    """The packed arrays of the runs still active in a batch."""

    def __init__(self, scenarios: Sequence):
        parts = [pack(sc) for sc in scenarios]
        self.scenarios = list(scenarios)
        self.form = parts[0][2]
        # optional state and parameter blocks are appended columns, zero (off) when unused
        # (CONTRACTS: a zero feature flag is the bit-identical default path): pad to the widest
        nx = max(p[0].shape[1] for p in parts)
        npar = max(p[1].shape[1] for p in parts)
        self.X = np.concatenate([_pad(p[0], nx) for p in parts])
        self.P = np.concatenate([_pad(p[1], npar) for p in parts])
        self.shapes = np.concatenate([p[3] for p in parts])
        self.dist = np.concatenate([p[4] for p in parts])
        self.runs = np.concatenate(
            [np.full(len(sc.agents), r, dtype=np.int64) for r, sc in enumerate(scenarios)]
        )
        self.law_name = scenarios[0].coupling.law
        self._owned: dict[int, tuple] = {}  # per run: :meth:`_own`
        self._printed = np.array([any(a.printed_forms & L.PRINTED_MASS_MATRIX for a in sc.agents)
                                  for sc in scenarios])  # fmt: skip
        self._law()

    def _own(self, r: int) -> tuple:
        """Run r's agent names and edges in the batch (``r<run>:<name>``), its agent pairs (i < j,
        local indices); built once per run."""
        if r not in self._owned:
            sc = self.scenarios[r]
            own = [f"r{r}:{a.name}" for a in sc.agents]
            edges = [Edge(f"r{r}:{e.a}", f"r{r}:{e.b}", e.k_rho, e.k_nu) for e in sc.coupling.edges]
            ia, ib = np.triu_indices(len(own), 1)
            self._owned[r] = (own, edges, ia.astype(np.int64), ib.astype(np.int64))
        return self._owned[r]

    def _law(self) -> None:
        """The law tuple and the agent pairs of the runs still active. Without coupling the law
        depends only on the number of agents, and single-agent runs have no pairs, so only the
        runs with several agents are walked (a sweep of single-agent runs drops one run per fault,
        hundreds per batch)."""
        alive = np.flatnonzero(np.r_[True, self.runs[1:] != self.runs[:-1]]) if self.runs.size else self.runs
        counts = np.diff(np.r_[alive, self.runs.size])
        names, edges, pairs = [], [], ([], [], [])
        printed = bool(self._printed[self.runs[alive]].any())
        coupled = self.law_name != "none"
        for start, count in zip(alive.tolist(), counts.tolist(), strict=True):
            if count == 1 and not coupled:
                continue
            r = int(self.runs[start])
            own, own_edges, ia, ib = self._own(r)
            if coupled:
                names += own
                edges += own_edges
            if ia.size:
                pairs[0].append(start + ia)
                pairs[1].append(start + ib)
                pairs[2].append(np.full(ia.size, r, dtype=np.int64))
        if not coupled:
            names = [""] * self.runs.size  # pack_law reads only their number
        self.law = pack_law(Coupling(law=self.law_name, edges=tuple(edges)), names, printed)
        self.pairs = tuple(np.concatenate(p) if p else np.zeros(0, dtype=np.int64) for p in pairs)

    def drop(self, run: int) -> None:
        keep = self.runs != run
        self.X = np.ascontiguousarray(self.X[keep])
        self.P = np.ascontiguousarray(self.P[keep])
        self.shapes = np.ascontiguousarray(self.shapes[keep])
        self.dist = np.ascontiguousarray(self.dist[keep])
        self.runs = self.runs[keep]
        self._law()


def own_loop(scenario) -> bool:
    """A run that :func:`simulate` cannot take as rows of a batch: a measured run (``[sensing]``,
    sim/measured.py: sensors and an observer per control period) or one with the safety filter
    (``[safety]``, sim/filtered.py: a QP over all agents between the controller's stages). The
    plan gives each such run a batch of its own."""
    return getattr(scenario, "sensing", None) is not None or getattr(scenario, "safety", None) is not None


def simulate_own(scenario, settings: SummarySettings) -> dict[str, np.ndarray]:
    """One run of its own loop (:func:`own_loop`), simulated by ``fleetform.sim.loop.run`` with a
    record every ``settings.every`` steps, and reduced by the same :class:`Accumulator` as a
    batch: the same summaries (arrays (1,)) from the same samples of the same run. A fault ends
    the run with its code and time, the samples before it kept."""
    from ..scenarios.registry import override
    from ..sim.loop import run

    sc = override(scenario, [f"integration.record_every={settings.every}"])
    cfg = sc.integration
    res = run(sc)
    acc = Accumulator(1, int(round(cfg.duration / cfg.dt)) * cfg.dt, settings.every * cfg.dt, settings)
    n = res.X.shape[1]
    ia, ib = np.triu_indices(n, 1)
    pairs = (ia.astype(np.int64), ib.astype(np.int64), np.zeros(ia.size, dtype=np.int64))
    acc.update(res.t, res.X, res.U, res.A, res.rho_e, res.rho_r, np.zeros(n, dtype=np.int64), pairs)
    if res.fault is not None:
        acc.fault(0, int(res.fault["code"]), float(res.fault["time"]))
    return acc.result()


def simulate_batch(scenarios: Sequence, settings: SummarySettings) -> dict[str, np.ndarray]:
    """Simulate the validated runs ``scenarios`` (sharing :func:`batch_key`) as one batch; returns
    every summary of :data:`fleetform.sweep.summary.SUMMARIES`, arrays (runs,). A run of its own
    loop (:func:`own_loop`) comes alone and goes to :func:`simulate_own`."""
    if len(scenarios) == 1 and own_loop(scenarios[0]):
        return simulate_own(scenarios[0], settings)
    fleet = _Fleet(scenarios)
    cfg = scenarios[0].integration
    nsteps = int(round(cfg.duration / cfg.dt))
    every = settings.every
    acc = Accumulator(len(scenarios), nsteps * cfg.dt, every * cfg.dt, settings)
    n0 = fleet.X.shape[0]
    per_record = L.NX + L.NU_OUT + L.NA + S_COLS.size
    nrec_chunk = int(np.clip(CHUNK_VALUES // (n0 * per_record), 1, 1000))
    chunk = -(-nrec_chunk * every // cfg.hold) * cfg.hold
    nrec = chunk // every + 2
    trec = np.zeros(nrec)
    widths = (fleet.X.shape[1], L.NU_OUT, L.NA, S_COLS.size)
    flat = tuple(np.empty(nrec * n0 * w) for w in widths)  # record buffers, viewed for n ≤ n0 agents
    continuous = cfg.control == "continuous"
    # a continuous batch that the continuous mode's SIMD path takes (it checks that itself, and
    # hands the recorded steps and the rest to the general loop): the same records bit for bit
    loop = simd_continuous.simulate if continuous else simulate
    code_law = LAW_CODES[fleet.law_name]
    s = 0
    while s < nsteps and fleet.X.shape[0]:
        n = fleet.X.shape[0]
        last = min(nsteps, s + chunk)
        Xsave = fleet.X.copy()
        # (only the k records written are read: never zeroed, and after a fault the same memory is
        # viewed for fewer agents; a new ≈ 32 MB per fault cost about a second per batch)
        xr, ur, ar, sr = (f[: nrec * n * w].reshape(nrec, n, w) for f, w in zip(flat, widths, strict=True))
        steps, code, agent, t_fault, k = loop(
            code_law, fleet.X, fleet.P, fleet.form, fleet.shapes, fleet.law, fleet.dist, 0.0, cfg.dt, nsteps,
            cfg.hold, continuous, every, S_COLS, xr, ur, ar, sr, trec, s, last, 0,
        )  # fmt: skip
        valid = slice(0, k) if code == 0 else slice(0, int(np.searchsorted(trec[:k], t_fault)))
        if code == 0:
            acc.update(trec[valid], xr[valid], ur[valid], ar[valid], sr[valid, :, :3], sr[valid, :, 3:],
                       fleet.runs, fleet.pairs)  # fmt: skip
            s = last
            continue
        run = int(fleet.runs[agent])
        acc.fault(run, int(code), float(t_fault))
        cut = code == L.FAULT_NAN and not continuous and steps % cfg.hold != 0
        if cut:  # a held control period would be cut: redo the chunk without the run
            fleet.X = Xsave
        else:
            acc.update(trec[valid], xr[valid], ur[valid], ar[valid], sr[valid, :, :3], sr[valid, :, 3:],
                       fleet.runs, fleet.pairs)  # fmt: skip
            s = int(steps)
        fleet.drop(run)
    return acc.result()


def run_batch(
    base, assignments: Sequence[Sequence[str]], settings: SummarySettings, threads: int | None = None
) -> dict:
    """The Dask task: build the runs (``base`` with each run's ``--set`` assignments, validated
    by the client before any work) and simulate them as one batch. ``threads``: numba threads of
    the batch's parallel loops (Dask tasks pass 1: a worker thread is one core; the results are
    the same bits with any number). Returns the summaries and the batch's wall time (s) and
    agent-steps."""
    from ..scenarios.registry import override

    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    t0 = time.perf_counter()
    scenarios = [override(base, list(a)) for a in assignments]
    out = simulate_batch(scenarios, settings)
    cfg = scenarios[0].integration
    out["_seconds"] = time.perf_counter() - t0
    out["_agent_steps"] = sum(len(sc.agents) for sc in scenarios) * int(round(cfg.duration / cfg.dt))
    return out
