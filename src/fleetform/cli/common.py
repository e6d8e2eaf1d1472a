"""Helpers shared by the commands of :mod:`fleetform.cli`: exit codes, the :class:`Command` record,
the ``--set`` option, loading a scenario or a saved result, the progress bar and run-and-write.

Nothing here prints except the progress bar (on a terminal's stderr); the commands print.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .._interrupt import checkpoint

__all__ = [
    "EXIT_FAILURE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "RESULT_HELP",
    "SCENARIO_HELP",
    "Command",
    "Progress",
    "check_any",
    "figure_formats",
    "figure_process",
    "load_result",
    "load_scenario",
    "naming_file",
    "one_line",
    "pdf_argument",
    "file_target",
    "remove_stale_figures",
    "run_and_write",
    "set_argument",
]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, one-line help, an option builder and a handler returning an exit code."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]
    description: str | None = None


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (its type name when it has none)."""
    msg = " ".join(str(exc).split())
    return msg or type(exc).__name__


SCENARIO_HELP = (
    "a shipped scenario (see 'fleetform scenarios') or a scenario file (.toml, docs/scenario-files.md)"
)

RESULT_HELP = "a result file written by 'fleetform run' (result.nc), or the directory holding it"


#: the --set examples of run and check (one scenario)
SET_EXAMPLES = "e.g. integration.duration=2.0, agents.uav1.params.mass=1.2 or agents.*.gains.k_rho=0.8"
#: the --set examples of demo: valid for every shipped study (unicycles have no uav1, and a heavier
#: uav1 cannot hover on appendix-a-saturation's rotors; a test applies each to every study)
EVERY_STUDY_SET_EXAMPLES = "e.g. integration.duration=2.0 or agents.*.gains.k_rho=0.8, applied to every study"


def set_argument(p: argparse.ArgumentParser, examples: str = SET_EXAMPLES) -> None:
    """The repeatable ``--set KEY=VALUE`` override of scenario fields; ``examples`` for its help."""
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help=f"override a scenario field by its dotted key, {examples} (repeatable)",
    )  # fmt: skip


def pdf_argument(p: argparse.ArgumentParser) -> None:
    """``--pdf``: also write every figure as PDF (vector, for papers); PNG alone otherwise."""
    p.add_argument(
        "--pdf", action="store_true",
        help="also write every figure as PDF (vector, for papers; PNG alone by default)",
    )  # fmt: skip


def station_process_arguments(p: argparse.ArgumentParser, to_port: bool = False) -> None:
    """The options shared by ``vehicle``, ``station`` and ``locate`` (docs/station.md); ``to_port``:
    also ``--to-port`` (where a vehicle or the localization sends to the station)."""
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario or a scenario file")
    p.add_argument("--keys", default="keys", metavar="DIR", help="key directory (default: %(default)s)")
    p.add_argument(
        "--state", default=None, metavar="DIR", help="where the signing stream time stamps persist"
    )
    p.add_argument("--record", default=None, metavar="FILE.npz", help="write what this process saw")
    p.add_argument(
        "--now", action="store_true", help="start at once instead of waiting for 'start T' on stdin"
    )
    if to_port:
        p.add_argument(
            "--to-port", type=int, default=None, help="station (or relay) UDP port (default: network.port)"
        )


def load_scenario(name: str, assignments: Sequence[str]):
    """A shipped scenario by name, or a scenario file (a path, ``.toml``), with --set applied."""
    from ..api import load

    return load(name, assignments)


def check_any(sc) -> dict:
    """The checks of the scenario's vehicle kind (quadrotor or unicycle); returns the analysis."""
    from ..api import check

    return check(sc)


@contextlib.contextmanager
def naming_file(name: str):
    """Bad input found by the checks of a scenario file is reported as ``FILE: …``."""
    from ..errors import ParameterError
    from ..scenarios.catalog import scenario_path

    path = scenario_path(name)
    try:
        yield
    except ParameterError as exc:
        if path is None:
            raise
        raise ParameterError(f"{path}: {one_line(exc)}") from None


class Progress:
    """A tqdm bar over simulated steps, on stderr, shown only when stderr is a terminal."""

    def __init__(self, label: str, quiet: bool):
        self.label = label
        self.quiet = quiet
        self.bar = None

    def __call__(self, done: int, total: int) -> None:
        checkpoint()  # between chunks: a Ctrl-C swallowed while compiling stops the run here
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.label, unit="step", unit_scale=True, leave=False,
                            disable=None, file=sys.stderr)  # fmt: skip
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _snapshot(out: Path) -> dict[str, int]:
    """name → mtime (ns) of the plain files in ``out``."""
    try:
        return {e.name: e.stat().st_mtime_ns for e in os.scandir(out) if e.is_file(follow_symlinks=False)}
    except FileNotFoundError:
        return {}


@contextlib.contextmanager
def output_folder(out: Path):
    """Hold ``out`` for one run: create it, lock it (a second run into it fails at once, exit 1),
    remove the temporaries that a killed run left there. On Ctrl-C, raise
    :class:`~fleetform.errors.Interrupted` saying exactly which files were written (or that
    nothing was, in which case a folder this run created is removed again)."""
    from .._atomic import locked_folder, remove_stale_temporaries
    from ..errors import Interrupted

    created = not out.exists()
    with locked_folder(out):
        remove_stale_temporaries(out)
        before = _snapshot(out)
        try:
            yield out
            checkpoint()  # a Ctrl-C swallowed during the run is reported here, with what was written
        except BaseException as exc:
            after = _snapshot(out)
            if created and not after:  # nothing written: leave no empty folder behind
                with contextlib.suppress(OSError):
                    out.rmdir()
            if not isinstance(exc, KeyboardInterrupt):
                raise
            written = sorted(n for n, m in after.items() if before.get(n) != m)
            if not written:
                raise Interrupted("interrupted; nothing was written") from None
            raise Interrupted(f"interrupted; wrote {len(written)} files into {out}/ before stopping: "
                              f"{', '.join(written)} (an incomplete set)") from None  # fmt: skip


def figure_formats(pdf: bool) -> tuple[str, ...]:
    """The formats of a command's figures: PNG, and PDF with ``--pdf``."""
    return ("png", "pdf") if pdf else ("png",)


def figure_process(pdf: bool = False):
    """A second process (:class:`fleetform._beside.Beside`) that warms matplotlib up (imported
    there, not here) until it is handed a run's figures; ``pdf``: the PDF backend as well."""
    from .._beside import Beside  # on use: multiprocessing is not every command's start-up

    return Beside("fleetform.viz.warm:warm_up_pdf" if pdf else "fleetform.viz.warm:warm_up")


def file_target(value, option: str, example: str) -> Path | None:
    """``value`` (an option's FILE, or None) as a Path; a ParameterError (exit 2) naming it where
    it is an existing directory (the atomic writer would otherwise fail on its temporary file's
    name). ``example``: the file name the message suggests inside it."""
    from ..errors import ParameterError

    if value is None:
        return None
    path = Path(value)
    if path.is_dir():
        raise ParameterError(f"{option} {value}: is a directory; give a file name, e.g. {path / example}")
    return path


def require_storable(sc) -> None:
    """Raise a one-line ParameterError where ``sc`` cannot be written as a scenario file: its
    result.nc would lack the scenario (``scenario_toml`` empty), and ``fleetform plot``, ``report``
    and ``export`` of it would fail after the run."""
    from ..errors import ParameterError
    from ..scenarios.files import dumps

    try:
        dumps(sc)
    except ParameterError as exc:
        raise ParameterError(
            f"{sc.name}: cannot be stored with its result (plot, report and export need it): {one_line(exc)}"
        ) from None


#: every file name that the figure writer (:func:`fleetform.viz.figures.plot_result`: errors,
#: paths, a fleet's ``fleet-<kind>`` of :data:`fleetform.viz.fleet.FLEET_FIGURES`, a measured
#: run's estimation and measured-positions, a unicycle's wheels) may write, in PNG or PDF; listed
#: here, not imported, so that a run's own process never loads matplotlib (a test compares them)
FIGURE_FILES = frozenset(
    f"{stem}.{fmt}"
    for stem in (
        "errors",
        "paths",
        "wheels",
        "estimation",
        "measured-positions",
        "fleet-error-magnitudes",
        "fleet-paths",
        "fleet-tracking-coupling",
    )  # fmt: skip
    for fmt in ("png", "pdf")
)


def remove_stale_figures(out: Path, written) -> list[str]:
    """Remove the figures an earlier run left in ``out`` that this one did not write (e.g. a
    fleet's ``fleet-*.png`` beside a single agent's new result, or PDFs of a ``--pdf`` run): only
    files named as the figure writer names its files (:data:`FIGURE_FILES`),
    never another file. Returns the names removed, sorted."""
    keep = {Path(f).name for f in written}
    removed = []
    for name in sorted(FIGURE_FILES - keep):
        p = out / name
        if p.is_file() and not p.is_symlink():
            p.unlink()
            removed.append(name)
    return removed


def run_and_write(sc, out: Path, quiet: bool = False, pdf: bool = False, figures=None, stale=None):
    """Run ``sc`` and write result.nc and the figures (PNG; with ``pdf`` also PDF) into ``out``;
    returns (result, files).

    ``figures``: a :func:`figure_process` started earlier (``fleetform run`` forks it before it
    loads the scenario, so that it is warm when the run ends); else one is started here. Either way
    it is stopped before this returns. The folder is held for the whole run (:func:`output_folder`).
    A faulted run is written as well (the partial result up to the fault). Unless ``quiet``, a
    progress bar is shown on a terminal. Figures of an earlier run that this one did not write
    are removed (:func:`remove_stale_figures`); their names are appended to ``stale`` if given."""
    import functools

    from ..sim.loop import run

    require_storable(sc)  # before the run: plot, report and export read the scenario from result.nc
    with output_folder(out):
        figures = figure_process(pdf) if figures is None else figures
        try:
            bar = Progress(sc.name, quiet)
            try:
                result = run(sc, progress=bar)
            finally:
                bar.close()
            formats = figure_formats(pdf)
            getattr(result, "rho_f", None)  # ρ_f computed here (numba loaded) and pickled with the result
            figures.start(functools.partial(result.plot, formats=formats), out)  # drawn there meanwhile
            data, report = result.to_netcdf(out / "result.nc"), result.report(out / "report.html")
            files = [data, *figures.join(), report]
            removed = remove_stale_figures(out, files)
            if stale is not None:
                stale.extend(removed)
        finally:
            figures.stop()  # interrupted or failed: the figure process is stopped before the folder is read
        return result, files


def _result_path(source: str) -> Path:
    from ..errors import ParameterError

    path = Path(source)
    if path.is_dir():
        path = path / "result.nc"
    if not path.is_file():
        raise ParameterError(
            f"result: no such file {str(path)!r} (expected a result.nc written by 'fleetform run')"
        )
    return path


def load_result(source: str, dataset_ok: bool = False):
    """(path, result) of a saved run: a SimResult, or a UnicycleResult for a unicycle file. With
    ``dataset_ok`` a unicycle file of an older fleetform (without the packed trace it is rebuilt
    from) comes back as its xarray Dataset (all that export needs)."""
    from ..errors import ParameterError
    from ..sim.dataset import load_netcdf
    from ..vehicles.kind import kind

    path = _result_path(source)
    try:
        ds = load_netcdf(path)
        if dataset_ok and "raw_X" not in ds:  # an older file without the packed arrays: export reads it
            return path, ds
        vehicle = kind(str(ds.attrs.get("vehicle", "quadrotor")))
        return path, vehicle.result_type.from_dataset(ds, f"result: {str(path)!r}")
    except ParameterError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise ParameterError(f"result: cannot read {str(path)!r}: {one_line(exc)}") from None
