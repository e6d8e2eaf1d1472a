"""The agent-SIMD path (sim/simd.py) against the general loop: bit-identical states, records and
faults, and taken only where it applies.

The general loop is forced by a disturbance that is never on (the same arithmetic; the SIMD path
refuses any disturbance); the SIMD path takes recorded steps (filling S, U and A as the general
controller does) and unrecorded ones (state only), so the records are compared too.
"""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.bench import bench_scenario
from fleetform.scenarios.registry import get, override
from fleetform.sim import simd
from fleetform.sim.integrate import simulate
from fleetform.sim.run import law_tuple, pack
from fleetform.vehicles import layout as L


def _simulate(sc, every, nsteps, general=False):
    """simulate's state, return value and records; ``general``: the general loop on every step (a
    disturbance that is never on: the same arithmetic, but the SIMD path refuses the run)."""
    X, P, form, shapes, dist = pack(sc)
    if general:
        dist[:, 0] = 1.0
        dist[:, 6:8] = -1.0  # active on −1 ≤ t < −1: never
        assert not simd.eligible(0, X, P, shapes, dist, sc.integration.hold, False)
    n = X.shape[0]
    nrec = nsteps // every + 2
    rec = (
        np.zeros((nrec, n, X.shape[1])), np.zeros((nrec, n, L.NU_OUT)), np.zeros((nrec, n, L.NA)),
        np.zeros((nrec, n, 3)), np.zeros(nrec),
    )  # fmt: skip
    cols = np.arange(L.S_RHO_E, L.S_RHO_E + 3).astype(np.int64)
    c = sc.integration
    out = simulate(0, X, P, form, shapes, law_tuple(sc), dist, 0.0, c.dt, nsteps, c.hold, c.control == "continuous",
                   every, cols, *rec)  # fmt: skip
    return X, out, rec


def _eligible(sc):
    X, P, form, shapes, dist = pack(sc)
    c = sc.integration
    return simd.eligible(0, X, P, shapes, dist, c.hold, c.control == "continuous")


CASES = {
    # 7 agents: not a multiple of the vector width (the loop's remainder runs too)
    "bench-7": (lambda: bench_scenario(7, 1500), 1500),
    "bench-1": (lambda: bench_scenario(1, 1500), 1500),
    "thesis-4.3-single": (lambda: get("thesis-4.3-single"), 3000),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_simd_path_is_bit_identical_to_the_general_loop(name):
    build, nsteps = CASES[name]
    sc = build()
    assert _eligible(sc)
    Xg, outg, recg = _simulate(sc, 1, nsteps, general=True)  # the general loop on every step
    Xs, outs, _ = _simulate(sc, nsteps + 1, nsteps)  # the SIMD path, unrecorded but the first and last
    assert outg[:4] == outs[:4] and outg[1] == 0
    assert np.array_equal(Xg.view(np.int64), Xs.view(np.int64))  # every bit, signs of zeros too
    # the SIMD path recording every step, and every 7th: the general loop's records at those steps
    X1, out1, rec1 = _simulate(sc, 1, nsteps)
    assert out1 == outg and np.array_equal(X1, Xg)
    for full, mine in zip(recg, rec1, strict=True):
        assert np.array_equal(full.view(np.int64), mine.view(np.int64))
    X7, out7, rec7 = _simulate(sc, 7, nsteps)
    assert np.array_equal(X7, Xg)
    k = out7[4]
    assert k == len(range(0, nsteps, 7)) + (nsteps % 7 != 0)
    for full, part in zip(recg[:4], rec7[:4], strict=True):
        assert np.array_equal(full[::7][: k - 1], part[: k - 1])
        assert np.array_equal(full[nsteps], part[k - 1])
    # and the run did something: every agent moved and turned
    moved = np.abs(recg[0][nsteps] - recg[0][0])
    assert (moved[:, L.RHO : L.RHO + 3].max(axis=1) > 0.1).all() and (
        moved[:, L.ROT : L.ROT + 9].max(axis=1) > 0.01
    ).all()


def test_a_fault_in_the_simd_path_stops_where_the_general_loop_stops():
    # a divergence limit that the transient crosses: one agent of five faults mid-run
    sc = override(bench_scenario(5, 3000), ["integration.e_max=1.0"])
    assert _eligible(sc)
    Xg, outg, recg = _simulate(sc, 1, 3000, general=True)
    Xs, outs, recs = _simulate(sc, 4000, 3000)
    assert outg[1] == L.FAULT_DIVERGED and 0 < outg[0] < 3000
    assert outs[:4] == outg[:4]
    assert np.array_equal(Xs, Xg)
    # the faulted sample is recorded by both: the general loop's record at the fault step
    for full, part in zip(recg[:4], recs[:4], strict=True):
        assert np.array_equal(full[outg[4] - 1], part[outs[4] - 1])
    # recording every 10th step (the fault step is not one): the same fault and records
    X10, out10, rec10 = _simulate(sc, 10, 3000)
    assert outg[0] % 10 != 0 and out10[:4] == outg[:4] and np.array_equal(X10, Xg)
    k = out10[4]
    for full, part in zip(recg[:4], rec10[:4], strict=True):
        assert np.array_equal(full[: outg[0]][::10], part[: k - 1]) and np.array_equal(
            full[outg[4] - 1], part[k - 1]
        )


@pytest.mark.parametrize(
    "assignment",
    [
        "integration.hold=2",
        "integration.control='continuous'",
        "agents.0.gains.p=2.0",
        "agents.0.params.mass=0.9",
        "agents.0.robust={'thrust_alignment': 2.0}",
    ],
)
def test_the_simd_path_is_not_taken_where_it_does_not_apply(assignment):
    base = bench_scenario(3, 100)
    assert _eligible(base)
    assert not _eligible(override(base, [assignment]))


def test_not_taken_for_a_time_varying_shape_or_a_coupling_law():
    sc = get("thesis-4.3-pair-k1")  # thesis coupling
    X, P, form, shapes, dist = pack(sc)
    assert not simd.eligible(1, X, P, shapes, dist, 1, False)
    sc = bench_scenario(2, 100)
    X, P, form, shapes, dist = pack(sc)
    shapes[1, 0, 11] = 1.0  # a sinusoid's frequency alone changes nothing (its amplitude is 0) ...
    assert simd.eligible(0, X, P, shapes, dist, 1, False)
    shapes[1, 0, 10] = 0.1  # ... its amplitude makes the shape move
    assert not simd.eligible(0, X, P, shapes, dist, 1, False)
    dist2 = dist.copy()
    dist2[0, 3] = 0.01  # a disturbance torque
    shapes[1, 0, 10] = 0.0
    assert not simd.eligible(0, X, P, shapes, dist2, 1, False)
