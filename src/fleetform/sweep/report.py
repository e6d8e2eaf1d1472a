"""What a finished sweep writes besides its store: figures (PNG, written atomically), the worst
runs with the exact command that re-runs each one as a normal scenario, and optionally their full
trajectories (re-run with :func:`fleetform.sim.run.run`, saved as netCDF).

- ``success_map.png``: the fraction of converged runs over the first two grid dimensions (the mean
  over every other dimension), for sweeps with at least two numeric dimensions;
- ``time_to_eps.png``: the histogram of the time to ε of every run that settled within ε by the
  horizon (a finite ``time_to_eps``), the converged ones and those that settled only inside the last
  window (not counted as converged); faulted and unsettled runs (NaN) are left out;
- ``profile_<dim>.png``: the peak errors against a numeric dimension, one line per value of the
  other dimension (when there is one other, of at most 8 values), and ``tradeoff_<dim>.png``: peak
  shape error against peak tracking error along that dimension;
- ``report.md``: totals, the worst runs and their commands; ``worst/run-<r>.nc``: trajectories.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from .._atomic import atomic_path, write_text
from ..vehicles import layout as L
from .plan import Plan


def _save(fig, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _numeric_dims(ds: xr.Dataset) -> list[str]:
    return [d for d in ds.dims if np.issubdtype(ds[d].dtype, np.number) and ds.sizes[d] > 1
            and ds[d].attrs.get("kind") == "values"]  # fmt: skip


def worst_runs(plan: Plan, ds: xr.Dataset) -> list[int]:
    """The ``summary.worst`` worst runs: by ``worst_by`` descending, faulted and NaN runs first."""
    s = plan.spec.summary
    k = min(s.worst, plan.nruns)
    if k == 0 or s.worst_by not in ds:
        return []
    score = np.asarray(ds[s.worst_by].values, dtype=float).ravel().copy()
    score[~np.isfinite(score)] = np.inf
    if "fault_code" in ds:
        score[np.asarray(ds["fault_code"].values).ravel() > 0] = np.inf
    order = np.lexsort((np.arange(score.size), -score))
    return [int(r) for r in order[:k]]


def figures(plan: Plan, ds: xr.Dataset, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    grid = _numeric_dims(ds)
    if "converged" in ds and len(grid) >= 2:
        a, b = grid[:2]
        frac = ds["converged"].astype(float).mean([d for d in ds.dims if d not in (a, b)]).transpose(b, a)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        m = ax.pcolormesh(
            ds[a].values, ds[b].values, frac.values, vmin=0, vmax=1, shading="nearest", cmap="viridis"
        )
        fig.colorbar(m, ax=ax, label="fraction converged")
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(f"{plan.spec.name}: success map")
        files.append(_save(fig, out / "success_map.png"))
    if "time_to_eps" in ds:
        t = np.asarray(ds["time_to_eps"].values, dtype=float).ravel()
        t = t[np.isfinite(t)]
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.hist(t, bins=max(10, min(100, int(np.sqrt(max(t.size, 1))))), color="tab:blue")
        ax.set_xlabel("time to ε (s)")
        ax.set_ylabel("runs")
        ax.set_title(f"{plan.spec.name}: {t.size} of {plan.nruns} runs settle within ε")
        files.append(_save(fig, out / "time_to_eps.png"))
    for d in grid[:2]:
        others = [o for o in ds.dims if o != d]
        if len(others) > 1 or (others and ds.sizes[others[0]] > 8):
            continue
        groups = (
            [(None, ds)]
            if not others
            else [(v, ds.isel({others[0]: i})) for i, v in enumerate(ds[others[0]].values)]
        )
        peaks = [v for v in ("peak_tracking_error", "peak_shape_error", "peak_attitude_error") if v in ds]
        if peaks:
            fig, axes = plt.subplots(len(peaks), 1, figsize=(6, 2.6 * len(peaks)), squeeze=False, sharex=True)
            for ax, v in zip(axes[:, 0], peaks, strict=True):
                for label, g in groups:
                    ax.plot(
                        g[d].values, g[v].values, marker=".", label=str(label) if label is not None else None
                    )
                ax.set_ylabel(f"{v} ({ds[v].attrs.get('units', '')})")
                if others:
                    ax.legend(title=others[0], fontsize=8)
            axes[-1, 0].set_xlabel(d)
            files.append(_save(fig, out / f"profile_{_safe(d)}.png"))
        if "peak_tracking_error" in ds and "peak_shape_error" in ds:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            for label, g in groups:
                ax.plot(g["peak_tracking_error"].values, g["peak_shape_error"].values, marker="o",
                        label=str(label) if label is not None else None)  # fmt: skip
            ax.set_xlabel("peak tracking error (m)")
            ax.set_ylabel("peak shape error (m)")
            ax.set_title(f"{plan.spec.name}: along {d} ({ds[d].values[0]:g} … {ds[d].values[-1]:g})")
            if others:
                ax.legend(title=others[0])
            files.append(_save(fig, out / f"tradeoff_{_safe(d)}.png"))
    return files


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def report_text(plan: Plan, ds: xr.Dataset, worst: list[int]) -> str:
    """Totals, the fraction converged, the slowest start and the worst runs with their commands."""
    lines = [f"# Sweep {plan.spec.name}", "", plan.spec.description, "",
             f"- runs: {plan.nruns} in {len(plan.batches)} batches; base `{plan.spec.base}`"]  # fmt: skip
    s = plan.spec.summary
    eps = ", ".join(f"{k} ≤ {v:g}" for k, v in s.epsilon)
    if "converged" in ds:
        c = np.asarray(ds["converged"].values).ravel()
        lines.append(f"- converged ({eps} over the last {s.window:g} s): {int((c > 0).sum())} of {c.size} "
                     f"({100.0 * (c > 0).mean():.3f} %)")  # fmt: skip
    if "time_to_eps" in ds:
        t = np.asarray(ds["time_to_eps"].values, dtype=float).ravel()
        if np.isfinite(t).any():
            r = int(np.nanargmax(t))
            lines.append(f"- slowest to settle: run {r} ({plan.coordinates(r)}), time to ε = {t[r]:.6g} s")
    if "fault_code" in ds:
        f = np.asarray(ds["fault_code"].values).ravel()
        for code in sorted(set(f[f > 0].tolist())):
            lines.append(
                f"- fault {code} ({L.FAULT_NAMES.get(code, 'unknown')}): {int((f == code).sum())} runs"
            )
    if worst:
        lines += ["", f"## The {len(worst)} worst runs (by {s.worst_by})", ""]
        flat = {v: np.asarray(ds[v].values).ravel() for v in ds.data_vars}
        for rank, r in enumerate(worst, 1):
            vals = ", ".join(
                f"{v} = {flat[v][r]:.6g}" for v in flat if v in (s.worst_by, "fault_code", "time_to_eps")
            )
            lines += [f"{rank}. run {r} ({plan.coordinates(r)}): {vals}", "", f"   `{plan.command(r)}`", ""]
    return "\n".join(lines) + "\n"


def write_report(plan: Plan, ds: xr.Dataset, out) -> list[Path]:
    """Figures, report.md and the worst runs' trajectories into ``out``; returns the paths."""
    out = Path(out)
    files = figures(plan, ds, out)
    worst = worst_runs(plan, ds)
    files.append(write_text(out / "report.md", report_text(plan, ds, worst)))
    if plan.spec.summary.trajectories:
        from ..scenarios.registry import override
        from ..sim.run import run

        for r in worst[: plan.spec.summary.trajectories]:
            files.append(run(override(plan.base, list(plan.runs[r][len(plan.spec.fixed) :]))).to_netcdf(
                out / "worst" / f"run-{r}.nc"))  # fmt: skip
    return files
