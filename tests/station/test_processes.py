"""The station and its vehicles as real processes over real loopback sockets (bounded in time: each
flight lasts a few seconds of flight time; every child is reaped by ``fly``).

The machine these tests run on is shared (2 cores, several test runs at once), so the ideal-link
reproduction flies at 25 Hz with ``command_wait`` (docs/station.md): at 100 Hz a loaded machine
misses the one-tick deadline and the flight departs from the offline run by centimetres, which
``fly`` reports as late commands in flight.json."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from ports import free_base
from procs import killed_after, nothing_compiled_in_flight, started

from fleetform.api import load
from fleetform.scenarios.files import save
from fleetform.sim.result import SimResult
from fleetform.sim.run import run
from fleetform.station import fly as fly_mod
from fleetform.station.network import LinkImpairment, NetworkConfig
from fleetform.vehicles import layout as L

PAIR = "thesis-4.3-pair-k1"
RATE, HOLD = 25.0, 40  # 25 Hz control, dt = 1 ms


def _scenario(duration: float, port: int, **net):
    sc = load(PAIR, [f"integration.duration={duration}", f"integration.hold={HOLD}"])
    cfg = dict(control_rate=RATE, imu_rate=100.0, port=port, ground=1.0, descent_rate=1.0)
    cfg.update(net)
    return dataclasses.replace(sc, network=NetworkConfig(**cfg))


def _flight(tmp_path, sc, kills=()):
    out = tmp_path / "flight"
    code = fly_mod.fly(sc, out, kills=kills)
    stats = json.loads((out / "flight.json").read_text())
    nothing_compiled_in_flight(stats)
    return code, SimResult.from_netcdf(out / "result.nc"), stats


def _rho(res):
    return res.X[:, :, L.RHO : L.RHO + 3]


def _events(stats, name):
    return stats["vehicles"][name]["events"]


def test_ideal_links_reproduce_run(tmp_path):
    sc = _scenario(3.0, free_base(2), command_wait=0.2)
    code, res, stats = _flight(tmp_path, sc)
    assert code == 0
    off = run(dataclasses.replace(sc, network=None))
    idx = np.searchsorted(off.t, res.t - 1e-9)
    assert np.allclose(off.t[idx], res.t)
    err = np.linalg.norm(_rho(res) - _rho(off)[idx], axis=-1)
    assert err.max() < 0.01, f"max {err.max():.3g} m; flight stats {stats['vehicles']}"
    assert stats["station"]["lost"] == {} and stats["station"]["counts"]["accepted"] > 0
    refused = {k: v for k, v in stats["station"]["counts"].items() if k != "accepted" and v}
    assert refused == {}
    # the result is that of run: plot/report/export read it
    assert (tmp_path / "flight" / "scenario.toml").exists()
    assert not any("key" in p.name for p in (tmp_path / "flight").glob("*.*") if p.is_file())


def test_command_blackout_one_vehicle_holds_then_lands(tmp_path):
    t_b = 1.0
    sc = _scenario(
        6.0, free_base(2),
        agents=(("uav2", LinkImpairment(), LinkImpairment(blackouts=((t_b, 100.0),))),),
    )  # fmt: skip
    code, res, stats = _flight(tmp_path, sc)
    assert code == 0
    ev = dict((m, t) for t, m in _events(stats, "uav2"))
    net = sc.network
    assert t_b < ev["hold"] <= t_b + net.hold_after + 0.1
    assert ev["land"] <= t_b + net.land_after + 0.1
    i2 = sc.names.index("uav2")
    z_land = res.X[np.searchsorted(res.t, ev["land"]), i2, L.RHO + 2]
    assert ev["landed"] <= ev["land"] + (net.ground - z_land) / net.descent_rate + 1.0
    assert res.X[-1, i2, L.RHO + 2] == pytest.approx(net.ground)
    # the rest keeps flying: no failsafe, still tracking off the ground
    assert _events(stats, "uav1") == []
    i1 = sc.names.index("uav1")
    assert res.X[-1, i1, L.RHO + 2] < net.ground - 0.3
    assert "uav2" in stats["station"]["lost"]


def test_station_sigkill_all_vehicles_land(tmp_path):
    sc = _scenario(6.0, free_base(2))
    code, res, stats = _flight(tmp_path, sc, kills=[("station", 1.0)])
    assert code == 0  # a requested kill is no failure
    for nm in sc.names:
        modes = [m for _, m in _events(stats, nm)]
        assert modes[-3:] == ["hold", "land", "landed"], (nm, modes)
    assert np.allclose(res.X[-1, :, L.RHO + 2], sc.network.ground)


def test_vehicle_sigkill_marked_lost_others_continue(tmp_path):
    t_k = 1.0
    sc = _scenario(3.0, free_base(2))
    code, res, stats = _flight(tmp_path, sc, kills=[("uav2", t_k)])
    assert code == 0  # a requested kill is no failure
    lost = stats["station"]["lost"]
    assert set(lost) == {"uav2"} and t_k < lost["uav2"] <= t_k + sc.network.lost_after + 0.1
    assert _events(stats, "uav1") == []
    assert stats["vehicles"]["uav1"]["samples"] == len(res.t)


# --- a child that fails mid-flight, unrequested: exit 1, one line naming it, the result written --


def _child_pid(parent: int, *argv: str) -> int | None:
    """The pid of ``parent``'s child started as ``fleetform ARGV...`` (fly's children run
    ``python -c MAIN ARGV...``), or None."""
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline") as fh:
                cmd = fh.read().split("\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and cmd[3 : 3 + len(argv)] == list(argv):
            return int(d)
    return None


def _mid_flight(out, v: int, deadline: float) -> None:
    """Wait until vehicle ``v`` has flushed its first record (about 0.7 s into the flight)."""
    while not (out / "records" / f"vehicle-{v}.npz").exists():
        assert time.monotonic() < deadline, "the flight did not start"
        time.sleep(0.05)
    time.sleep(0.3)


def test_vehicle_killed_unrequested_fails_the_flight(tmp_path):
    """A vehicle that dies mid-flight unrequested (SIGKILL from outside, not ``--kill``): fly
    exits 1 with one line naming it and what was written (the result, its state held from its
    record's end). It used to exit 0 and print "wrote …": only the station's exit was looked at."""
    sc = _scenario(3.0, free_base(2))
    path = save(sc, tmp_path / "pair.toml")
    out = tmp_path / "flight"
    p = subprocess.Popen([sys.executable, "-c", fly_mod._MAIN, "fly", str(path), "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)  # fmt: skip
    try:
        assert p.stderr.readline().startswith("flying "), p.stderr.read()
        _mid_flight(out, 2, time.monotonic() + 60)
        pid = _child_pid(p.pid, "vehicle", "--id", "2")
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        stdout, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 1, (stdout, err)
    assert stdout == ""  # no "wrote …" as for a good flight
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.fullmatch(
        rf"error: vehicle 2 \(uav2\): killed by SIGKILL \(not requested\); wrote {out}/result.nc and "
        rf"{out}/flight.json \(result.nc: uav2's recorded states to t = [0-9.]+ s, the last one held after\)",
        lines[0],
    ), err
    stats = json.loads((out / "flight.json").read_text())
    res = SimResult.from_netcdf(out / "result.nc")
    assert 0 < stats["vehicles"]["uav2"]["samples"] < len(res.t)
    assert "uav2" in stats["station"]["lost"] and _events(stats, "uav1") == []


def test_vehicle_hung_at_the_deadline_fails_the_flight(tmp_path, monkeypatch, capsys):
    """A vehicle stopped mid-flight (SIGSTOP: hung) is still running at the deadline: fly stops
    it (SIGKILL after the SIGTERM grace) and returns 1 with one line naming it; the result is
    written. It used to count as a success."""
    import threading

    monkeypatch.setattr(fly_mod, "DEADLINE_GRACE", 3.0)  # instead of 30 s after the flight's end
    sc = _scenario(3.0, free_base(2))
    out = tmp_path / "flight"
    got = []
    th = threading.Thread(target=lambda: got.append(fly_mod.fly(sc, out)))
    th.start()
    try:
        _mid_flight(out, 1, time.monotonic() + 60)
        pid = _child_pid(os.getpid(), "vehicle", "--id", "1")
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
    finally:
        th.join(120)
    assert got == [1]
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "error: vehicle 1 (uav1): still running at the deadline (3 s + 3 s after the start), "
        f"stopped; wrote {out}/result.nc and {out}/flight.json"
    ), lines
    stats = json.loads((out / "flight.json").read_text())
    assert (out / "result.nc").exists() and "uav1" in stats["station"]["lost"]
    _assert_no_children()


# --- bad input: one line, non-zero exit, nothing left running -------------------------------------


def _cli(*argv, timeout=240):
    p = subprocess.run(
        [sys.executable, "-c", fly_mod._MAIN, *argv], capture_output=True, text=True, timeout=timeout
    )
    return p.returncode, p.stderr.strip().splitlines()


def test_vehicle_id_not_in_scenario(tmp_path):
    from fleetform.station.keys import make_keys

    make_keys(tmp_path / "k", [1, 2])
    code, err = _cli("vehicle", "--id", "3", PAIR, "--keys", str(tmp_path / "k"), "--now")
    assert code == 2 and err == [
        "error: vehicle --id: 3 is not a vehicle of scenario 'thesis-4.3-pair-k1' (1: uav1, 2: uav2)"
    ]


def test_key_file_missing_or_world_readable(tmp_path):
    from fleetform.station.keys import make_keys

    k = tmp_path / "k"
    make_keys(k, [1])
    os.chmod(k / "vehicle-1.key", 0o644)
    code, err = _cli("vehicle", "--id", "1", PAIR, "--keys", str(k), "--now")
    assert code == 2 and len(err) == 1 and "mode 0644, readable or writable by others" in err[0]
    code, err = _cli("vehicle", "--id", "2", PAIR, "--keys", str(k), "--now")
    assert code == 2 and len(err) == 1 and "vehicle-2.key is missing" in err[0]


def test_port_in_use_fly_stops_cleanly(tmp_path):
    port = free_base(2)
    sc = _scenario(1.0, port)
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", port))  # the station's port
    try:
        code = fly_mod.fly(sc, tmp_path / "f")
    finally:
        blocker.close()
    assert code == 2
    log = (tmp_path / "f" / "logs" / "station.log").read_text()
    assert f"error: network: UDP port {port} on 127.0.0.1 is in use" in log
    _assert_no_children()


def test_mismatched_scenario_refused_at_handshake(tmp_path):
    from fleetform.station.keys import make_keys

    k = tmp_path / "k"
    make_keys(k, [1, 2])
    port = free_base(2)
    a = save(_scenario(2.0, port), tmp_path / "a.toml")
    b = save(dataclasses.replace(_scenario(2.0, port), description="another"), tmp_path / "b.toml")
    with killed_after(started(a, k, *(["vehicle", "--id", str(v)] for v in (1, 2)))):
        code, err = _cli("station", str(b), "--keys", str(k), "--now")
    # whichever vehicle's handshake the station reads first is named (the two start concurrently)
    assert (
        code == 2
        and len(err) == 1
        and re.match(
            r"error: handshake: vehicle ([12]) \(uav\1\) flies scenario [0-9a-f]+, the station [0-9a-f]+$",
            err[0],
        )
    )


def test_rate_the_machine_cannot_hold(tmp_path):
    """1 kHz for 100 agents: the cycle's work (controller and 100 signed commands), measured at
    start, does not fit half a millisecond."""
    from fleetform.station.bench import fleet
    from fleetform.station.keys import make_keys

    make_keys(tmp_path / "k", range(1, 101))
    sc = fleet(100).scenario
    sc = dataclasses.replace(
        sc, integration=dataclasses.replace(sc.integration, duration=1.0),
        network=NetworkConfig(control_rate=1000.0, imu_rate=1000.0, port=free_base(2)),
    )  # fmt: skip
    path = save(sc, tmp_path / "fast.toml")
    code, err = _cli("station", str(path), "--keys", str(tmp_path / "k"), "--now")
    assert code == 2 and len(err) == 1
    assert err[0].startswith("error: network.control_rate: 1000 Hz leaves 1 ms per cycle; this machine needs")


def _assert_no_children():
    time.sleep(0.2)
    mine = os.getpid()
    out = subprocess.run(["ps", "-o", "pid=,ppid=", "-e"], capture_output=True, text=True).stdout
    kids = [int(a) for a, b in (line.split() for line in out.splitlines()) if int(b) == mine]
    kids = [k for k in kids if _alive(k)]
    assert kids == [], kids


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().split()[2] != "Z"


def _fly_a_pair_for_30_s(tmp_path):
    """``fleetform fly`` of a free pair (30 s) in a session of its own: (the process, its --out,
    the scenario)."""
    sc = _scenario(30.0, free_base(2))
    path = save(sc, tmp_path / "pair.toml")
    out = tmp_path / "flight"
    p = subprocess.Popen([sys.executable, "-c", fly_mod._MAIN, "fly", str(path), "--out", str(out)],
                         stderr=subprocess.PIPE, text=True, start_new_session=True)  # fmt: skip
    return p, out, sc


def test_ctrl_c_on_fly_lands_everyone_then_writes_the_result(tmp_path):
    """Ctrl-C as a terminal sends it, to fly's whole process group: fly alone handles it (its
    children ignore SIGINT), stops the station, waits while every vehicle lands on its watchdog,
    writes result.nc and flight.json, says so in one line and exits 130; nothing is left running."""
    p, out, sc = _fly_a_pair_for_30_s(tmp_path)
    try:
        line = p.stderr.readline()  # "flying …" once every process has started
        assert line.startswith("flying "), line
        time.sleep(2.0)
        os.killpg(p.pid, signal.SIGINT)
        err = p.stderr.read()
        assert p.wait(120) == 130, err
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    lines = err.strip().splitlines()
    assert lines == [
        f"error: interrupted; the vehicles landed; wrote {out}/result.nc and {out}/flight.json"
    ], err
    stats = json.loads((out / "flight.json").read_text())
    # the station stopped by SIGTERM saved its record (a clean stop): flight.json has its section
    assert stats["station"]["cycles"] > 0 and stats["station"]["counts"]["accepted"] > 0
    res = SimResult.from_netcdf(out / "result.nc")
    for nm in sc.names:
        modes = [m for _, m in _events(stats, nm)]
        assert modes[-3:] == ["hold", "land", "landed"], (nm, modes)
        assert res.X[-1, sc.names.index(nm), L.RHO + 2] == pytest.approx(sc.network.ground)
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):  # no process of fly's group is left
        os.killpg(p.pid, 0)


def test_ctrl_c_on_fly_before_the_start_stops_at_once(tmp_path):
    """Ctrl-C while the vehicles wait for their start (the station still starting): nothing flew,
    so fly stops every child at once, writes no result, prints one line and exits 130 (it used to
    wait land_after + 120 s for vehicles that never flew, then fail on their missing records)."""
    p, out, sc = _fly_a_pair_for_30_s(tmp_path)
    try:
        deadline = time.monotonic() + 240
        # fly opens the station's log once every vehicle is ready (waiting for its start)
        while not (out / "logs" / "station.log").exists():
            assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
            time.sleep(0.02)
        os.killpg(p.pid, signal.SIGINT)
        t = time.monotonic()
        assert p.wait(30) == 130
        took = time.monotonic() - t
        err = p.stderr.read()
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert err.strip().splitlines() == [f"error: {fly_mod.INTERRUPTED_BEFORE_START}"], err
    assert took < 15, took  # each child stopped within its 2 s grace
    assert not (out / "result.nc").exists() and not (out / "flight.json").exists()
    time.sleep(0.5)
    ps = subprocess.run(["ps", "-o", "stat=,args=", "-g", str(p.pid)], capture_output=True, text=True)
    assert [x for x in ps.stdout.splitlines() if not x.startswith("Z")] == []  # none left running


def test_sigterm_is_a_clean_stop_record_and_stream_store_written(tmp_path):
    """fly stops its children with SIGTERM: a vehicle stopped so 0.5 s into its flight (before its
    first once-a-second record flush) still writes its record and its stream store, from the
    flight loop's ``finally``, and exits 143. With SIGTERM's default action it died without
    either."""
    from fleetform.station.keys import make_keys

    k, state = tmp_path / "k", tmp_path / "state"
    make_keys(k, [1, 2])
    state.mkdir()
    path = save(_scenario(10.0, free_base(2)), tmp_path / "pair.toml")
    rec = tmp_path / "v1.npz"
    argv = ["vehicle", "--id", "1", "--state", str(state), "--record", str(rec)]
    with killed_after(started(path, k, argv)) as (p,):
        p.stdin.write(f"start {time.monotonic() + 0.1!r}\n")
        p.stdin.flush()
        time.sleep(0.6)
        assert p.poll() is None
        p.send_signal(signal.SIGTERM)
        assert p.wait(20) == 143, p.stderr.read()
    r = np.load(rec)
    assert 1 <= len(r["t"]) <= 25 and r["t"][-1] <= 1.0  # what it flew until the stop
    assert (state / "vehicle-1.streams.json").exists()


def test_station_handshake_needs_every_vehicles_scenario_hash(tmp_path):
    """HEARTBEATs alone never complete the station's handshake (it used to return once any
    message of each vehicle came); the vehicles' matching scenario hashes do."""
    import threading

    from fleetform.errors import ParameterError
    from fleetform.station import wire
    from fleetform.station.keys import make_keys, read_key
    from fleetform.station.protocol import LinkKey, Sender
    from fleetform.station.station import Station

    k = tmp_path / "k"
    make_keys(k, [1, 2])
    port = free_base(2)
    sc = load(str(save(_scenario(2.0, port), tmp_path / "pair.toml")))
    st = Station(sc, k, handshake_s=1.5)
    senders = {v: Sender(LinkKey(read_key(k, f"vehicle-{v}"), v), v, wire.VEHICLE_COMPONENT) for v in (1, 2)}
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stop, with_hash = threading.Event(), threading.Event()

    def vehicles():  # what each vehicle sends while waiting: HEARTBEATs, then also its hash
        while not stop.is_set():
            for s in senders.values():
                tx.sendto(s.pack(wire.heartbeat(s.mav, True)), ("127.0.0.1", port))
                if with_hash.is_set():
                    tx.sendto(s.pack(wire.hash_text(s.mav, wire.scenario_hash(sc))), ("127.0.0.1", port))
            time.sleep(0.05)

    th = threading.Thread(target=vehicles)
    th.start()
    try:
        with pytest.raises(
            ParameterError, match=r"^handshake: no scenario hash from uav1, uav2 within 1.5 s$"
        ):
            st.handshake()
        with_hash.set()
        st.handshake()  # returns
    finally:
        stop.set()
        th.join()
        tx.close()
        st.end.close()


def test_station_waits_for_a_late_report_without_spinning(tmp_path):
    """Waiting for a report that never comes (0.3 s: command_wait) sleeps in select: the CPU time
    is well below the wall time (the old poll(0) after the instant spun: CPU ≈ wall)."""
    from fleetform.station.keys import make_keys
    from fleetform.station.station import Station

    make_keys(tmp_path / "k", [1, 2])
    sc = load(str(save(_scenario(2.0, free_base(2), command_wait=0.3), tmp_path / "pair.toml")))
    st = Station(sc, tmp_path / "k")
    try:
        w, c = time.monotonic(), time.process_time()
        st._wait_reports(time.monotonic(), 0.0, 0)  # no vehicle: nothing ever reports
        w, c = time.monotonic() - w, time.process_time() - c
    finally:
        st.end.close()
    assert 0.29 < w < 1.0
    assert c < 0.3 * w, (c, w)
