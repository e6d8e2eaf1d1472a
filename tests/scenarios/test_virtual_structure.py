"""The virtual structure (4.40)–(4.41), (4.56) with time-varying shapes: rotating, expanding and
smoothly switching shape vectors p_i(t), composed with a rotating formation frame into per-agent C⁴
references by the Leibniz helper, and tracked by a coupled fleet."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fleetform.coupling.graph import Coupling
from fleetform.reference import signals as sig
from fleetform.scenarios.thesis import thesis_agent
from fleetform.sim.model import Formation, InitialState, Integration, Scenario
from fleetform.sim.run import _reference_rows, check, run
from fleetform.vehicles import layout as L

SHAPES = {
    # p_i rotates in F about F's z axis at 0.5 rad/s, radius 0.6 m, three agents 120° apart
    "rotating": [sig.circle((0.0, 0.0, 0.0), 0.6, 0.5, 2.0 * np.pi * i / 3) for i in range(3)],
    # the shape grows from radius 0.4 m at 0.05 m/s
    "expanding": [
        sig.line(0.4 * np.array([np.cos(a), np.sin(a), 0.0]), 0.05 * np.array([np.cos(a), np.sin(a), 0.0]))
        for a in 2.0 * np.pi * np.arange(3) / 3
    ],
    # from a line to a triangle between t = 2 s and 6 s, C⁵
    "switching": [
        sig.segment((0.0, 0.8 * (i - 1), 0.0), 0.6 * np.array([np.cos(a), np.sin(a), 0.0]), 2.0, 6.0, k=5)
        for i, a in enumerate(2.0 * np.pi * np.array([2, 0, 1]) / 3)  # paths that do not cross
    ],
}


def fleet(kind: str, law: str = "thesis", duration: float = 20.0) -> Scenario:
    """Three agents on a tilted, rotating formation frame: ρ_f = a slow helix, ψ(t) polynomial
    about a tilted axis, shapes of ``kind``; coupled on a ring with k̃ = 0.2."""
    form = Formation(
        rho_f=sig.helix((0.0, 0.0, -2.0), 1.0, 0.4, 0.0),
        psi=sig.scalar_polynomial([0.1, 0.3, 0.02]),
        axis=(0.2, -0.1, 1.0),
    )
    agents = [
        thesis_agent(f"q{i}", shape, InitialState(rho=(0.3 * i, -0.2, -2.0 + 0.1 * i)))
        for i, shape in enumerate(SHAPES[kind])
    ]
    names = [a.name for a in agents]
    return Scenario(
        agents=tuple(agents),
        formation=form,
        integration=Integration(duration=duration),
        coupling=Coupling.uniform(names, "ring", 0.2, law=law),
        name=f"virtual-structure-{kind}",
    )


def fd(f, t, h=1e-4):
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_reference_jets_of_time_varying_shapes_match_finite_differences(kind):
    """ρ_r^(k+1) from the Leibniz composition (4.56) equals the derivative of ρ_r^(k), k = 0..3,
    for every agent, with a rotating and tilted R_f (also through the switching window)."""
    sc = fleet(kind)

    def row(t, k):
        return _reference_rows(sc, t)[:, L.S_RHO_R + 3 * k : L.S_RHO_R + 3 * k + 3]

    for t in (0.7, 2.5, 4.0, 5.9, 9.0):
        for k in range(4):
            want = fd(lambda s, k=k: row(s, k), t)
            got = row(t, k + 1)
            scale = 1.0 + np.abs(want).max()
            assert np.abs(got - want).max() < 1e-6 * scale, (kind, t, k)


def test_rotating_shape_is_the_shape_rotating_in_F():
    """Composition check at one instant: ρ_ir = ρ_f + R_f p_i(t) with R_f = exp(ψ S(a))."""
    from scipy.spatial.transform import Rotation

    sc = fleet("rotating")
    t = 3.3
    S = _reference_rows(sc, t)
    a = np.asarray(sc.formation.axis) / np.linalg.norm(sc.formation.axis)
    Rf = Rotation.from_rotvec(sc.formation.psi(t)[0] * a).as_matrix()
    for i, agent in enumerate(sc.agents):
        want = sc.formation.rho_f(t) + Rf @ agent.shape(t)
        np.testing.assert_allclose(S[i, L.S_RHO_R : L.S_RHO_R + 3], want, atol=1e-13)


@pytest.mark.parametrize("law", ["thesis", "consensus"])
@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_coupled_fleet_tracks_time_varying_shapes(kind, law):
    sc = fleet(kind, law)
    check(sc)
    res = run(sc)
    assert res.ok, res.fault
    e = np.linalg.norm(res.rho_e, axis=-1)
    assert e[0].max() > 0.2
    last = res.t >= res.t[-1] - 2.0
    assert e[last].max() < 5e-3
    assert res.shape_err[last].max() < 5e-3


def test_shape_error_is_translation_invariant_and_zero_in_formation():
    res = run(dataclasses.replace(fleet("switching"), integration=Integration(duration=1.0)))
    shifted = res.shape_err
    from fleetform.analysis.metrics import shape_error

    np.testing.assert_allclose(
        shape_error(res.rho + np.array([5.0, -2.0, 1.0]), res.rho_r), shifted, atol=1e-12
    )
    assert np.all(shape_error(res.rho_r + np.array([1.0, 2.0, 3.0]), res.rho_r) < 1e-12)
