"""The identification study of thesis Appendix A.1.1 from the shipped scenario ``appendix-a-crossing``: two
vehicles cross head-on at 2 m/s each, 0.3 m apart, seen by the 5 Hz camera (A.3 delays, 1 cm, markers
incomplete 30 % of the time). Over seeded runs it counts the ID swaps of the nearest-previous-position
rule (every detection by distance), of the thesis's rule (A.1.1: read IDs kept, incomplete markers by
distance) and of the robust tracker (linear_sum_assignment, chi-square gate):

- kinematic: the rules label the same camera frames of the scenario's references;
- closed loop: the scenario flown, its controllers on the observer fed by each rule's labels (run r with
  sensing seed r, the same sensor draws for every rule).

Prints both tables and writes OUT/crossing.csv (one row per run and rule).

    python examples/06_appendix_a_crossing.py OUT                  # 200 runs (a few minutes)
    python examples/06_appendix_a_crossing.py OUT --runs 10        # quick look
    python examples/06_appendix_a_crossing.py OUT --scenario my-crossing.toml
"""

from __future__ import annotations

import argparse
from pathlib import Path

import fleetform as ff
from fleetform.scenarios.appendix_a import crossing_closed_loop, crossing_study


def main(out: Path, runs: int, scenario: str) -> None:
    sc = ff.load(scenario)
    kin = crossing_study(runs, seed=0, scenario=sc)
    print(f"{sc.name}, kinematic (references), {runs} runs:\n{kin.summary()}", flush=True)
    flown = crossing_closed_loop(runs, seed=0, scenario=sc)
    print(f"{sc.name}, closed loop (measured runs), {runs} runs:\n{flown.summary()}", flush=True)
    rows = ["study,rule,run,swaps,wrong_fraction,ends_swapped,faulted"]
    for r in range(runs):
        rows.append(
            f"kinematic,nearest,{r},{kin.swaps_nearest[r]},{kin.wrong_nearest[r]:.6g},{int(kin.ends_swapped_nearest[r])},0"
        )
        rows.append(
            f"kinematic,thesis,{r},{kin.swaps_thesis[r]},{kin.wrong_thesis[r]:.6g},{int(kin.ends_swapped_thesis[r])},0"
        )
        rows.append(
            f"kinematic,tracker,{r},{kin.swaps_robust[r]},{kin.wrong_robust[r]:.6g},{int(kin.ends_swapped_robust[r])},0"
        )
        for rule in flown.swaps:
            rows.append(f"closed-loop,{rule},{r},{flown.swaps[rule][r]},{flown.wrong[rule][r]:.6g},"
                        f"{int(flown.ends_swapped[rule][r])},{int(flown.faulted[rule][r])}")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "crossing.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    print(f"wrote {out / 'crossing.csv'}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", nargs="?", default="out-crossing", type=Path)
    p.add_argument("--runs", type=int, default=200, help="seeded runs per rule (default: %(default)s)")
    p.add_argument("--scenario", default="appendix-a-crossing", help="a shipped name or a scenario file")
    a = p.parse_args()
    main(a.out, a.runs, a.scenario)
