"""The progress bar of long runs: shown on a terminal, hidden by --quiet and when not a terminal."""

from __future__ import annotations

import io

from fleetform import cli
from fleetform.scenarios.thesis import thesis_pair
from fleetform.sim.run import run


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal(monkeypatch):
    term = FakeTerminal()
    monkeypatch.setattr(cli.common.sys, "stderr", term)
    bar = cli.common.Progress("thesis-4.3-pair-k5", quiet=False)
    run(thesis_pair(5.0, duration=0.5), progress=bar)
    text = term.getvalue()
    assert "thesis-4.3-pair-k5:" in text and "/500 [" in text and "step/s" in text


def test_progress_bar_hidden_when_quiet_or_not_a_terminal(monkeypatch):
    for quiet, stream in ((True, FakeTerminal()), (False, io.StringIO())):
        monkeypatch.setattr(cli.common.sys, "stderr", stream)
        bar = cli.common.Progress("x", quiet=quiet)
        run(thesis_pair(5.0, duration=0.2), progress=bar)
        assert stream.getvalue() == ""
