"""The interactive HTML report (fleetform.viz.html): its content offline, and its behaviour in a
real headless Chromium driven by Playwright (Debian's /usr/bin/chromium; never `playwright install`).

A unicycle run gets the same page with the robots in the plane (its section at the end).

A missing browser or Playwright is a failure with the command that installs it, not a skip."""

from __future__ import annotations

import dataclasses
import functools
import io
import json
import os
import re
import shutil
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from conftest import scenario as plain_scenario
from fleetform.reference import signals as sig
from fleetform.scenarios import registry
from fleetform.scenarios.unicycle import thesis_34
from fleetform.sim.dataset import save_netcdf
from fleetform.sim.model import Agent, Disturbance, Formation, InitialState
from fleetform.sim.run import reference_state, run
from fleetform.unicycle.run import run as run_unicycle
from fleetform.viz.html import report_from_netcdf, write_html_report

CHROMIUM = "/usr/bin/chromium"
INSTALL = (
    "install the browser with `apt-get update && apt-get install -y chromium` (Debian) and Playwright with "
    "`.venv/bin/pip install -e '.[test]'`; do not run `playwright install` (it downloads its own browser)"
)
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-extensions", "--disable-default-apps", "--mute-audio"]  # fmt: skip
TIMEOUT_MS = 15_000
READY = "() => document.body.dataset.ready === '1' && !!window.fleetformReport"


# --- runs and reports ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def result():
    sc = registry.override(registry.get("thesis-4.3-pair-k5"), ["integration.duration=3"])
    res = run(sc)
    assert res.ok and res.t.size > 100
    return res


@pytest.fixture(scope="module")
def faulted():
    """A real partial run: agent b gets a huge torque at 0.3 s and diverges; its last record holds
    positions of ~1e208 m and non-finite errors."""

    def hover(name, east, dist):
        return Agent(name, shape=sig.constant((0.0, east, 0.0)), disturbance=dist)

    kick = Disturbance(torque=(1e30, 0.0, 0.0), t_on=0.3)
    sc = plain_scenario([hover("a", -0.5, None), hover("b", 0.5, kick)],
                        duration=1.0, formation=Formation(), e_max=1e300, allow_thrust_margin=True)  # fmt: skip
    X = reference_state(sc)
    agents = tuple(
        dataclasses.replace(a, initial=InitialState(rho=tuple(x[0:3]), nu=tuple(x[3:6]), R=x[6:15].reshape(3, 3),
                                                    omega=tuple(x[15:18])))
        for a, x in zip(sc.agents, X, strict=True)
    )  # fmt: skip
    res = run(dataclasses.replace(sc, agents=agents))
    assert not res.ok and res.fault["agent"] == "b", res.fault
    assert np.abs(res.rho[-1, 1]).max() > 1e100 and not np.all(np.isfinite(res.omega_e[-1, 1]))
    return res


@pytest.fixture(scope="module")
def report(result, tmp_path_factory) -> Path:
    return write_html_report(result, tmp_path_factory.mktemp("html") / "report.html")


def _data(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="fleetform-data">(.*?)</script>', text, re.S)
    assert m, "no embedded data block"
    return json.loads(m.group(1))


# --- content (no browser) ------------------------------------------------------------------------

#: anything that would make the page load a resource from elsewhere
REMOTE = [
    r"""\b(?:src|href|action|data|poster|srcset)\s*=\s*["']?\s*(?:[a-z][a-z0-9+.-]*:)?//""",
    r"""@import""",
    r"""url\(\s*["']?\s*(?:[a-z][a-z0-9+.-]*:)?//""",
    r"""\bimport\s*(?:\(\s*)?["']""",
    r"""\bfrom\s*["'](?:[a-z][a-z0-9+.-]*:)?//""",
    r"""\b(?:fetch|XMLHttpRequest|WebSocket|EventSource|importScripts|sendBeacon)\b""",
    r"""<script[^>]*\bsrc\s*=""",
    r"""<link[^>]*\brel\s*=\s*["']?stylesheet""",
    r"""<(?:iframe|object|embed|img|video|audio)\b""",
]


def _remote_references(text: str) -> list[str]:
    return [m.group(0) for pat in REMOTE for m in re.finditer(pat, text, re.I)]


def test_report_is_offline(report):
    text = report.read_text(encoding="utf-8")
    assert _remote_references(text) == []
    assert "http://" not in text and "https://" not in text
    # the only link is the empty inline favicon; there is exactly one code script and one data block
    assert re.findall(r"<link[^>]*>", text) == ['<link rel="icon" href="data:,">']
    assert len(re.findall(r"<script\b", text)) == 2


def test_offline_check_catches_remote_references():
    """The patterns above do find what they are meant to find (negative control)."""
    for bad in ('<script src="https://cdn.example/plotly.js"></script>', "<link href='//cdn.example/a.css'>",
                '<img src="http://x/y.png">', "import x from 'https://esm.sh/three'", "fetch('/data.json')",
                "<style>@import 'a.css';</style>", "background: url(https://x/y.png)"):  # fmt: skip
        assert _remote_references(bad), bad


def test_hostile_text_cannot_inject_markup(result, tmp_path):
    evil = '</script><script src="https://evil.invalid/x.js"></script><b>bold</b>'
    sc = dataclasses.replace(result.scenario, description=evil)
    path = write_html_report(dataclasses.replace(result, scenario=sc), tmp_path / "r.html", title=evil)
    text = path.read_text(encoding="utf-8")
    assert _remote_references(text) == []
    assert len(re.findall(r"<script\b", text)) == 2 and "<b>bold</b>" not in text
    assert _data(text)["title"] == evil  # the JSON still carries the exact text


def test_embedded_data_match_the_run(result, report):
    d = _data(report.read_text(encoding="utf-8"))
    T = result.t.size
    assert len(d["t"]) == T and d["names"] == ["uav1", "uav2"]  # 301 samples ≤ 600: every one is a frame
    np.testing.assert_allclose(d["t"], result.t, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d["rho"], result.rho, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(d["rho_r"], result.rho_r, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.reshape(d["R"], (T, 2, 3, 3)), result.R, atol=1e-4)
    norms = result.error_norms()
    for k in ("rho_e", "nu_e", "att_err", "omega_e"):
        np.testing.assert_allclose(d["ferr"][k], norms[k], rtol=1e-4, atol=1e-12)
        np.testing.assert_allclose(np.transpose(d["err"][k]), norms[k], rtol=1e-4, atol=1e-12)
    assert d["edges"] == [[0, 1, 5.0, 5.0]]
    # formation frame: rho_f(t) and R_f = exp(psi S(e3)) with psi = t for this scenario
    f = result.scenario.formation
    tk = np.asarray(d["t"])
    np.testing.assert_allclose(d["formation"]["rho_f"], [f.rho_f(t) for t in tk], atol=1e-6)
    Rf = np.reshape(d["formation"]["R_f"], (T, 3, 3))
    psi = np.array([f.psi(t)[0] for t in tk])
    np.testing.assert_allclose(Rf[:, :, 0], np.stack([np.cos(psi), np.sin(psi), 0 * psi], -1), atol=1e-5)
    np.testing.assert_allclose(Rf[:, :, 2], np.tile([0.0, 0.0, 1.0], (T, 1)), atol=1e-5)
    assert d["fault"] is None


def test_tables_show_the_analysis(result, report):
    text = report.read_text(encoding="utf-8")
    for tid in ("table-run", "table-agents", "table-params", "table-law", "table-edges", "table-ktilde"):
        assert f'id="{tid}"' in text, tid
    a = result.analysis
    ktilde = text.split('id="table-ktilde"')[1].split("</table>")[0]
    assert "-9, 1" in ktilde and ">9<" in ktilde  # K̃ = I − L with k = 5: eigenvalues −9, 1; condition 9
    agents = text.split('id="table-agents"')[1].split("</table>")[0]
    assert f"{a['thrust_margin'][0]:.4g}" in agents and f"{float(a['thrust_bound'][0]):.4g}" in agents
    assert 'id="fault-banner"' not in text and 'id="table-fault"' not in text


def test_downsampling_keeps_first_and_last(result, tmp_path):
    d = _data(write_html_report(result, tmp_path / "r.html", max_frames=50).read_text(encoding="utf-8"))
    assert len(d["t"]) == 50 and d["t"][0] == result.t[0] and d["t"][-1] == pytest.approx(result.t[-1])
    assert np.all(np.diff(d["t"]) > 0)
    with pytest.raises(ValueError, match="max_frames"):
        write_html_report(result, tmp_path / "bad.html", max_frames=1)


def test_faulted_run_report(faulted, tmp_path):
    text = write_html_report(faulted, tmp_path / "f.html").read_text(encoding="utf-8")
    d = _data(text)  # json.loads rejects NaN: non-finite values must have become null
    assert d["fault"]["agent"] == "b" and None in d["ferr"]["omega_e"][-1]
    assert 'id="fault-banner"' in text and 'id="table-fault"' in text and faulted.fault["what"] in text


def test_write_is_atomic(result, tmp_path, monkeypatch):
    path = tmp_path / "r.html"
    path.write_text("old", encoding="utf-8")

    def boom(src, dst):
        raise OSError("disk full")

    import fleetform._atomic as atomic

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_html_report(result, path)
    assert path.read_text(encoding="utf-8") == "old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "r.html"
    ]
    monkeypatch.undo()
    write_html_report(result, path)
    assert path.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]
    assert path.stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask() -> int:
    u = os.umask(0)
    os.umask(u)
    return u


def test_report_from_netcdf(result, report, tmp_path):
    nc = save_netcdf(result, tmp_path / "result.nc")
    out = report_from_netcdf(nc, tmp_path / "sub" / "from_nc.html")
    d, ref = _data(out.read_text(encoding="utf-8")), _data(report.read_text(encoding="utf-8"))
    for key in ("t", "rho", "rho_r", "R", "f", "ferr", "err", "edges", "names", "formation"):
        assert d[key] == ref[key], key  # the scenario is recognised by its sha256: formation frame included
    assert 'id="table-params"' in out.read_text(encoding="utf-8").split("Parameters and gains")[1][:200]
    # a scenario that is not a shipped one: no formation frame, and the page says so
    other = dataclasses.replace(result, scenario=dataclasses.replace(result.scenario, description="edited"))
    out2 = report_from_netcdf(save_netcdf(other, tmp_path / "other.nc"), tmp_path / "other.html")
    text2 = out2.read_text(encoding="utf-8")
    assert _data(text2)["formation"] is None and "Not stored in the data file" in text2
    assert _data(text2)["rho"] == ref["rho"]


# --- the page in a real browser ------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        pytest.fail(f"Playwright for Python is not installed ({exc}): {INSTALL}")
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        pytest.fail(
            f"Chromium not found at {CHROMIUM} (which chromium: {shutil.which('chromium')}): {INSTALL}"
        )
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True, timeout=60_000)
        try:
            yield b
        finally:
            b.close()


class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 (the base class's name)
        pass


@pytest.fixture(scope="module")
def served(report):
    """The report served on loopback (ephemeral port); shut down after the module."""
    httpd = ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(report.parent))
    )
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/{report.name}"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(timeout=5)


class _Page:
    """A page with every console error, page error and request recorded; requests to anything but
    the report itself are aborted."""

    def __init__(self, browser, url: str):
        self.url = url
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.ctx = browser.new_context(viewport={"width": 1280, "height": 900}, service_workers="block")
        self.ctx.set_default_timeout(TIMEOUT_MS)
        self.ctx.route("**/*", self._route)
        self.page = self.ctx.new_page()
        self.page.on(
            "console",
            lambda m: (
                self.errors.append(f"console.{m.type}: {m.text}") if m.type in ("error", "warning") else None
            ),
        )
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url, wait_until="load", timeout=TIMEOUT_MS)
        self.page.wait_for_function(READY, timeout=TIMEOUT_MS)

    def _route(self, route):
        if route.request.url == self.url:
            route.continue_()
        else:
            route.abort()

    def js(self, expr: str, arg=None):
        return self.page.evaluate(expr, arg)

    def positions(self) -> np.ndarray:
        return np.array([[p["x"], p["y"]] for p in self.js("fleetformReport.agentScreenPositions()")])

    def shot(self, selector: str = "#view") -> np.ndarray:
        from PIL import Image

        png = self.page.locator(selector).screenshot(timeout=TIMEOUT_MS)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)

    def close(self):
        self.ctx.close()


@pytest.fixture
def page(browser, served):
    pg = _Page(browser, served)
    try:
        yield pg
    finally:
        pg.close()


def test_page_loads_offline_without_errors(page, result):
    assert page.js("fleetformReport.nframes") == result.t.size
    assert page.js("document.querySelectorAll('#play, #slider, #view, #time, #plots, #tables').length") == 6
    assert "thesis-4.3-pair-k5" in page.page.title()
    assert "altitude −z" in page.page.inner_text("#view + .controls ~ .note")
    page.js("fleetformReport.setFrame(fleetformReport.nframes - 1)")
    assert page.errors == []
    assert page.requests == [page.url]  # the file itself and nothing else


def _colour_pixels(img: np.ndarray, hex_colour: str, tol: int = 40) -> int:
    rgb = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(img - rgb).max(axis=-1) <= tol).sum())


def test_view_is_drawn(page):
    img = page.shot("#view")
    h, w, _ = img.shape
    assert h > 300 and w > 400
    colours = page.js("fleetformReport.data.colors")
    for c in colours:  # every agent's colour appears (bodies, rotors, trails)
        assert _colour_pixels(img, c) >= 30, c
    lum = img.mean(axis=-1)
    assert (lum < 90).sum() >= 100  # dark ink: arms, thrust axes, labels
    assert lum.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    # the agents are inside the view
    pos = page.positions()
    assert np.all((pos[:, 0] > 0) & (pos[:, 0] < w) & (pos[:, 1] > 0) & (pos[:, 1] < h)), pos


def test_slider_moves_the_agents(page):
    p0, img0, t0 = page.positions(), page.shot("#view"), page.page.inner_text("#time")
    page.page.focus("#slider")
    page.page.keyboard.press("End")  # a real input event on the range control
    n = page.js("fleetformReport.nframes")
    assert page.js("fleetformReport.frame()") == n - 1
    assert page.js("document.getElementById('slider').value") == str(n - 1)
    p1, img1 = page.positions(), page.shot("#view")
    assert np.all(np.linalg.norm(p1 - p0, axis=1) > 20), (p0, p1)
    assert np.abs(img1 - img0).max(axis=-1).astype(bool).mean() > 0.002  # the picture changed
    assert page.page.inner_text("#time") != t0 and "3.000 s" in page.page.inner_text("#time")
    page.page.keyboard.press("Home")
    np.testing.assert_allclose(page.positions(), p0, atol=1e-6)  # and back
    assert page.errors == []


def test_side_view_shows_altitude_up_and_east_right(page, result):
    """Camera looking north (azimuth 0, elevation 0): of two samples at the same northing (same
    depth, same perspective), the one with the larger −z is higher on screen and the one further
    east is further right: NED is drawn as east, north, up."""
    T, n = result.rho.shape[:2]
    rho = result.rho.reshape(T * n, 3)  # sample s = frame s // n, agent s % n
    north, east, up = rho[:, 0], rho[:, 1], -rho[:, 2]
    same = np.abs(north[:, None] - north[None, :]) < 0.002
    dup = np.where(same, np.abs(up[:, None] - up[None, :]), -1.0)
    a, b = np.unravel_index(np.argmax(dup), dup.shape)
    assert dup[a, b] > 0.2, "no two samples at equal northing and different altitude"
    page.js("() => { const c = fleetformReport.camera; c.az = 0; c.el = 0; c.zoom = 1; }")
    page.js(f"fleetformReport.setFrame({a // n})")
    xa, ya = page.positions()[a % n]
    page.js(f"fleetformReport.setFrame({b // n})")
    xb, yb = page.positions()[b % n]
    assert (ya < yb) == (up[a] > up[b]), (up[a], up[b], ya, yb)  # screen y grows downwards
    if abs(east[a] - east[b]) > 0.05:
        assert (xa > xb) == (east[a] > east[b]), (east[a], east[b], xa, xb)


def test_play_advances_and_pause_stops(page):
    page.js("fleetformReport.setFrame(0)")
    page.page.click("#play")
    page.page.wait_for_function("fleetformReport.frame() >= 5", timeout=TIMEOUT_MS)
    assert page.page.inner_text("#play") == "Pause" and page.js("fleetformReport.playing()")
    page.page.click("#play")
    assert page.page.inner_text("#play") == "Play"
    k = page.js("fleetformReport.frame()")
    page.page.wait_for_timeout(300)
    assert page.js("fleetformReport.frame()") == k and not page.js("fleetformReport.playing()")
    # at 10× the 3 s run plays to its end in well under a second, then stops by itself
    page.page.select_option("#speed", "10")
    page.page.click("#play")
    page.page.wait_for_function("!fleetformReport.playing()", timeout=TIMEOUT_MS)
    assert page.js("fleetformReport.frame()") == page.js("fleetformReport.nframes") - 1
    assert page.page.inner_text("#play") == "Play" and page.errors == []


def test_drag_orbits_and_plots_seek(page):
    page.js("fleetformReport.setFrame(100)")
    box = page.page.locator("#view").bounding_box()
    p0 = page.positions()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.page.mouse.move(cx, cy)
    page.page.mouse.down()
    page.page.mouse.move(cx + 120, cy + 30, steps=6)
    page.page.mouse.up()
    assert page.js("fleetformReport.frame()") == 100  # orbiting does not move in time
    assert np.abs(page.positions() - p0).max() > 10
    # a click near the right end of the error plots seeks to the end of the run
    pb = page.page.locator("#plots").bounding_box()
    page.page.mouse.click(pb["x"] + pb["width"] - 12, pb["y"] + pb["height"] / 2)
    assert page.js("fleetformReport.frame()") > 0.9 * page.js("fleetformReport.nframes")
    assert page.errors == []


def test_opens_from_a_file_url_and_draws_a_faulted_run(browser, faulted, tmp_path):
    path = write_html_report(faulted, tmp_path / "faulted.html")
    pg = _Page(browser, path.as_uri())
    try:
        n = pg.js("fleetformReport.nframes")
        assert n == faulted.t.size
        pg.js(f"fleetformReport.setFrame({n - 1})")  # the last frame holds NaNs (null in the data)
        # Play at the last frame restarts from the first, synchronously in the click handler (read it
        # in the same task: a short faulted run may replay to its end within a few animation frames)
        restarted = pg.js("(() => { document.getElementById('play').click(); const f = fleetformReport.frame(); "
                          "fleetformReport.pause(); return f; })()")  # fmt: skip
        assert restarted < n - 1
        assert "fault" in pg.page.inner_text("#fault-banner")
        pg.js("fleetformReport.pause(); fleetformReport.setFrame(0)")
        img = pg.shot("#view")
        for c in pg.js("fleetformReport.data.colors"):  # both agents drawn: the 1e208 m sample did not
            assert _colour_pixels(img, c) >= 30, c  # shrink the scene to a point
        pos, (h, w) = pg.positions(), img.shape[:2]
        assert np.all((pos > 20) & (pos < [w - 20, h - 20])) and np.linalg.norm(pos[0] - pos[1]) > 20, pos
        assert pg.errors == [] and pg.requests == [pg.url]
    finally:
        pg.close()


# --- a unicycle run: the robots in the plane -----------------------------------------------------


@pytest.fixture(scope="module")
def unicycles():
    """The coupled Section 3.4 run, 3 s, with an 80 N wheel limit: r1's wheels clip at the start."""
    res = run_unicycle(thesis_34(coupled=True, duration=3.0, wheel_force_max=80.0))
    assert res.ok and res.analysis["wheel_saturated"] and res.t.size > 100
    return res


@pytest.fixture(scope="module")
def unicycle_report(unicycles, tmp_path_factory) -> Path:
    return write_html_report(unicycles, tmp_path_factory.mktemp("uhtml") / "report.html")


def test_unicycle_report_is_offline(unicycle_report):
    text = unicycle_report.read_text(encoding="utf-8")
    assert _remote_references(text) == [] and len(re.findall(r"<script\b", text)) == 2
    assert "x to the right, y up" in text and "altitude −z" not in text


def test_unicycle_embedded_data_match_the_run(unicycles, unicycle_report):
    r = unicycles
    d = _data(unicycle_report.read_text(encoding="utf-8"))
    T = r.t.size
    assert d["vehicle"] == "unicycle" and d["scene"] == "plane" and d["names"] == ["r1", "r2"]
    assert len(d["t"]) == T and "R" not in d
    np.testing.assert_allclose(d["rho"], r.rho, rtol=1e-6, atol=1e-9)  # (T, n, 2): the plane
    np.testing.assert_allclose(d["rho_r"], r.rho_r, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(d["phi"], r.phi, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(d["phi_r"], r.phi_r, rtol=1e-5, atol=1e-9)
    np.testing.assert_array_equal(d["sat"], r.wheel_saturated)
    assert np.any(d["sat"]) and not np.all(d["sat"])
    norms = r.error_norms()
    for k in ("rho_e", "nu_e", "phi_e", "omega_e"):
        np.testing.assert_allclose(d["ferr"][k], norms[k], rtol=1e-4, atol=1e-12)
        np.testing.assert_allclose(np.transpose(d["err"][k]), norms[k], rtol=1e-4, atol=1e-12)
    for k in ("F_L", "F_R"):
        np.testing.assert_allclose(d["ferr"][k], getattr(r, k), rtol=1e-4, atol=1e-9)
    assert np.max(np.abs(d["ferr"]["F_L"])) == pytest.approx(80.0)  # clipped at the limit
    assert d["limits"] == [80.0, 80.0] and d["edges"] == [[0, 1, 5.0, 5.0]]
    keys = [p["key"] for p in d["panels"]]
    assert keys == ["rho_e", "nu_e", "phi_e", "omega_e", "wheels"]
    wheel = d["panels"][-1]
    assert wheel["log"] is False and wheel["limits"] == [80.0, 80.0]
    assert [sr["key"] for sr in wheel["series"]] == ["F_L", "F_R"]
    assert d["readout"] == ["rho_e", "nu_e", "phi_e", "omega_e", "F_L", "F_R"]
    # formation frame: the recorded rho_f and R_f = R(phi_f) in the plane
    np.testing.assert_allclose(d["formation"]["rho_f"], r.rho_f, atol=1e-6)
    Rf = np.reshape(d["formation"]["R_f"], (T, 3, 3))
    c, s = np.cos(r.phi_f), np.sin(r.phi_f)
    np.testing.assert_allclose(Rf[:, :2, 0], np.stack([c, s], -1), atol=1e-5)
    np.testing.assert_allclose(Rf[:, :2, 1], np.stack([-s, c], -1), atol=1e-5)
    assert d["fault"] is None


def _section(text: str, tid: str) -> str:
    return text.split(f'id="{tid}"')[1].split("</table>")[0]


def test_unicycle_tables_show_the_analysis(unicycles, unicycle_report):
    text = unicycle_report.read_text(encoding="utf-8")
    for tid in ("table-run", "table-agents", "table-wheels", "table-params", "table-initial", "table-law",
                "table-edges", "table-ktilde"):  # fmt: skip
        assert f'id="{tid}"' in text, tid
    a = unicycles.analysis
    run_t = _section(text, "table-run")
    assert "<td>realisation</td><td>backstepping</td>" in run_t
    assert "<td>wheel forces clipped at their limits</td><td>yes</td>" in run_t
    agents = _section(text, "table-agents")
    assert f"{a['v_r_min'][0]:.4g} … {a['v_r_max'][0]:.4g}" in agents  # v_r range 0.8 … 0.8
    assert f">{a['force_bound'][1]:.4g}<" in agents and ">80<" in agents
    wheels = _section(text, "table-wheels")
    w = a["wheel"]["r1"]
    assert f">{w['peak_demand']:.4g}<" in wheels and f">{w['saturated_steps']}<" in wheels
    assert ">never<" in wheels  # r2 never clips
    params = _section(text, "table-params")
    assert ">5 I<" in params and ">0.5<" in params  # K_ν = 5 I, b = 0.5 m
    assert "-9, 1" in _section(text, "table-ktilde")
    assert 'id="table-other"' not in text  # every entry of the analysis has its table
    assert "|φ<sub>e</sub>| (rad)" in text.split('id="readout"')[1].split("</thead>")[0]


def test_unicycle_report_from_netcdf(unicycles, unicycle_report, tmp_path):
    nc = unicycles.to_netcdf(tmp_path / "result.nc")
    out = report_from_netcdf(nc, tmp_path / "from_nc.html")
    d, ref = _data(out.read_text(encoding="utf-8")), _data(unicycle_report.read_text(encoding="utf-8"))
    for key in ("t", "rho", "phi", "rho_r", "phi_r", "sat", "ferr", "err", "edges", "names", "formation",
                "panels", "limits"):  # fmt: skip
        assert d[key] == ref[key], key
    assert d["source"] == "netCDF file result.nc"


def test_unicycle_page_in_the_browser(browser, unicycles, unicycle_report):
    pg = _Page(browser, unicycle_report.as_uri())
    try:
        assert pg.js("fleetformReport.nframes") == unicycles.t.size
        assert pg.js("document.querySelectorAll('#play, #slider, #view, #time, #plots, #tables').length") == 6
        assert "x to the right, y up" in pg.page.inner_text("#view + .controls ~ .note")
        img0, p0 = pg.shot("#view"), pg.positions()
        h, w = img0.shape[:2]
        for c in pg.js("fleetformReport.data.colors"):  # bodies, heading arrows, trails, reference paths
            assert _colour_pixels(img0, c) >= 30, c
        lum = img0.mean(axis=-1)
        assert (lum < 90).sum() >= 20 and len(np.unique(img0.reshape(-1, 3), axis=0)) > 50  # wheels, labels
        assert np.all((p0[:, 0] > 0) & (p0[:, 0] < w) & (p0[:, 1] > 0) & (p0[:, 1] < h)), p0
        assert _colour_pixels(img0, "#d62728", tol=12) >= 5  # r1's wheels clip at t = 0: drawn red
        plots = pg.shot("#plots")
        for c in pg.js("fleetformReport.data.colors"):
            assert _colour_pixels(plots, c) >= 30, c
        # the slider (a real input event) moves the robots and the picture
        pg.page.focus("#slider")
        pg.page.keyboard.press("End")
        n = pg.js("fleetformReport.nframes")
        assert pg.js("fleetformReport.frame()") == n - 1
        img1, p1 = pg.shot("#view"), pg.positions()
        assert np.all(np.linalg.norm(p1 - p0, axis=1) > 20), (p0, p1)
        assert np.abs(img1 - img0).max(axis=-1).astype(bool).mean() > 0.002
        assert _colour_pixels(img1, "#d62728", tol=12) == 0  # no clipping at the end
        assert "3.000 s" in pg.page.inner_text("#time")
        assert (
            pg.page.inner_text("#readout tbody tr:first-child td:nth-child(6)")
            == f"{unicycles.F_L[-1, 0]:.4f}"
        )
        pg.page.keyboard.press("Home")
        np.testing.assert_allclose(pg.positions(), p0, atol=1e-6)
        assert pg.errors == [] and pg.requests == [pg.url]
    finally:
        pg.close()


def test_unicycle_top_view_shows_x_right_and_y_up(browser, unicycles, unicycle_report):
    """Camera straight down (elevation ~π/2, azimuth 0): the thesis's axes, x to the right and y up."""
    pg = _Page(browser, unicycle_report.as_uri())
    try:
        pg.js("() => { const c = fleetformReport.camera; c.az = 0; c.el = 1.55; c.zoom = 1; }")
        a, b = 0, unicycles.t.size - 1  # r1 moves from about (5.8, -0.2) to the circle near x = -0.5
        pg.js(f"fleetformReport.setFrame({a})")
        xa, ya = pg.positions()[0]
        pg.js(f"fleetformReport.setFrame({b})")
        xb, yb = pg.positions()[0]
        (x0, y0), (x1, y1) = unicycles.rho[a, 0], unicycles.rho[b, 0]
        assert abs(x1 - x0) > 1 and abs(y1 - y0) > 0.3
        assert (xa > xb) == (x0 > x1) and (ya < yb) == (y0 > y1), (x0, y0, x1, y1, xa, ya, xb, yb)
        assert pg.errors == []
    finally:
        pg.close()
