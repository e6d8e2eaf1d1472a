"""The report's page template, style and script are package data files (viz/assets), shipped by
the package-data patterns of pyproject.toml, and the page that write_html_report writes holds them
verbatim (the browser test, test_html_report.py, runs that page in headless chromium)."""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

import fleetform
from fleetform.viz import html as report

ROOT = Path(fleetform.__file__).resolve().parent
ASSETS = ROOT / "viz" / "assets"
PYPROJECT = ROOT.parents[1] / "pyproject.toml"


def test_every_asset_is_package_data():
    patterns = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["tool"]["setuptools"]["package-data"][
        "fleetform"
    ]
    files = sorted(p.relative_to(ROOT).as_posix() for p in ASSETS.iterdir())
    assert {"viz/assets/report.css", "viz/assets/report.html", "viz/assets/report.js"} <= set(files)
    for f in files:
        assert any(fnmatch.fnmatch(f, pat) for pat in patterns), f"{f} is not package data"


def test_no_script_or_style_inside_python():
    # the script's public object and the page's stylesheet live only in the asset files
    for p in (ROOT / "viz").glob("*.py"):
        text = p.read_text(encoding="utf-8")
        assert "use strict" not in text and "grid-template-columns" not in text, p.name
    assert '"use strict"' in (ASSETS / "report.js").read_text(encoding="utf-8")


def test_the_page_holds_the_assets(tmp_path):
    from fleetform.sim.run import run

    sc = fleetform.load("thesis-4.3-single", ["integration.duration=0.2"])
    page = report.write_html_report(run(sc), tmp_path / "r.html").read_text(encoding="utf-8")
    assert report.asset("report.js").strip() in page and report.asset("report.css").strip() in page
    assert page.startswith("<!DOCTYPE html>") and "__" + "JS__" not in page and "__" + "DATA__" not in page
