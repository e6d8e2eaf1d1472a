"""``fleetform demo``: run every shipped scenario and write a report (Markdown and HTML).

The report's text is built by :mod:`fleetform.viz.demo_report`; this module only plans, runs and
writes."""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from .common import (
    EVERY_STUDY_SET_EXAMPLES,
    EXIT_FAILURE,
    EXIT_OK,
    check_any,
    one_line,
    pdf_argument,
    run_and_write,
    set_argument,
)

HELP = "run every shipped scenario and write a report"

#: the demo's record interval (s): a result for people, not a study's raw data (see docs/design.md).
#: With MIN_SAMPLES every run keeps ≥ 400 samples: ≤ 2.5 px apart on a 1000 px wide figure
RECORD_DT = 0.1
#: a study records at most about this many samples × agents (a 200-agent, 120 s run: every 0.6 s)
AGENT_SAMPLES = 40_000
#: but a short run keeps at least this many samples (a 6 s run: every 15 ms)
MIN_SAMPLES = 400

DESCRIPTION = (
    "Run every shipped scenario into DIR/<name>/ and write DIR/report.md with each "
    "scenario's description, final errors, fault and figures. The demo records at most every "
    f"{RECORD_DT} s (--record-dt; 0 keeps each scenario's own record_every, as 'fleetform run' does; "
    f"a run shorter than {MIN_SAMPLES} such samples finer, a fleet coarser, to about "
    f"{AGENT_SAMPLES} samples × agents; a measured run at the control instants nearest below that). "
    "Exit 1 if any run faulted."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", metavar="DIR", default="demo-output", help="output directory (default: %(default)s)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.add_argument(
        "--record-dt", metavar="S", type=float, default=RECORD_DT,
        help="record at most every S seconds, a large fleet coarser (default: %(default)s; "
        "0: each scenario's own record_every)",
    )  # fmt: skip
    pdf_argument(p)
    set_argument(p, EVERY_STUDY_SET_EXAMPLES)


def demo_record_every(sc, record_dt: float) -> int:
    """The record_every of ``sc`` in the demo: its own, raised to the steps of ``record_dt`` (or of
    duration / :data:`MIN_SAMPLES` where that is shorter) and to those that keep samples × agents
    near :data:`AGENT_SAMPLES`; never lowered; ``record_dt`` ≤ 0 keeps its own."""
    integ = sc.integration
    own = int(integ.record_every)
    if not record_dt > 0.0:
        return own
    n = len(getattr(sc, "agents", ())) or 1
    duration = float(integ.duration)
    interval = max(min(float(record_dt), duration / MIN_SAMPLES), duration * n / AGENT_SAMPLES)
    return max(own, int(round(interval / float(integ.dt))))


def _demo_interval(sc, record_dt: float):
    """``sc`` recorded at :func:`demo_record_every` if that passes the checks, else ``sc``."""
    import dataclasses

    k = demo_record_every(sc, record_dt)
    if k == sc.integration.record_every:
        return sc
    coarse = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, record_every=k))
    return coarse if _valid(coarse) else sc


def _valid(sc) -> bool:
    from ..errors import ParameterError

    try:
        check_any(sc)
    except ParameterError:
        return False
    return True


def prepare(names: list[str], assignments: Sequence[str], record_dt: float = 0.0) -> dict[str, dict]:
    """Build, override and check every scenario before anything runs; each is recorded at the
    demo's interval (:func:`demo_record_every`) unless ``assignments`` set ``integration.record_every``.

    A bad ``--set`` (unknown key, or a value that makes a valid scenario invalid) raises
    ParameterError: bad input, exit 2, nothing written. A shipped scenario that is broken by
    itself is recorded as an error and the others still run."""
    from ..errors import ParameterError
    from ..scenarios import registry

    plan: dict[str, dict] = {}
    for name in names:
        try:
            base = registry.get(name)
        except Exception as exc:
            plan[name] = {"error": f"cannot build: {type(exc).__name__}: {one_line(exc)}"}
            continue
        sc = registry.override(base, assignments)  # ParameterError: a bad key or value, exit 2
        try:
            check_any(sc)
        except ParameterError as exc:
            if assignments and _valid(base):
                raise ParameterError(f"scenario '{name}' with --set: {one_line(exc)}") from None
            plan[name] = {"error": f"invalid scenario: {one_line(exc)}"}
            continue
        if not any(str(a).split("=")[0].strip() == "integration.record_every" for a in assignments):
            sc = _demo_interval(sc, record_dt)
        plan[name] = {"scenario": sc}
    return plan


def handler(args: argparse.Namespace) -> int:
    import math

    from .._atomic import write_text
    from ..errors import ParameterError
    from ..scenarios import registry
    from ..viz.demo import write_demo_html
    from ..viz.demo_report import demo_markdown
    from ..viz.summary import errors_text, fault_text

    if not (math.isfinite(args.record_dt) and args.record_dt >= 0.0):
        raise ParameterError(f"--record-dt: must be a finite number of seconds ≥ 0, got {args.record_dt!r}")
    out = Path(args.out)
    names = registry.names()
    descs = {name: registry.describe(name) for name in names}
    entries = prepare(names, args.set, args.record_dt)
    failed = False
    for k, name in enumerate(names, 1):
        entry = entries[name]
        if "error" not in entry:
            try:
                entry["result"], entry["files"] = run_and_write(
                    entry["scenario"], out / name, args.quiet, pdf=args.pdf
                )
            except Exception as exc:  # keep going: one broken scenario should not hide the others
                if args.traceback:
                    traceback.print_exc()
                entry["error"] = f"{type(exc).__name__}: {one_line(exc)}"
        if "error" in entry:
            failed = True
            print(f"error: {name}: {entry['error']}", file=sys.stderr)
            continue
        result = entry["result"]
        if result.fault is not None:
            failed = True
            print(f"error: {name}: run faulted: {fault_text(result.fault)}; partial result in {out / name}",
                  file=sys.stderr)  # fmt: skip
        if not args.quiet:
            status = "FAULT" if result.fault is not None else "ok"
            print(f"[{k}/{len(names)}] {name}: {status}; {errors_text(result)} -> {out / name}/")
    report = out / "report.md"
    text = demo_markdown(entries, descs, pdf=args.pdf)
    write_text(report, text)
    page = write_demo_html(text, out, out / "report.html")
    if not args.quiet:
        print(f"wrote {report} and {page} (figures linked from the study folders)")
    return EXIT_FAILURE if failed else EXIT_OK
