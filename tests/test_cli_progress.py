"""Progress of the long steps (planner/progress.py): a bar in a terminal, lines in a log."""

from __future__ import annotations

import io
import json
import re
import time
from pathlib import Path

import pytest

from planner import progress
from planner.cli import main
from planner.progress import Progress, for_command, note


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_mode_is_silent_for_a_short_step_and_speaks_during_a_long_one() -> None:
    log = io.StringIO()
    shown = Progress("lines", log, silent_for=0.05, line_every=0.1)
    with shown.stage("quick"):
        pass
    assert log.getvalue() == ""
    with shown.stage("planning x"):
        note("route 1 of 2", part="route")
        time.sleep(0.12)
        note("route 2 of 2", part="route")
        note("IPOPT on 24 intervals", part="solve")
        time.sleep(0.15)
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("swarmplan: planning x (route 1 of 2)... ")
    assert "swarmplan: planning x (route 2 of 2, IPOPT on 24 intervals)... " in "\n".join(lines)
    assert re.fullmatch(r"swarmplan: planning x done in 0\.\d s", lines[-1])
    # one line at silent_for, then one every line_every: 0.05, 0.15, (0.25): 2 or 3, and the end
    assert 3 <= len(lines) <= 4


def test_verbose_announces_every_step_and_quiet_says_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert for_command(stream=_Terminal()).mode == "off"  # under pytest, as the simulator
    monkeypatch.delenv("PYTEST_CURRENT_TEST")
    log = io.StringIO()
    verbose = for_command(verbose=True, stream=_Terminal())
    assert verbose.mode == "lines" and verbose.silent_for == 0.0
    shown = Progress("lines", log, silent_for=0.0)
    with shown.stage("drawing plan.png"):
        pass
    assert log.getvalue().splitlines() == [
        "swarmplan: drawing plan.png...",
        "swarmplan: drawing plan.png done in 0.0 s",
    ]
    quiet = io.StringIO()
    with Progress("off", quiet).stage("planning"):
        note("nothing to see")
    assert quiet.getvalue() == ""
    assert for_command(quiet=True, stream=_Terminal()).mode == "off"


def test_terminal_gets_a_bar_and_a_step_with_its_own_bar_gets_none(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("PYTEST_CURRENT_TEST")
    screen = _Terminal()
    shown = for_command(stream=screen)
    assert shown.mode == "bar" and shown.terminal
    shown.silent_for = 0.0
    with shown.stage("drawing animation.gif", total=4) as stage:
        for _ in range(4):
            time.sleep(0.02)
            stage.advance()
        time.sleep(0.6)  # one redraw
    text = screen.getvalue()
    assert "drawing animation.gif" in text and "4/4" in text
    screen = _Terminal()
    shown = Progress("bar", screen, silent_for=0.0)
    with shown.stage("tracking the plan with 5 robots", own_bar=True):
        time.sleep(0.05)
    assert screen.getvalue() == ""
    assert for_command(stream=io.StringIO()).mode == "lines"


def test_a_step_cut_short_says_nothing_more() -> None:
    log = io.StringIO()
    with pytest.raises(RuntimeError), Progress("lines", log, silent_for=0.0).stage("planning"):
        raise RuntimeError("stop")
    assert log.getvalue() == "swarmplan: planning...\n"


def test_note_outside_a_step_does_nothing() -> None:
    note("route 1 of 1")  # no stage: no error, nothing kept
    with Progress("off", io.StringIO()).stage("x") as stage:
        note("inside")
    assert stage.title() == "x (inside)"
    note("after")
    assert stage.title() == "x (inside)"


def test_bad_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="mode: expected 'bar', 'lines' or 'off', got 'loud'"):
        Progress("loud", io.StringIO())  # type: ignore[arg-type]


def test_plan_in_a_log_reports_planning_and_its_route(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Under a pipe (pytest's capture is no terminal) planning prints lines on stderr."""
    monkeypatch.setattr(progress, "SILENT_FOR", 0.0)
    monkeypatch.setattr(progress, "LINE_EVERY", 0.1)
    monkeypatch.delenv("PYTEST_CURRENT_TEST")  # progress is off under pytest otherwise
    code = main(["plan", "auto-two-gaps", "--no-plots", "--out", str(tmp_path / "o")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    err = captured.err.splitlines()
    assert err[0] == "swarmplan: reading auto-two-gaps..."
    done = next(i for i, line in enumerate(err) if " done in " in line)
    assert err[done].startswith("swarmplan: reading auto-two-gaps done in "), err
    # Between them, at most the lines "reading auto-two-gaps... N s" of a slow read.
    assert all(
        re.fullmatch(r"swarmplan: reading auto-two-gaps\.\.\. \d+ s", x) for x in err[1:done]
    )
    err = err[done + 1 :]
    assert err[0] == "swarmplan: planning auto-two-gaps..."
    assert re.fullmatch(r"swarmplan: planning auto-two-gaps done in \d+\.\d s", err[-1])
    assert any("(route 1 of 1, IPOPT on " in line for line in err[1:-1]), err
    # stdout: the plan's limits line (issue 10), its summary line and, for an automatic
    # corridor, why that route (issue 12).
    out = captured.out.splitlines()
    assert len(out) == 3, out
    assert out[0].startswith("auto-two-gaps: limits: compressed to "), out
    assert out[1].startswith("auto-two-gaps: verified, cost "), out
    assert out[2].startswith("auto-two-gaps: took route 0 (cells 0, 2, 1)"), out
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["diagnosis_kind"] is None
