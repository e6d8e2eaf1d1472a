"""``[defaults.hardware]``: the hardware of every agent without its own ``[agents.hardware]`` (which
replaces it whole); the writer puts hardware shared by all agents there, and the round trip is lossless."""

from __future__ import annotations

import dataclasses

import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios.files import difference, dumps, loads
from fleetform.scenarios.thesis import thesis_pair
from fleetform.vehicles.hardware import HardwareConfig

HW = dict(
    layout="+", arm=0.17, c_tau=0.016, thrust_max=4.0, motor_time_constant=0.02, saturation="keep-torque"
)


def _pair(*hardware):
    sc = thesis_pair(1.0, duration=1.0)
    agents = tuple(
        dataclasses.replace(a, hardware=None if hw is None else HardwareConfig(**hw, agent=a.name))
        for a, hw in zip(sc.agents, hardware, strict=True)
    )
    return dataclasses.replace(sc, agents=agents)


def _section(text: str, header: str) -> str:
    return text.split(header, 1)[1].split("\n[", 1)[0]


def test_shared_hardware_is_written_once_under_defaults_and_read_back_exactly():
    sc = _pair(HW, HW)
    text = dumps(sc)
    assert text.count("[defaults.hardware]") == 1 and "[agents.hardware]" not in text
    assert 'layout = "+"' in _section(text, "[defaults.hardware]")
    back = loads(text)
    assert difference(sc, back) is None
    assert [a.hardware.agent for a in back.agents] == ["uav1", "uav2"]
    assert dumps(back) == text


@pytest.mark.parametrize("hardware", [(HW, None), (None, HW), (HW, {**HW, "arm": 0.2})])
def test_hardware_that_differs_between_agents_stays_with_each_agent(hardware):
    sc = _pair(*hardware)
    text = dumps(sc)
    assert "[defaults.hardware]" not in text
    assert text.count("[agents.hardware]") == sum(h is not None for h in hardware)
    back = loads(text)
    assert difference(sc, back) is None and dumps(back) == text


def test_an_agents_own_hardware_table_replaces_the_default_whole():
    text = dumps(_pair(HW, HW))
    own = "\n[agents.hardware]\nthrust_max = 6.0\n"
    at = text.index("[[agents]]", text.index("[[agents]]") + 1)  # the second agent's entry
    end = text.index("[agents.initial]", at)
    back = loads(text[:end] + own.lstrip("\n") + "\n" + text[end:])
    first, second = (a.hardware for a in back.agents)
    assert first == HardwareConfig(**HW, agent="uav1")
    assert second == HardwareConfig(thrust_max=6.0, agent="uav2")  # the library defaults, not [defaults]


def test_a_bad_default_hardware_value_is_refused_naming_the_field():
    text = dumps(_pair(HW, HW)).replace("thrust_max = 4.0", "thrust_max = -1.0")
    with pytest.raises(ParameterError, match=r"defaults\.hardware\.thrust_max"):
        loads(text)
