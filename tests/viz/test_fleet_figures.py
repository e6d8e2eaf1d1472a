"""Fleet figures (thesis Figs 4.3–4.7): files are written atomically, and each plotted line holds
the quantity it claims, recomputed here from the recorded errors and the graph by hand."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest
from PIL import Image

from fleetform.scenarios import registry
from fleetform.sim.run import run
from fleetform.viz import fleet


def _run(name: str, duration: float = 2.0):
    return run(registry.override(registry.get(name), [f"integration.duration={duration}"]))


@pytest.fixture(scope="module")
def complete():
    return _run("thesis-4.3-line5-complete")


@pytest.fixture(scope="module")
def uncoupled():
    return _run("thesis-4.3-line5-uncoupled")


@pytest.fixture(scope="module")
def single():
    return _run("thesis-4.3-single")


def _lines(ax, key: str) -> dict:
    """Data lines of ``ax`` with gid ``key:<agent>``, by agent."""
    out = {}
    for line in ax.get_lines():
        gid = line.get_gid() or ""
        if gid.startswith(key + ":"):
            out[gid.split(":", 1)[1]] = line
    return out


def _gid(ax, gid: str):
    found = [line for line in ax.get_lines() if line.get_gid() == gid]
    assert len(found) == 1, (gid, [line.get_gid() for line in ax.get_lines()])
    return found[0]


def _k_tilde(sc) -> tuple[np.ndarray, np.ndarray]:
    """K̃ = I − L for ρ and ν, built from the scenario's edge list (not from the library)."""
    names = [a.name for a in sc.agents]
    n = len(names)
    out = []
    for c in range(2):
        lap = np.zeros((n, n))
        for e in sc.coupling.edges:
            i, j = names.index(e.a), names.index(e.b)
            w = (e.k_rho, e.k_rho if e.k_nu is None else e.k_nu)[c]
            lap[i, i] += w
            lap[j, j] += w
            lap[i, j] -= w
            lap[j, i] -= w
        out.append(np.eye(n) - lap)
    return out[0], out[1]


def _eps(sc, e: np.ndarray) -> np.ndarray:
    """(4.89): Σ_{j∈N_i} (e_j − e_i) by looping over the edges."""
    names = [a.name for a in sc.agents]
    out = np.zeros_like(e)
    for edge in sc.coupling.edges:
        i, j = names.index(edge.a), names.index(edge.b)
        out[:, i] += e[:, j] - e[:, i]
        out[:, j] += e[:, i] - e[:, j]
    return out


def _shape_rms(rho: np.ndarray, rho_r: np.ndarray) -> np.ndarray:
    d = rho - rho_r
    n = d.shape[1]
    per = np.zeros(d.shape[:2])
    for i in range(n):
        others = [j for j in range(n) if j != i]
        per[:, i] = np.linalg.norm(d[:, i] - d[:, others].mean(axis=1), axis=-1)
    return np.sqrt((per**2).mean(axis=1))


def _texts(fig) -> str:
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts) + "\n".join(
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    )


# --- Figure 4.3 ----------------------------------------------------------------------------------


def test_error_magnitudes_lines_are_the_metrics(complete):
    r = complete
    names = [a.name for a in r.scenario.agents]
    fig = fleet.error_magnitudes_figure(r)
    assert isinstance(fig, matplotlib.figure.Figure)
    assert len(fig.axes) == 6
    Kr, Kn = _k_tilde(r.scenario)
    expected = {
        "rho_tilde": np.linalg.norm(np.einsum("ij,tjc->tic", Kr, r.rho_e), axis=-1),
        "nu_tilde": np.linalg.norm(np.einsum("ij,tjc->tic", Kn, r.nu_e), axis=-1),
        "rho_e": np.linalg.norm(r.rho_e, axis=-1),
        "nu_e": np.linalg.norm(r.nu_e, axis=-1),
        "att_err": r.att_err,
        "omega_e": np.linalg.norm(r.omega_e, axis=-1),
    }
    for ax, (key, want) in zip(fig.axes, expected.items(), strict=True):
        lines = _lines(ax, key)
        assert list(lines) == names, key
        assert len(ax.get_lines()) == len(names)
        for i, nm in enumerate(names):
            np.testing.assert_array_equal(lines[nm].get_xdata(), r.t)
            np.testing.assert_allclose(lines[nm].get_ydata(), want[:, i], rtol=1e-12, atol=1e-14, err_msg=key)
    # the generalized coordinates of a coupled fleet are not the tracking errors
    rho_t = _lines(fig.axes[0], "rho_tilde")["uav1"].get_ydata()
    assert np.max(np.abs(rho_t - expected["rho_e"][:, 0])) > 0.1
    assert "no coupling" not in _texts(fig)


def test_error_magnitudes_uncoupled_generalized_equal_tracking(uncoupled):
    r = uncoupled
    fig = fleet.error_magnitudes_figure(r)
    for key, e in (("rho_tilde", r.rho_e), ("nu_tilde", r.nu_e)):
        lines = _lines(fig.axes[0 if key == "rho_tilde" else 1], key)
        for i, nm in enumerate(a.name for a in r.scenario.agents):
            np.testing.assert_allclose(
                lines[nm].get_ydata(), np.linalg.norm(e[:, i], axis=-1), rtol=1e-12, atol=0
            )
    assert "no coupling" in _texts(fig)


def test_fault_is_marked_on_every_panel(complete):
    faulted = dataclasses.replace(
        complete, fault={"code": 3, "what": "thrust below zero", "agent": "uav5", "time": 1.25, "step": 1250}
    )
    for fig in (fleet.error_magnitudes_figure(faulted), fleet.tracking_vs_coupling_figure(faulted)):
        for ax in fig.axes:
            np.testing.assert_array_equal(_gid(ax, "fault").get_xdata(), [1.25, 1.25])
        assert "FAULT at t = 1.25 s (agent 'uav5')" in fig.get_suptitle()


# --- Figures 4.4, 4.6, 4.7 -----------------------------------------------------------------------


def _enu(p):
    return np.asarray(p)[..., 1], np.asarray(p)[..., 0], -np.asarray(p)[..., 2]


def test_paths_show_ned_with_altitude_up(complete):
    r = complete
    names = [a.name for a in r.scenario.agents]
    n = len(names)
    fig = fleet.fleet_paths_figure(r, snapshots=3)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.name == "3d"
    assert "north" in ax.get_ylabel() and "east" in ax.get_xlabel() and "altitude" in ax.get_zlabel()
    # formation path, per agent vehicle + reference, per snapshot actual + reference shape
    assert len(ax.get_lines()) == 1 + 2 * n + 2 * 3
    for key, arr in (("rho", r.rho), ("rho_r", r.rho_r)):
        lines = _lines(ax, key)
        assert list(lines) == names
        for i, nm in enumerate(names):
            xs, ys, zs = lines[nm].get_data_3d()
            np.testing.assert_array_equal(xs, arr[:, i, 1])
            np.testing.assert_array_equal(ys, arr[:, i, 0])
            np.testing.assert_array_equal(zs, -arr[:, i, 2])
    # the line formation ρ_f = (0.5 t, 0, −1) m (NED): 1 m altitude, moving north
    xs, ys, zs = _gid(ax, "rho_f").get_data_3d()
    np.testing.assert_allclose(ys, 0.5 * r.t, atol=1e-12)
    np.testing.assert_allclose(xs, 0.0, atol=1e-12)
    np.testing.assert_allclose(zs, 1.0, atol=1e-12)
    assert ax.get_zlim()[0] < 1.0 < ax.get_zlim()[1]


def test_paths_shape_segments_join_coupled_agents(complete):
    r = complete
    names = [a.name for a in r.scenario.agents]
    pairs = {frozenset((names.index(e.a), names.index(e.b))) for e in r.scenario.coupling.edges}
    assert len(pairs) == 10  # complete graph on five agents
    fig = fleet.fleet_paths_figure(r, snapshots=3)
    ax = fig.axes[0]
    ks = [int(line.get_gid().split(":")[1]) for line in ax.get_lines() if line.get_gid().startswith("shape:")]
    assert ks == [0, (len(r.t) - 1) // 2, len(r.t) - 1]
    for k in ks:
        for gid, arr in ((f"shape:{k}", r.rho), (f"shape_r:{k}", r.rho_r)):
            pts = np.stack(_gid(ax, gid).get_data_3d(), axis=-1).reshape(-1, 3, 3)
            assert np.isnan(pts[:, 2]).all()  # segments are separated by NaN
            shown = set()
            disp = np.stack(_enu(arr[k]), axis=-1)
            for a, b in pts[:, :2]:
                i = int(np.argmin(np.linalg.norm(disp - a, axis=1)))
                j = int(np.argmin(np.linalg.norm(disp - b, axis=1)))
                np.testing.assert_array_equal(a, disp[i])
                np.testing.assert_array_equal(b, disp[j])
                shown.add(frozenset((i, j)))
            assert shown == pairs


def test_paths_uncoupled_shape_in_agent_order(uncoupled):
    fig = fleet.fleet_paths_figure(uncoupled, snapshots=2)
    ax = fig.axes[0]
    pts = np.stack(_gid(ax, "shape:0").get_data_3d(), axis=-1).reshape(-1, 3, 3)
    disp = np.stack(_enu(uncoupled.rho[0]), axis=-1)
    assert len(pts) == 4
    for s, (a, b) in enumerate(pts[:, :2]):
        np.testing.assert_array_equal(a, disp[s])
        np.testing.assert_array_equal(b, disp[s + 1])
    assert "no coupling" in _texts(fig)


# --- Figure 4.5 ----------------------------------------------------------------------------------


def test_tracking_vs_coupling_lines_are_the_metrics(complete):
    r = complete
    names = [a.name for a in r.scenario.agents]
    fig = fleet.tracking_vs_coupling_figure(r)
    assert len(fig.axes) == 3
    assert [len(ax.get_lines()) for ax in fig.axes] == [len(names), len(names), 1]
    eps = np.linalg.norm(_eps(r.scenario, r.rho_e), axis=-1)
    for i, nm in enumerate(names):
        np.testing.assert_allclose(_lines(fig.axes[0], "rho_e")[nm].get_ydata(), np.linalg.norm(r.rho_e[:, i], axis=-1),
                                   rtol=1e-12, atol=0)  # fmt: skip
        np.testing.assert_allclose(
            _lines(fig.axes[1], "rho_eps")[nm].get_ydata(), eps[:, i], rtol=1e-12, atol=1e-14
        )
    assert eps.max() > 1.0  # uav5 starts 2.24 m off: a check that the coupling panel is not empty
    shape = _gid(fig.axes[2], "shape_rms")
    np.testing.assert_allclose(shape.get_ydata(), _shape_rms(r.rho, r.rho_r), rtol=1e-12, atol=1e-14)
    assert shape.get_ydata()[0] > 0.5


def test_tracking_vs_coupling_uncoupled_is_zero_and_says_so(uncoupled):
    fig = fleet.tracking_vs_coupling_figure(uncoupled)
    for line in _lines(fig.axes[1], "rho_eps").values():
        assert np.all(line.get_ydata() == 0.0)
    assert "no coupling" in _texts(fig)
    assert _gid(fig.axes[2], "shape_rms").get_ydata()[0] > 0.5  # shape error exists without coupling


# --- files ---------------------------------------------------------------------------------------


#: both formats (PNG alone is the default)
BOTH = ("png", "pdf")


def _check_files(paths: list[Path]) -> None:
    for p in paths:
        assert p.exists() and p.stat().st_size > 1000, p
        if p.suffix == ".png":
            with Image.open(p) as im:
                assert im.format == "PNG" and im.size[0] > 300
        else:
            assert p.suffix == ".pdf" and p.read_bytes().startswith(b"%PDF")


def test_fleet_figures_writes_png_and_pdf(complete, single, tmp_path):
    paths = fleet.fleet_figures(complete, tmp_path / "out", formats=BOTH)
    assert [p.name for p in paths] == [
        f"thesis-4.3-line5-complete-{kind}.{fmt}"
        for kind in ("error-magnitudes", "paths", "tracking-coupling")
        for fmt in ("png", "pdf")
    ]
    _check_files(paths)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(p.name for p in paths)
    # one agent: no coupling, zero shape error, still every figure
    one = fleet.fleet_figures(single, tmp_path / "one", prefix="a/b c", formats=BOTH)
    assert [p.name for p in one][:2] == ["a_b_c-error-magnitudes.png", "a_b_c-error-magnitudes.pdf"]
    _check_files(one)
    fig = fleet.tracking_vs_coupling_figure(single)
    assert np.all(_gid(fig.axes[2], "shape_rms").get_ydata() == 0.0)
    assert "no coupling" in _texts(fig) and "one agent" in _texts(fig)


def test_plot_stem_keeps_dots_and_drops_image_suffix(single, tmp_path):
    a = fleet.plot_tracking_vs_coupling(single, tmp_path / "run-4.3", formats=BOTH)
    assert [p.name for p in a] == ["run-4.3.png", "run-4.3.pdf"]
    b = fleet.plot_fleet_paths(single, tmp_path / "p.png", formats=BOTH)
    assert [p.name for p in b] == ["p.png", "p.pdf"]
    _check_files(a + b)


def test_interrupted_write_leaves_no_file(complete, tmp_path, monkeypatch):
    old = tmp_path / "old.png"
    fleet.plot_error_magnitudes(complete, tmp_path / "old", formats=BOTH)
    before = old.read_bytes()

    def broken(self, fname, *args, **kwargs):  # half a file, then the disk is full
        if hasattr(fname, "write"):  # the PNG writer renders into memory first
            fname.write(b"\x89PNG half")
        else:
            with open(fname, "wb") as fh:
                fh.write(b"%PDF half")
        raise OSError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        fleet.plot_error_magnitudes(complete, tmp_path / "new", formats=BOTH)
    with pytest.raises(OSError, match="disk full"):
        fleet.plot_error_magnitudes(complete, tmp_path / "old", formats=BOTH)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.pdf", "old.png"]
    assert old.read_bytes() == before
