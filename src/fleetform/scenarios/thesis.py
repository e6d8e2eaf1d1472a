"""The thesis's simulation studies (Section 4.3) as scenario objects, with every value the thesis
leaves open chosen here and justified (ERRATA.md, row (4.83)–(4.84) "missing values"):

- k_s = (0.9, 1.0, 1.1): Theorem 2.2.3 needs distinct positive weights; values close to 1 keep the
  attitude law as close as possible to the thesis's (implicitly equal) weighting.
- κ = 0.5: "K_R = 0.5 I" with K_R a scalar (ERRATA.md, Thm 2.2.3).
- p = 1: σ(e) = e/√(1 + eᵀe), the bounded candidate the thesis names in (2.54); (2.55) with p = 1.
- g = 9.81 m/s², m = 1 kg, J = I ("J_i = 1"), K_ω = 1.2 I, k_ρ = 1, K_ν = I (4.84).
- (4.83) "v_i" is the body velocity ν_i; roll, pitch, yaw zero.
- shapes (4.87c) as the text means it: p_i = r [sin(2πi/n), cos(2πi/n), 0] with r = 0.3 (ERRATA.md).
- R_f = R_z(t) (4.87b): ψ(t) = t about e3.
"""

from __future__ import annotations

import math

import numpy as np

from ..reference import signals as sig
from ..sim.model import Agent, Formation, InitialState, Integration, Scenario
from ..vehicles.params import QuadrotorGains, QuadrotorParams

THESIS_K_S = (0.9, 1.0, 1.1)


def thesis_gains(agent: str | None = None) -> QuadrotorGains:
    """(4.84) with the open values chosen above."""
    return QuadrotorGains(k_rho=1.0, K_nu=np.eye(3), kappa=0.5, k_s=THESIS_K_S, K_omega=1.2 * np.eye(3), p=1.0,
                          agent=agent)  # fmt: skip


def thesis_shape(i: int, n: int, r: float = 0.3) -> sig.Signal:
    """(4.87c) as meant: agent i of n (1-based) equally spaced on a circle of radius r in F."""
    a = 2.0 * math.pi * i / n
    return sig.constant((r * math.sin(a), r * math.cos(a), 0.0))


def thesis_formation() -> Formation:
    """(4.87a)–(4.87b): ρ_f = [cos t, sin t, sin t], R_f = R_z(t)."""
    return Formation(rho_f=sig.thesis_487a(), psi=sig.scalar_line(0.0, 1.0), axis=(0.0, 0.0, 1.0))


#: (4.83): initial conditions of agents 1 and 2
THESIS_INITIAL = (
    InitialState(rho=(0.5, 0.5, 0.0), nu=(0.01, 0.1, 0.2), omega=(0.1, 0.2, -0.1)),
    InitialState(rho=(-0.5, 0.5, 0.0), nu=(0.01, 0.1, 0.2), omega=(0.1, 0.2, -0.1)),
)


def thesis_single(duration: float = 20.0, **integration) -> Scenario:
    """``thesis-4.3-single``: agent 1 of (4.83) alone on (4.87), gains (4.84)."""
    agent = Agent(
        name="uav1",
        params=QuadrotorParams(mass=1.0, inertia=np.eye(3), g=9.81, agent="uav1"),
        gains=thesis_gains("uav1"),
        shape=thesis_shape(1, 1),
        initial=THESIS_INITIAL[0],
    )
    return Scenario(
        agents=(agent,),
        formation=thesis_formation(),
        integration=Integration(duration=duration, **integration),
        name="thesis-4.3-single",
        description="one quadrotor from (4.83) tracking the circular formation path (4.87), gains (4.84)",
    )
