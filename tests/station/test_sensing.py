"""The localization source and the observer in the station (scenarios with ``[sensing]``): real
processes on loopback (``fly`` starts vehicles, ``fleetform locate`` and the station), a free block
of ports, a few seconds of flight at 25 Hz."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ports import free_base
from procs import killed_after, started
from test_split import flown

from fleetform.api import load
from fleetform.errors import ParameterError
from fleetform.station.network import LinkImpairment, NetworkConfig
from fleetform.vehicles import layout as L

OBS = "appendix-a-pair-observer"


def test_camera_observer_and_localization_lost(tmp_path):
    """appendix-a-pair-observer in split mode; the localization link blacks out at t_b = 2 s.

    Before: locate sends about 5 frames/s of both agents, each stamped with its capture time,
    late by the A.3 chain (0.2 s to 0.43 s) and within a few noise σ (1 cm) of the vehicle's true
    position at that time; the station's observer, from HIGHRES_IMU and those detections, keeps
    its estimate as close to the truth as the measured run's observer (median below 8 cm).
    After: the station holds everyone on the observer once no detection is newer than network.localization_timeout, stops commanding after
    the observer's timeout (sensing.track_timeout_s), and every vehicle lands on its watchdog."""
    t_b = 2.0
    sc = load(OBS, ["integration.duration=8.0"])
    net = NetworkConfig(mode="split", control_rate=25.0, imu_rate=100.0, port=free_base(2), command_wait=0.2,
                        ground=1.0, descent_rate=1.0, localization=LinkImpairment(blackouts=((t_b, 100.0),)))  # fmt: skip
    sc = dataclasses.replace(sc, network=net)
    res, stats = flown(tmp_path, sc)
    out = tmp_path / "flight"
    cam = sc.sensing.localization
    # -- the detections locate sent (its record), against the vehicles' truth
    d = np.load(out / "records" / "locate.npz")
    n = len(sc.names)
    sent = d["t_arrival"] < t_b  # those the station could receive
    assert sent.sum() >= 0.7 * cam.rate_hz * (t_b - cam.worst_delay_s) * n
    delay = d["t_arrival"] - d["t_capture"]
    assert np.all(delay >= cam.search_min_s - 1e-9) and np.all(delay <= cam.worst_delay_s + 1e-9)
    err = []
    for i in range(n):
        rows = d["truth"] == i
        true = np.stack(
            [np.interp(d["t_capture"][rows], res.t, res.X[:, i, L.RHO + c]) for c in range(3)], -1
        )
        err.append(d["position"][rows] - true)
    err = np.concatenate(err)
    sigma = float(np.max(cam.noise_std))
    assert np.all(np.abs(err) < 5 * sigma + 0.005)  # + 5 mm: the 40 ms truth samples interpolated
    st = stats["station"]
    # all but those that locate, late on a loaded machine, sent into the blackout
    assert st["detections_applied"] >= 0.6 * sent.sum() and st["imu_samples"] > 0
    # -- the observer's estimates (the station's record) against the truth, before the blackout
    r = np.load(out / "records" / "station.npz")
    before = (r["t"] > 0.5) & (r["t"] < t_b)
    est = np.linalg.norm(
        r["X"][before][:, :, :3] - res.X[np.searchsorted(res.t, r["t"][before])][:, :, :3], axis=-1
    )
    print(
        f"observer position error before the blackout: median {np.median(est):.3g} m, max {est.max():.3g} m"
    )
    # the offline measured run of the same observer (sim/measured.py, 100 Hz) over 0.5–2 s:
    # median 4.6 cm, max 13 cm (measured); the station's must be of that order
    assert np.median(est) < 0.08 and est.max() < 0.2
    # -- localization lost: hold on the observer, then land
    ev = dict((w, t) for t, w in st["localization_events"])
    last = d["t_capture"][sent].max()  # the newest capture the station can have had
    sure = d["t_capture"][d["t_arrival"] < t_b - 0.1].max()  # and one it surely had
    assert set(ev) == {"hold", "land"}, st["localization_events"]
    # at the first control instant past each timeout; + 0.3 s: a loaded machine's late cycles
    assert sure + net.localization_timeout <= ev["hold"] <= last + net.localization_timeout + 0.3
    assert sure + sc.sensing.track_timeout_s <= ev["land"] <= last + sc.sensing.track_timeout_s + 0.3
    for nm in sc.names:
        modes = [m for _, m in stats["vehicles"][nm]["events"]]
        assert modes[-3:] == ["hold", "land", "landed"], (nm, modes)
    assert np.allclose(res.X[-1, :, L.RHO + 2], net.ground)


def test_split_mode_converges_through_30_percent_loss_on_every_link(tmp_path):
    """Issue 10: appendix-a-pair-observer in split mode, 30 % of the datagrams lost on every
    vehicle's uplink and downlink and on the localization link, on top of the camera's A.3 delays,
    25 Hz: the formation converges from 1.5 m and its tracking error stays below 10 cm over the
    last 3 s of a 13 s flight (measured 7.0 cm on 2 busy xdist workers; strict real time over
    30 s: max 8.2 cm after 8 s, docs/station.md "Lossy flights"). ``command_wait`` 0.2 s keeps
    the shared machine's load out of the loop (strict real time on 2 loaded workers, IMU samples
    came after their tick, the observer lost both agents and the flight went 48 m off; with the
    gate-aware watch the station now holds and lands then). The localization timeouts are
    raised for the lossy link (3 s / 4 s: twelve frames of one agent lost in a row), so the
    station never holds."""
    duration = 13.0
    sc = load(OBS, [f"integration.duration={duration}", "sensing.track_timeout_s=4.0"])
    lossy = LinkImpairment(loss=0.3)
    net = NetworkConfig(mode="split", control_rate=25.0, imu_rate=100.0, port=free_base(2), ground=1.0,
                        descent_rate=1.0, uplink=lossy, downlink=lossy, localization=lossy,
                        localization_timeout=3.0, command_wait=0.2)  # fmt: skip
    res, stats = flown(tmp_path, dataclasses.replace(sc, network=net))
    e = np.linalg.norm(res.rho_e, axis=-1).max(axis=1)  # the worse agent's tracking error (m)
    last = res.t >= duration - 3.0
    print(f"tracking error {e[0]:.3g} m → max {e[last].max():.3g} m over the last 3 s")
    assert e[0] > 1.0 and e[last].max() < 0.10, e[last].max()
    st = stats["station"]
    assert st["localization_events"] == [] and st["lost"] == {}, st
    relay = stats["relays"]["localization"]
    assert 0.2 < relay["lost"] / relay["received"] < 0.4, relay  # the loss did happen
    for nm in sc.names:
        assert stats["vehicles"][nm]["events"] == [], stats["vehicles"][nm]


def test_locate_needs_a_camera(tmp_path):
    """A scenario without [sensing] has no camera to simulate: one line, before binding a port."""
    from fleetform.station.locate import Locate

    with pytest.raises(
        ParameterError, match=r"^locate: scenario 'thesis-4.3-pair-k1' has no \[sensing\] table"
    ):
        Locate(load("thesis-4.3-pair-k1"), tmp_path)


def test_locate_takes_part_in_the_scenario_handshake(tmp_path):
    """Station, vehicles and the localization source compare the scenario's hash: a locate on
    another scenario file than the station's, or than the vehicles', is one line and exit 2 on
    the side that reads the other's hash; nothing is left running."""
    import re

    from test_processes import _assert_no_children, _cli

    from fleetform.scenarios.files import save
    from fleetform.station.keys import make_keys

    k = tmp_path / "k"
    make_keys(k, [1, 2])
    sc = load(OBS, ["integration.duration=30.0"])
    sc = dataclasses.replace(sc, network=NetworkConfig(control_rate=25.0, imu_rate=100.0, port=free_base(2)))
    a = save(sc, tmp_path / "a.toml")
    b = save(dataclasses.replace(sc, description="another"), tmp_path / "b.toml")
    hexes = r"[0-9a-f]{16}"
    # the station (a) reads the hash of a locate (b) waiting for its start
    with killed_after(started(b, k, ["locate"])):
        code, err = _cli("station", str(a), "--keys", str(k), "--now")
    assert code == 2 and len(err) == 1, err
    assert re.fullmatch(
        rf"error: handshake: the localization source \(locate\) flies scenario {hexes}, the station {hexes}",
        err[0],
    ), err
    # a locate (b) reads the hashes of vehicles (a) waiting for their start
    with killed_after(started(a, k, *(["vehicle", "--id", str(v)] for v in (1, 2)))):
        code, err = _cli("locate", str(b), "--keys", str(k), "--now")
    assert code == 2 and len(err) == 1, err
    assert re.fullmatch(
        rf"error: handshake: vehicle ([12]) \(uav\1\) flies scenario {hexes}, the localization source {hexes}",
        err[0],
    ), err
    _assert_no_children()


def test_worst_age_of_the_newest_detection_and_timeouts_refused(tmp_path):
    """Without loss, the newest capture the station holds of an agent is at most the camera's
    worst delay plus one frame period old (A.3: 0.43 + 0.2 s): a simulated camera over 1000 s,
    read every millisecond, reaches that bound (to 2 %) and never exceeds it. A
    localization_timeout below it, or an observer timeout not beyond it, is one line at fly's
    start, before any process or port."""
    from fleetform.sensing.localization import Camera
    from fleetform.station import fly as fly_mod
    from fleetform.station.observe import worst_age

    sc = load(OBS)
    cfg = sc.sensing.localization
    cam = Camera(cfg, 1, np.random.default_rng(3))
    rows = [cam.observe(t, np.zeros((1, 3)), np.zeros(1)) for t in cam.capture_times(0.0, 1000.0)]
    cap = np.concatenate([r.t_capture for r in rows])
    arr = np.concatenate([r.t_arrival for r in rows])
    order = np.argsort(arr)
    newest = np.maximum.accumulate(cap[order])
    tk = np.arange(1.0, 999.0, 0.001)
    age = tk - newest[np.searchsorted(arr[order], tk, side="right") - 1]
    bound = worst_age(cfg, LinkImpairment())
    assert bound == pytest.approx(0.63)
    assert age.max() <= bound and age.max() > 0.98 * bound, age.max()
    late = LinkImpairment(delay=0.05)
    assert worst_age(cfg, late) == pytest.approx(0.68)
    for net, sensing, msg in (
        (NetworkConfig(localization_timeout=0.6), {}, r"^network\.localization_timeout: 0\.6 s is shorter than the newest detection's worst age 0\.63 s"),
        (NetworkConfig(localization_timeout=0.65, localization=late), {}, r"^network\.localization_timeout: 0\.65 s .* worst age 0\.68 s"),
        (NetworkConfig(), {"track_timeout_s": 1.0}, r"^sensing\.track_timeout_s: 1 s must exceed network\.localization_timeout = 1 s"),
    ):  # fmt: skip
        bad = dataclasses.replace(sc, network=net, sensing=dataclasses.replace(sc.sensing, **sensing))
        with pytest.raises(ParameterError, match=msg):
            fly_mod.fly(bad, tmp_path / "f")
        assert not (tmp_path / "f").exists()


def test_localization_watch_counts_only_detections_the_observer_applied():
    """A detection outside the observer's χ² gate (5 m off its estimate) does not count as
    localization for the station's watch; one at the estimate does."""
    from fleetform.sensing.localization import Detections
    from fleetform.sim.run import pack
    from fleetform.station.observe import StationObserver

    sc = load(OBS)
    X0 = pack(sc)[0]
    obs = StationObserver(sc, 0.01, X0)
    obs.advance(0.5)
    rho = obs.estimate(0.5, [0, 1]).rho

    def frame(tc, pos):
        return Detections(np.full(2, tc), np.full(2, 0.5), pos, np.zeros(2), np.arange(2), np.arange(2))

    obs.take_detection(frame(0.2, rho + 5.0))
    obs.advance(0.52)
    assert np.all(obs.last_seen == 0.0) and obs.applied == 0 and obs.obs.rejected == 2
    obs.take_detection(frame(0.3, rho))
    obs.advance(0.54)
    assert np.allclose(obs.last_seen, 0.3) and obs.applied == 2
