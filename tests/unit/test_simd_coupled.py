"""The agent-SIMD path of the coupled laws (sim/simd_coupled.py) against the general loop:
bit-identical states, records and faults, and taken only where it applies.

The general loop is forced as in test_simd.py, by a disturbance that is never on (the same
arithmetic; the SIMD paths refuse any disturbance). The coupled SIMD path takes unrecorded steps
only, so a run recorded at its first and last step goes through it almost entirely.
"""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.bench import bench_scenario
from fleetform.coupling.pack import LAW_CODES
from fleetform.scenarios.registry import override
from fleetform.sim import simd, simd_coupled
from fleetform.sim.integrate import simulate
from fleetform.sim.run import law_tuple, pack
from fleetform.vehicles import layout as L


def _simulate(sc, every, nsteps, general=False, blocks=1):
    X, P, form, shapes, dist = pack(sc)
    law = law_tuple(sc)
    law[0][2] = blocks  # the coupled SIMD path's agent blocks (numba's threads)
    code = LAW_CODES[sc.law]
    if general:
        dist[:, 0] = 1.0
        dist[:, 6:8] = -1.0  # active on −1 ≤ t < −1: never
        assert not simd_coupled.eligible(code, X, P, shapes, dist, sc.integration.hold, False)
    n = X.shape[0]
    nrec = nsteps // every + 2
    rec = (
        np.zeros((nrec, n, X.shape[1])), np.zeros((nrec, n, L.NU_OUT)), np.zeros((nrec, n, L.NA)),
        np.zeros((nrec, n, 9)), np.zeros(nrec),
    )  # fmt: skip
    cols = np.arange(L.S_U, L.S_U + 9).astype(np.int64)  # û, û̇, û̈: what the law computed
    c = sc.integration
    out = simulate(code, X, P, form, shapes, law, dist, 0.0, c.dt, nsteps, c.hold, False,
                   every, cols, *rec)  # fmt: skip
    return X, out, rec


def _eligible(sc):
    X, P, form, shapes, dist = pack(sc)
    c = sc.integration
    return simd_coupled.eligible(LAW_CODES[sc.law], X, P, shapes, dist, c.hold, c.control == "continuous")


CASES = {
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


@pytest.mark.parametrize("name", sorted(CASES))
def test_coupled_simd_path_is_bit_identical_to_the_general_loop(name):
    build, nsteps = CASES[name]
    sc = build()
    assert _eligible(sc)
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


@pytest.mark.parametrize("law", ["thesis", "consensus"])
def test_a_fault_in_the_coupled_simd_path_stops_where_the_general_loop_stops(law):
    # a divergence limit that the transient crosses: the run faults mid-way
    sc = override(bench_scenario(5, 3000, law=law), ["integration.e_max=1.0"])
    assert _eligible(sc)
    Xg, outg, recg = _simulate(sc, 1, 3000, general=True)
    Xs, outs, recs = _simulate(sc, 4000, 3000)
    assert outg[1] == L.FAULT_DIVERGED and 0 < outg[0] < 3000
    assert outs[:4] == outg[:4]
    assert np.array_equal(Xs, Xg)
    for full, part in zip(recg, recs, strict=True):  # the faulted sample, recorded by both
        assert np.array_equal(full[outg[4] - 1], part[outs[4] - 1])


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
    assert _eligible(base)
    assert not _eligible(override(base, [assignment]))
    X, P, form, shapes, dist = pack(base)
    assert not simd_coupled.eligible(0, X, P, shapes, dist, 1, False)  # law none: sim/simd.py's
