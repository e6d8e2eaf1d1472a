"""Every shipped scenario checks, runs (shortened) through the command line and writes every file
and figure it should; the README's first command runs them all (fleetform demo)."""

from __future__ import annotations

import pytest

from fleetform import cli
from fleetform.scenarios import registry
from fleetform.sim.dataset import load_netcdf
from fleetform.unicycle.model import UnicycleScenario

NAMES = registry.names()
#: the figures are PNG unless --pdf asks for PDFs too (tests/unit/test_cli_run.py::test_run_pdf)
FLEET = {f"fleet-{k}.png" for k in ("error-magnitudes", "paths", "tracking-coupling")}
BASE = {"result.nc", "errors.png", "paths.png"}
MEASURED = {f"{k}.png" for k in ("estimation", "measured-positions")}
#: variables the result file must hold (issue: the front door, "Interfaces later work relies on")
QUAD_VARS = {
    "rho",
    "rho_r",
    "rho_e",
    "nu_e",
    "R",
    "omega",
    "f",
    "tau",
    "att_err",
    "omega_e",
    "V_att",
    "shape_err",
}
COUPLED_VARS = {"rho_eps", "nu_eps", "rho_tilde", "nu_tilde"}


def test_the_thesis_studies_are_shipped():
    want = {"thesis-4.3-single", "thesis-4.3-pair-k0", "thesis-4.3-pair-k1", "thesis-4.3-pair-k5",
            "thesis-4.3-line5-uncoupled", "thesis-4.3-line5-path", "thesis-4.3-line5-complete",
            "thesis-4.3-line5-constant", "thesis-3.4-unicycles", "thesis-3.4-unicycles-uncoupled"}  # fmt: skip
    want |= {f"{n}-consensus" for n in want if "pair-k1" in n or "pair-k5" in n or "path" in n or "complete" in n
             or "constant" in n}  # fmt: skip
    assert want <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_shipped_scenario_runs_and_writes_everything(name, tmp_path, capsys):
    sc = registry.get(name)
    unicycle = isinstance(sc, UnicycleScenario)
    assert cli.main(["check", name]) == 0
    out = tmp_path / name
    assert cli.main(["run", name, "--out", str(out), "--quiet", "--set", "integration.duration=1"]) == 0
    assert capsys.readouterr().err == ""
    files = {p.name for p in out.iterdir()}
    if unicycle:
        want = BASE | {"wheels.png", "report.html"}
    else:
        want = BASE | {"report.html"} | (FLEET if len(sc.agents) > 1 else set())
        if getattr(sc, "sensing", None) is not None:  # a measured run: estimates and measurements
            want |= MEASURED
    assert files == want
    for f in out.iterdir():
        assert f.stat().st_size > 500, f.name
    ds = load_netcdf(out / "result.nc")
    assert ds.attrs["scenario"] == name and ds.attrs["complete"] == 1
    assert ds.sizes["agent"] == len(sc.agents) and float(ds["time"][-1]) == pytest.approx(1.0)
    if not unicycle:
        need = QUAD_VARS | (COUPLED_VARS if sc.law != "none" else set())
        assert need <= set(ds.data_vars)
        for v in need:
            assert ds[v].attrs["units"] and ds[v].attrs["description"], v
