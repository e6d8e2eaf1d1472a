"""``fleetform export RESULT``: a saved result as CSV and/or MATLAB .mat."""

from __future__ import annotations

import argparse

from .common import EXIT_OK, RESULT_HELP, file_target, load_result

HELP = "export a saved result to CSV and/or MATLAB .mat"
DESCRIPTION = (
    "Export a saved result: --csv FILE (one long table: time, agent, variable, component, value, "
    "units; a measured run's per-detection variables meas_* go to a second table, FILE with "
    "-detections before its suffix) and/or --mat FILE (MATLAB: every variable as time x agent x "
    "component)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=RESULT_HELP)
    p.add_argument(
        "--csv", metavar="FILE", default=None, help="write one long CSV table (time, agent, variable, …)"
    )
    p.add_argument("--mat", metavar="FILE", default=None, help="write a MATLAB .mat file")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def handler(args: argparse.Namespace) -> int:
    from ..errors import ParameterError

    if not (args.csv or args.mat):
        raise ParameterError("export: give --csv FILE and/or --mat FILE")
    from ..sim.export import csv_tables as to_csv_tables
    from ..sim.export import detections_path, to_mat

    csv, mat = file_target(args.csv, "--csv", "run.csv"), file_target(args.mat, "--mat", "run.mat")
    if csv is not None:
        file_target(detections_path(csv), "--csv (its detections table)", "run-detections.csv")
    path, result = load_result(args.result, dataset_ok=True)
    files = (to_csv_tables(result, csv) if csv else []) + ([to_mat(result, mat)] if mat else [])
    if not args.quiet:
        print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK
