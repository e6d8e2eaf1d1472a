"""The planar virtual structure (3.19)–(3.22), (3.58) and the flatness of the reference unicycle
(3.12)–(3.15): every jet against central finite differences of the row below it, the printed
forms of docs/thesis-errata.md as negative controls, and an open-loop round trip of (3.12)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetform.reference import signals as sig
from fleetform.scenarios.unicycle import thesis_34
from fleetform.unicycle.control import plan, reference
from fleetform.unicycle.flatness import formation_jets, planar_flatness, reference_jets, rotation_jet
from fleetform.unicycle.model import PlanarFormation, UnicycleAgent, UnicycleParams, UnicycleScenario

H = 1e-5


def _fd(fun, t, h=H):
    return (fun(t + h) - fun(t - h)) / (2.0 * h)


def _rich(rng) -> UnicycleScenario:
    """A reference with varying speed and turn rate: a lissajous VC, a rotating and oscillating
    formation heading and time-varying shapes (so every term of (3.22), (3.58) is non-zero)."""
    rho_f = sig.sinusoid([2.0, 1.0], [0.5, 1.0], [0.3, 0.0], [0.1, -0.2]) + sig.line([0.0, 0.0], [0.4, 0.1])
    psi = sig.scalar_sinusoid(0.4, 0.7, 0.2) + sig.scalar_line(0.1, 0.3)
    agents = []
    for i in range(3):
        shape = sig.sinusoid(rng.uniform(0.05, 0.2, 2), rng.uniform(0.5, 1.5, 2), rng.uniform(0, 6, 2),
                             rng.uniform(-0.5, 0.5, 2))  # fmt: skip
        m, J = rng.uniform(0.5, 2.0), rng.uniform(0.2, 2.0)
        agents.append(UnicycleAgent(f"r{i}", params=UnicycleParams(mass=m, inertia=J), shape=shape))
    return UnicycleScenario(
        agents=tuple(agents), formation=PlanarFormation(rho_f=rho_f, psi=psi, min_separation=0.0)
    )


@pytest.fixture(scope="module")
def rich():
    return _rich(np.random.default_rng(7))


def test_rotation_jet_against_finite_differences():
    phi = sig.scalar_sinusoid(0.8, 1.3, 0.4) + sig.scalar_polynomial([0.2, -0.5, 0.3, 0.05])
    for t in (0.0, 0.7, 2.3):
        E = rotation_jet(phi.jet(t, 4)[:, 0])
        assert abs(E[0] - np.exp(1j * phi(t)[0])) < 1e-15
        for k in range(1, 5):
            fd = _fd(lambda s, k=k: rotation_jet(phi.jet(s, 4)[:, 0])[k - 1], t)
            assert abs(E[k] - fd) < 1e-6 * max(1.0, abs(E[k])), (t, k)


def test_reference_jets_against_finite_differences(rich):
    """(3.22a–c) and (3.58): ρ_r^(k) is the derivative of ρ_r^(k−1), for every agent."""
    P = plan(rich)
    for t in (0.0, 1.1, 3.7):
        rr = reference(P, t)[3].rho
        for k in range(1, 5):
            fd = _fd(lambda s, k=k: reference(P, s)[3].rho[k - 1], t)
            assert np.max(np.abs(rr[k] - fd)) < 1e-6 * max(1.0, np.max(np.abs(rr[k]))), (t, k)


def test_reference_is_the_virtual_structure(rich):
    """(3.20)/(3.21b): ρ_ir = ρ_f + R_f p_i with R_f = R(φ_f) written out componentwise."""
    P = plan(rich)
    t = 2.0
    rho_f, psi, _ = formation_jets(rich.formation, t)
    c, s = math.cos(psi[0]), math.sin(psi[0])
    for i, a in enumerate(rich.agents):
        px, py = a.shape(t)
        x = rho_f[0].real + px * c - py * s
        y = rho_f[0].imag + px * s + py * c
        got = reference(P, t)[3].rho[0, i]
        assert abs(got - complex(x, y)) < 1e-14


def test_flatness_jets_against_finite_differences(rich):
    """v_r, v̇_r, v̈_r, v⃛_r; φ_r, ω_r, ω̇_r, ω̈_r; f_r, ḟ_r, f̈_r = m(v̇_r, v̈_r, v⃛_r); τ_r = J ω̇_r."""
    P = plan(rich)

    def ref(s):
        return reference(P, s)[3]

    for t in (0.3, 1.9, 4.4):
        r = ref(t)
        assert np.all(r.v[0] > 0.1)
        assert np.allclose(r.v[0], np.abs(r.rho[1]), rtol=0, atol=1e-14)  # (3.14a)
        for k in range(1, 4):
            fd = _fd(lambda s, k=k: ref(s).v[k - 1], t)
            assert np.max(np.abs(r.v[k] - fd)) < 1e-6 * max(1.0, np.abs(r.v[k]).max()), ("v", t, k)
        # φ_r: unwrapped difference, then ω_r … ω̈_r row by row
        dphi = np.angle(np.exp(1j * (ref(t + H).phi - ref(t - H).phi))) / (2 * H)
        assert np.max(np.abs(r.omega[0] - dphi)) < 1e-6
        for k in range(1, 3):
            fd = _fd(lambda s, k=k: ref(s).omega[k - 1], t)
            assert np.max(np.abs(r.omega[k] - fd)) < 1e-6 * max(1.0, np.abs(r.omega[k]).max()), ("ω", t, k)
        assert np.allclose(r.f, P.m * r.v[1:], rtol=0, atol=1e-12)  # (3.12b), (3.52c), (3.57c) corrected
        for k in range(1, 3):
            fd = _fd(lambda s, k=k: ref(s).f[k - 1], t)
            assert np.max(np.abs(r.f[k] - fd)) < 1e-6 * max(1.0, np.abs(r.f[k]).max()), ("f", t, k)
        assert np.allclose(r.tau, P.J * r.omega[1], rtol=0, atol=1e-12)  # (3.12d)
        assert np.allclose(r.H, np.exp(1j * r.phi), rtol=0, atol=1e-14)  # (3.13b)


def test_corrected_formulas_as_printed_in_errata(rich):
    """ω_r = (ẋÿ − ẏẍ)/v², ω̇_r = (ẋy⃛ − ẏx⃛)/v² − 2(ẋÿ − ẏẍ)(ẋẍ + ẏÿ)/v⁴ (docs/thesis-errata.md (3.13c),
    (3.14b), (3.15b)), and the printed forms are not the derivatives of the heading (negative control)."""
    P = plan(rich)
    t = 1.3
    r = reference(P, t)[3]
    d1, d2, d3 = r.rho[1], r.rho[2], r.rho[3]
    xd, yd, xdd, ydd, xddd, yddd = d1.real, d1.imag, d2.real, d2.imag, d3.real, d3.imag
    v2 = xd**2 + yd**2
    om = (xd * ydd - yd * xdd) / v2
    omd = (xd * yddd - yd * xddd) / v2 - 2 * (xd * ydd - yd * xdd) * (xd * xdd + yd * ydd) / v2**2
    assert np.allclose(r.omega[0], om, rtol=0, atol=1e-13)
    assert np.allclose(r.omega[1], omd, rtol=0, atol=1e-12)
    printed_om = (ydd * xd + xdd * yd) / v2  # (3.13c) as printed: numerator sign
    assert np.max(np.abs(printed_om - r.omega[0])) > 0.1
    printed_omd = (yddd * xd + 2 * ydd * xdd + xddd * yd) / v2 - 2 * (ydd * xd + xdd * yd) * (
        xd * xdd + yd * ydd
    ) / v2**2
    assert np.max(np.abs(printed_omd - r.omega[1])) > 0.1  # (3.15b) as printed


def test_thesis_circle_has_zero_reference_force():
    """docs/thesis-errata.md (3.12): on the constant-speed circle (3.86) f_r = m v̇_r = 0, so a condition
    0 < f_r^min cannot hold; the printed ḟ_r = m ρ⃛_r (3.52c) is not even zero there."""
    sc = thesis_34()
    P = plan(sc)
    for t in np.linspace(0.0, 6.0, 13):
        r = reference(P, float(t))[3]
        assert np.max(np.abs(r.f)) < 1e-12
        assert np.allclose(r.v[0], [0.8, 1.2], atol=1e-12) and np.allclose(r.omega[0], 1.0, atol=1e-12)
        assert np.min(np.abs(P.m * r.rho[3])) > 0.7  # the printed "ḟ_r = m ρ⃛_r": a vector of size m v_r ω_r²


def test_reference_jets_broadcast_over_time(rich):
    """The vectorized (time-first) evaluation equals the one-time evaluation."""
    from fleetform.unicycle.control import reference_grid

    P = plan(rich)
    times = np.array([0.0, 0.5, 2.5])
    g = reference_grid(P, times)
    for k, t in enumerate(times):
        one = reference(P, float(t))
        assert np.allclose(g.rho[k], one[3].rho, rtol=0, atol=1e-13)
        assert np.allclose(g.omega[k], one[3].omega, rtol=0, atol=1e-12)
        assert np.allclose(g.R_f[k], one[2], rtol=0, atol=1e-14)
    rf, _, Rf = formation_jets(rich.formation, 1.0)
    p = np.ones((5, 2), dtype=complex) * 0.1
    assert reference_jets(rf, Rf, p).shape == (5, 2)


def test_open_loop_round_trip(rich):
    """Flatness is exact: integrating (3.12) open loop with f_r, τ_r from the reference state at
    t = 0 reproduces ρ_r(t) (RK4, dt = 1 ms, 5 s)."""
    from fleetform.unicycle.control import reference_grid

    P = plan(rich)
    dt, T = 1e-3, 5.0
    n = int(T / dt)
    g = reference_grid(P, 0.5 * dt * np.arange(2 * n + 1))
    r0 = g.at(0)[3]
    x = np.stack([r0.rho[0].real, r0.rho[0].imag, np.unwrap(r0.phi), r0.v[0], r0.omega[0]], axis=1)

    def f(k, x):  # (3.12) driven by the flat inputs at grid index k (half steps)
        fr, tau = g.f[k, 0], g.tau[k]
        return np.stack(
            [x[:, 3] * np.cos(x[:, 2]), x[:, 3] * np.sin(x[:, 2]), x[:, 4], fr / P.m, tau / P.J], axis=1
        )

    worst = 0.0
    for k in range(n):
        k1 = f(2 * k, x)
        k2 = f(2 * k + 1, x + dt / 2 * k1)
        k3 = f(2 * k + 1, x + dt / 2 * k2)
        k4 = f(2 * k + 2, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.max(np.abs(x[:, 0] + 1j * x[:, 1] - g.rho[2 * k + 2, 0]))))
    assert worst < 1e-8


def test_flatness_is_singular_at_rest():
    """At v_r = 0 the heading is undefined: the map returns non-finite rates (check rejects it)."""
    jet = np.zeros((5, 1), dtype=complex)
    jet[2] = 1.0
    r = planar_flatness(jet, np.ones(1), np.ones(1))
    assert r.v[0][0] == 0.0 and not np.isfinite(r.omega[0][0])
