"""The study the thesis could not do (Appendix A): which localization rates and delays the thesis pair
survives, with the controller on the latest measurement and with the delay-compensated observer.

Each cell flies ``appendix-a-pair-*`` with the camera at ``rate`` Hz and a fixed capture-to-arrival
delay (frame age 0, image search = delay, no hops), IMU 400 Hz, control 100 Hz, and reports the RMS
tracking error ‖ρ_e‖ over the last third of the run. A cell *converged* when that error is below
CONVERGED_M (10 cm) without a fault; a cell that faulted is marked ✗. Writes OUT/stability-map.png/.pdf
and OUT/stability-map.csv and prints the table.

    python examples/05_appendix_a_stability_map.py OUT            # 4 × 4 grid, 12 s runs (a few minutes)
    python examples/05_appendix_a_stability_map.py OUT --quick    # 2 × 2 grid, 4 s runs (the test suite)
    python examples/05_appendix_a_stability_map.py OUT --full     # 5 × 5 grid, 20 s runs
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from fleetform.scenarios.appendix_a import appendix_a_pair
from fleetform.sensing.localization import LocalizationConfig
from fleetform.sim.measured import run_any

#: a cell converged when its RMS tracking error over the last third of the run is below this (m)
CONVERGED_M = 0.1
GRIDS = {  # name: (rates Hz, delays s, duration s)
    "quick": ([2.0, 10.0], [0.0, 0.4], 4.0),
    "coarse": ([1.0, 3.0, 10.0, 30.0], [0.0, 0.15, 0.3, 0.5], 12.0),
    "full": ([1.0, 2.0, 5.0, 10.0, 30.0], [0.0, 0.1, 0.2, 0.3, 0.5], 20.0),
}


def cell(estimator: str, rate: float, delay: float, duration: float) -> float:
    cam = LocalizationConfig(
        rate_hz=rate, frame_age_max_s=0.0, search_min_s=delay, search_max_s=delay, n_hops=0
    )
    sc = appendix_a_pair(estimator, duration=duration)
    sc = dataclasses.replace(sc, sensing=dataclasses.replace(sc.sensing, localization=cam))
    r = run_any(sc)
    if r.fault is not None:
        return np.inf
    e = np.linalg.norm(r.rho_e, axis=2)
    tail = r.t >= 2 * duration / 3
    return float(np.sqrt((e[tail] ** 2).mean()))


def main(out: Path, grid: str) -> None:
    rates, delays, duration = GRIDS[grid]
    table = {}
    for est in ("latest", "observer"):
        for r in rates:
            for d in delays:
                table[est, r, d] = cell(est, r, d, duration)
                v = table[est, r, d]
                verdict = (
                    "converged" if v < CONVERGED_M else ("faulted" if not np.isfinite(v) else "not converged")
                )
                print(
                    f"{est:9s} rate {r:5.1f} Hz delay {d:4.2f} s: RMS ‖ρ_e‖ = {v:.4g} m ({verdict})",
                    flush=True,
                )
    out.mkdir(parents=True, exist_ok=True)
    rows = ["estimator,rate_hz,delay_s,rms_tracking_error_m,converged"] + [
        f"{e},{r},{d},{v},{int(v < CONVERGED_M)}" for (e, r, d), v in table.items()
    ]
    (out / "stability-map.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, est in zip(axes, ("latest", "observer"), strict=True):
        Z = np.array([[table[est, r, d] for r in rates] for d in delays])
        finite = np.where(np.isfinite(Z), Z, np.nan)
        im = ax.imshow(finite, origin="lower", cmap="viridis", norm=LogNorm(1e-3, 10.0), aspect="auto")
        for i, _ in enumerate(delays):
            for j, _ in enumerate(rates):
                z = Z[i, j]
                label = "✗" if not np.isfinite(z) else f"{z:.2g}" + ("" if z < CONVERGED_M else "\nnot conv.")
                ax.text(j, i, label, ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(len(rates)), [f"{r:g}" for r in rates])
        ax.set_yticks(range(len(delays)), [f"{d:g}" for d in delays])
        ax.set_xlabel("localization rate (Hz)")
        ax.set_ylabel("delay (s)")
        ax.set_title(
            "controller on the latest measurement" if est == "latest" else "delay-compensated observer"
        )
    fig.colorbar(
        im,
        ax=axes,
        label=f"RMS tracking error, last third of {duration:g} s (m); converged < {CONVERGED_M:g} m",
    )
    for ext in ("png", "pdf"):
        fig.savefig(out / f"stability-map.{ext}", dpi=120)
    print(f"wrote {out / 'stability-map.png'}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    grid = "full" if "--full" in sys.argv else "quick" if "--quick" in sys.argv else "coarse"
    main(Path(args[0] if args else "out-stability-map"), grid)
