"""The small things of the command line: a closed pipe, ``schema --write``, help text,
"did you mean", the words of ``corridor``, plurals, ``-v``/``-q`` everywhere, run's plan
line (tests/test_cli_run.py, with its slow run) and the goal angle that looks like degrees."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli import COMMANDS, EXIT_CODES, SCHEMA_FILE, build_parser, main
from planner.commands import describe, plural
from planner.scenario import scenario_schema

REPO = Path(__file__).resolve().parents[1]
ALL_COMMANDS = (*COMMANDS, "list", "schema")


def test_list_into_a_closed_pipe_exits_quietly() -> None:
    """``swarmplan list -v | head -2``: no BrokenPipeError traceback, exit 141."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner.cli", "list", "-v"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=REPO,
    )
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()  # what head does after its lines
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == EXIT_CODES["broken_pipe"] == 141
    assert first.startswith(b"auto-")
    assert err == ""


def test_schema_write_goes_to_the_working_folder_or_a_path(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["schema", "--write"]) == 0
    assert (tmp_path / SCHEMA_FILE).read_text() == scenario_schema()
    assert capsys.readouterr().out == f"wrote {tmp_path / SCHEMA_FILE}\n"
    target = tmp_path / "sub"
    target.mkdir()
    assert main(["schema", "--write", str(target)]) == 0  # a folder: the file in it
    assert (target / SCHEMA_FILE).read_text() == scenario_schema()
    assert main(["schema", "--write", str(tmp_path / "x.json"), "-q"]) == 0
    assert capsys.readouterr().out.endswith(f"{target / SCHEMA_FILE}\n")
    assert (tmp_path / "x.json").exists()
    assert main(["schema", "--write", str(tmp_path / "missing" / "x.json")]) == 2
    assert capsys.readouterr().err.startswith("swarmplan: --write: expected a writable file")


def _helps() -> dict[str, str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return {name: sub.choices[name].format_help() for name in ALL_COMMANDS}


def test_help_has_no_rst_markup_and_every_command_a_description_and_v_q() -> None:
    for name, text in _helps().items():
        assert "``" not in text and ":func:" not in text and ":mod:" not in text, name
        parser = build_parser()
        sub = next(a for a in parser._actions if a.dest == "command")
        assert sub.choices[name].description, name
        assert "--verbose, -v" in text and "--quiet, -q" in text, name
    assert describe("``swarmplan x``: plan with :func:`planner.plan` and ``y``\n\nmore ``w``") == (
        "Plan with planner.plan and y\n\nmore w"
    )


@pytest.mark.parametrize(
    ("word", "hint"), [("pln", "did you mean 'plan'?"), ("simulat", "did you mean 'simulate'?")]
)
def test_a_misspelled_command_gets_did_you_mean(
    word: str, hint: str, capsys: pytest.CaptureFixture
) -> None:
    assert main([word, "x"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"swarmplan: unknown command {word!r} ({hint})")
    assert err.count("\n") == 1


def test_plural() -> None:
    assert [plural(n, "cell") for n in (0, 1, 2)] == ["0 cells", "1 cell", "2 cells"]


def test_list_v_says_1_cell(capsys: pytest.CaptureFixture) -> None:
    assert main(["list", "-v"]) == 0
    out = capsys.readouterr().out
    assert "1 cells" not in out
    line = next(x for x in out.splitlines() if x.startswith("paper-expansion "))
    assert "corridor 1 cell " in line
    assert main(["list", "-q"]) == 0
    assert capsys.readouterr().out == ""


def test_corridor_says_what_its_numbers_are(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["corridor", "auto-two-gaps", "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "convex cells, " in out and "overlaps at least " in out
    assert "(the group's thinnest width)" in out
    data = json.loads((tmp_path / "c" / "corridor.json").read_text())
    assert len(data["routes"]) == 1
    assert "best of 1 route: cells [" in out
    assert "narrowest overlap " in out and " wide (the group needs >= " in out


def test_goal_theta_in_degrees_warns(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["plan", "paper-tunnel-ellipse", "--no-plots", "-q", "--out", str(tmp_path)]
    main([*argv, "--set", "goal.theta=60", "--set", "robots.max_speed=1"])  # fails fast
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (
        "swarmplan: goal.theta: 60 is more than 2 pi, but theta is in radians (if 60 is "
        "degrees, write 1.0472); planned as given: the region's orientation is 60 mod pi "
        "= 0.3097 rad"
    )
    main([*argv, "--set", "goal.theta=-6.2", "--set", "robots.max_speed=1"])
    assert "goal.theta" not in capsys.readouterr().err


def test_a_crash_is_exit_70_never_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A crash, even while the commands are loaded, is 70 (an internal error), never 1."""
    import planner.cli

    def broken(*_: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(planner.cli, "build_parser", broken)
    assert main(["list"]) == EXIT_CODES["internal_error"] == 70
    assert "internal error: RuntimeError: boom" in capsys.readouterr().err
