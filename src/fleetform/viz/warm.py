"""A head start for a process that will draw figures: matplotlib imported, and one throw-away
figure with a log axis and mathtext labels drawn as PNG (and PDF where the run writes PDFs) into
memory, which loads the fonts, builds the mathtext parser and imports the backends. It costs ≈ 1 s once per process; the figure
process of a run (:mod:`fleetform._beside`) spends it while the run's own process simulates, and
imports this module itself (the run's process never does: ``fleetform.viz`` imports matplotlib)."""

from __future__ import annotations

import io

__all__ = ["warm_up", "warm_up_pdf"]


def warm_up(formats: tuple[str, ...] = ("png",)) -> None:
    """Import the figure code and draw a small figure into memory in each of ``formats`` (nothing
    is written)."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from . import figures  # noqa: F401 - the figure modules of every vehicle kind

    fig = Figure(figsize=(3, 2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.exp(-5 * t) + 1e-3, label=r"$\|\rho_e\|$")
    ax.set_yscale("log")
    ax.set_ylabel(r"$\angle R_e$ (rad)")
    ax.legend()
    fig.suptitle("warm-up")
    for fmt in formats:
        fig.savefig(io.BytesIO(), format=fmt, dpi=50)
    from PIL import Image  # the palette quantizer of the PNG writer (fleetform.viz.plots.write_png)

    Image.new("RGB", (8, 8), "white").quantize(8, method=Image.Quantize.FASTOCTREE)


def warm_up_pdf() -> None:
    """:func:`warm_up` for a run that writes PDFs too (its backend imported as well)."""
    warm_up(("png", "pdf"))
