"""3D animation: frame count and content of a GIF, what each frame draws, the MP4 branch with and
without ffmpeg (availability monkeypatched both ways), clear errors, atomic writes; and the planar
animation of a unicycle run (the same checks, robots drawn in the plane)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib import animation
from PIL import Image, ImageSequence

from fleetform.errors import ParameterError
from fleetform.scenarios import registry
from fleetform.scenarios.unicycle import thesis_34
from fleetform.sim.run import run
from fleetform.unicycle.run import run as run_unicycle
from fleetform.viz import animate as anim


@pytest.fixture(scope="module")
def complete():
    return run(registry.override(registry.get("thesis-4.3-line5-complete"), ["integration.duration=2"]))


def _frames(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


def test_frame_indices():
    np.testing.assert_array_equal(anim.frame_indices(5, 300), [0, 1, 2, 3, 4])
    idx = anim.frame_indices(201, 6)
    np.testing.assert_array_equal(idx, [0, 40, 80, 120, 160, 200])
    assert len(anim.frame_indices(0, 10)) == 0


def test_gif_has_the_frames_and_they_differ(complete, tmp_path):
    out = anim.animate(complete, tmp_path / "sub" / "run.gif", fps=10, max_frames=5, dpi=40)
    assert out == tmp_path / "sub" / "run.gif"
    frames = _frames(out)
    assert len(frames) == 5
    assert all(f.shape == frames[0].shape for f in frames)
    assert frames[0].shape[:2] == (240, 280)  # figsize (7, 6) in at 40 dpi
    for a, b in zip(frames, frames[1:], strict=False):
        assert np.any(a != b)
    with Image.open(out) as im:
        assert im.info["duration"] == 100  # 10 fps
    assert [p.name for p in out.parent.iterdir()] == ["run.gif"]


class _Recorder(animation.PillowWriter):
    """A PillowWriter that records, at each frame, the data of the artists named by gid."""

    instances: list = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.seen = []
        self.colors = []
        self.outfile_seen = None
        _Recorder.instances.append(self)

    def setup(self, fig, outfile, dpi=None):
        self.outfile_seen = str(outfile)
        super().setup(fig, outfile, dpi)

    def grab_frame(self, **kwargs):
        ax = self.fig.axes[0]
        self.seen.append({line.get_gid(): _line_data(line) for line in ax.get_lines()})
        self.colors.append({line.get_gid(): line.get_color() for line in ax.get_lines()})
        super().grab_frame(**kwargs)


def _line_data(line) -> np.ndarray:
    """The points of a 3D line (…, 3) or of a 2D one (…, 2)."""
    if hasattr(line, "get_data_3d"):
        return np.stack(line.get_data_3d(), axis=-1)
    return np.column_stack([np.asarray(v, dtype=float) for v in line.get_data()])


def _enu(p):
    p = np.asarray(p)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def test_frames_draw_agents_thrust_and_edges(complete, tmp_path, monkeypatch):
    _Recorder.instances.clear()
    monkeypatch.setattr(animation, "PillowWriter", _Recorder)
    r = complete
    arm = 0.2
    anim.animate(r, tmp_path / "a.gif", max_frames=4, dpi=30, arm=arm)
    (w,) = _Recorder.instances
    idx = anim.frame_indices(len(r.t), 4)
    assert len(w.seen) == 4
    names = [a.name for a in r.scenario.agents]
    for k, seen in zip(idx, w.seen, strict=True):
        for i, nm in enumerate(names):
            np.testing.assert_array_equal(seen[f"agent:{nm}"][0], _enu(r.rho[k, i]))
            np.testing.assert_array_equal(seen[f"ref:{nm}"][0], _enu(r.rho_r[k, i]))
            # thrust along −b3 (NED), one arm at hover thrust m g
            a = r.scenario.agents[i].params
            tip = r.rho[k, i] - r.R[k, i, :, 2] * arm * r.f[k, i] / (a.mass * a.g)
            np.testing.assert_allclose(seen[f"thrust:{nm}"][1], _enu(tip), rtol=0, atol=1e-12)
            trail = seen[f"trail:{nm}"]
            np.testing.assert_array_equal(trail[-1], _enu(r.rho[k, i]))
        b1 = seen["b1"].reshape(-1, 3, 3)
        np.testing.assert_allclose(b1[:, 1] - b1[:, 0], _enu(arm * r.R[k, :, :, 0]), atol=1e-12)
        assert len(seen["edges"]) == 3 * 10  # complete graph on five agents
        np.testing.assert_allclose(seen["rho_f"][0], _enu([0.5 * r.t[k], 0.0, -1.0]), atol=1e-12)
    assert w.outfile_seen.endswith(".gif") and w.outfile_seen != str(tmp_path / "a.gif")


def test_mp4_without_ffmpeg_is_a_clear_error(complete, tmp_path, monkeypatch):
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    with pytest.raises(ParameterError, match=r"\.mp4 needs ffmpeg"):
        anim.animate(complete, tmp_path / "run.mp4")
    assert list(tmp_path.iterdir()) == []


class _FakeFFMpeg(_Recorder):
    """Stands in for FFMpegWriter where ffmpeg is not installed: frames saved as a GIF."""

    def __init__(self, fps=5, codec=None, **kwargs):
        super().__init__(fps=fps)
        self.codec = codec

    def finish(self):
        self._frames[0].save(self.outfile, format="GIF", save_all=True, append_images=self._frames[1:],
                             duration=int(1000 / self.fps), loop=0)  # fmt: skip


def test_mp4_with_ffmpeg_uses_the_ffmpeg_writer(complete, tmp_path, monkeypatch):
    _Recorder.instances.clear()
    monkeypatch.setattr(animation.writers, "is_available", lambda name: name == "ffmpeg")
    monkeypatch.setattr(animation, "FFMpegWriter", _FakeFFMpeg)
    out = anim.animate(complete, tmp_path / "run.mp4", fps=8, max_frames=3, dpi=25)
    (w,) = _Recorder.instances
    assert isinstance(w, _FakeFFMpeg) and w.fps == 8 and w.codec == "h264"
    assert w.outfile_seen.endswith(".mp4") and w.outfile_seen != str(out)
    assert w.outfile_seen.startswith(str(tmp_path))
    frames = _frames(out)
    assert len(frames) == 3
    assert frames[0].shape[0] % 2 == 0 and frames[0].shape[1] % 2 == 0  # h264 needs even sizes
    assert [p.name for p in tmp_path.iterdir()] == ["run.mp4"]


@pytest.mark.parametrize(
    ("name", "kw", "match"),
    [
        ("run.avi", {}, r"unknown suffix '\.avi'"),
        ("run", {}, "unknown suffix ''"),
        ("run.gif", {"fps": 0}, "fps must be a positive number"),
        ("run.gif", {"max_frames": 0}, "max_frames must be an integer"),
    ],
)
def test_bad_arguments(complete, tmp_path, name, kw, match):
    with pytest.raises(ParameterError, match=match):
        anim.animate(complete, tmp_path / name, **kw)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_write_leaves_target_alone(complete, tmp_path, monkeypatch):
    target = tmp_path / "run.gif"
    anim.animate(complete, target, max_frames=2, dpi=20)
    before = target.read_bytes()
    calls = []
    grab = animation.PillowWriter.grab_frame

    def failing(self, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        grab(self, **kwargs)

    monkeypatch.setattr(animation.PillowWriter, "grab_frame", failing)
    with pytest.raises(KeyboardInterrupt):
        anim.animate(complete, target, max_frames=5, dpi=20)
    with pytest.raises(KeyboardInterrupt):
        calls.clear()
        anim.animate(complete, tmp_path / "new.gif", max_frames=5, dpi=20)
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]
    assert target.read_bytes() == before


# --- unicycles: the robots in the plane ------------------------------------------------------------


@pytest.fixture(scope="module")
def unicycles():
    """The coupled Section 3.4 run, 1 s, with an 80 N wheel limit: r1's wheels clip at the start."""
    res = run_unicycle(thesis_34(coupled=True, duration=1.0, wheel_force_max=80.0))
    assert res.ok and res.analysis["wheel_saturated"]
    return res


def test_unicycle_gif_has_the_frames_and_they_differ(unicycles, tmp_path):
    out = unicycles.animate(tmp_path / "sub" / "u.gif", fps=10, max_frames=5, dpi=40)  # the method
    assert out == tmp_path / "sub" / "u.gif"
    frames = _frames(out)
    assert len(frames) == 5 and all(f.shape == (240, 280, 3) for f in frames)
    for a, b in zip(frames, frames[1:], strict=False):
        assert np.any(a != b)
    with Image.open(out) as im:
        assert im.info["duration"] == 100
    assert [p.name for p in out.parent.iterdir()] == ["u.gif"]


def test_unicycle_frames_draw_the_robots_in_the_plane(unicycles, tmp_path, monkeypatch):
    _Recorder.instances.clear()
    monkeypatch.setattr(animation, "PillowWriter", _Recorder)
    r, arm = unicycles, 0.1
    anim.animate(r, tmp_path / "u.gif", max_frames=4, dpi=30, arm=arm)
    (w,) = _Recorder.instances
    assert w.fig.axes[0].name == "rectilinear" and w.fig.axes[0].get_aspect() == 1.0  # 2D, one scale
    idx = anim.frame_indices(len(r.t), 4)
    sat = r.wheel_saturated[idx] > 0
    assert sat.any() and not sat.all()  # both wheel colours are exercised
    assert len(w.seen) == 4
    for m, (k, seen, colors) in enumerate(zip(idx, w.seen, w.colors, strict=True)):
        for i, nm in enumerate(r.names):
            p = r.rho[k, i]
            h = np.array([np.cos(r.phi[k, i]), np.sin(r.phi[k, i])])
            lat = np.array([-h[1], h[0]])
            np.testing.assert_array_equal(seen[f"agent:{nm}"][0], p)
            np.testing.assert_array_equal(seen[f"ref:{nm}"][0], r.rho_r[k, i])
            np.testing.assert_array_equal(seen[f"trail:{nm}"][-1], p)
            head = seen[f"heading:{nm}"]
            np.testing.assert_allclose(head[1] - head[0], arm * h, atol=1e-12)  # along the heading φ
            nose = seen[f"body:{nm}"][2]
            np.testing.assert_allclose(nose, p + 0.95 * arm * h, atol=1e-12)
            wheels = seen[f"wheels:{nm}"].reshape(2, 3, 2)[:, :2]  # two NaN-separated segments
            np.testing.assert_allclose(wheels.mean(axis=1), [p + 0.75 * arm * lat, p - 0.75 * arm * lat],
                                       atol=1e-12)  # fmt: skip
            np.testing.assert_allclose(wheels[:, 1] - wheels[:, 0], [0.8 * arm * h] * 2, atol=1e-12)
            assert (colors[f"wheels:{nm}"] == "tab:red") == bool(sat[m, i]), (k, nm)
            hr = seen[f"ref_heading:{nm}"]
            phr = r.phi_r[k, i]
            np.testing.assert_allclose(hr[1] - hr[0], 0.8 * arm * np.array([np.cos(phr), np.sin(phr)]),
                                       atol=1e-12)  # fmt: skip
        edge = seen["edges"]  # the one coupled pair (r1, r2)
        assert edge.shape == (3, 2)
        np.testing.assert_array_equal(edge[:2], r.rho[k])
        np.testing.assert_array_equal(seen["rho_f"][0], r.rho_f[k])
        axes = seen["frame_axes"].reshape(2, 3, 2)
        c, s = np.cos(r.phi_f[k]), np.sin(r.phi_f[k])
        np.testing.assert_allclose(
            axes[:, 1] - axes[:, 0], 1.5 * arm * np.array([[c, s], [-s, c]]), atol=1e-12
        )
    np.testing.assert_array_equal(w.seen[0]["rho_f_path"], r.rho_f)
    assert w.outfile_seen.endswith(".gif") and w.outfile_seen != str(tmp_path / "u.gif")


def test_unicycle_mp4_with_and_without_ffmpeg(unicycles, tmp_path, monkeypatch):
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    with pytest.raises(ParameterError, match=r"\.mp4 needs ffmpeg"):
        unicycles.animate(tmp_path / "u.mp4")
    assert list(tmp_path.iterdir()) == []
    _Recorder.instances.clear()
    monkeypatch.setattr(animation.writers, "is_available", lambda name: name == "ffmpeg")
    monkeypatch.setattr(animation, "FFMpegWriter", _FakeFFMpeg)
    out = anim.animate(unicycles, tmp_path / "u.mp4", fps=8, max_frames=3, dpi=25)
    (w,) = _Recorder.instances
    assert isinstance(w, _FakeFFMpeg) and w.fps == 8 and w.codec == "h264"
    assert w.outfile_seen.endswith(".mp4") and w.outfile_seen != str(out)
    frames = _frames(out)
    assert len(frames) == 3 and frames[0].shape[0] % 2 == 0 and frames[0].shape[1] % 2 == 0
    assert [p.name for p in tmp_path.iterdir()] == ["u.mp4"]
