"""Split mode (docs/station.md): the station sends f, R_D, ω_D, ω̇_D and each vehicle runs the
attitude law (4.32) on board at its tick rate, the compiled function of ``run``
(control/onboard.py). Real processes on loopback, on a free block of ports, a few seconds of
flight; the shared machine flies at 25 Hz with ``command_wait`` like test_processes.py."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
from ports import free_base
from procs import nothing_compiled_in_flight

from fleetform.api import load
from fleetform.sim.result import SimResult
from fleetform.sim.run import run
from fleetform.station import fly as fly_mod
from fleetform.station.network import LinkImpairment, NetworkConfig
from fleetform.vehicles import layout as L

PAIR = "thesis-4.3-pair-k1"


def flown(tmp_path, sc):
    """``fly`` sc into tmp_path/flight: (result, flight statistics); the flight must succeed."""
    out = tmp_path / "flight"
    code = fly_mod.fly(sc, out)
    stats = json.loads((out / "flight.json").read_text())
    assert code == 0, stats
    nothing_compiled_in_flight(stats)
    return SimResult.from_netcdf(out / "result.nc"), stats


def _rho_at(result, t):
    idx = np.searchsorted(result.t, t - 1e-9)
    assert np.allclose(result.t[idx], t)
    return result.X[idx][:, :, L.RHO : L.RHO + 3]


def test_split_mode_converges_and_follows_run(tmp_path):
    """thesis-4.3-pair-k1 in split mode at 25 Hz, 6 s: the formation converges (tracking error
    from 1.5 m to below 0.15 m, as run does) and the flight stays within 4 cm of the offline run
    at the same control rate (hold = T/dt; measured 2.1 cm), less than half of what the 25 Hz
    sampling itself changes (run at 25 Hz against run at every 1 ms step: 6.3 cm); every command
    is a signed attitude setpoint, none late."""
    duration, rate = 6.0, 25.0
    sc = load(PAIR, [f"integration.duration={duration}", "integration.hold=40"])  # dt = 1 ms
    net = NetworkConfig(mode="split", control_rate=rate, imu_rate=100.0, port=free_base(2),
                        command_wait=0.2, ground=1.0, descent_rate=1.0)  # fmt: skip
    sc = dataclasses.replace(sc, network=net)
    res, stats = flown(tmp_path, sc)
    off = run(dataclasses.replace(sc, network=None))
    every = run(
        dataclasses.replace(sc, network=None, integration=dataclasses.replace(sc.integration, hold=1))
    )
    rho = res.X[:, :, L.RHO : L.RHO + 3]
    dev = np.linalg.norm(rho - _rho_at(off, res.t), axis=-1).max()
    sampling = np.linalg.norm(_rho_at(every, res.t) - _rho_at(off, res.t), axis=-1).max()
    e = np.linalg.norm(res.rho_e, axis=-1).max(axis=1)
    print(f"split vs run at {rate:g} Hz: max {dev:.3g} m (25 Hz vs 1 kHz run: {sampling:.3g} m); "
          f"tracking {e[0]:.3g} → {e[-1]:.3g} m")  # fmt: skip
    assert e[0] > 1.0 and e[-1] < 0.15
    assert dev < 0.04 and dev < 0.5 * sampling, stats["vehicles"]
    for nm in sc.names:
        v = stats["vehicles"][nm]
        assert v["events"] == [] and v["commands"] >= 0.9 * duration * rate and v["late_commands"] == 0
    assert stats["station"]["lost"] == {}
    assert {k: v for k, v in stats["station"]["counts"].items() if k != "accepted" and v} == {}


def test_split_mode_flies_through_30_percent_loss(tmp_path):
    """30 % of the datagrams lost on every vehicle's uplink and downlink, strict real time: the
    vehicles bridge lost setpoints on board (no watchdog hold), about 70 % of the setpoints
    arrive, and the formation still converges from 1.5 m to below 0.3 m in 8 s (measured
    0.19 m; central mode under the same loss 0.16 m; run at 25 Hz 0.14 m)."""
    duration, rate = 8.0, 25.0
    sc = load(PAIR, [f"integration.duration={duration}", "integration.hold=40"])
    lossy = LinkImpairment(loss=0.3)
    net = NetworkConfig(mode="split", control_rate=rate, imu_rate=100.0, port=free_base(2), ground=1.0,
                        descent_rate=1.0, uplink=lossy, downlink=lossy)  # fmt: skip
    res, stats = flown(tmp_path, dataclasses.replace(sc, network=net))
    e = np.linalg.norm(res.rho_e, axis=-1).max(axis=1)
    assert e[0] > 1.0 and e[-1] < 0.3, e[-1]
    for nm in sc.names:
        v = stats["vehicles"][nm]
        assert v["events"] == [], v["events"]
        assert 0.5 < v["commands"] / (duration * rate) < 0.9
