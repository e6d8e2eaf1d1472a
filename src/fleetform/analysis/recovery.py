"""Recovery from an upside-down start (issue 13, ``robust-inverted``, docs/robust.md): where the
altitude is lost and when the agent has converged.

Inputs are recorded arrays, leading axes (time, agent): t (T,) s; z (T, n) m, the NED altitude
coordinate (positive down); vz (T, n) m/s, the inertial vertical velocity (positive down);
alpha (T, n), the alignment α = e3ᵀR_e e3 of the body thrust axis with the desired one;
rho_e (T, n) m, the position error norm ‖ρ_e‖.

Per agent:
- ``loss``: the altitude loss max_t (z(t) − z(0)) (m);
- ``t_turn``: the first time α > 0, the end of the turn during which the body thrust axis points
  more than 90° away from the desired one (s); ``fall_turn`` = z(t_turn) − z(0) (m) and
  ``v_turn`` = vz(t_turn) (m/s);
- ``t_peak``: the time of the largest downward speed, where braking begins (the net vertical
  acceleration turns upward); ``v_peak`` (m/s), ``fall_peak`` = z(t_peak) − z(0) (m);
- ``brake`` = loss − fall_peak, the altitude lost while braking (m), and ``a_brake`` =
  v_peak²/(2 brake), the mean braking deceleration that it implies (m/s²);
- ``t_low``: the time of the lowest point (s);
- ``t_conv``: the last recorded time at which ‖ρ_e‖ > tol (s; 0 if never), and ``converged``:
  ‖ρ_e‖ ≤ tol at the last sample.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..vehicles import layout as L


@dataclasses.dataclass(frozen=True)
class Recovery:
    """Per-agent recovery figures (n,) (module docstring)."""

    loss: np.ndarray
    t_turn: np.ndarray
    fall_turn: np.ndarray
    v_turn: np.ndarray
    t_peak: np.ndarray
    v_peak: np.ndarray
    fall_peak: np.ndarray
    brake: np.ndarray
    a_brake: np.ndarray
    t_low: np.ndarray
    t_conv: np.ndarray
    converged: np.ndarray

    @staticmethod
    def concatenate(parts: list[Recovery]) -> Recovery:
        return Recovery(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in dataclasses.fields(Recovery)
            }
        )


def _first(mask: np.ndarray) -> np.ndarray:
    """Index of the first True per column (T, n) -> (n,); the last index where a column has none."""
    return np.where(mask.any(axis=0), mask.argmax(axis=0), mask.shape[0] - 1)


def recovery(t: np.ndarray, z: np.ndarray, vz: np.ndarray, alpha: np.ndarray, rho_e: np.ndarray,
             tol: float = 1e-2) -> Recovery:  # fmt: skip
    """The figures of the module docstring from the recorded arrays (shapes there)."""
    t = np.asarray(t, dtype=float)
    cols = np.arange(z.shape[1])
    dz = z - z[0]
    i_turn = _first(alpha > 0.0)
    i_peak = vz.argmax(axis=0)
    loss = dz.max(axis=0)
    fall_peak = dz[i_peak, cols]
    brake = loss - fall_peak
    v_peak = vz[i_peak, cols]
    bad = rho_e > tol
    last_bad = np.where(bad.any(axis=0), bad.shape[0] - 1 - bad[::-1].argmax(axis=0), -1)
    return Recovery(
        loss=loss,
        t_turn=t[i_turn],
        fall_turn=dz[i_turn, cols],
        v_turn=vz[i_turn, cols],
        t_peak=t[i_peak],
        v_peak=v_peak,
        fall_peak=fall_peak,
        brake=brake,
        a_brake=np.divide(v_peak**2, 2.0 * brake, out=np.full_like(brake, np.inf), where=brake > 0.0),
        t_low=t[dz.argmax(axis=0)],
        t_conv=np.where(last_bad >= 0, t[np.maximum(last_bad, 0)], 0.0),
        converged=~bad[-1],
    )


def recovery_of(res, tol: float = 1e-2) -> Recovery:
    """The figures of a quadrotor run result (a ``SimResult``: t, rho, R, nu, rho_e and the
    diagnostics A with R_e); vz = e3ᵀRν."""
    vz = np.einsum("tnj,tnj->tn", res.R[:, :, 2, :], res.nu)
    return recovery(
        res.t, res.rho[:, :, 2], vz, res.A[:, :, L.A_RE + 8], np.linalg.norm(res.rho_e, axis=-1), tol
    )
