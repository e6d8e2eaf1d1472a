"""The agent-SIMD path (sim/simd.py) against the general loop: bit-identical states, records and
faults, and taken only where it applies.

The general loop is forced by a disturbance that is never on (the same arithmetic; the SIMD path
refuses any disturbance); the SIMD paths take the unrecorded steps (state only) and hand every
recorded step to the general loop, so the records check that handing over, and the states after
it.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import loop_records
from fleetform.bench import bench_scenario
from fleetform.coupling.pack import LAW_CODES
from fleetform.scenarios.registry import get, override
from fleetform.sim import simd, simd_coupled
from fleetform.sim.integrate import simulate
from fleetform.sim.run import law_tuple, pack
from fleetform.vehicles import layout as L


def _simulate(sc, every, nsteps, general=False, blocks=1):
    """simulate's state, return value and records; ``general``: the general loop on every step (a
    disturbance that is never on: the same arithmetic, but the SIMD paths refuse the run);
    ``blocks``: the coupled SIMD path's agent blocks (numba's threads)."""
    X, P, form, shapes, dist = pack(sc)
    code = LAW_CODES[sc.law]
    law = law_tuple(sc)
    law[0][2] = blocks
    if general:
        dist[:, 0] = 1.0
        dist[:, 6:8] = -1.0  # active on −1 ≤ t < −1: never
        assert not simd.eligible(code, X, P, shapes, dist, sc.integration.hold, False)
        assert not simd_coupled.eligible(code, X, P, shapes, dist, sc.integration.hold, False)
    n = X.shape[0]
    rec = loop_records(nsteps, every, n, X.shape[1], COLS.size)
    c = sc.integration
    # first, last and nrec given: with them omitted numba compiles another specialization of the
    # whole loop (≈ 25 s of the suite, session 17)
    out = simulate(code, X, P, form, shapes, law, dist, 0.0, c.dt, nsteps, c.hold, c.control == "continuous",
                   every, COLS, *rec, 0, nsteps, 0)  # fmt: skip
    return X, out, rec


#: the recorded scratch columns: the errors ρ_e and what the law computed, û, û̇, û̈
COLS = np.r_[L.S_RHO_E : L.S_RHO_E + 3, L.S_U : L.S_U + 9].astype(np.int64)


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
    # recording every step (the general loop throughout) and every 7th (the SIMD path between the records)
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


@pytest.mark.parametrize(("law", "n"), [("none", 5), ("none", 1), ("thesis", 5), ("consensus", 5)])
def test_a_fault_in_the_simd_path_stops_where_the_general_loop_stops(law, n):
    # a divergence limit that the transient crosses: one agent of five faults mid-run, or the one
    # agent (n = 1: the SIMD path's own function for one agent, simd.agent_step)
    sc = override(bench_scenario(n, 3000, law=law), ["integration.e_max=1.0"])
    assert _eligible(sc) if law == "none" else _eligible_coupled(sc)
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


# --- the coupled laws' SIMD path (sim/simd_coupled.py) ---------------------------------------------
# It takes unrecorded steps only, so a run recorded at its first and last step goes through it
# almost entirely, and a run recorded every 7th step alternates with the general loop.


def _eligible_coupled(sc):
    X, P, form, shapes, dist = pack(sc)
    c = sc.integration
    return simd_coupled.eligible(LAW_CODES[sc.law], X, P, shapes, dist, c.hold, c.control == "continuous")


COUPLED = {
    # 7 agents on a ring: not a multiple of the vector width (the loops' remainders run too)
    "thesis-ring-7": (lambda: bench_scenario(7, 1200, law="thesis"), 1200),
    "consensus-ring-7": (lambda: bench_scenario(7, 1200, law="consensus"), 1200),
    "thesis-grid-12": (lambda: bench_scenario(12, 600, law="thesis", graph="grid"), 600),
    "consensus-complete-5": (lambda: bench_scenario(5, 600, law="consensus", graph="complete"), 600),
}


@pytest.mark.parametrize("law", ["thesis", "consensus"])
def test_agent_blocks_on_threads_give_the_same_bits(law):
    # 2 · BLOCK_MIN + 3 agents in two blocks (the block edge inside a vector's lanes) and in one
    sc = bench_scenario(2 * simd_coupled.BLOCK_MIN + 3, 300, law=law, graph="grid")
    Xg, outg, _ = _simulate(sc, 1, 300, general=True)
    X1, out1, _ = _simulate(sc, 301, 300, blocks=1)
    X2, out2, _ = _simulate(sc, 301, 300, blocks=2)
    assert outg[:4] == out1[:4] == out2[:4] and outg[1] == 0
    assert np.array_equal(X1.view(np.int64), Xg.view(np.int64))
    assert np.array_equal(X2.view(np.int64), Xg.view(np.int64))


@pytest.mark.parametrize("name", sorted(COUPLED))
def test_coupled_simd_path_is_bit_identical_to_the_general_loop(name):
    build, nsteps = COUPLED[name]
    sc = build()
    assert _eligible_coupled(sc)
    X, P, _, shapes, dist = pack(sc)
    assert not simd.eligible(LAW_CODES[sc.law], X, P, shapes, dist, 1, False)  # not the uncoupled path
    Xg, outg, recg = _simulate(sc, 1, nsteps, general=True)
    Xs, outs, _ = _simulate(sc, nsteps + 1, nsteps)  # the SIMD path between the first and last step
    assert outg[:4] == outs[:4] and outg[1] == 0
    assert np.array_equal(Xg.view(np.int64), Xs.view(np.int64))  # every bit, signs of zeros too
    # recording every 7th step: the general loop's records at those steps
    X7, out7, rec7 = _simulate(sc, 7, nsteps)
    assert np.array_equal(X7.view(np.int64), Xg.view(np.int64))
    k = out7[4]
    for full, part in zip(recg, rec7, strict=True):
        assert np.array_equal(full[::7][: k - 1], part[: k - 1])
        assert np.array_equal(full[nsteps], part[k - 1])
    moved = np.abs(recg[0][nsteps] - recg[0][0])
    assert (moved[:, L.RHO : L.RHO + 3].max(axis=1) > 0.02).all()  # every agent moved


def test_the_coupling_changes_the_motion():
    # the same fleet with and without the law: the SIMD paths compute different closed loops
    a = _simulate(bench_scenario(6, 800, law="consensus"), 900, 800)[0]
    b = _simulate(bench_scenario(6, 800, law="none"), 900, 800)[0]
    assert np.abs(a - b).max() > 1e-4


@pytest.mark.parametrize(
    "assignment",
    [
        "integration.hold=2",
        "integration.control='continuous'",
        "agents.0.gains.p=2.0",
        "agents.1.params.mass=0.9",
    ],
)
def test_the_coupled_simd_path_is_not_taken_where_it_does_not_apply(assignment):
    base = bench_scenario(4, 100, law="thesis")
    assert _eligible_coupled(base)
    assert not _eligible_coupled(override(base, [assignment]))
    X, P, form, shapes, dist = pack(base)
    assert not simd_coupled.eligible(0, X, P, shapes, dist, 1, False)  # law none: sim/simd.py's
