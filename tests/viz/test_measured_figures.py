"""The figures of a measured run (estimation error with the camera's fix times; true, estimated and
measured positions) are written by ``result.plot`` (hence ``fleetform run``/``plot``), also from a saved
result.nc, and an ideal run gets none of them."""

from __future__ import annotations

import dataclasses

import numpy as np
from matplotlib.image import imread

import fleetform as ff
from fleetform.scenarios.appendix_a import appendix_a_pair
from fleetform.sim.measured import run_any
from fleetform.viz.measured import measured_figures

MEASURED = ("estimation", "measured-positions")


def _drawn(path) -> bool:
    """The PNG has content: many distinct pixel values, not a blank canvas."""
    img = imread(path)[..., :3]
    return img.std() > 0.05 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_a_measured_run_gets_the_estimation_figures_also_from_its_saved_result(tmp_path):
    r = run_any(appendix_a_pair("observer", duration=1.5))
    assert r.fault is None and "est_err" in r.extra
    files = {p.name for p in r.plot(tmp_path / "live", formats=("png", "pdf"))}
    for stem in MEASURED:
        assert {f"{stem}.png", f"{stem}.pdf"} <= files
        assert _drawn(tmp_path / "live" / f"{stem}.png")
        assert (tmp_path / "live" / f"{stem}.pdf").stat().st_size > 1000
    back = ff.load_result(r.to_netcdf(tmp_path / "result.nc"))  # what ``fleetform plot`` reads
    again = {p.name for p in measured_figures(back, tmp_path / "saved")}
    assert {f"{s}.png" for s in MEASURED} <= again


def test_an_ideal_run_gets_no_estimation_figures(tmp_path):
    sc = ff.load("thesis-4.3-single")
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, duration=1.0))
    files = {p.name for p in ff.run(sc).plot(tmp_path)}
    assert "errors.png" in files
    assert not any(name.startswith(MEASURED) for name in files)
