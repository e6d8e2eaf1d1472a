"""Figures of a :class:`~fleetform.sim.result.SimResult`, written as PNG (and PDF on request).

- :func:`plot_errors`: ‖ρ_e‖, ‖ν_e‖, the attitude error angle ∠R_e and ‖ω_e‖ over time per agent on
  log axes, like thesis Figures 4.3 and 4.5.
- :func:`plot_paths`: the 3D paths of the formation centre ρ_f, the references ρ_ir and the
  vehicles ρ_i, like thesis Figure 4.4.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no display,
no global figure state), and each file is written atomically: a temporary file in the same
directory, then :func:`os.replace`. ``path_stem`` is a path without suffix; ``.png`` (and
``.pdf``) are appended to it as text (so a stem such as ``out/thesis-4.3-single`` keeps its dots).

Every ``plot_*`` function takes ``formats`` (a subset of :data:`FORMATS`, in the order written):
PNG alone by default (:data:`DEFAULT_FORMATS`: what the reports show), PDF where asked for
(``--pdf`` of ``run``, ``plot`` and ``demo``). A PNG is stored as a 256-colour palette image
(:func:`write_png`): line figures on white need no more, and it is a third of the bytes of RGBA.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._atomic import atomic_path
from .decimate import envelope, path
from .palette import TAB10, TAB10_AGENTS

__all__ = ["DEFAULT_FORMATS", "FORMATS", "check_formats", "fixed_layout", "plot_errors", "plot_paths"]

#: the formats a figure can be written in
FORMATS = ("png", "pdf")
#: what a run's figures are written as unless PDF is asked for
DEFAULT_FORMATS = ("png",)
#: above this many agents, lines are thin and unlabelled (one legend entry per kind)
LEGEND_MAX_AGENTS = TAB10_AGENTS


def agent_names(result) -> list[str]:
    agents = getattr(result.scenario, "agents", None)
    n = result.X.shape[1]
    return [a.name for a in agents] if agents else [f"agent{i}" for i in range(n)]


def agent_colors(n: int):
    """RGBA colours of n agents: tab10 (:data:`fleetform.viz.palette.TAB10`) up to
    :data:`LEGEND_MAX_AGENTS`, else viridis sampled on [0, 0.9]."""
    from matplotlib import colormaps
    from matplotlib.colors import to_rgba

    if n <= LEGEND_MAX_AGENTS:
        return [to_rgba(c) for c in TAB10[:n]]
    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.9, n)]


def figure_title(result, what: str, width_in: float | None = None) -> str:
    """The title "<scenario>: <what>" and a fault line; wrapped to ``width_in`` inches of 12 pt text if given
    (a long scenario name would otherwise run off the figure)."""
    name = getattr(result.scenario, "name", "custom")
    title = f"{name}: {what}"
    if width_in is not None:
        import textwrap

        title = textwrap.fill(title, width=int(width_in * 9.5), break_on_hyphens=False)
    if result.fault is not None:
        f = result.fault
        who = f" (agent '{f['agent']}')" if f.get("agent") else ""
        title += f"\nFAULT at t = {f['time']:.4g} s{who}: {f['what']}"
    return title


#: resolution of the PNG figures (the PDF is vector): 100 dpi gives 1000 × 700 px for a 10 × 7 in
#: figure, sharp on screen at a third of the bytes of 150 dpi
PNG_DPI = 100


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """``formats`` as a tuple, each checked to be one of :data:`FORMATS` (ValueError naming it)."""
    out = tuple(formats)
    for fmt in out:
        if fmt not in FORMATS:
            raise ValueError(f"figure format {fmt!r}: expected one of {', '.join(FORMATS)}")
    return out


#: colours of a PNG figure (a palette image; the antialiased edges of lines share them)
PNG_COLOURS = 256


def write_png(fig: Figure, target, dpi: int = PNG_DPI) -> None:
    """Render ``fig`` at ``dpi`` and write it to ``target`` as a palette PNG of at most
    :data:`PNG_COLOURS` colours (Pillow's fast octree quantizer: deterministic, ≈ 20 ms for a
    1000 × 700 figure). The figures are opaque (white face), so the alpha channel is dropped."""
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    buf.seek(0)
    with Image.open(buf) as im:
        rgb = im.convert("RGB")
    pal = rgb.quantize(PNG_COLOURS, method=Image.Quantize.FASTOCTREE)
    # the octree averages its bins (white comes out 254): the face colour's entry is set exact
    k, face = pal.getpixel((0, 0)), rgb.getpixel((0, 0))
    colours = pal.getpalette()
    colours[3 * k : 3 * k + 3] = face
    pal.putpalette(colours)
    pal.save(target, format="PNG")


def save_figure(
    fig: Figure, path_stem, formats: Sequence[str] = DEFAULT_FORMATS, dpi: int = PNG_DPI
) -> list[Path]:
    """Write ``fig`` to ``<path_stem>.<format>`` for each of ``formats`` (:data:`FORMATS`),
    atomically; returns the paths, in that order.

    A constrained layout is computed once, for the first format, and kept for the others: it does
    not depend on the format, and it is half of a save. A figure with a fixed layout
    (:func:`fixed_layout`) costs neither."""
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in check_formats(formats):
        target = Path(f"{stem}.{fmt}")
        with atomic_path(target) as tmp:
            if fmt == "png":
                write_png(fig, tmp, dpi)
            else:
                fig.savefig(tmp, format=fmt, dpi=dpi)
        fig.set_layout_engine("none")  # the positions that the first save computed stay
        out.append(target)
    return out


#: height of one line of a figure's suptitle (12 pt text and its leading), inches
SUPTITLE_LINE_IN = 0.24


def fixed_layout(
    fig: Figure,
    *,
    left: float,
    right: float,
    bottom: float,
    top: float,
    col_gap: float = 0.0,
    row_gap: float = 0.0,
    measure_y: bool = False,
    fit: bool = False,
) -> None:
    """Place the subplot grid of ``fig`` with margins and gaps given in inches (``top`` measured
    to the top of the upper axes, so it holds the suptitle and any axes titles).

    With ``measure_y`` the left margin and the column gap are widened, where needed, to the
    measured width of the y axes (tick labels and label; a log axis spanning less than a decade
    labels its minor ticks, "2×10⁻¹", twice as wide as "10⁻¹"). With ``fit`` a margin is widened
    by what the axes' texts (a 3D axes' tick labels, for example) would leave the figure by. Only
    those texts are laid out, and matplotlib keeps their layout for the draw.

    This replaces the constrained layout for the fixed figures of every run (:func:`plot_errors`,
    :func:`plot_paths`): the constrained solver lays out every text of the figure twice per save,
    which was 40 % of drawing them (docs/design.md). ``tests/viz/test_layout.py`` renders them
    and checks that no text leaves the figure or crosses another axes."""
    width, height = fig.get_size_inches()
    grid = fig.axes[0].get_subplotspec().get_gridspec() if fig.axes else None
    nrows, ncols = grid.get_geometry() if grid is not None else (1, 1)

    def place(left: float, col_gap: float) -> None:  # reads right, bottom and top when called
        ax_w = (width - left - right - (ncols - 1) * col_gap) / ncols
        ax_h = (height - bottom - top - (nrows - 1) * row_gap) / nrows
        fig.subplots_adjust(left=left / width, right=1.0 - right / width, bottom=bottom / height,
                            top=1.0 - top / height, wspace=col_gap / ax_w, hspace=row_gap / ax_h)  # fmt: skip

    fig.set_layout_engine("none")
    place(left, col_gap)
    if measure_y and fig.axes:
        renderer = fig.canvas.get_renderer()
        need = 0.0  # inches from an axes' left edge to the left end of its y axis' texts
        for ax in fig.axes:
            box = ax.yaxis.get_tightbbox(renderer)
            if box is not None:
                need = max(need, (ax.get_window_extent(renderer).x0 - box.x0) / fig.dpi)
        pad = 0.08
        if need + pad > left or need + pad > col_gap:
            left, col_gap = max(left, need + pad), max(col_gap, need + pad)
            place(left, col_gap)
    if fit and fig.axes:
        renderer = fig.canvas.get_renderer()
        box = fig.bbox
        out = [0.0, 0.0, 0.0, 0.0]  # inches beyond the left, right, bottom, top edge
        for ax in fig.axes:
            t = ax.get_tightbbox(renderer)
            out = [max(out[0], (box.x0 - t.x0) / fig.dpi), max(out[1], (t.x1 - box.x1) / fig.dpi),
                   max(out[2], (box.y0 - t.y0) / fig.dpi), max(out[3], (t.y1 - box.y1) / fig.dpi)]  # fmt: skip
        if max(out) > 0.0:
            pad = 0.04
            left += out[0] + pad if out[0] > 0 else 0.0
            right += out[1] + pad if out[1] > 0 else 0.0
            bottom += out[2] + pad if out[2] > 0 else 0.0
            top += out[3] + pad if out[3] > 0 else 0.0
            place(left, col_gap)


def title_lines(fig: Figure) -> int:
    """The number of lines of ``fig``'s suptitle (a fault adds one)."""
    return fig.get_suptitle().count("\n") + 1 if fig.get_suptitle() else 0


def log_y(ax) -> None:
    """A log y axis with minor ticks (and grid lines) at 2 and 5 of each decade only: the same
    reading aid as all eight, at a fraction of matplotlib's tick and text layout time."""
    from matplotlib.ticker import LogLocator

    ax.set_yscale("log")
    ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))


def positive_for_log(y: np.ndarray) -> np.ndarray:
    """y with values that a log axis cannot show (≤ 0, non-finite) replaced by NaN (gaps)."""
    y = np.array(y, dtype=float)
    y[~(np.isfinite(y) & (y > 0))] = np.nan
    return y


def plot_errors(result, path_stem, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Error magnitudes over time per agent (log y): ‖ρ_e‖ (m), ‖ν_e‖ (m/s), ∠R_e (rad), ‖ω_e‖ (rad/s).

    Writes ``<path_stem>.png`` (and ``.pdf`` if ``formats`` asks); returns the paths. A fault time is marked."""
    norms = result.error_norms()
    panels = (
        ("rho_e", r"$\|\rho_e\|$ (m)", "position error"),
        ("nu_e", r"$\|\nu_e\|$ (m/s)", "velocity error"),
        ("att_err", r"$\angle R_e$ (rad)", "attitude error angle"),
        ("omega_e", r"$\|\omega_e\|$ (rad/s)", "angular velocity error"),
    )
    t = np.asarray(result.t, dtype=float)
    names = agent_names(result)
    n = len(names)
    colors = agent_colors(n)
    many = n > LEGEND_MAX_AGENTS
    fig = Figure(figsize=(10, 7))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, (key, ylabel, what) in zip(axes, panels, strict=True):
        y = positive_for_log(norms[key])
        for i in range(n):
            ax.plot(
                *envelope(t, y[:, i]),
                color=colors[i],
                lw=0.7 if many else 1.3,
                label=None if many else names[i],
            )
        if np.isfinite(y).any():
            log_y(ax)
        ax.set_ylabel(ylabel)
        ax.set_title(what, fontsize=10, y=1.0)  # y given: no search for top-side ticks to clear (none here)
        ax.grid(True, which="both", alpha=0.3)
        if result.fault is not None:
            ax.axvline(result.fault["time"], color="red", ls="--", lw=1.0)
    for ax in axes[2:]:
        ax.set_xlabel("t (s)")
    if many:
        axes[0].text(0.98, 0.97, f"{n} agents (colour: agent order)", transform=axes[0].transAxes,
                     ha="right", va="top", fontsize=8)  # fmt: skip
    else:
        axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(figure_title(result, "error magnitudes (cf. thesis Fig. 4.3, 4.5)", fig.get_figwidth()))
    # axes titles (10 pt) over each row; y labels and log tick labels left of each column
    fixed_layout(fig, left=0.75, right=0.12, bottom=0.5, top=0.32 + SUPTITLE_LINE_IN * title_lines(fig),
                 col_gap=0.75, row_gap=0.36, measure_y=True)  # fmt: skip
    return save_figure(fig, path_stem, formats)


def formation_centre(result, t: np.ndarray) -> np.ndarray | None:
    """ρ_f at the times ``t`` (time, 3), or None without a formation; at the recorded times it is
    the result's own (``result.rho_f``, cached where the run was computed)."""
    own = np.asarray(result.t, dtype=float)
    if t.shape == own.shape and np.array_equal(t, own) and hasattr(type(result), "rho_f"):
        return result.rho_f
    formation = getattr(result.scenario, "formation", None)
    rho_f = getattr(formation, "rho_f", None)
    if rho_f is None or not callable(rho_f):
        return None
    try:
        return np.array([rho_f(float(tk)) for tk in t], dtype=float).reshape(len(t), 3)
    except Exception:
        return None


def enu(p: np.ndarray):
    """NED (x north, y east, z down) → display axes (east, north, up = −z): a right-handed picture."""
    return p[..., 1], p[..., 0], -p[..., 2]


def plot_paths(result, path_stem, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """3D paths: formation centre ρ_f (grey, dotted), references ρ_ir (dashed) and vehicles ρ_i
    (solid, start ○, end ×) per agent. NED is shown as east, north, up (z inverted).

    Writes ``<path_stem>.png`` (and ``.pdf`` if ``formats`` asks); returns the paths."""
    t = np.asarray(result.t, dtype=float)
    rho = np.asarray(result.rho, dtype=float)
    rho_r = np.asarray(result.rho_r, dtype=float)
    names = agent_names(result)
    n = len(names)
    colors = agent_colors(n)
    many = n > LEGEND_MAX_AGENTS
    fig = Figure(figsize=(8, 7))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    centre = formation_centre(result, t)
    if centre is not None:
        ax.plot(*enu(path(centre)), color="0.5", ls=":", lw=1.2, label=r"formation $\rho_f$")
    lw = 0.7 if many else 1.3
    for i in range(n):
        c = colors[i]
        first = i == 0
        ref_label = (
            r"references $\rho_{ir}$" if many and first else (None if many else rf"{names[i]} $\rho_r$")
        )
        veh_label = r"vehicles $\rho_i$" if many and first else (None if many else rf"{names[i]} $\rho$")
        dark = tuple(0.55 * x for x in c[:3])  # the reference in a darker shade, drawn over the vehicle
        ax.plot(*enu(path(rho[:, i])), color=c, ls="-", lw=lw + 0.8, alpha=0.6, label=veh_label)
        ax.plot(*enu(path(rho_r[:, i])), color=dark, ls="--", lw=lw, label=ref_label)
        if len(t):
            ax.scatter(*enu(rho[0, i]), color=c, marker="o", s=18)
            ax.scatter(*enu(rho[-1, i]), color=c, marker="x", s=24)
    ax.set_xlabel(r"east $\rho_y$ (m)")
    ax.set_ylabel(r"north $\rho_x$ (m)")
    ax.set_zlabel(r"up $-\rho_z$ (m)")
    try:
        ax.set_aspect("equal")
    except (NotImplementedError, ValueError):  # older matplotlib: keep the automatic box
        pass
    ax.legend(loc="upper left", fontsize=8)
    what = "spatial paths (NED shown as east, north, up; cf. thesis Fig. 4.4)"
    fig.suptitle(figure_title(result, what, fig.get_figwidth()))
    # a 3D axes draws its labels inside its own box: only the suptitle needs room
    fixed_layout(fig, left=0.68, right=0.68, bottom=0.08, top=0.06 + SUPTITLE_LINE_IN * title_lines(fig),
                 fit=True)  # fmt: skip
    return save_figure(fig, path_stem, formats)
