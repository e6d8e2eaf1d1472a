"""The crossing study of the shipped scenario ``appendix-a-crossing`` (read from its file): the robust
tracker makes fewer ID swaps than the nearest-previous-position rule, and the thesis's rule (which keeps
complete markers' IDs) mislabels fewer rows than the nearest rule, on the camera frames of the
references and with the scenario flown (controllers on the observer fed by each rule's labels)."""

from __future__ import annotations

import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios.appendix_a import crossing_closed_loop, crossing_study
from fleetform.scenarios.files import SHIPPED_DIR, load


@pytest.fixture(scope="module")
def crossing():
    return load(SHIPPED_DIR / "appendix-a-crossing.toml")


def test_kinematic_crossing_of_the_shipped_scenario(crossing):
    st = crossing_study(10, seed=0, scenario=crossing)
    assert st.swaps_nearest.sum() > 0  # the agents pass within one frame's step: the nearest rule swaps
    assert st.swaps_robust.sum() < st.swaps_nearest.sum()
    assert st.wrong_thesis.mean() < st.wrong_nearest.mean()


def test_closed_loop_crossing_of_the_shipped_scenario(crossing):
    st = crossing_closed_loop(8, seed=0, scenario=crossing)
    assert not st.faulted["tracker"].any() and not st.faulted["thesis"].any()
    assert st.swaps["nearest"].sum() > 0
    assert st.wrong["thesis"].mean() < st.wrong["nearest"].mean()
    assert st.swaps["tracker"].sum() < st.swaps["nearest"].sum()
    assert st.wrong["tracker"].mean() < st.wrong["nearest"].mean()


def test_closed_loop_crossing_refuses_a_bad_run_count(crossing):
    with pytest.raises(ParameterError, match="crossing.runs"):
        crossing_closed_loop(0, scenario=crossing)
