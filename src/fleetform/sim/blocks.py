"""Uncoupled fleets on every core: the agents cut into contiguous blocks, each block integrated by
the same compiled loop (:func:`fleetform.sim.integrate.simulate`, which releases the GIL) in a
thread of its own.

Without coupling (law ``none``, no safety filter) an agent's arithmetic involves no other agent:
the formation frame is recomputed from t alone, the fleet sweeps are loops over agents. So each
agent's numbers are the same whatever block it is in, and the merged records are bit-identical to
one call over the whole fleet. Blocks run chunk by chunk in lockstep, so progress is reported as
before. A fault stops the serial loop at the faulting step for every agent, with the faulted
sample recorded; the blocks cannot know of a fault in another block, so after any fault the
caller runs the whole fleet again in one call (faults are rare and then the run ends early).

The number of threads is the number of CPUs this process may use, or the environment variable
``FLEETFORM_THREADS``; no block has fewer than :data:`BLOCK_MIN` agents.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import ParameterError

__all__ = ["BLOCK_MIN", "agent_threads", "simulate_in_blocks"]

#: agents per block at least: below this a thread's start and the lockstep cost more than they save
BLOCK_MIN = 64


def agent_threads(n: int, uncoupled: bool) -> int:
    """Python threads for a run of n agents: 1 when coupled, else min(CPUs, n // BLOCK_MIN), at
    least 1. (A coupled run's SIMD path cuts its agents into ``agent_threads(n, True)`` blocks on
    numba's threads instead: sim/run.py, sim/simd_coupled.py.)
    A ``FLEETFORM_THREADS`` that is not a positive integer is refused (ParameterError), coupled or not."""
    env = os.environ.get("FLEETFORM_THREADS", "").strip()
    if env and not (env.isdigit() and int(env) > 0):
        raise ParameterError(f"FLEETFORM_THREADS: must be a whole number of threads ≥ 1, got {env!r}")
    if not uncoupled:
        return 1
    if env:
        cpus = int(env)
    elif hasattr(os, "sched_getaffinity"):  # the CPUs this process may run on
        cpus = len(os.sched_getaffinity(0))
    else:
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, n // BLOCK_MIN))


def simulate_in_blocks(threads, simulate, law_for, args, records, nsteps, chunk, progress):
    """Run ``simulate`` over ``threads`` agent blocks; fill the state X (in ``args``) and
    ``records`` = (Xrec, Urec, Arec, Srec, trec) of the whole fleet and return (steps, code, agent,
    t, nrec) as simulate does, or None after a fault in any block (X and the records are then left
    as they were: blocks work on copies).

    args: simulate's arguments (law_code, X, P, form, shapes, law, dist, t0, dt, nsteps, hold,
    continuous, record_every, S_cols); ``law_for(lo, hi)`` gives the law tuple of agents lo … hi−1."""
    law_code, X, P, form, shapes, _, dist, t0, dt, _, hold, continuous, record_every, S_cols = args
    Xrec, Urec, Arec, Srec, trec = records
    n = X.shape[0]
    edges = np.linspace(0, n, threads + 1).round().astype(int)
    blocks = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        rec = tuple(np.zeros((r.shape[0], hi - lo, *r.shape[2:])) for r in (Xrec, Urec, Arec, Srec))
        blocks.append(
            [X[lo:hi].copy(), np.ascontiguousarray(P[lo:hi]), np.ascontiguousarray(shapes[lo:hi]),
             law_for(lo, hi), np.ascontiguousarray(dist[lo:hi]), *rec, np.zeros_like(trec), 0]
        )  # fmt: skip

    def one(b, first, last):
        Xb, Pb, Sb, lawb, Db, Xr, Ur, Ar, Sr, tr, k = b
        return simulate(law_code, Xb, Pb, form, Sb, lawb, Db, t0, dt, nsteps, hold, continuous, record_every,
                        S_cols, Xr, Ur, Ar, Sr, tr, first, last, k)  # fmt: skip

    first = 0
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="fleetform-agents") as pool:
        while True:
            last = min(nsteps, first + chunk)
            outs = [f.result() for f in [pool.submit(one, b, first, last) for b in blocks]]
            if any(o[1] != 0 for o in outs):
                return None
            for b, o in zip(blocks, outs, strict=True):
                b[-1] = o[4]
            if progress is not None:
                progress(outs[0][0], nsteps)
            if last == nsteps:
                break
            first = last
    for (lo, hi), b in zip(zip(edges[:-1], edges[1:], strict=True), blocks, strict=True):
        X[lo:hi] = b[0]
        for full, part in zip((Xrec, Urec, Arec, Srec), b[5:9], strict=True):
            full[:, lo:hi] = part
    trec[:] = blocks[0][9]
    return outs[0]
