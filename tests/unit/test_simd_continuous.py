"""The continuous mode's agent-SIMD path (sim/simd_continuous.py: the controller at every RK4 stage,
each stage a vectorized sweep over agents) against the general loop: bit-identical states, records
and faults, taken only where it applies, and by `run`.

The general loop never takes a SIMD path in the continuous mode (:func:`fleetform.sim.simd.eligible`
refuses it), so :func:`fleetform.sim.integrate.simulate` is the reference here as it is.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import loop_records
from fleetform.bench import bench_scenario
from fleetform.coupling.pack import LAW_CODES
from fleetform.scenarios.registry import get, override
from fleetform.sim import integrate, simd_continuous
from fleetform.sim.frame import make_workspace
from fleetform.sim.run import law_tuple, pack, run
from fleetform.sim.simd import shape_vectors
from fleetform.vehicles import layout as L

#: the recorded scratch columns: the errors ρ_e and ν_e and the virtual input û with its derivatives
COLS = np.r_[L.S_RHO_E : L.S_RHO_E + 6, L.S_U : L.S_U + 9].astype(np.int64)


def _continuous(sc):
    return override(sc, ["integration.control='continuous'"])


def _simulate(sc, every, nsteps, fast, chunk=None):
    """The state, return value and records of a run of ``nsteps`` steps recorded every ``every``
    steps, by the general loop or (``fast``) by simd_continuous.simulate, in chunks of ``chunk``
    steps as `run` calls it with a progress bar."""
    X, P, form, shapes, dist = pack(sc)
    n = X.shape[0]
    rec = loop_records(nsteps, every, n, X.shape[1], COLS.size)
    c = sc.integration
    assert c.control == "continuous"
    loop = simd_continuous.simulate if fast else integrate.simulate
    args = (
        LAW_CODES[sc.law],
        X,
        P,
        form,
        shapes,
        law_tuple(sc),
        dist,
        0.0,
        c.dt,
        nsteps,
        c.hold,
        True,
        every,
        COLS,
    )
    first, k = 0, 0
    chunk = chunk or nsteps
    while True:
        last = min(nsteps, first + chunk)
        out = loop(*args, *rec, first, last, k)
        k = out[4]
        if out[1] != 0 or last == nsteps:
            return X, out, rec
        first = last


CASES = {
    # 7 agents: not a multiple of the vector width (the loop's remainder runs too)
    "bench-7": (lambda: bench_scenario(7, 1200), 1200),
    "bench-1": (lambda: bench_scenario(1, 1200), 1200),
    "thesis-4.3-single": (lambda: get("thesis-4.3-single"), 2000),
}


def _eligible(sc):
    X, P, form, shapes, dist = pack(sc)
    return simd_continuous.eligible(LAW_CODES[sc.law], X, P, shapes, dist)


@pytest.mark.parametrize("name", sorted(CASES))
def test_advance_is_bit_identical_to_the_general_loop(name):
    """simd_continuous.advance alone over every step but the last against the general loop
    recording only the first and the last step: the same state, every bit."""
    build, nsteps = CASES[name]
    sc = _continuous(build())
    assert _eligible(sc)
    Xg, outg, recg = _simulate(sc, nsteps + 1, nsteps, fast=False)
    assert outg[1] == 0
    X, P, form, shapes, dist = pack(sc)
    ws = make_workspace(X.shape[0])
    pf = shape_vectors(shapes, 0.0, ws)
    K = np.empty(4 * X.size)
    reached = simd_continuous.advance(
        X,
        np.empty_like(X),
        P,
        form,
        pf,
        0.0,
        sc.integration.dt,
        0,
        nsteps,
        ws,
        K,
        np.empty_like(X),
        np.empty_like(X),
    )
    assert reached == nsteps
    assert np.array_equal(X.view(np.int64), recg[0][1].view(np.int64))  # the general loop's state at nsteps
    moved = np.abs(X - recg[0][0])  # and the run did something: every agent moved and turned
    assert (moved[:, L.RHO : L.RHO + 3].max(axis=1) > 0.1).all()
    assert (moved[:, L.ROT : L.ROT + 9].max(axis=1) > 0.01).all()


@pytest.fixture
def advance_calls(monkeypatch):
    """The calls of simd_continuous.advance that simulate makes (the path is taken, not skipped)."""
    calls = []
    real = simd_continuous.advance

    def counted(*args):
        calls.append(args[7:9])
        return real(*args)

    monkeypatch.setattr(simd_continuous, "advance", counted)
    return calls


@pytest.mark.parametrize("name", sorted(CASES))
def test_simulate_with_the_simd_path_is_bit_identical_to_the_general_loop(name, advance_calls):
    """simd_continuous.simulate recording every 37th step (the general loop on those, the SIMD path
    between them), also in chunks as `run` calls it: the same state, return value and records."""
    build, nsteps = CASES[name]
    sc = _continuous(build())
    Xg, outg, recg = _simulate(sc, 37, nsteps, fast=False)
    for chunk in (None, 250):
        advance_calls.clear()
        Xs, outs, recs = _simulate(sc, 37, nsteps, fast=True, chunk=chunk)
        assert len(advance_calls) >= nsteps // 37  # every stretch between two records
        assert outs == outg
        assert np.array_equal(Xg.view(np.int64), Xs.view(np.int64))
        for full, mine in zip(recg, recs, strict=True):
            assert np.array_equal(full.view(np.int64), mine.view(np.int64))


def test_short_stretches_stay_in_the_general_loop(advance_calls):
    """One agent recorded every 7th step: stretches of 6 agent-steps cost more in calls than the
    SIMD path saves (STRETCH_MIN), so the general loop takes them, with the same result."""
    sc = _continuous(bench_scenario(1, 200))
    assert 6 < simd_continuous.STRETCH_MIN
    Xg, outg, recg = _simulate(sc, 7, 200, fast=False)
    Xs, outs, recs = _simulate(sc, 7, 200, fast=True)
    assert advance_calls == [] and outs == outg and np.array_equal(Xg, Xs)


@pytest.mark.parametrize("n", [5, 1])
def test_a_fault_in_the_simd_path_stops_where_the_general_loop_stops(n, advance_calls):
    """A divergence limit that the transient crosses: the same fault step, agent, time, state and
    faulted sample, unrecorded between the first step and the fault, and recording every 40th."""
    sc = _continuous(override(bench_scenario(n, 3000), ["integration.e_max=1.0"]))
    assert _eligible(sc)
    for every in (4000, 40):
        Xg, outg, recg = _simulate(sc, every, 3000, fast=False)
        Xs, outs, recs = _simulate(sc, every, 3000, fast=True)
        assert outg[1] == L.FAULT_DIVERGED and 0 < outg[0] < 3000 and outg[0] % 40 != 0
        assert outs == outg and np.array_equal(Xs, Xg)
        for full, part in zip(recg, recs, strict=True):
            assert np.array_equal(full, part)
    assert advance_calls  # the SIMD path ran, and stopped before the fault


@pytest.mark.parametrize(
    "assignment",
    [
        "agents.0.gains.p=2.0",
        "agents.0.params.mass=0.9",
        "agents.0.robust={'thrust_alignment': 2.0}",
    ],
)
def test_not_taken_where_it_does_not_apply(assignment):
    base = _continuous(bench_scenario(3, 100))
    assert _eligible(base)
    assert not _eligible(override(base, [assignment]))
    assert not _eligible(_continuous(bench_scenario(3, 100, law="thesis", graph="ring")))


def test_run_takes_it_and_gives_the_general_loops_result():
    """`run` of an eligible continuous scenario recording every 5th step: the records of the general
    loop, bit for bit (a run that cannot take it, coupled, still runs as before)."""
    sc = override(_continuous(bench_scenario(70, 400)), ["integration.record_every=5"])
    r = run(sc, check_first=False)
    Xg, outg, recg = _simulate(sc, 5, 400, fast=False)
    assert r.ok and outg[1] == 0
    assert np.array_equal(r.X.view(np.int64), recg[0][: outg[4]].view(np.int64))
    assert np.array_equal(r.U, recg[1][: outg[4]]) and np.array_equal(r.A, recg[2][: outg[4]])
    coupled = override(
        _continuous(bench_scenario(5, 100, law="thesis", graph="ring")), ["integration.record_every=5"]
    )
    assert run(coupled, check_first=False).ok
