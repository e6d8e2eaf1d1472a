"""The recovery figures of an upside-down start (fleetform.analysis.recovery) on a trajectory whose
figures are known in closed form: free fall for T while α ≤ 0, then a constant braking
deceleration a until the lowest point, then a climb."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.analysis.recovery import Recovery, recovery


def _fall_and_brake(g=9.81, T=1.5, a=2.0, dt=1e-3, t_end=30.0):
    t = np.arange(0.0, t_end + dt / 2, dt)
    v0 = g * T
    t_low = T + v0 / a
    vz = np.where(t < T, g * t, v0 - a * (t - T))
    z = np.where(t < T, 0.5 * g * t**2, 0.5 * g * T**2 + v0 * (t - T) - 0.5 * a * (t - T) ** 2)
    z_low = 0.5 * g * T**2 + v0**2 / (2 * a)
    z = np.where(t > t_low, z_low - 0.1 * (t - t_low), z)  # climb back
    vz = np.where(t > t_low, -0.1, vz)
    alpha = np.where(t < T, -0.5, 0.9)
    rho_e = np.exp(-(t - t_low) / 2.0) * 10.0
    return t, z - 1.0, vz, alpha, rho_e, (g, T, a, t_low)


def test_figures_of_a_fall_and_a_constant_braking():
    t, z, vz, alpha, rho_e, (g, T, a, t_low) = _fall_and_brake()
    # two agents: the second falls from a different height (only z(0) differs)
    rec = recovery(t, np.stack([z, z + 5.0], 1), np.stack([vz, vz], 1), np.stack([alpha, alpha], 1),
                   np.stack([rho_e, rho_e], 1), tol=1e-2)  # fmt: skip
    loss = 0.5 * g * T**2 + (g * T) ** 2 / (2 * a)
    np.testing.assert_allclose(rec.loss, loss, rtol=1e-6)
    np.testing.assert_allclose(rec.t_turn, T, atol=1.1e-3)
    np.testing.assert_allclose(rec.fall_turn, 0.5 * g * T**2, rtol=1e-2)
    np.testing.assert_allclose(rec.v_peak, g * T, rtol=1e-3)
    np.testing.assert_allclose(rec.brake, (g * T) ** 2 / (2 * a), rtol=1e-3)
    np.testing.assert_allclose(rec.a_brake, a, rtol=1e-3)
    np.testing.assert_allclose(rec.t_low, t_low, atol=1.1e-3)
    # ‖ρ_e‖ = 10 exp(−(t − t_low)/2) crosses 1 cm at t_low + 2 ln 1000
    np.testing.assert_allclose(rec.t_conv, t_low + 2.0 * np.log(1e3), atol=1.1e-3)
    assert rec.converged.all()


def test_not_converged_and_never_turned():
    t, z, vz, alpha, rho_e, _ = _fall_and_brake(t_end=8.0)
    rec = recovery(t, z[:, None], vz[:, None], -np.ones((t.size, 1)), rho_e[:, None])
    assert not rec.converged[0]
    assert rec.t_conv[0] == t[-1]
    assert rec.t_turn[0] == t[-1]  # α never positive: the end of the record


def test_concatenate_keeps_agent_order():
    t, z, vz, alpha, rho_e, _ = _fall_and_brake()
    one = recovery(t, z[:, None], vz[:, None], alpha[:, None], rho_e[:, None])
    two = recovery(t, 2 * z[:, None], vz[:, None], alpha[:, None], rho_e[:, None])
    both = Recovery.concatenate([one, two])
    assert both.loss.shape == (2,)
    assert both.loss[1] == pytest.approx(2 * one.loss[0], rel=1e-12)
