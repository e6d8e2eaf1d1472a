"""The ``[sensing]`` and ``[agents.hardware]`` tables of scenario files: a named vehicle set with
overrides, an observer table, and the load ↔ dump round trip of what they build."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios import files
from fleetform.scenarios.reader import loads
from fleetform.scenarios.writer import dumps
from fleetform.vehicles.hardware import vehicle_set

PAIR = (Path(__file__).resolve().parents[1] / "data" / "scenarios" / "pair.toml").read_text(encoding="utf-8")
EXTRA = """
[agents.hardware]
set = "ardrone2"
saturation = "keep-torque"

[sensing]
control_rate_hz = 100.0
estimator = "latest"
[sensing.localization]
noise_std = [0.01, 0.02, 0.03]
miss_prob = 0.1
[sensing.observer]
buffer_s = 0.7
compensate_delay = false
[sensing.observer.imu]
rate_hz = 200.0
"""


def test_a_named_set_with_overrides_and_the_round_trip():
    sc = loads(PAIR.replace("duration = 0.01", "duration = 0.5\ndt = 0.0025") + EXTRA)
    hw = sc.agents[1].hardware
    _, ardrone = vehicle_set("ardrone2")
    assert hw.saturation == "keep-torque" and hw.agent == "uav2"
    assert (hw.arm, hw.thrust_max, hw.pwm) == (ardrone.arm, ardrone.thrust_max, ardrone.pwm)
    assert sc.agents[0].hardware is None
    s = sc.sensing
    assert s.estimator == "latest" and s.localization.noise_std == (0.01, 0.02, 0.03)
    assert s.observer.buffer_s == 0.7 and not s.observer.compensate_delay and s.observer.imu.rate_hz == 200.0
    text = dumps(sc)
    assert "set =" not in text  # the writer states every field
    back = loads(text)
    assert files.difference(sc, back) is None
    assert dumps(back) == text


def test_a_control_period_off_the_integration_grid_is_refused():
    bad = (
        PAIR.replace("duration = 0.01", "duration = 0.5\ndt = 0.0025")
        + "\n[sensing]\ncontrol_rate_hz = 300.0\n"
    )
    with pytest.raises(ParameterError, match="sensing.control_rate_hz"):
        loads(bad)
