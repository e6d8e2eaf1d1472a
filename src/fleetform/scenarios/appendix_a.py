"""The scenarios of thesis Appendix A in simulation (issue: flyable under the thesis's real conditions).

- ``appendix-a-pair-no-observer`` / ``-observer``: the thesis pair (4.83)–(4.87), coupled k̃ = 1 (with a
  faster attitude loop, :data:`PAIR_GAINS`), with
  the overhead camera of A.1.1/A.3 (5 Hz, frame age ≤ 1/5 s, image search 1/5 s, three 1/100 s hops:
  worst case 0.43 s; 1 cm noise), the IMU at 400 Hz and the controller at 100 Hz (A.2), acting on the
  latest measurement (what the thesis's set-up did) or on the delay-compensated observer (its
  recommendation, A.3 and 5.2).
- ``appendix-a-saturation-clip`` / ``-keep-torque``: one AR.Drone 2.0 model (the ``ardrone2`` set, 2 N
  per rotor) carrying a payload (hover at 86 % of the rotors), released 5 m below its reference under a disturbance torque,
  so that the commanded rotor thrusts all exceed 2 N; on-board ``clip`` (A.3: the torque is wiped
  out) or ``keep-torque`` (5.2).
- ``appendix-a-crossing``: two vehicles whose references cross head-on at 2 m/s each, 0.3 m apart, seen
  by the camera with incomplete markers (no ID 30 % of the time), the thesis's nearest-previous-position
  rule identifying them; :func:`crossing_study` counts the ID swaps of each rule over seeded runs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..coupling.graph import Coupling
from ..reference import signals as sig
from ..sensing.localization import LocalizationConfig
from ..sim.measured import SensingConfig
from ..sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
from ..vehicles.hardware import vehicle_set
from ..vehicles.params import QuadrotorGains, QuadrotorParams
from .thesis import thesis_pair

#: plant step of the measured scenarios: 1/800 s (two steps per IMU sample, eight per control period)
DT = 1.0 / 800.0


#: gains of the measured pair: the thesis's k_s and σ_p, a position loop at ω_n = √2 rad/s (ζ = 1/√2) and
#: an attitude loop at ω_n = 4 rad/s (ζ = 0.6: κ(k_j + k_k) = J ω_n², K_ω = 2ζω_n J), see appendix_a_pair
PAIR_GAINS = {"k_rho": 2.0, "K_nu": 2.0, "kappa": 8.0, "K_omega": 4.8}


def appendix_a_pair(
    estimator: str, duration: float = 30.0, gains: dict | None = None, **localization
) -> Scenario:
    """The thesis pair with the Appendix A sensing; ``estimator`` ``latest`` or ``observer``.

    The gains are :data:`PAIR_GAINS` instead of (4.84) (``gains`` overrides them; ``{}`` keeps (4.84)):
    the thesis's attitude loop (κ = 0.5, K_ω = 1.2: ω_n ≈ 1 rad/s) is as slow as its position loop, and
    on estimates this cascade turns the observer's few-mrad tilt error into a force error that it
    barely resists (a constant 2 mrad error of R̂ alone gives 6 cm): 11 cm RMS with (4.84) against
    3.9 cm with these gains (docs/sensing.md, "Measured runs")."""
    sc = thesis_pair(1.0, duration=duration, dt=DT, record_every=1)
    g = PAIR_GAINS if gains is None else gains
    if g:
        agents = tuple(dataclasses.replace(a, gains=dataclasses.replace(a.gains, **g)) for a in sc.agents)
        sc = dataclasses.replace(sc, agents=agents)
    tag = "no-observer" if estimator == "latest" else "observer"
    sensing = SensingConfig(control_rate_hz=100.0, localization=LocalizationConfig(**localization),
                            estimator=estimator, identify="marker", seed=1)  # fmt: skip
    return dataclasses.replace(
        sc, sensing=sensing, name=f"appendix-a-pair-{tag}",
        description=f"thesis pair (k̃ = 1; k_ρ = 2, K_ν = 2, attitude loop 4 rad/s) with the Appendix A camera (5 Hz, ≤ 0.43 s late, 1 cm), "
                    f"IMU 400 Hz, control 100 Hz, on {'the latest measurement' if tag == 'no-observer' else 'the observer'}",
    )  # fmt: skip


def appendix_a_saturation(mode: str, duration: float = 6.0, payload: float = 0.244) -> Scenario:
    """One ``ardrone2`` vehicle carrying ``payload`` kg (0.7 kg in all: hover takes 86 % of the four
    rotors' 8 N) with on-board saturation ``mode`` (``clip`` or ``keep-torque``), position gains
    k_ρ = 4, K_ν = 2 (within the thrust bound of (4.19)), attitude gains κ = J_x·12²/2.1 and
    K_ω = 2·0.7·12·J with k_s = (1.1, 1, 0.9): the stiffness κ(k_j + k_k) = κ·(1.9, 2.0, 2.1) about
    x, y, z gives ω_n = √(κ(k_j + k_k)/J_ii) ≈ 11.4, 10.1, 8.2 rad/s and ζ = K_ω,ii/(2√(κ(k_j + k_k)
    J_ii)) ≈ 0.74, 0.83, 1.03 with the ardrone2 inertia (not the 12 rad/s, ζ = 0.7 the numbers were
    written from); released level 5 m below its reference
    with a constant disturbance torque (0.03, 0.015, 0) N m (an imbalance): while it climbs the
    thrust it asks for exceeds 8 N, and the attitude loop must keep cancelling the torque."""
    body, hw = vehicle_set("ardrone2", agent="uav1")
    hw = dataclasses.replace(hw, saturation=mode)
    J = np.asarray(body["inertia"], dtype=float)
    wn, zeta = 12.0, 0.7
    kappa = float(J[0] * wn**2 / 2.1)
    gains = QuadrotorGains(k_rho=4.0, K_nu=2.0 * np.eye(3), kappa=kappa, k_s=(1.1, 1.0, 0.9),
                           K_omega=2.0 * zeta * wn * J, agent="uav1")  # fmt: skip
    agent = Agent(
        name="uav1", params=QuadrotorParams(mass=body["mass"] + payload, inertia=J, agent="uav1"), gains=gains,
        initial=InitialState(rho=(0.0, 0.0, 5.0)), hardware=hw,
        disturbance=Disturbance(torque=(0.03, 0.015, 0.0)),
    )  # fmt: skip
    return Scenario(
        agents=(agent,), formation=Formation(rho_f=sig.constant((0.0, 0.0, 0.0))),
        integration=Integration(dt=1e-3, duration=duration, record_every=5),
        name=f"appendix-a-saturation-{mode}",
        description=f"AR.Drone 2.0 model with payload 5 m below its reference, disturbance torque, rotors 0–2 N, on-board saturation {mode}",
    )  # fmt: skip


def appendix_a_crossing(duration: float = 6.0) -> Scenario:
    """Two vehicles whose references cross head-on at 2 m/s each with a 0.3 m miss distance."""
    speed, miss = 2.0, 0.3
    shapes = []
    agents = []
    for sgn in (1.0, -1.0):
        p0 = (-sgn * speed * duration / 2, -sgn * miss / 2, -1.0)
        shapes.append(sig.line(p0, (sgn * speed, 0.0, 0.0)))
    for i, s in enumerate(shapes, start=1):
        p = sig.signal_jet_array(s.params, 0.0, 1)
        agents.append(
            Agent(
                name=f"uav{i}",
                params=QuadrotorParams(agent=f"uav{i}"),
                gains=QuadrotorGains(
                    k_rho=2.0, K_nu=2.0, kappa=2.0, k_s=(0.9, 1.0, 1.1), K_omega=2.5, agent=f"uav{i}"
                ),
                shape=s,
                initial=InitialState(rho=tuple(p[0]), nu=tuple(p[1])),
            )  # fmt: skip
        )
    cam = LocalizationConfig(yaw=False, miss_prob=0.3)
    sensing = SensingConfig(
        localization=cam, estimator="observer", identify="nearest", seed=2, track_timeout_s=2.0
    )
    return Scenario(
        agents=tuple(agents), formation=Formation(min_separation=0.2), coupling=Coupling(),
        integration=Integration(dt=DT, duration=duration, record_every=1), sensing=sensing,
        name="appendix-a-crossing",
        description="two vehicles crossing head-on at 2 m/s each, 0.3 m apart, markers incomplete 30 % of the time, every ID by distance (the nearest rule)",
    )  # fmt: skip


def crossing_study(runs: int = 200, seed: int = 0, scenario: Scenario | None = None):
    """ID swaps of the nearest rule, the thesis rule and the robust tracker on the references of ``scenario`` (default
    ``appendix-a-crossing``) seen by its camera (``sensing.localization``) over ``runs`` seeded camera
    realisations: the kinematic study of :func:`fleetform.sensing.identify.crossing_study`."""
    from ..sensing.identify import crossing_study as study
    from ..sim.run import _reference_rows

    sc = scenario or appendix_a_crossing()
    t = np.arange(0.0, sc.integration.duration + 1e-9, 0.005)
    rho = np.stack([_reference_rows(sc, float(x))[:, :3] for x in t])
    return study(t, rho, runs=runs, seed=seed, camera=sc.sensing.localization)


@dataclasses.dataclass(frozen=True)
class ClosedLoopCrossing:
    """Per rule (``nearest``, ``thesis``, ``tracker``) and run (runs,): ``swaps`` the ID-swap events of the rows the
    rule labelled, ``wrong`` the fraction of rows labelled with another agent's ID, ``ends_swapped``
    whether the last frame is wrong, ``faulted`` whether the run stopped with a fault."""

    runs: int
    swaps: dict
    wrong: dict
    ends_swapped: dict
    faulted: dict

    def summary(self) -> str:
        return "\n".join(
            f"{rule:8s} swaps {int(self.swaps[rule].sum()):5d} in {int((self.swaps[rule] > 0).sum()):4d}/{self.runs} runs, "
            f"mislabelled rows {100 * float(self.wrong[rule].mean()):5.1f} %, runs ending swapped "
            f"{int(self.ends_swapped[rule].sum())}, runs faulted {int(self.faulted[rule].sum())}"
            for rule in self.swaps
        )  # fmt: skip


def crossing_closed_loop(runs: int = 200, seed: int = 0, scenario: Scenario | None = None,
                         rules: tuple[str, ...] = ("nearest", "thesis", "tracker")) -> ClosedLoopCrossing:  # fmt: skip
    """The crossing flown: ``runs`` measured runs of ``scenario`` (default ``appendix-a-crossing``) per
    identification rule, run r with ``sensing.seed = seed + r`` (the same sensor draws for every rule),
    the controllers acting on the observer fed by the rule's labels. Counts the rule's ID swaps on the
    recorded detections (``meas_id`` against ``meas_truth``, in arrival order)."""
    from ..sensing.identify import score_labels
    from ..sensing.localization import Detections, frames_of
    from ..sim.measured import run_any

    sc = scenario or appendix_a_crossing()
    if isinstance(runs, bool) or int(runs) != runs or runs < 1:
        from ..errors import ParameterError

        raise ParameterError(f"crossing.runs: must be an integer ≥ 1, got {runs!r}")
    n = len(sc.agents)
    out = {k: {rule: np.zeros(int(runs)) for rule in rules} for k in ("swaps", "wrong", "ends", "fault")}
    for r in range(int(runs)):
        for rule in rules:
            res = run_any(
                dataclasses.replace(sc, sensing=dataclasses.replace(sc.sensing, identify=rule, seed=seed + r))
            )
            ex = {k: np.asarray(v[1]) for k, v in res.extra.items() if k.startswith("meas_")}
            det = Detections(ex["meas_t_capture"], ex["meas_t_arrival"], ex["meas_position"], ex["meas_yaw"],
                             ex["meas_id"], ex["meas_truth"])  # fmt: skip
            s, w, e = score_labels(list(frames_of(det)), n)
            out["swaps"][rule][r], out["wrong"][rule][r], out["ends"][rule][r] = s, w, e
            out["fault"][rule][r] = res.fault is not None
    return ClosedLoopCrossing(int(runs), {k: v.astype(int) for k, v in out["swaps"].items()}, out["wrong"],
                              {k: v.astype(bool) for k, v in out["ends"].items()},
                              {k: v.astype(bool) for k, v in out["fault"].items()})  # fmt: skip


SCENARIOS = {
    "appendix-a-pair-no-observer": (lambda: appendix_a_pair("latest"), "thesis pair with the Appendix A camera and the controller on the latest measurement (A.2–A.3)"),
    "appendix-a-pair-observer": (lambda: appendix_a_pair("observer"), "thesis pair with the Appendix A camera, IMU and the delay-compensated observer (5.2)"),
    "appendix-a-saturation-clip": (lambda: appendix_a_saturation("clip"), "motors saturating after a large initial error, each motor clipped (A.3)"),
    "appendix-a-saturation-keep-torque": (lambda: appendix_a_saturation("keep-torque"), "motors saturating after a large initial error, thrust lowered to keep the torque (5.2)"),
    "appendix-a-crossing": (appendix_a_crossing, "two vehicles crossing close at speed, incomplete markers, every detection's ID by distance (the nearest rule)"),
}  # fmt: skip
