"""The localization source and the observer in the station (scenarios with ``[sensing]``): real
processes on loopback (``fly`` starts vehicles, ``fleetform locate`` and the station), a free block
of ports, a few seconds of flight at 25 Hz."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_split import flown, free_base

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


def test_locate_needs_a_camera(tmp_path):
    """A scenario without [sensing] has no camera to simulate: one line, before binding a port."""
    from fleetform.station.locate import Locate

    with pytest.raises(
        ParameterError, match=r"^locate: scenario 'thesis-4.3-pair-k1' has no \[sensing\] table"
    ):
        Locate(load("thesis-4.3-pair-k1"), tmp_path)
