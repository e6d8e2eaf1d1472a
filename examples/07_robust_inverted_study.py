"""The ``robust-inverted`` study of issue 13 (docs/robust.md): upside-down starts with the attitude-aware
thrust f = ‖h‖ max(0, α)^k against the thesis thrust f = ‖h‖. For each thrust: the altitude loss,
the turn (until α > 0) and the free fall during it, the braking after it, and the time to converge
(the last time ‖ρ_e‖ > 1 cm). Writes OUT/robust-inverted-study.csv (one row per start and thrust)
and prints the table with the bound (2 + ū/g)² on the ratio of the losses.

    python examples/07_robust_inverted_study.py OUT           # the first 20 starts (seconds)
    python examples/07_robust_inverted_study.py OUT --full    # all 200 starts, 240 s (minutes)
    python examples/07_robust_inverted_study.py OUT --brisk   # with ū = 2 m/s² (BRISK_GAINS)

The shipped scenario's position loop has ū = k_ρ + ‖K_ν‖₂ = 8 m/s² (INVERTED_GAINS); ``--brisk``
runs the same starts under BRISK_GAINS (ū = 2 m/s²), where the bound (2 + ū/g)² = 4.86 keeps the
ratio of the losses below 5 whatever the thrust shaping.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from fleetform.analysis.recovery import Recovery, recovery_of
from fleetform.scenarios.robust import BRISK_GAINS, INVERTED_GAINS, INVERTED_N, robust_inverted
from fleetform.sim.run import run
from fleetform.vehicles.params import QuadrotorGains

THRUSTS = {"aware k=2": 2.0, "thesis": 0.0}
CHUNK = 50  # agents per run: the starts are independent, this bounds the memory of the records


def study(alignment: float, n: int, duration: float, gains: dict) -> Recovery:
    sc = robust_inverted(alignment=alignment, duration=duration, gains=gains)
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, record_every=50))
    parts = []
    for a in range(0, n, CHUNK):
        res = run(dataclasses.replace(sc, agents=sc.agents[a : min(n, a + CHUNK)]))
        if not res.ok:
            raise SystemExit(f"run faulted: {res.fault}")
        parts.append(recovery_of(res))
    return Recovery.concatenate(parts)


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "robust-inverted-study")
    full = "--full" in argv
    n, duration = (INVERTED_N, 240.0) if full else (20, 120.0)
    gains = BRISK_GAINS if "--brisk" in argv else INVERTED_GAINS
    out.mkdir(parents=True, exist_ok=True)
    recs = {name: study(k, n, duration, gains) for name, k in THRUSTS.items()}
    fields = [f.name for f in dataclasses.fields(Recovery)]
    lines = ["thrust,start," + ",".join(fields)]
    for name, rec in recs.items():
        for i in range(n):
            lines.append(f"{name},{i}," + ",".join(f"{float(getattr(rec, f)[i]):.6g}" for f in fields))
    (out / "robust-inverted-study.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    ub = QuadrotorGains(**gains).thrust_bound()  # ū = k_ρ + ‖K_ν‖₂
    print(f"robust-inverted: {n} starts, {duration:g} s, k_ρ = {gains['k_rho']:g}, ū = {ub:g} m/s²")
    print(f"{'':24s}" + "".join(f"{name:>14s}" for name in recs))
    rows = [
        ("worst altitude loss (m)", lambda r: r.loss.max()),
        ("median altitude loss (m)", lambda r: np.median(r.loss)),
        ("worst turn, α ≤ 0 (s)", lambda r: r.t_turn.max()),
        ("median turn (s)", lambda r: np.median(r.t_turn)),
        ("worst fall in turn (m)", lambda r: r.fall_turn.max()),
        ("worst peak speed (m/s)", lambda r: r.v_peak.max()),
        ("worst braking (m)", lambda r: r.brake.max()),
        ("median braking (m/s²)", lambda r: np.median(r.a_brake)),
        ("converged", lambda r: float(r.converged.sum())),
        ("worst t_conv (s)", lambda r: r.t_conv.max()),
        ("median t_conv (s)", lambda r: np.median(r.t_conv)),
    ]
    for label, fn in rows:
        print(f"{label:24s}" + "".join(f"{fn(rec):14.4g}" for rec in recs.values()))
    aware, thesis = recs["aware k=2"], recs["thesis"]
    print(f"ratio of the worst losses {thesis.loss.max() / aware.loss.max():.3g}; per start at most "
          f"{(thesis.loss / aware.loss).max():.3g}; bound (2 + ū/g)² = {(2 + ub / 9.81) ** 2:.3g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
