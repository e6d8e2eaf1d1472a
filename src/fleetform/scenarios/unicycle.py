"""The unicycle simulation study of thesis Section 3.4 as scenario objects.

Every value the thesis leaves open is chosen here and justified:

- **Formation (3.86)**: ρ_f(t) = [cos t, sin t] m. The thesis gives no formation heading for this
  study; R_f = R(φ_f) with φ_f = t (ω_f = 1 rad/s), the heading the thesis itself uses for the same
  circle in Chapter 4 ((4.87b), R_f = R_z(t)): F's x-axis points radially outward, so the position
  errors in F read as radial / along-track components, and the S̄(ω_f) terms of (3.24) are exercised.
- **Shape (3.87)** as the text means it (docs/thesis-errata.md (3.87)): equal spacing p_i = r[cos(2πi/n),
  sin(2πi/n)], r = 0.2 m; with n = 2: p_1 = (−0.2, 0), p_2 = (0.2, 0) in F. The references are the
  circles of radius 0.8 m and 1.2 m about the origin, at constant speeds v_r = 0.8 and 1.2 m/s
  and ω_r = 1 rad/s — constant-speed references, so f_r = m v̇_r = 0 (docs/thesis-errata.md (3.12), (3.36)).
- **Initial errors (3.88)** are taken as the tracking errors (3.23) in F at t = 0, for both runs,
  so the coupled and the uncoupled run start from the same physical state (the thesis calls them
  "generalized coordinates"; read as (3.68) with K̃ = I − L they would put the coupled robots in a
  different place, 0.24 m from the shape instead of 2.2 m, and the comparison would be void).
  ρ_e and ν_e fix the position, the speed v = ‖ρ̇‖ and the heading (no side slip (3.4), forward
  driving); φ_e = ∓π/6 and ω_e = 0.2, 0.3 rad/s are the heading errors (3.44) of the backstepping
  realisation, which fix its desired heading R_d(0) and ω(0).
- **Gains (3.89)**: "K_ρ = 5 I" is the scalar k_ρ = 5 (Proposition 3.2.1 needs a scalar); K_ν = 5 I;
  c_R = c_ω = 1; m = 1 kg; J = 1 kg m²; the coupling gains k̃_ρ = k̃_ν = 5 on the edge (r1, r2).
- **Saturation**: σ_p with p = 1, σ(e) = e/√(1 + eᵀe), the bounded candidate of (2.54). With the
  linear (3.25) the virtual input and hence the forces grow with the 5 m initial errors, and the
  thesis coupling law would do nothing at all (docs/thesis-errata.md Findings: with σ linear and equal gains
  K̃⁻¹(−kK̃ρ_e − KK̃ν_e) = −kρ_e − Kν_e).
- **Coupling law of the coupled run: ``consensus``** (docs/thesis-errata.md Findings), with the gains (3.89).
  The thesis law (3.68)/(3.72) cannot show the claim of Section 3.4: linear it equals the uncoupled
  run, saturated it *slows* the shape (on two robots K̃ = [[−4, 5], [5, −4]] maps the shape error
  into the saturated range and K̃⁻¹ divides the shape correction by 9; tests/unicycle). It stays
  available as ``coupling.law = thesis``.
- **Realisation: ``backstepping``** (docs/thesis-errata.md R1 with the heading law (3.59) of Theorem 2.2.2, see
  docs/unicycle.md). The robots keep v ≥ 0.6 m/s in both runs, away from its v = 0 singularity.
- **Differential drive**: wheel lever arm b = 0.5 m (track 1 m; a robot with J = 1 kg m² and
  m = 1 kg has a 1 m radius of gyration, so a 1 m track is its scale), wheel radius 0.1 m, wheel
  force limit 300 N. The thesis assumes actuators that do not limit (Section 3.1.2); 300 N is the
  round value above the largest demand of the two runs (226 N, r1 at t = 0: at 0.7 m/s its desired
  heading turns at 9 rad/s and the feedforward J ω̇_d asks 223 N m), so both run unsaturated and the
  design's guarantees hold along them. With a realistic limit the run reports the clipping
  (``analysis["wheel"]``; tests/unicycle).
- **Integration**: RK4, dt = 2 ms (the fastest rate in the runs is ω ≈ 10 rad/s at the start),
  15 s (all errors below 1e-3 by then), recorded every 10 ms.
"""

from __future__ import annotations

import math

import numpy as np

from ..coupling.graph import Coupling, Edge
from ..reference import signals as sig
from ..unicycle.model import (
    InitialErrors,
    PlanarFormation,
    UnicycleAgent,
    UnicycleController,
    UnicycleGains,
    UnicycleIntegration,
    UnicycleParams,
    UnicycleScenario,
)

__all__ = ["THESIS_34_INITIAL", "thesis_34", "thesis_34_formation", "thesis_34_shape"]

#: (3.88): initial errors of robots 1 and 2
THESIS_34_INITIAL = (
    InitialErrors(rho_e=(-5.0, 0.2), nu_e=(0.01, 0.1), phi_e=-math.pi / 6, omega_e=0.2),
    InitialErrors(rho_e=(-5.0, -2.0), nu_e=(0.3, 0.1), phi_e=math.pi / 6, omega_e=0.3),
)
THESIS_34_RADIUS = 0.2
THESIS_34_K_TILDE = 5.0
THESIS_34_WHEEL_FORCE_MAX = 300.0


def thesis_34_formation() -> PlanarFormation:
    """(3.86): ρ_f = [cos t, sin t] m, R_f = R(t)."""
    return PlanarFormation(
        rho_f=sig.sinusoid([1.0, 1.0], [1.0, 1.0], [0.5 * math.pi, 0.0]),
        psi=sig.scalar_line(0.0, 1.0),
    )


def thesis_34_shape(i: int, n: int, r: float = THESIS_34_RADIUS) -> sig.Signal:
    """(3.87) as meant (docs/thesis-errata.md): robot i of n (1-based) at angle 2πi/n on a circle of radius r."""
    a = 2.0 * math.pi * i / n
    return sig.constant((r * math.cos(a), r * math.sin(a)))


def thesis_34_agent(
    i: int, n: int = 2, wheel_force_max: float = THESIS_34_WHEEL_FORCE_MAX, **gains
) -> UnicycleAgent:
    """Robot i with the parameters and gains (3.89) and the initial errors (3.88)."""
    name = f"r{i}"
    g = {"k_rho": 5.0, "K_nu": 5.0 * np.eye(2), "c_R": 1.0, "c_omega": 1.0, "p": 1.0} | gains
    return UnicycleAgent(
        name=name,
        params=UnicycleParams(
            mass=1.0,
            inertia=1.0,
            wheel_base=0.5,
            wheel_radius=0.1,
            wheel_force_max=wheel_force_max,
            agent=name,
        ),  # fmt: skip
        gains=UnicycleGains(agent=name, **g),
        shape=thesis_34_shape(i, n),
        initial=THESIS_34_INITIAL[i - 1],
    )


def thesis_34(coupled: bool = True, law: str = "consensus", realisation: str = "backstepping",
              duration: float = 15.0, wheel_force_max: float = THESIS_34_WHEEL_FORCE_MAX, **integration
              ) -> UnicycleScenario:  # fmt: skip
    """``thesis-3.4-unicycles`` (coupled) and ``thesis-3.4-unicycles-uncoupled``: two robots from
    (3.88) on the circular formation (3.86)–(3.87), gains (3.89); see the module docstring."""
    agents = tuple(thesis_34_agent(i, 2, wheel_force_max) for i in (1, 2))
    k = THESIS_34_K_TILDE
    coupling = Coupling(law=law, edges=(Edge("r1", "r2", k, k),)) if coupled else Coupling(law="none")
    name = "thesis-3.4-unicycles" + ("" if coupled else "-uncoupled")
    text = f"{law} coupling, k̃_ρ = k̃_ν = {k:g}" if coupled else "no coupling"
    return UnicycleScenario(
        agents=agents,
        formation=thesis_34_formation(),
        coupling=coupling,
        controller=UnicycleController(realisation=realisation),
        integration=UnicycleIntegration(duration=duration, **integration),
        name=name,
        description=f"two unicycles from (3.88) on the circle (3.86) with shape (3.87), gains (3.89), {text}",
    )
