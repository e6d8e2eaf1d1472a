"""Throughput of the closed loop: agent-steps per second of controller + RK4 for n agents.

Every step evaluates the controller of every agent (zero-order hold, ``hold = 1``; or, with
``control="continuous"``, at each of the four RK4 stages) and takes one
RK4 step of the whole fleet; recording is switched off (``record_every`` larger than the step
count), so the numbers measure the compiled loop and nothing else. The agents are independent
(coupling law ``none``) and track the thesis path (4.87a) ρ_f(t) = [cos t, sin t, sin t]ᵀ with
ψ(t) = t (4.87b), each with its own constant shape vector on a circle of radius 0.3 m (4.87c)
and an initial position error, so the controller does real work.

Compilation (or loading the on-disk cache) is excluded: every n is warmed up once, reported as
``warmup_s``, and the best of ``repeats`` timed runs is kept. Nothing here asserts on speed.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Iterable

import numba
import numpy as np

from .coupling.graph import Coupling
from .coupling.pack import LAW_CODES
from .reference import signals as sig
from .sim.model import Agent, Formation, InitialState, Integration, Scenario
from .sim.run import check, run
from .vehicles.params import ParameterError

__all__ = ["DEFAULT_NS", "bench", "bench_scenario", "choose_steps", "machine_info"]

DEFAULT_NS = (1, 10, 100, 1000)
#: wall time (s) that an automatically sized timed run aims at
TARGET_S = 0.5
#: fewest and most steps of an automatically sized run
MIN_STEPS = 200
MAX_STEPS = 20_000_000
#: radius (m) of the shape circle (4.87c) and initial position error (m) of every agent
SHAPE_RADIUS = 0.3
INITIAL_ERROR = (0.5, -0.3, 0.2)
#: initial angular velocity (rad/s, body) of (4.83)
INITIAL_OMEGA = (0.1, 0.2, -0.1)


def _cpu_model() -> str | None:
    """The CPU model name from /proc/cpuinfo (Linux), else None."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith(("model name", "hardware")):
                    return line.split(":", 1)[1].strip() or None
    except OSError:
        pass
    return None


def machine_info() -> dict:
    """Where the numbers were measured: processor, CPU model, architecture, Python, numba, CPU count."""
    return {
        "processor": platform.processor() or platform.machine(),
        "cpu_model": _cpu_model(),
        "machine": platform.machine(),
        "system": platform.system(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "cpu_count": os.cpu_count(),
        "numba_threads": numba.get_num_threads(),
        "numba_threading_layer": _threading_layer(),
    }


def _threading_layer() -> str | None:
    """numba's threading layer once a parallel function has run (else None)."""
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def bench_scenario(
    n: int, steps: int, dt: float = 1e-3, law: str = "none", graph: str | None = None, control: str = "zoh"
) -> Scenario:
    """n agents tracking (4.87a) with ψ = t for ``steps`` steps of ``dt``, unrecorded.

    Agent i has the shape p_i = r[cos 2πi/n, sin 2πi/n, 0]ᵀ (r = 0.3 m) and starts at
    ρ_f(0) + p_i + (0.5, −0.3, 0.2) m with ω = (0.1, 0.2, −0.1) rad/s. With a coupling law the
    agents are coupled on ``graph`` (``ring`` by default, or ``grid``, ``path``, ``complete``) with
    k̃_ρ = k̃_ν = 0.1 (K̃ = I − L positive definite on a ring: eigenvalues in [0.6, 1]). The
    references overlap at large n, so the separation check is off (a compute workload)."""
    n, steps, dt = _check_inputs(n, steps, dt, law)
    graph = _graph_name(law, graph, n)
    rho_f = sig.thesis_487a()
    rho_f0 = rho_f(0.0)
    agents = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        p = (SHAPE_RADIUS * math.cos(a), SHAPE_RADIUS * math.sin(a), 0.0)
        rho0 = tuple(float(rho_f0[k] + p[k] + INITIAL_ERROR[k]) for k in range(3))
        agents.append(
            Agent(name=f"q{i}", shape=sig.constant(p), initial=InitialState(rho=rho0, omega=INITIAL_OMEGA))
        )
    if control not in CONTROLS:
        raise ParameterError(f"bench.control: unknown mode {control!r}, expected one of {list(CONTROLS)}")
    integration = Integration(dt=dt, duration=steps * dt, control=control, hold=1, record_every=steps + 1)
    names = [a.name for a in agents]
    coupling = Coupling(law=law) if graph is None else _bench_coupling(names, graph, law)
    return Scenario(
        agents=tuple(agents),
        formation=Formation(rho_f=rho_f, psi=sig.scalar_line(0.0, 1.0), min_separation=0.0),
        integration=integration,
        coupling=coupling,
        name=f"bench-{law}-{graph or 'none'}-{n}",
        description=f"benchmark: {n} agents, law {law}, (4.87a), {steps} steps of {dt} s",
    )


def choose_steps(seconds_per_step: float, target_s: float = TARGET_S) -> int:
    """Steps for a timed run of about ``target_s`` seconds, to two significant digits."""
    if not (seconds_per_step > 0 and math.isfinite(seconds_per_step)):
        return MIN_STEPS
    raw = target_s / seconds_per_step
    if raw >= 100:
        scale = 10 ** (int(math.floor(math.log10(raw))) - 1)
        raw = round(raw / scale) * scale
    return int(min(MAX_STEPS, max(MIN_STEPS, raw)))


def _timed_run(scenario: Scenario) -> float:
    t0 = time.perf_counter()
    result = run(scenario, check_first=False)
    seconds = time.perf_counter() - t0
    if result.fault is not None:
        raise RuntimeError(f"bench: {scenario.name} faulted: {result.fault}")
    return seconds


def bench(
    ns: Iterable[int] = DEFAULT_NS,
    dt: float = 1e-3,
    steps: int | None = None,
    repeats: int = 3,
    law: str = "none",
    graph: str | None = None,
    *,
    target_s: float = TARGET_S,
    control: str = "zoh",
) -> list[dict]:
    """Closed-loop agent-steps per second for each fleet size in ``ns``.

    For each n: validate the scenarios (``check``, untimed), warm up once (compilation or cache
    load, reported as ``warmup_s``), size the run if ``steps`` is None (a short probe run, then
    steps for about ``target_s`` seconds), and keep the best of ``repeats`` timed runs of
    ``run(scenario, check_first=False)``. Returns one record per n with n, law, graph, dt, steps,
    repeats, seconds, agent_steps_per_s, real_time_factor (simulated s per wall s), warmup_s and
    machine. Raises ParameterError on bad input."""
    ns = tuple(ns) if not isinstance(ns, int) else (ns,)
    if not ns:
        raise ParameterError("bench.n: at least one fleet size is required, got none")
    if isinstance(repeats, bool) or not isinstance(repeats, int | np.integer) or repeats < 1:
        raise ParameterError(f"bench.repeats: must be an integer ≥ 1, got {repeats!r}")
    if not (isinstance(target_s, int | float) and math.isfinite(target_s) and target_s > 0):
        raise ParameterError(f"bench.target_s: must be finite and > 0, got {target_s!r}")
    if control not in CONTROLS:
        raise ParameterError(f"bench.control: unknown mode {control!r}, expected one of {list(CONTROLS)}")
    for n in ns:
        _check_inputs(n, MIN_STEPS if steps is None else steps, dt, law)
        _graph_name(law, graph, int(n))
    records = []
    for n in ns:
        n = int(n)
        warm = bench_scenario(n, 10, dt, law, graph, control)
        check(warm)
        warmup_s = _timed_run(warm)
        if steps is None:
            probe_steps = max(MIN_STEPS, 20_000 // n)
            probe = _timed_run(bench_scenario(n, probe_steps, dt, law, graph, control))
            k = choose_steps(probe / probe_steps, target_s)
        else:
            k = int(steps)
        scenario = bench_scenario(n, k, dt, law, graph, control)
        check(scenario)
        seconds = min(_timed_run(scenario) for _ in range(repeats))
        machine = machine_info()  # after a run: the threading layer is known
        records.append(
            {
                "n": n,
                "law": law,
                "control": control,
                "graph": _graph_name(law, graph, n),
                "dt": float(dt),
                "steps": k,
                "repeats": int(repeats),
                "seconds": seconds,
                "agent_steps_per_s": n * k / seconds,
                "real_time_factor": k * dt / seconds,
                "warmup_s": warmup_s,
                "machine": machine,
            }
        )
    return records


def _check_inputs(n, steps, dt, law):
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError(f"bench.n: must be an integer ≥ 1, got {n!r}")
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise ParameterError(f"bench.steps: must be an integer ≥ 1, got {steps!r}")
    if isinstance(dt, bool) or not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise ParameterError(f"bench.dt: must be finite and > 0, got {dt!r}")
    if law not in LAW_CODES:
        raise ParameterError(f"bench.law: unknown law {law!r}, expected one of {sorted(LAW_CODES)}")
    return int(n), int(steps), float(dt)


BENCH_K = 0.1
#: controller modes: held over each step ("zoh") or evaluated at every RK4 stage ("continuous")
CONTROLS = ("zoh", "continuous")
GRAPHS = ("ring", "grid", "path", "complete")


def _graph_name(law: str, graph: str | None, n: int) -> str | None:
    if law == "none" or n == 1:
        return None
    graph = graph or "ring"
    if graph not in GRAPHS:
        raise ParameterError(f"bench.graph: unknown graph {graph!r}, expected one of {list(GRAPHS)}")
    return graph


def _bench_coupling(names, graph: str, law: str) -> Coupling:
    if graph != "grid":
        return Coupling.uniform(names, graph, BENCH_K, law=law)
    import networkx as nx

    n = len(names)
    w = max(1, int(math.isqrt(n)))
    G = nx.Graph()
    G.add_nodes_from(names)
    for i in range(n):
        if (i + 1) % w and i + 1 < n:
            G.add_edge(names[i], names[i + 1])
        if i + w < n:
            G.add_edge(names[i], names[i + w])
    return Coupling.from_graph(G, law=law, k_rho=BENCH_K, k_nu=BENCH_K)
