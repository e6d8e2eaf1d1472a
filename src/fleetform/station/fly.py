"""``fleetform fly SCENARIO --out DIR``: the station and every vehicle as real processes on
loopback, the impairment relays of non-ideal links in a thread, one flight, one result.

Order: keys (DIR/keys, made if absent), scenario file (DIR/scenario.toml: every process reads
the same file, and the handshake compares its hash), relays bound, vehicles started and ready,
with ``[sensing]`` the localization source (``fleetform locate``) started and ready, station started (handshake) and ready, one start instant sent to all, the flight, every child
reaped (SIGKILL after a grace period; children also die with this process, PR_SET_PDEATHSIG).
The result (DIR/result.nc, the format of ``run``: ``plot``, ``report`` and ``export`` read it)
holds the vehicles' true states at the control instants and the commands they applied; the
reference and diagnostics are re-evaluated from those states by the same compiled controller.
DIR/flight.json holds the link and timing statistics (no key material).

Exit code (:func:`fly`): 0 when every child ended by itself with 0, or was stopped on request
(``kills``, the SIGTERM with which ``fly`` stops what runs after Ctrl-C). A child that exited
non-zero or died of a signal unrequested, or that still ran :data:`DEADLINE_GRACE` s after the
flight's end (stopped then: SIGTERM, SIGKILL after 2 s), makes it 1, with one ``error:`` line per
such child on stderr naming it, its exit status and what was written: the result is written all
the same (a vehicle's state held from its record's end on).

``kills`` (testing aid): ``[("station", 1.0), ("uav2", 2.0)]`` SIGKILLs a process at that flight time.
"""

from __future__ import annotations

import contextlib
import json
import math
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from .._atomic import write_text
from ..errors import ParameterError
from ..scenarios.files import save
from ..vehicles import layout as L
from .keys import key_path, make_keys
from .network import NetworkConfig
from .relay import Impairment, Relay, RelayHub
from .runtime import Ports, control_period, die_with_parent

__all__ = ["fly"]

_MAIN = "import sys; from fleetform.cli import main; sys.exit(main())"


def _child_preexec() -> None:
    """In each child before it starts: die with ``fly``, and ignore Ctrl-C. A terminal's Ctrl-C
    goes to the whole process group; ``fly`` alone handles it (it stops the station, so that the
    vehicles land on their watchdogs, then writes the result), and a vehicle that died of the
    same SIGINT would stop mid-air instead of landing."""
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _sigint_deferred():
    """Hold a Ctrl-C back until the block is done, then raise it. Popen runs the interpreter's
    fork hooks (threading's, logging's) in this process; a KeyboardInterrupt raised inside one is
    "unraisable" and was lost: one Ctrl-C in five while a child started went unseen and the
    flight went on. Outside the main thread (no signal handlers there) a plain block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: hit.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        raise KeyboardInterrupt


class _Child:
    def __init__(self, name: str, argv: list[str], log: Path, what: str):
        self.name = name
        self.what = what  # how an error line names it: "vehicle 2 (uav2)", "station", ...
        self.started = False  # sent its start instant
        self.requested = False  # killed on request (``kills``) or stopped by fly (SIGTERM)
        self.log = log
        self.logf = open(log, "wb")
        with _sigint_deferred():
            self.proc = subprocess.Popen(
                [sys.executable, "-c", _MAIN, *argv], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=self.logf, preexec_fn=_child_preexec,
            )  # fmt: skip

    def last_error(self) -> str:
        self.logf.flush()
        lines = [x for x in self.log.read_text(errors="replace").splitlines() if x.strip()]
        err = [x for x in lines if x.startswith("error:")]
        return (err or lines or [f"{self.name} exited with code {self.proc.returncode}"])[-1]

    def wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if select.select([self.proc.stdout], [], [], 0.2)[0]:
                line = self.proc.stdout.readline().decode().strip()
                if line == "ready":
                    return
                if not line and self.proc.poll() is not None:
                    break
            elif self.proc.poll() is not None:
                break
        self.proc.poll()
        code = self.proc.returncode
        raise _ChildFailed(self, 2 if code in (2, None) else 1)

    def start(self, t0: float) -> None:
        self.started = True
        try:
            self.proc.stdin.write(f"start {t0!r}\n".encode())
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass

    def stop(self, grace: float = 2.0) -> None:
        if self.proc.poll() is None:
            self.requested = True
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.logf.close()


class _ChildFailed(Exception):
    def __init__(self, child: _Child, code: int):
        super().__init__(child.last_error())
        self.child, self.code = child, code


def fly(scenario, out, *, keys=None, kills=(), ready_timeout: float = 300.0, status: bool = False,
        announce: bool = False) -> int:  # fmt: skip
    """Fly ``scenario`` (validated) with its processes; writes DIR/result.nc and DIR/flight.json.
    Returns the exit code (0 ok, 1 a failure during the flight: a child that failed at its start,
    or one that exited non-zero, died of a signal unrequested or still ran at the deadline, each
    named in an ``error:`` line on stderr, which says what was written; 2 bad input at the start;
    130 Ctrl-C: everyone landed, the result written). Ctrl-C before the start instant was sent stops
    every child at once and raises KeyboardInterrupt(:data:`INTERRUPTED_BEFORE_START`), nothing
    written (the command line prints it as its one line and exits 130). ``announce``: one line
    on stderr at the start."""
    net = scenario.network or NetworkConfig()
    names = list(scenario.names)
    net.validate(names)
    T, _, _ = control_period(net, scenario.integration.dt)
    if scenario.sensing is not None:
        from .observe import check_timeouts

        check_timeouts(scenario, net)
    for who, _t in kills:
        if who != "station" and who not in names:
            raise ParameterError(
                f"fly --kill: {who!r} is neither 'station' nor an agent ({', '.join(names)})"
            )
    out = Path(out)
    (out / "records").mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    keys_dir = Path(keys) if keys is not None else out / "keys"
    vids = list(range(1, len(names) + 1))
    if keys is None and not all(key_path(keys_dir, f"vehicle-{v}").exists() for v in vids):
        make_keys(keys_dir, vids, force=True)
    state = out / "state"
    state.mkdir(exist_ok=True)
    scen = save(scenario, out / "scenario.toml")
    ports = Ports(net.port, len(names))
    rng = np.random.default_rng(net.seed)
    relays, up_port, down_port = [], {}, {}
    for v, nm in zip(vids, names, strict=True):
        up, down = net.link(nm, "uplink"), net.link(nm, "downlink")
        up_port[v] = ports.uplink_relay(v) if not up.ideal else ports.station
        down_port[v] = ports.downlink_relay(v) if not down.ideal else ports.vehicle(v)
        if not up.ideal:
            relays.append(
                Relay(
                    f"{nm}-uplink", up_port[v], ("127.0.0.1", ports.station), Impairment(up, rng.spawn(1)[0])
                )
            )
        if not down.ideal:
            relays.append(
                Relay(
                    f"{nm}-downlink",
                    down_port[v],
                    ("127.0.0.1", ports.vehicle(v)),
                    Impairment(down, rng.spawn(1)[0]),
                )
            )
    loc_port = ports.station
    if scenario.sensing is not None and not net.localization.ideal:
        loc_port = ports.localization_relay
        relays.append(
            Relay(
                "localization",
                loc_port,
                ("127.0.0.1", ports.station),
                Impairment(net.localization, rng.spawn(1)[0]),
            )
        )
    hub = RelayHub(relays, t0=math.inf)  # before the start (hub.t0 below) no blackout window applies
    children: dict[str, _Child] = {}
    hung: set[str] = set()
    common = ["--keys", str(keys_dir), "--state", str(state)]
    code = 0
    try:
        hub.start()
        for v, nm in zip(vids, names, strict=True):
            argv = ["vehicle", "--id", str(v), str(scen), *common, "--to-port", str(up_port[v]),
                    "--record", str(out / "records" / f"vehicle-{v}.npz")]  # fmt: skip
            children[nm] = _Child(nm, argv, out / "logs" / f"vehicle-{v}.log", f"vehicle {v} ({nm})")
        for nm in names:
            children[nm].wait_ready(ready_timeout)
        if scenario.sensing is not None:
            argv = ["locate", str(scen), *common, "--to-port", str(loc_port),
                    "--record", str(out / "records" / "locate.npz")]  # fmt: skip
            children["locate"] = _Child(
                "locate", argv, out / "logs" / "locate.log", "localization source (locate)"
            )
            children["locate"].wait_ready(ready_timeout)
        argv = ["station", str(scen), *common, "--record", str(out / "records" / "station.npz")]
        argv += [x for v in vids for x in ("--down-port", f"{v}={down_port[v]}")]
        children["station"] = _Child("station", argv, out / "logs" / "station.log", "station")
        children["station"].wait_ready(ready_timeout)
        t0 = time.monotonic() + 0.3
        hub.t0 = t0
        for c in children.values():
            c.start(t0)
        if announce:
            print(f"flying {scenario.name or 'the scenario'}: {len(names)} vehicles, {net.mode} mode, "
                  f"{scenario.integration.duration:g} s (Ctrl-C lands everyone)", file=sys.stderr, flush=True)  # fmt: skip
        pending = sorted(kills, key=lambda x: x[1])
        deadline = t0 + scenario.integration.duration + DEADLINE_GRACE
        while time.monotonic() < deadline and any(c.proc.poll() is None for c in children.values()):
            while pending and time.monotonic() >= t0 + pending[0][1]:
                who, _ = pending.pop(0)
                if children[who].proc.poll() is None:
                    children[who].requested = True
                    children[who].proc.kill()
            time.sleep(0.02)
        # still running at the deadline (hung, stopped): a failure; stopped below, by ``finally``
        hung = {c.name for c in children.values() if c.proc.poll() is None}
    except KeyboardInterrupt:
        if not any(c.started for c in children.values()):
            # Ctrl-C before the start: nothing flew, so nothing lands and no result exists; the
            # children (waiting for their start) are stopped at once, by ``finally`` below
            raise KeyboardInterrupt(INTERRUPTED_BEFORE_START) from None
        # Ctrl-C: stop the station; the vehicles land on their watchdogs, then the result is written
        code = 130
        if "station" in children:
            children["station"].stop()
        _wait_landed(out, vids, [children.get(nm) for nm in names], net.land_after + LANDING_TIMEOUT)
    except _ChildFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.code
    finally:
        for c in children.values():
            c.stop()
        hub.close()
    failed = {}
    for c in children.values():
        status = _failure(c, c.name in hung, scenario.integration.duration)
        if status is not None:
            failed[c.name] = status
    ends, missing = _write_result(scenario, out, T, hub.stats(), kills)
    for nm in missing:
        failed[nm] = f"{failed[nm]}, left no record" if nm in failed else "left no record"
    if missing:
        (out / "result.nc").unlink(missing_ok=True)  # not one of an earlier flight into DIR
        wrote = f"wrote {out}/flight.json only (no result.nc: {', '.join(missing)} left no record)"
    else:
        wrote = f"wrote {out}/result.nc and {out}/flight.json"
    for nm, status in failed.items():
        c = children[nm]
        if nm in ends and not missing:  # a vehicle whose record ends before the flight's end
            detail = f" (result.nc: {nm}'s recorded states to t = {ends[nm]:.2f} s, the last one held after)"
        elif nm == "station" and not (out / "records" / "station.npz").exists():
            detail = " (flight.json without a station section: the station left no record)"
        else:
            detail = ""
        print(f"error: {c.what}: {status}; {wrote}{detail}", file=sys.stderr, flush=True)
    return 1 if failed and code == 0 else code


#: how long (s) after the flight's end (start instant + duration) ``fly`` waits for its children
#: to exit by themselves; one still running then is stopped and fails the flight (exit 1)
DEADLINE_GRACE = 30.0


def _failure(c: _Child, hung: bool, duration: float) -> str | None:
    """Why child ``c`` fails the flight (its exit status, for an error line), or None: it exited
    0, or was killed or stopped on request."""
    if hung:
        return (
            f"still running at the deadline ({duration:g} s + {DEADLINE_GRACE:g} s after the start), stopped"
        )
    rc = c.proc.returncode
    if rc is None or rc == 0 or c.requested:
        return None
    if rc < 0:
        try:
            sig = signal.Signals(-rc).name
        except ValueError:
            sig = f"signal {-rc}"
        return f"killed by {sig} (not requested)"
    return f"exited with code {rc} ({c.last_error()})"


#: the one line of a Ctrl-C before the start (``fleetform fly`` exits 130, nothing written)
INTERRUPTED_BEFORE_START = "interrupted before the start; nothing flew, no result written"

#: after Ctrl-C, how long (s) beyond net.land_after fly waits for every vehicle to be on the ground
LANDING_TIMEOUT = 120.0


def _wait_landed(out: Path, vids, procs, timeout: float) -> None:
    """Wait until every vehicle's record (flushed by the vehicle every second) ends in ``landed``,
    or its process has ended, or ``timeout`` (s) has passed."""
    import zipfile

    from .vehicle import MODES

    deadline = time.monotonic() + timeout
    landed = MODES.index("landed")
    while time.monotonic() < deadline:
        done = 0
        for v, c in zip(vids, procs, strict=True):
            if c is None or c.proc.poll() is not None:
                done += 1
                continue
            try:
                mode = np.load(out / "records" / f"vehicle-{v}.npz")["mode"]
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):  # not flushed yet
                continue
            done += bool(mode.size and mode[-1] == landed)
        if done == len(vids):
            return
        time.sleep(0.25)


def _write_result(scenario, out: Path, T: float, relay_stats: dict, kills) -> tuple[dict, list]:
    """Write DIR/result.nc and DIR/flight.json. Returns ({name: the flight time (s) its record
    ends at} for each vehicle whose record ends before the flight's end, [the names of the
    vehicles that left no record]); with any of the latter, flight.json alone is written."""
    from ..control.controller import Controller
    from ..sim.result import REC_S_COLS, SimResult

    names = list(scenario.names)
    n = len(names)
    K = int(round(scenario.integration.duration / T))
    t = np.arange(K + 1) * T
    X = np.zeros((K + 1, n, L.NX))
    U = np.zeros((K + 1, n, L.NU_OUT))
    vehicles, ends, missing = {}, {}, []
    for v, nm in enumerate(names, start=1):
        path = out / "records" / f"vehicle-{v}.npz"
        if not path.exists():
            missing.append(nm)
            continue
        r = np.load(path)
        m = min(len(r["t"]), K + 1)
        if m < K + 1:
            ends[nm] = float(t[m - 1]) if m else 0.0
        X[:m, v - 1], U[:m, v - 1] = r["X"][:m], r["U"][:m]
        X[m:, v - 1], U[m:, v - 1] = X[m - 1, v - 1], 0.0  # a killed vehicle: its last state
        vehicles[nm] = {
            "samples": int(m),
            "events": [[float(a), str(b)] for a, b in zip(r["events_t"], r["events"], strict=True)],
            "commands": int(r["commands"]), "late_commands": int(r["late"]),
            "counts": dict(zip(r["count_names"].tolist(), r["counts"].tolist(), strict=True)),
            "compiled_in_flight": r["compiled_in_flight"].tolist(),
        }  # fmt: skip
    if not missing:
        ctrl = Controller.from_scenario(scenario)
        S = np.zeros((K + 1, n, REC_S_COLS.size))
        A = np.zeros((K + 1, n, L.NA))
        for k in range(K + 1):
            ctrl.evaluate(t[k], X[k].copy())
            S[k] = ctrl._S[:, REC_S_COLS]
            A[k] = ctrl._A
        result = SimResult(
            scenario=scenario, t=t, X=X, U=U, A=A, S=S, P=ctrl.P, fault=None, analysis=ctrl.analysis
        )
        result.to_netcdf(out / "result.nc")
    stats = {
        "control_period_s": T,
        "vehicles": vehicles,
        "relays": relay_stats,
        "kills": [list(k) for k in kills],
    }
    sp = out / "records" / "station.npz"
    if sp.exists():
        r = np.load(sp)
        cyc = int(r["cycles"])
        late = r["late"][:cyc]
        comp = r["compute"][:cyc]
        stats["station"] = {
            "cycles": cyc,
            "lateness_ms": {
                q: float(np.percentile(late, p) * 1e3) for q, p in (("p50", 50), ("p99", 99), ("max", 100))
            },
            "compute_ms": {
                q: float(np.percentile(comp, p) * 1e3) for q, p in (("p50", 50), ("p99", 99), ("max", 100))
            },
            "counts": dict(zip(r["count_names"].tolist(), r["counts"].tolist(), strict=True)),
            "lost": dict(zip(r["lost_names"].tolist(), r["lost_t"].tolist(), strict=True)),
            "fault": str(r["fault"]),
            "localization_events": [
                [float(a), str(b)] for a, b in zip(r["loc_events_t"], r["loc_events"], strict=True)
            ],
            "detections_applied": int(r["detections"]),
            "imu_samples": int(r["imu_samples"]),
            "compiled_in_flight": r["compiled_in_flight"].tolist(),
        }
    lp = out / "records" / "locate.npz"
    if lp.exists():
        stats["locate"] = {"sent": int(np.load(lp)["sent"])}
    write_text(out / "flight.json", json.dumps(stats, indent=2) + "\n")
    return ends, missing
