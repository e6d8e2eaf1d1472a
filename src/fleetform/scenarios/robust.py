"""The robustness studies of issue 13 (docs/robust.md) as scenario objects.

- ``robust-wind``: the uncoupled agent of the line study (thesis gains (4.84), reference moving in
  +x at 0.5 m/s, R_f = I, starting on it) pushed by a constant 0.6 N inertial force along y from
  t = 5 s, with integral action k_i = 1 m/s², γ = 0.2/s (the wind needs 0.6 m/s² < k_i; the linear
  loop s³ + s² + s + γ k_i needs γ k_i < K_ν k_ρ = 1, and the slow thesis attitude loop a small γ).
  ``--set agents.uav1.robust.k_i=0`` is the thesis controller.
- ``robust-mass-error``: the same reference, a controller that believes 0.8 kg for a 1 kg plant:
  hovering it lacks g(1/0.8 − 1) = 2.45 m/s², beyond k_ρ; gains k_ρ = 2, K_ν = 3 I, k_i = 4, γ = 0.2/s.
- ``robust-inverted``: 200 agents, each started upside down (tilted 150°–175° from level about a
  random horizontal axis, random yaw, seeded), with the attitude-aware thrust f = ‖h‖ max(0, α)²
  and INVERTED_GAINS (the attitude loop of the almost-global test, k_ρ = 4, K_ν = 4 I);
  ``--set agents.*.robust.thrust_alignment=0`` is the thesis thrust f = ‖h‖. The study (altitude
  loss, turn, braking, convergence of all 200 with both thrusts): docs/robust.md and
  examples/07_robust_inverted_study.py.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.robust import RobustOptions
from ..control.safety import SafetyFilter
from ..reference import signals as sig
from ..sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
from ..vehicles.params import QuadrotorGains, QuadrotorParams
from .thesis import LINE5_SPEED, line5_formation, thesis_agent

WIND_FORCE = (0.0, 0.6, 0.0)
WIND_T_ON = 5.0
INVERTED_N = 200
INVERTED_SEED = 13
#: the attitude loop of the almost-global test (brisk escape from the rotations by π)
BRISK_GAINS = dict(k_rho=1.0, K_nu=np.eye(3), kappa=5.0, k_s=(1.0, 2.0, 3.0), K_omega=3.0 * np.eye(3))
#: robust-inverted's gains: the attitude loop of BRISK_GAINS under a position loop four times as
#: stiff, ū = k_ρ + ‖K_ν‖₂ = 8 m/s² (m ū = 8 N ≤ f_r^min = mg, (4.19)). Whatever the thrust shaping
#: in [0, ‖h‖], the ratio of the altitude losses (thesis thrust / aware thrust) is bounded by
#: (2 + ū/g)²: 4.86 with BRISK_GAINS (ū = 2 m/s², measured 3.42), 7.93 here (measured 5.77), so
#: the factor 5 is a property of the position loop's bound as much as of the thrust (docs/robust.md)
INVERTED_GAINS = dict(BRISK_GAINS, k_rho=4.0, K_nu=4.0 * np.eye(3))


def _on_line(name: str, **kw) -> Agent:
    return thesis_agent(name, sig.constant((0.0, 0.0, 0.0)),
                        InitialState(rho=(0.0, 0.0, -1.0), nu=(LINE5_SPEED, 0.0, 0.0)), **kw)  # fmt: skip


def robust_wind(k_i: float = 1.0, duration: float = 90.0) -> Scenario:
    """``robust-wind`` (module docstring)."""
    agent = _on_line(
        "uav1",
        disturbance=Disturbance(force=WIND_FORCE, t_on=WIND_T_ON),
        robust=RobustOptions(k_i=k_i, gamma=0.2, xi_max=5.0, xi_band=1.0, agent="uav1"),
    )
    return Scenario(
        agents=(agent,),
        formation=line5_formation(),
        integration=Integration(duration=duration),
        name="robust-wind",
        description="one quadrotor on a line at 0.5 m/s, a 0.6 N inertial push from t = 5 s, integral action k_i = 1",
    )


def robust_mass_error(k_i: float = 4.0, duration: float = 60.0) -> Scenario:
    """``robust-mass-error`` (module docstring)."""
    name = "uav1"
    agent = Agent(
        name=name,
        params=QuadrotorParams(mass=0.8, inertia=np.eye(3), g=9.81, agent=name),
        gains=QuadrotorGains(
            k_rho=2.0,
            K_nu=3.0 * np.eye(3),
            kappa=0.5,
            k_s=(0.9, 1.0, 1.1),
            K_omega=1.2 * np.eye(3),
            p=1.0,
            agent=name,
        ),  # fmt: skip
        shape=sig.constant((0.0, 0.0, 0.0)),
        initial=InitialState(rho=(0.0, 0.0, -1.0), nu=(LINE5_SPEED, 0.0, 0.0)),
        robust=RobustOptions(k_i=k_i, gamma=0.2, xi_max=5.0, xi_band=1.0, plant_mass=1.0, agent=name),
    )
    return Scenario(
        agents=(agent,),
        formation=line5_formation(),
        integration=Integration(duration=duration),
        name="robust-mass-error",
        description="one quadrotor on a line at 0.5 m/s whose controller believes 0.8 kg for a 1 kg plant, k_i = 4",
    )


def inverted_attitudes(n: int, seed: int) -> np.ndarray:
    """n seeded upside-down attitudes (n, 3, 3): R_z(ψ) · rotation by 150°–175° about a random
    horizontal axis (so e3ᵀ R e3 = cos(tilt) ≤ −0.87)."""
    rng = np.random.default_rng(seed)
    psi = rng.uniform(-math.pi, math.pi, n)
    tilt = np.deg2rad(rng.uniform(150.0, 175.0, n))
    ax = rng.uniform(-math.pi, math.pi, n)
    axes = np.stack([np.cos(ax), np.sin(ax), np.zeros(n)], axis=1)
    from scipy.spatial.transform import Rotation  # on use: scipy.spatial costs ≈ 0.8 s to import

    return (Rotation.from_euler("z", psi[:, None]) * Rotation.from_rotvec(axes * tilt[:, None])).as_matrix()


def robust_inverted(n: int = INVERTED_N, seed: int = INVERTED_SEED, alignment: float = 2.0,
                    duration: float = 120.0, gains: dict | None = None) -> Scenario:  # fmt: skip
    """``robust-inverted`` (module docstring): n agents hovering at their own points of a grid
    (1 m apart, so no references meet), each started upside down and at rest on its point, with
    ``gains`` (default INVERTED_GAINS; BRISK_GAINS for the ū = 2 m/s² comparison of
    docs/robust.md). 120 s: with INVERTED_GAINS every start has converged (‖ρ_e‖ ≤ 1 cm) with
    either thrust (docs/robust.md has the times)."""
    gains = INVERTED_GAINS if gains is None else gains
    Rs = inverted_attitudes(n, seed)
    side = math.ceil(math.sqrt(n))
    agents = []
    for i in range(n):
        nm = f"q{i}"
        p = (float(i % side), float(i // side), 0.0)
        agents.append(Agent(
            name=nm,
            params=QuadrotorParams(mass=1.0, inertia=np.eye(3), g=9.81, agent=nm),
            gains=QuadrotorGains(**gains, agent=nm),
            shape=sig.constant(p),
            initial=InitialState(rho=(p[0], p[1], -1.0), R=Rs[i]),
            robust=RobustOptions(thrust_alignment=alignment, agent=nm),
        ))  # fmt: skip
    return Scenario(
        agents=tuple(agents),
        formation=Formation(rho_f=sig.constant((0.0, 0.0, -1.0)), psi=sig.scalar_constant(0.0)),
        integration=Integration(duration=duration, record_every=100),
        name="robust-inverted",
        description=f"{n} quadrotors started upside down (seed {seed}), attitude-aware thrust k = {alignment:g}",
        seed=seed,
    )


#: robust-swap: four agents on the corners of a square of half-diagonal SWAP_R (m) cross to the
#: opposite corners, rotated by SWAP_TWIST (rad) so that the mirror symmetry that would deadlock a
#: minimum-norm filter is broken (each straight path misses the centre by SWAP_R sin(SWAP_TWIST/2))
SWAP_R = 1.5
SWAP_TWIST = 0.1
SWAP_T = (2.0, 10.0)
#: protected region of robust-swap: the ratio 2.5 of the Crazyflie study (control/safety.py) at
#: the size of a 1 kg quadrotor
SWAP_SAFETY = SafetyFilter(radius=0.3, height=0.75)


def swap_shapes(n: int = 4, r: float = SWAP_R, twist: float = SWAP_TWIST, t=SWAP_T) -> list[sig.Signal]:
    """n shape vectors from r(cos θ_i, sin θ_i, 0) to the opposite point turned by ``twist``."""
    out = []
    for i in range(n):
        a = 2.0 * math.pi * i / n + math.pi / 4
        p0 = (r * math.cos(a), r * math.sin(a), 0.0)
        p1 = (r * math.cos(a + math.pi + twist), r * math.sin(a + math.pi + twist), 0.0)
        out.append(sig.segment(p0, p1, t[0], t[1]))
    return out


def robust_swap(safety: SafetyFilter | None = SWAP_SAFETY, duration: float = 20.0) -> Scenario:
    """``robust-swap``: four agents swap places through the centre of the formation (their references
    would meet there), with the safety filter. formation.min_separation is 0: the references do
    cross, which is the point; ``--set safety.enabled=false`` runs without the filter."""
    agents = []
    for i, shape in enumerate(swap_shapes()):
        nm = f"uav{i + 1}"
        p = shape.params[:, 0]
        agents.append(Agent(
            name=nm,
            params=QuadrotorParams(mass=1.0, inertia=np.eye(3), g=9.81, agent=nm),
            gains=QuadrotorGains(**BRISK_GAINS, agent=nm),
            shape=shape,
            initial=InitialState(rho=(float(p[0]), float(p[1]), -1.0)),
        ))  # fmt: skip
    return Scenario(
        agents=tuple(agents),
        formation=Formation(
            rho_f=sig.constant((0.0, 0.0, -1.0)), psi=sig.scalar_constant(0.0), min_separation=0.0
        ),
        integration=Integration(duration=duration, record_every=10),
        name="robust-swap",
        description="four quadrotors swap places through the formation centre, safety filter on û",
        safety=safety,
    )
