"""``fleetform plot RESULT``: the figures (and an animation) of a saved result."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import (
    EXIT_OK,
    RESULT_HELP,
    figure_formats,
    file_target,
    load_result,
    pdf_argument,
    remove_stale_figures,
)

HELP = "write the figures (and an animation) of a saved result"
DESCRIPTION = (
    "Write the figures of a saved result (PNG, with --pdf also PDF): error norms and paths, and for a fleet "
    "the thesis's Figures 4.3-4.7 (for unicycles errors, paths and wheel forces); with --animate FILE.gif "
    "(or .mp4 with ffmpeg) an animation (3D, or in the plane for unicycles)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=RESULT_HELP)
    p.add_argument(
        "--out", metavar="DIR", default=None, help="where to write the figures (default: beside RESULT)"
    )
    p.add_argument(
        "--animate", metavar="FILE", default=None,
        help="also write an animation of the run (3D; unicycles in the plane): FILE.gif, or FILE.mp4 where ffmpeg is available",
    )  # fmt: skip
    p.add_argument(
        "--fps", type=float, default=20.0, help="animation frames per second (default: %(default)s)"
    )
    p.add_argument(
        "--frames", type=int, default=300, metavar="N",
        help="most animation frames, at evenly spread samples, first and last included (default: %(default)s)",
    )  # fmt: skip
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    pdf_argument(p)


def handler(args: argparse.Namespace) -> int:
    if args.animate and args.frames < 1:
        from ..errors import ParameterError

        raise ParameterError(f"--frames: must be a whole number of frames ≥ 1, got {args.frames}")
    file_target(args.animate, "--animate", "fleet.gif")
    path, result = load_result(args.result)
    out = Path(args.out) if args.out else path.parent
    if args.animate:
        from ..viz.animate import _check

        # a bad suffix, --fps or a missing ffmpeg fails before any work
        _check(Path(args.animate), args.fps, args.frames)
    files = result.plot(out, formats=figure_formats(args.pdf))
    stale = remove_stale_figures(out, files)
    if args.animate:
        files.append(result.animate(args.animate, fps=args.fps, max_frames=args.frames))
    if not args.quiet:
        print(f"wrote {len(files)} files: " + ", ".join(str(f) for f in files))
        if stale:
            print(f"removed the earlier figures this result does not make: {', '.join(stale)}")
    return EXIT_OK
