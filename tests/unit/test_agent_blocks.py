"""An uncoupled fleet integrated in agent blocks on several threads (fleetform.sim.blocks) gives
the same bits as one call over the whole fleet: records, final state, fault."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from fleetform.bench import bench_scenario
from fleetform.errors import ParameterError
from fleetform.sim import blocks
from fleetform.sim.model import Disturbance
from fleetform.sim.run import run


def _recorded(sc, steps=400, every=7):
    return dataclasses.replace(
        sc,
        integration=dataclasses.replace(
            sc.integration, duration=steps * sc.integration.dt, record_every=every
        ),
    )


def _both(monkeypatch, sc, progress=None):
    out = {}
    for threads in ("1", "3"):
        monkeypatch.setenv("FLEETFORM_THREADS", threads)
        out[threads] = run(sc, check_first=False, progress=progress)
    return out["1"], out["3"]


def _same(a, b):
    for key in ("t", "X", "U", "A", "S"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
    assert a.fault == b.fault


@pytest.mark.parametrize("control", ["zoh", "continuous"])
def test_blocks_are_bit_identical_to_one_call(monkeypatch, control):
    sc = _recorded(bench_scenario(3 * blocks.BLOCK_MIN + 5, 10, control=control))
    seen = []
    serial, threaded = _both(monkeypatch, sc, progress=lambda done, total: seen.append(done))
    _same(serial, threaded)
    assert serial.t.size == 400 // 7 + 2 and np.all(np.isfinite(serial.X))
    assert seen[-1] == 400  # progress reported from the blocks too


def test_a_fault_in_one_block_gives_the_serial_fault_and_record(monkeypatch):
    sc = _recorded(bench_scenario(2 * blocks.BLOCK_MIN + 3, 10), steps=3000, every=50)
    agents = list(sc.agents)
    k = len(agents) - 10  # in the last block
    agents[k] = dataclasses.replace(agents[k], disturbance=Disturbance(force=(0.0, 0.0, 1e9), t_on=1.0))
    sc = dataclasses.replace(sc, agents=tuple(agents))
    serial, threaded = _both(monkeypatch, sc)
    assert serial.fault is not None and serial.fault["agent"] == agents[k].name, serial.fault
    assert 1.0 <= serial.fault["time"] < 3.0
    _same(serial, threaded)


def test_coupled_and_small_fleets_stay_on_one_thread(monkeypatch):
    monkeypatch.setenv("FLEETFORM_THREADS", "8")
    assert blocks.agent_threads(1000, uncoupled=False) == 1
    assert blocks.agent_threads(blocks.BLOCK_MIN * 2 - 1, uncoupled=True) == 1
    assert blocks.agent_threads(blocks.BLOCK_MIN * 3, uncoupled=True) == 3
    assert blocks.agent_threads(10**5, uncoupled=True) == 8


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5"])
def test_a_bad_thread_count_is_refused_naming_the_variable_and_value(monkeypatch, bad):
    monkeypatch.setenv("FLEETFORM_THREADS", bad)
    for uncoupled in (True, False):
        with pytest.raises(
            ParameterError,
            match=rf"^FLEETFORM_THREADS: must be a whole number of threads ≥ 1, got '{re.escape(bad)}'$",
        ):
            blocks.agent_threads(1000, uncoupled)
