"""3D animation of a run: :func:`animate` writes a GIF (Pillow) or an MP4 (ffmpeg).

Each frame shows, in NED drawn as east, north, up (altitude −z upward, as in
:mod:`fleetform.viz.plots`):

- every agent at ρ_i (●) with its body axes b1 (red), b2 (green) from R_i (arms of length
  ``arm``) and its thrust direction −b3 (the thrust acts along −e3 of B), drawn in the agent's
  colour with length ``arm · f_i / (m_i g)`` (one arm at hover thrust);
- its reference ρ_i,r (×) and a trail of ρ_i over the last ``trail`` seconds;
- segments between coupled agents (none for law "none");
- the formation frame: its origin ρ_f(t) (◆), its axes R_f e1, e2, e3 (grey, 1.5 ``arm``) and the
  whole path ρ_f (dotted);
- the time in the title.

Artists carry a ``gid``: ``agent:<name>``, ``ref:<name>``, ``trail:<name>``, ``thrust:<name>``,
``b1``, ``b2``, ``edges``, ``rho_f``, ``frame_axes``, ``rho_f_path``.

A :class:`~fleetform.unicycle.result.UnicycleResult` is animated in the plane instead (2D axes
with the thesis's axes, x to the right and y up, equal scale): every robot at ρ_i (●), its body
(a pentagon pointing along the heading φ_i, ``arm`` long), its heading arrow (length ``arm``), its
two wheels (at ±0.75 ``arm`` across the body, drawn red while a wheel force is clipped at its
limit), its reference ρ_i,r (×) with the reference heading φ_i,r (a thin segment), the trail,
the faint reference path, the coupling edges and the formation frame (ρ_f ◆, R_f e1, R_f e2 from
φ_f, and the path of ρ_f). Extra gids: ``body:<name>``, ``heading:<name>``, ``wheels:<name>``,
``ref_heading:<name>``, ``ref_path:<name>``.

At most ``max_frames`` frames, at evenly spread samples of the recorded run (first and last
included), are played at ``fps``. The file is written atomically: frames go to a temporary file
with the same suffix in the same directory, which then replaces ``path`` (:func:`os.replace`); an
error or interruption leaves ``path`` as it was.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._atomic import atomic_path
from ..errors import ParameterError
from .fleet import _equal_box, coupled_pairs, snapshot_indices
from .plots import agent_colors, agent_names, enu, formation_centre

__all__ = ["SUFFIXES", "animate", "frame_indices"]

#: file suffix → matplotlib writer name
SUFFIXES = {".gif": "pillow", ".mp4": "ffmpeg"}


def frame_indices(nt: int, max_frames: int) -> np.ndarray:
    """Sample indices of the frames: all ``nt`` samples if there are at most ``max_frames``, else
    ``max_frames`` of them spread evenly (first and last included)."""
    return snapshot_indices(nt, max_frames)


def _check(path: Path, fps, max_frames) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ParameterError(
            f"animate: path {str(path)!r}: unknown suffix {path.suffix!r}; use .gif (Pillow) or .mp4 (ffmpeg)"
        )
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ParameterError(f"animate: fps must be a positive number, got {fps!r}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int | np.integer) or max_frames < 1:
        raise ParameterError(f"animate: max_frames must be an integer ≥ 1, got {max_frames!r}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ParameterError(
            f"animate: path {str(path)!r}: writing .mp4 needs ffmpeg, which matplotlib cannot find "
            "(install ffmpeg or set matplotlib.rcParams['animation.ffmpeg_path']); or write a .gif"
        )
    return suffix


def _writer(suffix: str, fps: float):
    if suffix == ".mp4":
        return animation.FFMpegWriter(fps=fps, codec="h264")
    return animation.PillowWriter(fps=fps)


def _write_frames(fig, draw, frames, path: Path, suffix: str, fps, dpi) -> Path:
    """Draw each frame with ``draw(k)`` and write the movie to ``path`` atomically."""
    with atomic_path(path, suffix) as tmp:  # the writer picks its format from the suffix
        writer = _writer(suffix, float(fps))
        with writer.saving(fig, str(tmp), dpi):
            for k in frames:
                draw(int(k))
                writer.grab_frame()
    return path


def _rotations_f(result, t: np.ndarray) -> np.ndarray | None:
    """R_f(t) = exp(ψ(t) S(a)) per sample (Rodrigues), or None if the scenario has no formation."""
    formation = getattr(result.scenario, "formation", None)
    psi = getattr(formation, "psi", None)
    if psi is None or not callable(psi):
        return None
    a = np.asarray(getattr(formation, "axis", (0.0, 0.0, 1.0)), dtype=float)
    a = a / np.linalg.norm(a)
    ang = np.array([float(np.asarray(psi(float(tk))).reshape(-1)[0]) for tk in t])
    S = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    s, c = np.sin(ang)[:, None, None], np.cos(ang)[:, None, None]
    return np.eye(3) + s * S + (1.0 - c) * (S @ S)


def _hover_thrust(result, n: int) -> np.ndarray:
    agents = getattr(result.scenario, "agents", None) or ()
    out = np.full(n, np.nan)
    for i, a in enumerate(agents[:n]):
        p = getattr(a, "params", None)
        if p is not None and hasattr(p, "mass") and hasattr(p, "g"):
            out[i] = float(p.mass) * float(p.g)
    if np.isnan(out).any():
        f = np.asarray(result.f, dtype=float)
        fallback = np.nanmedian(f) if np.isfinite(f).any() else 1.0
        out[np.isnan(out)] = fallback if fallback > 0 else 1.0
    return out


def _default_arm(rho: np.ndarray, rho_r: np.ndarray) -> float:
    pts = np.concatenate([rho.reshape(-1, 3), rho_r.reshape(-1, 3)])
    pts = pts[np.isfinite(pts).all(axis=1)]
    extent = float((pts.max(axis=0) - pts.min(axis=0)).max()) if len(pts) else 1.0
    arm = 0.05 * extent if extent > 0 else 0.2
    n = rho_r.shape[1]
    if n >= 2 and rho_r.shape[0]:
        d = np.linalg.norm(rho_r[0][:, None] - rho_r[0][None], axis=-1)[np.triu_indices(n, 1)]
        d = d[np.isfinite(d) & (d > 0)]
        if d.size:
            arm = min(arm, 0.4 * float(d.min()))
    return arm


def _seg(p: np.ndarray, q: np.ndarray):
    """Display coordinates of segments from rows of p to rows of q (NaN-separated), for set_data_3d."""
    pts = np.full((3 * len(p), 3), np.nan)
    pts[0::3] = p
    pts[1::3] = q
    return enu(pts)


def _is_unicycle(result) -> bool:
    return getattr(result, "vehicle", "quadrotor") == "unicycle"


def _planar_box(ax, refs: list[np.ndarray], robots: np.ndarray, pad: float) -> None:
    """Equal-scale limits around the references and the formation centre, widened by the robots
    that stay within ten times that box of it (a diverging robot does not shrink the picture)."""
    pts = np.concatenate([np.asarray(a, dtype=float).reshape(-1, 2) for a in refs])
    pts = pts[np.isfinite(pts).all(axis=1)]
    rob = np.asarray(robots, dtype=float).reshape(-1, 2)
    rob = rob[np.isfinite(rob).all(axis=1)]
    if len(pts):
        c, r = 0.5 * (pts.min(axis=0) + pts.max(axis=0)), max(0.5, float(np.ptp(pts, axis=0).max()) / 2)
        rob = rob[np.abs(rob - c).max(axis=1) <= 10 * r]
    pts = np.concatenate([pts, rob]) if len(rob) else pts
    if not len(pts):
        return
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = 0.5 * max(float((hi - lo).max()), 1e-9) * (1.0 + 2.0 * pad)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")


def _planar_pairs(result) -> list[tuple[int, int]]:
    """The coupled robot pairs (k̃_ρ > 0 or k̃_ν > 0), none for law "none"."""
    from ..coupling.graph import edge_pairs

    c = result.scenario.coupling
    if c.law == "none":
        return []
    return [(i, j) for i, j, kr, kn in edge_pairs(c, result.names) if kr > 0.0 or kn > 0.0]


def _segments2(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y of planar segments from rows of p to rows of q, NaN-separated, for set_data."""
    pts = np.full((3 * len(p), 2), np.nan)
    pts[0::3] = p
    pts[1::3] = q
    return pts[:, 0], pts[:, 1]


#: the robot's outline in body coordinates (units of ``arm``): a pentagon pointing along body x
BODY = np.array([(-0.8, -0.6), (0.5, -0.6), (0.95, 0.0), (0.5, 0.6), (-0.8, 0.6), (-0.8, -0.6)])


def _animate_unicycle(result, path: Path, suffix: str, fps, frames, trail, dpi, figsize, arm) -> Path:
    t = np.asarray(result.t, dtype=float)
    rho = np.asarray(result.rho, dtype=float)
    rho_r = np.asarray(result.rho_r, dtype=float)
    phi = np.asarray(result.phi, dtype=float)
    phi_r = np.asarray(result.phi_r, dtype=float)
    sat = np.asarray(result.wheel_saturated, dtype=float) > 0
    rho_f = np.asarray(result.rho_f, dtype=float)
    phi_f = np.asarray(result.phi_f, dtype=float)
    names = list(result.names)
    n = len(names)
    colors = agent_colors(n)
    if arm is None:
        pad3 = np.zeros((*rho.shape[:2], 1))
        arm = _default_arm(np.concatenate([rho, pad3], -1), np.concatenate([rho_r, pad3], -1))
    arm = float(arm)
    pairs = _planar_pairs(result)
    ii = np.array([p[0] for p in pairs], dtype=int)
    jj = np.array([p[1] for p in pairs], dtype=int)

    if suffix == ".mp4":  # h264 needs even frame sizes
        figsize = tuple(max(2, 2 * round(s * dpi / 2)) / dpi for s in figsize)
    fig = Figure(figsize=figsize)  # fixed margins: a layout engine would rerun on every frame
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.12, 0.09, 0.84, 0.8))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    _planar_box(ax, [rho_r, rho_f], rho, pad=0.05 + arm / 10)
    ax.plot(rho_f[:, 0], rho_f[:, 1], color="0.6", ls=":", lw=1.0, gid="rho_f_path")
    for i, nm in enumerate(names):
        dark = tuple(0.55 * v for v in colors[i][:3])
        ax.plot(rho_r[:, i, 0], rho_r[:, i, 1], color=dark, ls="--", lw=0.6, alpha=0.5, gid=f"ref_path:{nm}")
    empty = (np.full(1, np.nan),) * 2

    def line(style, gid, **kw):
        return ax.plot(*empty, style, gid=gid, **kw)[0]

    def per_robot(style, kind, **kw):
        return [line(style, f"{kind}:{nm}", color=c, **kw) for nm, c in zip(names, colors, strict=True)]

    trails = per_robot("-", "trail", lw=1.0, alpha=0.7)
    body = per_robot("-", "body", lw=1.3)
    heading = per_robot("-", "heading", lw=2.0)
    wheels = [line("-", f"wheels:{nm}", color="0.15", lw=3.0) for nm in names]
    agent = per_robot("o", "agent", ms=4)
    ref = [
        line("x", f"ref:{nm}", color=tuple(0.55 * v for v in c[:3]), ms=6)
        for nm, c in zip(names, colors, strict=True)
    ]
    ref_heading = [line("-", f"ref_heading:{nm}", color=tuple(0.55 * v for v in c[:3]), lw=0.8)
                   for nm, c in zip(names, colors, strict=True)]  # fmt: skip
    edges = line("-", "edges", color="k", lw=0.7, alpha=0.5)
    f_origin = line("D", "rho_f", color="0.35", ms=4)
    f_axes = line("-", "frame_axes", color="0.45", lw=1.0)
    title = str(getattr(result.scenario, "name", "custom"))

    def draw(k: int) -> None:
        p = rho[k]
        h = np.stack([np.cos(phi[k]), np.sin(phi[k])], axis=-1)  # R(φ) e1
        lat = np.stack([-h[:, 1], h[:, 0]], axis=-1)  # R(φ) e2
        for i in range(n):
            lo = int(np.searchsorted(t, t[k] - trail, side="left"))
            trails[i].set_data(rho[lo : k + 1, i, 0], rho[lo : k + 1, i, 1])
            outline = p[i] + arm * (BODY[:, :1] * h[i] + BODY[:, 1:] * lat[i])
            body[i].set_data(outline[:, 0], outline[:, 1])
            heading[i].set_data(*_segments2(p[i : i + 1], (p[i] + arm * h[i])[None]))
            side = arm * np.array([[0.75], [-0.75]]) * lat[i]  # left wheel at +y of B, right at −y of B
            wheels[i].set_data(*_segments2(p[i] + side - 0.4 * arm * h[i], p[i] + side + 0.4 * arm * h[i]))
            wheels[i].set_color("tab:red" if sat[k, i] else "0.15")
            agent[i].set_data(p[i : i + 1, 0], p[i : i + 1, 1])
            ref[i].set_data(rho_r[k, i : i + 1, 0], rho_r[k, i : i + 1, 1])
            hr = np.array([np.cos(phi_r[k, i]), np.sin(phi_r[k, i])])
            ref_heading[i].set_data(*_segments2(rho_r[k, i : i + 1], (rho_r[k, i] + 0.8 * arm * hr)[None]))
        if len(pairs):
            edges.set_data(*_segments2(p[ii], p[jj]))
        o = rho_f[k]
        f_origin.set_data(o[:1], o[1:2])
        c, s = np.cos(phi_f[k]), np.sin(phi_f[k])
        axes = 1.5 * arm * np.array([[c, s], [-s, c]])  # R_f e1, R_f e2
        f_axes.set_data(*_segments2(np.repeat(o[None], 2, axis=0), o + axes))
        fig.suptitle(f"{title}: t = {t[k]:.2f} s", fontsize=11)

    return _write_frames(fig, draw, frames, path, suffix, fps, dpi)


def animate(result, path, fps: float = 20, max_frames: int = 300, *, trail: float = 2.0, dpi: int = 100,
            figsize: tuple[float, float] = (7.0, 6.0), arm: float | None = None) -> Path:  # fmt: skip
    """Write a 3D animation of ``result`` to ``path`` (``.gif`` with Pillow, ``.mp4`` with ffmpeg).

    ``fps``: frames per second of the file; ``max_frames``: most frames (evenly spread samples);
    ``trail``: seconds of path behind each agent; ``dpi``, ``figsize``: frame size (an MP4's is
    rounded to even pixels); ``arm``: length (m) of the drawn body axes (default from the size of
    the scene and the spacing of the references). Raises ParameterError for an unknown suffix, for
    ``.mp4`` without ffmpeg and for bad ``fps``/``max_frames``, before any work. Creates the parent
    directory; returns ``path``. A UnicycleResult is drawn in the plane (see the module doc)."""
    path = Path(path)
    suffix = _check(path, fps, max_frames)
    t = np.asarray(result.t, dtype=float)
    frames = frame_indices(len(t), int(max_frames))
    if not len(frames):
        raise ParameterError("animate: the result has no samples to animate")
    if _is_unicycle(result):
        return _animate_unicycle(result, path, suffix, fps, frames, trail, dpi, figsize, arm)
    rho = np.asarray(result.rho, dtype=float)
    rho_r = np.asarray(result.rho_r, dtype=float)
    R = np.asarray(result.R, dtype=float)
    f = np.asarray(result.f, dtype=float)
    names = agent_names(result)
    n = len(names)
    colors = agent_colors(n)
    arm = float(arm) if arm is not None else _default_arm(rho, rho_r)
    hover = _hover_thrust(result, n)
    centre = formation_centre(result, t)
    Rf = _rotations_f(result, t) if centre is not None else None
    pairs = coupled_pairs(result)
    title = str(getattr(result.scenario, "name", "custom"))

    if suffix == ".mp4":  # h264 needs even frame sizes
        figsize = tuple(max(2, 2 * round(s * dpi / 2)) / dpi for s in figsize)
    fig = Figure(figsize=figsize)  # fixed margins: a layout engine would rerun on every frame
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.94, 0.9), projection="3d")
    ax.set_xlabel(r"east $\rho_y$ (m)")
    ax.set_ylabel(r"north $\rho_x$ (m)")
    ax.set_zlabel(r"altitude $-\rho_z$ (m)")
    _equal_box(ax, [rho, rho_r] + ([centre] if centre is not None else []), pad=0.05 + arm / 10)
    if centre is not None:
        ax.plot(*enu(centre), color="0.6", ls=":", lw=1.0, gid="rho_f_path")
    empty = (np.full(1, np.nan),) * 3

    def line(style, gid, **kw):
        return ax.plot(*empty, style, gid=gid, **kw)[0]

    agent = [line("o", f"agent:{nm}", color=c, ms=5) for nm, c in zip(names, colors, strict=True)]
    ref = [
        line("x", f"ref:{nm}", color=tuple(0.55 * v for v in c[:3]), ms=6)
        for nm, c in zip(names, colors, strict=True)
    ]
    trails = [
        line("-", f"trail:{nm}", color=c, lw=1.0, alpha=0.7) for nm, c in zip(names, colors, strict=True)
    ]
    thrust = [line("-", f"thrust:{nm}", color=c, lw=2.0) for nm, c in zip(names, colors, strict=True)]
    b1 = line("-", "b1", color="tab:red", lw=1.2)
    b2 = line("-", "b2", color="tab:green", lw=1.2)
    edges = line("-", "edges", color="k", lw=0.7, alpha=0.5)
    f_origin = line("D", "rho_f", color="0.35", ms=4)
    f_axes = line("-", "frame_axes", color="0.45", lw=1.0)
    ii = np.array([p[0] for p in pairs], dtype=int)
    jj = np.array([p[1] for p in pairs], dtype=int)

    def draw(k: int) -> None:
        p = rho[k]
        for i in range(n):
            agent[i].set_data_3d(*enu(p[i : i + 1]))
            ref[i].set_data_3d(*enu(rho_r[k, i : i + 1]))
            lo = int(np.searchsorted(t, t[k] - trail, side="left"))
            trails[i].set_data_3d(*enu(rho[lo : k + 1, i]))
            tip = p[i] - R[k, i, :, 2] * arm * f[k, i] / hover[i]  # thrust along −b3
            thrust[i].set_data_3d(*_seg(p[i : i + 1], tip[None]))
        b1.set_data_3d(*_seg(p, p + arm * R[k, :, :, 0]))
        b2.set_data_3d(*_seg(p, p + arm * R[k, :, :, 1]))
        if len(pairs):
            edges.set_data_3d(*_seg(p[ii], p[jj]))
        if centre is not None:
            f_origin.set_data_3d(*enu(centre[k : k + 1]))
            if Rf is not None:
                o = np.repeat(centre[k : k + 1], 3, axis=0)
                f_axes.set_data_3d(*_seg(o, o + 1.5 * arm * Rf[k].T))
        fig.suptitle(f"{title}: t = {t[k]:.2f} s", fontsize=11)

    return _write_frames(fig, draw, frames, path, suffix, fps, dpi)
