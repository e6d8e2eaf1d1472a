"""Running a sweep: the plan (validated before any work), the batches on Dask (or in this
process), the store appended as batches finish, the progress bar, and the dataset.

Where the batches run:

- ``workers=0``: in this process, one batch after the other (no Dask);
- ``workers=N`` (default: the cores of this machine, at most the number of batches): a
  ``dask.distributed.LocalCluster`` of N worker processes with one thread each, bound to the
  loopback interface, without dashboard, closed when the sweep ends (also on an error or Ctrl-C);
- ``scheduler="tcp://HOST:PORT"``: an existing cluster (unreachable: an error within
  :data:`CONNECT_TIMEOUT` seconds), or ``client=``: an existing ``distributed.Client``.

A batch is one Dask task (key ``fleetform-sweep-<digest>-<b>``): a worker that dies mid-task is
replaced and the scheduler runs its task again elsewhere, and results are the same wherever a
batch runs (the batches and every seed follow from the spec alone).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time

import numpy as np

from ..errors import ParameterError
from .batch import run_batch
from .plan import Plan, make_plan
from .spec import SweepSpec, digest, load
from .store import Store, to_dataset, write_results

CONNECT_TIMEOUT = 3.0


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, client, nbatches: int):
    if client is not None:
        yield client
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            c = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(
                f"--scheduler {scheduler}: no Dask scheduler reachable within {CONNECT_TIMEOUT:g} s "
                f"({' '.join(str(exc).split()) or type(exc).__name__})"
            ) from None
        with c:
            yield c
        return
    import dask

    n = max(1, min(workers or os.cpu_count() or 1, nbatches))
    # Dask's statistical profiler samples every worker thread 100 times a second; a batch is one
    # compiled call, so its samples say nothing, and they cost a batch 5-10 % (docs/sweeps.md)
    quiet_profiler = dask.config.set({"distributed.worker.profile.enabled": False})
    with quiet_profiler, LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster, set_as_default=False) as c:  # fmt: skip
        yield c


def sweep(
    spec, out=None, *, workers=None, scheduler=None, client=None, resume=False, quiet=True, **overrides
):
    """Run a sweep: a shipped sweep's name, a spec file or a spec dict (docs/sweeps.md); ``out``:
    the output directory (None: nothing written); ``workers``: local worker processes (0: in this
    process), or ``scheduler`` / ``client`` for an existing Dask cluster; ``overrides``: top-level
    or summary keys of the spec (``num`` sets every random axis's). Returns the xarray Dataset of
    the per-run summaries indexed by the sweep axes; its attributes count the batches computed now
    (``batches_computed``) and those already stored (``batches_stored_before``)."""
    return run_sweep(spec, out, workers=workers, scheduler=scheduler, client=client, resume=resume, quiet=quiet,
                     overrides=overrides)[1]  # fmt: skip


def run_sweep(spec, out=None, *, workers: int | None = None, scheduler: str | None = None, client=None,
              resume: bool = False, quiet: bool = True, overrides: dict | None = None, figures: bool = True):  # fmt: skip
    """Run a sweep; returns ``(plan, dataset, info)``.

    spec: a :class:`SweepSpec`, a shipped sweep's name, a spec file or a spec dict; out: the output
    directory (None: nothing is written); info: runs, batches, ``computed`` (batches computed
    now), ``stored_before`` (already in the store with ``resume``), wall seconds, runs/s and
    agent-steps/s of the computed batches, and the files written."""
    if workers is not None and (not isinstance(workers, int) or workers < 0):
        raise ParameterError(f"--workers: an integer ≥ 0, got {workers!r}")
    if workers and scheduler:
        raise ParameterError("--workers and --scheduler: give one of them")
    spec = load(spec, overrides) if not isinstance(spec, SweepSpec) else spec
    t_start = time.perf_counter()
    plan = make_plan(spec)
    store = Store.open(out, plan, resume) if out is not None else None
    stored = store.done() if store is not None else set()
    todo = [b for b in range(len(plan.batches)) if b not in stored]
    memory: dict[int, dict] = {}
    bar = _bar(plan, stored, quiet)
    steps = 0
    t0 = time.perf_counter()

    def keep(b: int, res: dict) -> None:
        nonlocal steps
        steps += int(res.get("_agent_steps", 0))
        if store is not None:
            store.write(b, res)
        else:
            memory[b] = res
        bar.update(plan.batches[b].size)

    try:
        # plan.base has the spec's fixed assignments already: a task applies the axes' only
        nfixed = len(spec.fixed)
        payload = [[plan.runs[r][nfixed:] for r in plan.batches[b]] for b in todo]
        if workers == 0 and scheduler is None and client is None:
            for b, assignments in zip(todo, payload, strict=True):
                keep(b, run_batch(plan.base, assignments, spec.summary))
        elif todo:
            from distributed import as_completed

            with _client(workers, scheduler, client, len(todo)) as c:
                key = digest(spec)
                futures = {
                    c.submit(run_batch, plan.base, assignments, spec.summary, 1, key=f"fleetform-sweep-{key}-{b}",
                             pure=False, retries=2): b
                    for b, assignments in zip(todo, payload, strict=True)
                }  # fmt: skip
                for fut in as_completed(list(futures), loop=c.loop):
                    keep(futures.pop(fut), fut.result())
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    if store is not None:
        summaries = store.summaries()
    else:
        summaries = _gather(plan, memory)
    computed = len(todo)
    info = {
        "runs": plan.nruns, "batches": len(plan.batches), "computed": computed, "stored_before": len(stored),
        "seconds": time.perf_counter() - t_start, "simulate_seconds": seconds,
        "runs_per_second": sum(plan.batches[b].size for b in todo) / seconds if computed and seconds > 0 else float("nan"),
        "agent_steps_per_second": steps / seconds if computed and seconds > 0 else float("nan"),
        "files": [],
    }  # fmt: skip
    ds = to_dataset(plan, summaries, {"batches_computed": computed, "batches_stored_before": len(stored)})
    if out is not None:
        info["files"].append(write_results(out, ds))
        if figures:
            from .report import write_report

            info["files"] += write_report(plan, ds, out)
    return plan, ds, info


def _gather(plan: Plan, results: dict[int, dict]) -> dict[str, np.ndarray]:
    out = {}
    for name in plan.spec.summary.keep:
        first = results[next(iter(results))][name] if results else np.zeros(0)
        arr = np.zeros(plan.nruns, dtype=np.asarray(first).dtype)
        for b, res in results.items():
            arr[plan.batches[b]] = res[name]
        out[name] = arr
    return out


def _bar(plan: Plan, stored: set[int], quiet: bool):
    from tqdm import tqdm

    done = sum(plan.batches[b].size for b in stored)
    return tqdm(total=plan.nruns, initial=done, desc=plan.spec.name, unit="run", disable=quiet or None,
                file=sys.stderr, smoothing=0.1, dynamic_ncols=True)  # fmt: skip
