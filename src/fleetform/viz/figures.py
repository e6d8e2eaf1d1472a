"""The figures of any result, chosen by its vehicle kind (``result.vehicle``): the output
``plot`` of :mod:`fleetform.outputs` behind ``result.plot(outdir)``.

- quadrotor: ``errors`` and ``paths`` (:mod:`fleetform.viz.plots`), and for a fleet the thesis's
  Figures 4.3–4.7 (:func:`fleetform.viz.fleet.fleet_figures`, prefix ``fleet``), and for a measured
  run ``estimation`` and ``measured-positions`` (:func:`fleetform.viz.measured.measured_figures`);
- unicycle: ``errors``, ``paths`` and ``wheels`` (:func:`fleetform.viz.unicycle.plot_unicycle`);
- a kind without an entry in :data:`FIGURES`: the error norms of ``result.error_norms()``
  (:func:`fleetform.viz.plots.plot_errors`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from .fleet import fleet_figures
from .measured import measured_figures
from .plots import DEFAULT_FORMATS, plot_errors, plot_paths
from .unicycle import plot_unicycle

__all__ = ["FIGURES", "plot_result"]


def quadrotor_figures(result, outdir, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = plot_errors(result, out / "errors", formats=formats) + plot_paths(
        result, out / "paths", formats=formats
    )
    if result.X.shape[1] > 1:
        files += fleet_figures(result, out, prefix="fleet", formats=formats)
    return files + measured_figures(result, out, formats=formats)


def generic_figures(result, outdir, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    return plot_errors(result, out / "errors", formats=formats)


#: vehicle kind → figures(result, outdir, *, formats) -> paths
FIGURES: dict[str, Callable] = {"quadrotor": quadrotor_figures, "unicycle": plot_unicycle}


def plot_result(result, outdir, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the figures of ``result`` into ``outdir`` (atomic), each in every one of ``formats``
    (default PNG; ``("png", "pdf")`` adds vector PDFs); returns the paths."""
    return FIGURES.get(getattr(result, "vehicle", "quadrotor"), generic_figures)(
        result, outdir, formats=formats
    )
