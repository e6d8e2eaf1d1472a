"""The thesis's simulation studies (Section 4.3) as scenario objects, with every value the thesis
leaves open chosen here and justified (docs/thesis-errata.md, row (4.83)–(4.84) "missing values"):

- k_s = (0.9, 1.0, 1.1): Theorem 2.2.3 needs distinct positive weights; values close to 1 keep the
  attitude law as close as possible to the thesis's (implicitly equal) weighting.
- κ = 0.5: "K_R = 0.5 I" with K_R a scalar (docs/thesis-errata.md, Thm 2.2.3).
- p = 1: σ(e) = e/√(1 + eᵀe), the bounded candidate the thesis names in (2.54); (2.55) with p = 1.
- g = 9.81 m/s², m = 1 kg, J = I ("J_i = 1"), K_ω = 1.2 I, k_ρ = 1, K_ν = I (4.84).
- (4.83) "v_i" is the body velocity ν_i; roll, pitch, yaw zero.
- shapes (4.87c) as the text means it: p_i = r [sin(2πi/n), cos(2πi/n), 0] with r = 0.3 (docs/thesis-errata.md).
- R_f = R_z(t) (4.87b): ψ(t) = t about e3.
"""

from __future__ import annotations

import math

import numpy as np

from ..coupling.graph import Coupling, Edge
from ..reference import signals as sig
from ..sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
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


# --- Section 4.3: fleets ----------------------------------------------------------------------------
#
# Open values chosen for the fleet studies (the thesis gives none of them):
# - pair (4.83)–(4.87): 30 s, long enough for the k̃ = 5 detour to decay to < 1e-3 m.
# - line5: five agents on a diagonal line in the x–y plane of F, 1 m apart along (1, 1, 0)/√2
#   (agent 3, the middle one, at the origin of F: "F is located at the position of the UAV in the
#   middle"), moving in +x at 0.5 m/s at 1 m altitude (NED z = −1), R_f = I.
# - "blown off": agent 5 starts 2.24 m from its reference, (−1, 2, 0) m, level, with the reference
#   velocity: deep in the saturated range of σ (‖σ‖ ≈ 0.91), where the thesis coupling acts
#   (docs/thesis-errata.md Findings: with σ linear the thesis coupling cancels).
# - 5-agent graphs: the path 1–2–3–4–5 along the line and the complete graph, k̃_ρ = k̃_ν = 1 (the
#   thesis's "k̃ = 1"); both give an invertible, indefinite K̃ (eigenvalues of a path K̃:
#   1, 0.62, −0.38, −1.62, −2.62; complete: 1, −4 ×4).
# - constant perturbation (Figure 4.7): a constant inertial force of 0.6 N in +y on agent 5 from
#   t = 0 (60 % of what k_ρ = 1 N/kg can hold with ‖σ‖ < 1, so agent 5 settles 0.75 m off its
#   reference when uncoupled instead of being dragged away).

LINE5_SPEED = 0.5
LINE5_SPACING = 1.0
LINE5_OFFSET = (-1.0, 2.0, 0.0)
LINE5_FORCE = (0.0, 0.3, 0.0)


def thesis_agent(name: str, shape: sig.Signal, initial: InitialState, mass: float = 1.0, **kw) -> Agent:
    """A quadrotor with the parameters and gains (4.84)."""
    return Agent(
        name=name,
        params=QuadrotorParams(mass=mass, inertia=np.eye(3), g=9.81, agent=name),
        gains=thesis_gains(name),
        shape=shape,
        initial=initial,
        **kw,
    )


def thesis_pair(k: float, law: str = "thesis", duration: float = 30.0, **integration) -> Scenario:
    """``thesis-4.3-pair-k*``: the two agents of (4.83) on (4.87) with shapes ±0.3 e2 (4.87c as
    meant), gains (4.84) and the coupling gains k̃_ρ = k̃_ν = k ((4.85a): 1, (4.86a): 5)."""
    agents = tuple(thesis_agent(f"uav{i}", thesis_shape(i, 2), THESIS_INITIAL[i - 1]) for i in (1, 2))
    coupling = Coupling(law=law, edges=(Edge("uav1", "uav2", k, k),))
    allow = law == "consensus" and k > 1.0
    suffix = "" if law == "thesis" else f"-{law}"
    return Scenario(
        agents=agents,
        formation=thesis_formation(),
        integration=Integration(duration=duration, allow_thrust_margin=allow, **integration),
        coupling=coupling,
        name=f"thesis-4.3-pair-k{k:g}{suffix}",
        description=f"two quadrotors (4.83) on (4.87), law {law}, k̃ = {k:g}",
    )


def line5_shape(i: int) -> sig.Signal:
    """Agent i (1…5) of the diagonal line, 1 m apart along (1, 1, 0)/√2, agent 3 at F's origin."""
    s = (i - 3) * LINE5_SPACING / math.sqrt(2.0)
    return sig.constant((s, s, 0.0))


def line5_formation() -> Formation:
    """ρ_f(t) = (0.5 t, 0, −1) m, R_f = I: the line moves in +x."""
    return Formation(rho_f=sig.line((0.0, 0.0, -1.0), (LINE5_SPEED, 0.0, 0.0)), psi=sig.scalar_constant(0.0))


def thesis_line5(graph: str | None, law: str = "thesis", k: float = 1.0, constant: bool = False,
                 duration: float = 40.0, **integration) -> Scenario:  # fmt: skip
    """``thesis-4.3-line5-*``: four agents exactly on their references, agent 5 blown off (and, with
    ``constant``, pushed by a constant force); graph ``path``, ``complete`` or None (uncoupled)."""
    agents = []
    for i in range(1, 6):
        p = line5_shape(i).params[:, 0]
        rho = tuple(float(x) for x in p + np.array([0.0, 0.0, -1.0]))
        dist = None
        if i == 5:
            rho = tuple(r + o for r, o in zip(rho, LINE5_OFFSET, strict=True))
            if constant:
                dist = Disturbance(force=LINE5_FORCE)
        agents.append(
            thesis_agent(
                f"uav{i}", line5_shape(i), InitialState(rho=rho, nu=(LINE5_SPEED, 0.0, 0.0)), disturbance=dist
            )
        )
    names = [a.name for a in agents]
    if graph is None:
        coupling, tag = Coupling(law=law), "uncoupled"
    else:
        coupling, tag = Coupling.uniform(names, graph, k, law=law), graph
    allow = law == "consensus" and graph == "complete"
    kind = "constant" if constant else tag
    suffix = "" if law == "thesis" or graph is None else f"-{law}"
    return Scenario(
        agents=tuple(agents),
        formation=line5_formation(),
        integration=Integration(duration=duration, allow_thrust_margin=allow, **integration),
        coupling=coupling,
        name=f"thesis-4.3-line5-{kind}{suffix}",
        description=(
            f"five quadrotors on a diagonal line moving in +x, uav5 blown off"
            f"{' and constantly pushed' if constant else ''}; {tag}"
            f"{'' if graph is None else f' graph, k̃ = {k:g}, law {law}'}"
        ),
    )
