"""Shared builders for the test suite."""

from __future__ import annotations

import dataclasses
import os
import sys
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fleetform.reference import signals as sig
from fleetform.scenarios.thesis import thesis_formation, thesis_gains
from fleetform.sim.model import Agent, InitialState, Integration, Scenario
from fleetform.vehicles.params import QuadrotorGains, QuadrotorParams

# The suite starts many Python processes that import fleetform (flights on loopback, CLI
# runs, Ctrl-C at random moments, Dask workers). Where the environment sets PYTHONDONTWRITEBYTECODE,
# none of them found fleetform's bytecode and each compiled its ~120 modules from source again:
# ≈ 0.2 s per process on a 2-vCPU VM (median of 8 imports of the CLI, the station, the vehicle and
# the run: 0.99 s with bytecode, 1.16 s without). The suite writes it (into the ignored __pycache__
# folders, where numba's cache already lives), for its own processes and the ones it starts.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False


def loop_records(nsteps: int, every: int, n: int, nx: int, ncols: int) -> tuple[np.ndarray, ...]:
    """Zeroed record arrays (X, U, A, S columns, t) of the compiled loop for ``nsteps`` steps of n
    agents recorded every ``every`` steps (the loop's own sizes; sim/integrate.py: simulate)."""
    from fleetform.vehicles import layout as L

    nrec = nsteps // every + 2
    return (
        np.zeros((nrec, n, nx)), np.zeros((nrec, n, L.NU_OUT)), np.zeros((nrec, n, L.NA)),
        np.zeros((nrec, n, ncols)), np.zeros(nrec),
    )  # fmt: skip


def random_spd(rng: np.random.Generator, lo: float = 0.5, hi: float = 1.5) -> np.ndarray:
    """A random symmetric positive definite 3×3 matrix with eigenvalues in [lo, hi], not diagonal."""
    Q = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    return Q @ np.diag(rng.uniform(lo, hi, 3)) @ Q.T


def random_agents(
    rng,
    n,
    *,
    anisotropic=True,
    pos_err=1.0,
    vel_err=1.0,
    name="q",
    shape=None,
    gains=None,
    inertia=(0.02, 0.05),
    mass=None,
):
    """n agents with random attitudes (uniform on SO(3)), random J ≠ I and, if ``anisotropic``,
    random anisotropic K_ν and K_ω; position/velocity errors of the given scale; ``inertia``: the
    range of J's eigenvalues (kg m²); ``mass``: every agent's mass (kg) instead of a random one in
    [0.8, 1.5] (drawn all the same, so the other draws do not change)."""
    agents = []
    Rs = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    for i in range(n):
        nm = f"{name}{i}"
        g = gains or QuadrotorGains(
            k_rho=1.0,
            K_nu=random_spd(rng, 0.6, 1.0) if anisotropic else np.eye(3),
            kappa=0.7,
            k_s=(0.8, 1.0, 1.3),
            K_omega=random_spd(rng, 1.0, 2.0) if anisotropic else 1.5 * np.eye(3),
            p=float(rng.choice([1.0, 1.5, 2.0])) if anisotropic else 1.0,
            agent=nm,
        )
        m = float(rng.uniform(0.8, 1.5))  # drawn also where ``mass`` is given: the later draws stay
        agents.append(
            Agent(
                name=nm,
                params=QuadrotorParams(
                    mass=m if mass is None else float(mass),
                    inertia=random_spd(rng, *inertia) if anisotropic else np.eye(3),
                    agent=nm,
                ),  # fmt: skip
                gains=g,
                shape=shape if shape is not None else sig.constant((0.0, 0.3, 0.0)),
                initial=InitialState(
                    rho=tuple(rng.normal(0, pos_err, 3)),
                    nu=tuple(rng.normal(0, vel_err, 3)),
                    R=Rs[i],
                    omega=tuple(rng.normal(0, 0.5, 3)),
                ),
            )
        )
    return tuple(agents)


def scenario(agents, duration=5.0, formation=None, **integration) -> Scenario:
    """Independent agents (law none); their references may coincide (min_separation 0)."""
    return Scenario(
        agents=tuple(agents),
        formation=dataclasses.replace(formation or thesis_formation(), min_separation=0.0),
        integration=Integration(duration=duration, **integration),
    )


def omega_d_defects(res, dt: float):
    """Largest deviations of the recorded ω_d and ω̇_d from 4th-order central finite differences of
    the recorded f_d and ω_d along a run recorded at every step (dt): (ω_d defect, ω̇_d defect)."""
    from fleetform.geometry.so3 import minimal_tilt_rate
    from fleetform.vehicles import layout as L

    def ddt(y):
        return (-y[4:] + 8 * y[3:-1] - 8 * y[1:-3] + y[:-4]) / (12 * dt)

    fd, om_d = res.f_d, res.omega_d
    omdd = res.A[:, :, L.A_OMDD : L.A_OMDD + 3]
    fd_dot = ddt(fd)
    om_fd = np.array([[minimal_tilt_rate(tuple(fd[k + 2, i]), tuple(fd_dot[k, i])) for i in range(fd.shape[1])]
                      for k in range(fd_dot.shape[0])])  # fmt: skip
    return float(np.abs(om_fd - om_d[2:-2]).max()), float(np.abs(ddt(om_d) - omdd[2:-2]).max())


def defects_away_from(res, dt, cross):
    """omega_d_defects over the windows of records ≥ 4 samples away from the indices ``cross``."""
    edges = [0, *[c for k in cross for c in (k - 3, k + 4)], res.t.size]
    out = []
    for lo, hi in zip(edges[::2], edges[1::2], strict=True):
        if hi - lo > 12:
            part = dataclasses.replace(res, t=res.t[lo:hi], X=res.X[lo:hi], U=res.U[lo:hi], A=res.A[lo:hi],
                                       S=res.S[lo:hi])  # fmt: skip
            out.append(omega_d_defects(part, dt))
    return np.max(out, axis=0)


__all__ = ["defects_away_from", "omega_d_defects", "random_agents", "random_spd", "scenario", "thesis_gains"]


def assert_attitude_energy_balance(res) -> None:
    """Along a continuous-mode run from a non-zero attitude error, the attitude Lyapunov function
    V = ½ω_eᵀJω_e + κΣ k_s(1 − e_sᵀR_e e_s) never increases (≤ 1e-12) and V(t) − V(0) + W(t) − W(0)
    (W the accumulated ∫ω_eᵀK_ωω_e dt) stays at round-off (≤ 1e-9)."""
    assert res.ok, res.fault
    V, W = res.V_att, res.dissipated
    assert float(np.max(np.diff(V, axis=0))) <= 1e-12
    assert float(np.max(np.abs(V - V[0] + (W - W[0])))) <= 1e-9
    assert np.all(V[0] > 1e-2)


#: the test files that take longest (minutes on CI's 2-core machine: a cold numba compile in a
#: subprocess, 100 filtered crossings, real processes, every shipped scenario with its figures),
#: collected first so that the two xdist workers of the README's test command (one file at a time,
#: ``--dist loadfile``) start them at once instead of finishing on one of them alone.
LONG_FILES = (
    "unit/test_jit_cache.py",
    "robust/test_safety.py",
    "scenarios/test_shipped.py",
    "reliability/test_interrupts.py",
    "scenarios/test_single_agent.py",
    "station/test_processes.py",
)

#: files that need none of the quadrotor loop's compiled code: neither ``run`` nor ``check`` nor the
#: controller object, in the process (measured with wrappers that logged each call per test) or in
#: a process it starts (read). On a fresh checkout the cold-cache test of ``unit/test_jit_cache.py``
#: compiles the loop into the suite's own cache (FILL_ENV); these files go right after it, to the
#: other worker, which would otherwise compile the same loop at the same time (≈ 2 × 300 CPU-s on
#: CI). The other files wait for that compile (:func:`_wait_for_the_cache_fill`). The longest first.
INDEPENDENT_FILES = (
    "unicycle/test_unicycle_thesis34.py",
    "sensing/test_observer.py",
    "unicycle/test_unicycle_faults.py",
    "unicycle/test_unicycle_reload.py",
    "sensing/test_identify.py",
    "unicycle/test_unicycle_control.py",
    "reliability/test_self_contained.py",
    "reliability/test_beside.py",
    "test_lint.py",
    "unit/test_rotations.py",
    "unit/test_geometry_core.py",
    "unit/test_signals.py",
    "station/test_relay.py",
    "station/test_protocol.py",
    "station/test_port_layout.py",
    "sensing/test_imu.py",
    "sensing/test_localization.py",
    "unicycle/test_unicycle_flatness.py",
    "unicycle/test_unicycle_bad_input.py",
    "unit/test_atomic.py",
    "unit/test_coupling_graph.py",
    "unit/test_set_literals.py",
    "unit/test_scenario_sensing_tables.py",
    "unit/test_suite_order.py",
    "robust/test_recovery.py",
    "viz/test_decimate.py",
)

#: set (by the controlling process, for the xdist workers it starts) to a folder of markers when
#: the suite's numba cache had no quadrotor loop at the start: the cold-cache test then compiles it
#: there (``filling`` while it does, ``filled`` once it has ended, also on failure)
FILL_ENV = "FLEETFORM_TEST_CACHE_FILL"
#: the longest wait for that compile (s): longer than it takes on CI, bounded if its worker died
FILL_WAIT_S = 1500.0


#: the files in the order they are handed out: the cold-cache test's file, the independent files
#: while it compiles, then the other long files
ORDER = (LONG_FILES[0], *INDEPENDENT_FILES, *LONG_FILES[1:])
_RANK = {name: k for k, name in enumerate(ORDER)}
TESTS = os.path.dirname(os.path.abspath(__file__))


def _name(path) -> str:
    """A test file's path relative to tests/ ("unit/test_pack.py", the form of ORDER's names)."""
    return os.path.relpath(os.path.abspath(path), TESTS).replace(os.sep, "/")


def pytest_configure(config):
    """Under xdist, hand out the files in collection order (ORDER first) instead of xdist's
    default of the files with the most tests first, which starts the one-test cold-compile file
    last, so that one worker runs it alone at the end. In the controlling process: if the suite's
    numba cache holds no quadrotor loop yet (a fresh checkout), set FILL_ENV for the workers."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False
    if hasattr(config, "workerinput") or FILL_ENV in os.environ:
        return
    import tempfile

    from fleetform._jit import cache_is_cold
    from fleetform.sim.integrate import simulate
    from fleetform.sim.run import reference_scan

    if cache_is_cold(simulate, reference_scan):
        global _fill_folder
        _fill_folder = os.environ[FILL_ENV] = tempfile.mkdtemp(prefix="fleetform-cache-fill-")


#: the FILL_ENV folder that this process made (None: none, or another process's)
_fill_folder = None


def pytest_unconfigure(config):
    if _fill_folder is not None:
        import shutil

        shutil.rmtree(_fill_folder, ignore_errors=True)


_waited = False


@pytest.fixture(autouse=True)
def _wait_for_the_cache_fill(request):
    """Before this process's first test outside INDEPENDENT_FILES: if the cold-cache test is compiling
    the quadrotor loop into the suite's cache (FILL_ENV, a fresh checkout), wait until it has ended,
    so that this worker loads the loop instead of compiling it a second time beside it."""
    global _waited
    folder = os.environ.get(FILL_ENV)
    if _waited or not folder or _name(request.path) in INDEPENDENT_FILES:
        yield
        return
    _waited = True
    filling, filled = os.path.join(folder, "filling"), os.path.join(folder, "filled")
    t0 = time.monotonic()
    while os.path.exists(filling) and not os.path.exists(filled) and time.monotonic() - t0 < FILL_WAIT_S:
        time.sleep(0.5)
    yield


def pytest_collection_modifyitems(session, config, items):
    """Put the files of ORDER first, in that order; every other test keeps its place."""
    # stable: the order inside each file and among the rest is unchanged
    items.sort(key=lambda item: _RANK.get(_name(item.path), len(ORDER)))
