"""An external reference: per-agent position jets from a planner or another simulator instead of
the formation (4.40)–(4.41), and optionally a yaw reference ψ_r(t) instead of the minimal-tilt
choice (4.49).

Per agent i at one time: ρ_r, ρ̇_r, ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾ (m, m/s, … m/s⁴; inertial I, NED) — the
flatness map (4.42)–(4.55) needs the snap for τ_r — and, if given, ψ_r, ψ̇_r, ψ̈_r (rad, rad/s,
rad/s²; the ZYX yaw of R_r, reference/flatness.heading_attitude). The errors (4.7) are then taken
in I (the formation frame is the identity, ω_f = 0).

Packed for the compiled controller as rows E (n, NE): ``E_RHO`` 15 values (5 × 3, row k the k-th
derivative), ``E_YAW`` 1 flag (1: yaw reference on), ``E_PSI`` 3 values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

E_RHO = 0
E_YAW = 15
E_PSI = 16
NE = 19


@dataclass(frozen=True)
class ExternalReference:
    """Position jets (n, 5, 3) and optional yaw jets (n, 3) = (ψ_r, ψ̇_r, ψ̈_r) of n agents; a NaN
    row of ``psi`` (or ``psi = None``) keeps the minimal-tilt choice for that agent."""

    rho: np.ndarray
    psi: np.ndarray | None = None

    def __post_init__(self):
        rho = np.asarray(self.rho, dtype=float)
        if rho.ndim != 3 or rho.shape[1:] != (5, 3):
            raise ParameterError(
                f"reference.rho: must have shape (n, 5, 3) (ρ_r … ρ_r⁽⁴⁾ per agent), got {rho.shape}"
            )
        bad = np.argwhere(~np.isfinite(rho))
        if bad.size:
            i, k, c = (int(x) for x in bad[0])
            raise ParameterError(f"reference.rho[{i}, {k}, {c}]: must be finite, got {rho[i, k, c]}")
        object.__setattr__(self, "rho", rho)
        if self.psi is not None:
            psi = np.asarray(self.psi, dtype=float)
            if psi.shape != (rho.shape[0], 3):
                raise ParameterError(f"reference.psi: must have shape ({rho.shape[0]}, 3), got {psi.shape}")
            part = np.isnan(psi).any(axis=1) & ~np.isnan(psi).all(axis=1)
            if part.any() or np.isinf(psi).any():
                i = int(np.argmax(part | np.isinf(psi).any(axis=1)))
                raise ParameterError(f"reference.psi[{i}]: must be finite (or all NaN: no yaw), got {psi[i]}")
            object.__setattr__(self, "psi", psi)

    @property
    def n(self) -> int:
        return self.rho.shape[0]

    def pack_into(self, E: np.ndarray) -> None:
        """Write the rows E (n, NE) of the compiled controller in place."""
        n = self.n
        E[:, E_RHO : E_RHO + 15] = self.rho.reshape(n, 15)
        if self.psi is None:
            E[:, E_YAW] = 0.0
            E[:, E_PSI : E_PSI + 3] = 0.0
        else:
            on = ~np.isnan(self.psi).any(axis=1)
            E[:, E_YAW] = on
            E[:, E_PSI : E_PSI + 3] = np.where(on[:, None], self.psi, 0.0)
