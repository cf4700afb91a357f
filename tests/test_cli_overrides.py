"""Overrides from the command line: ``--set key.path=value``, ``--count``, ``--seed``,
``--horizon``, ``--time-limit`` and ``-v`` (planner/scenario_overrides.py, planner/commands)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from planner.cli import build_parser, main
from planner.commands import VERBOSE_PRINT_LEVEL, load_from_args
from planner.scenario import ScenarioError, load_scenario
from planner.scenario_overrides import apply_overrides, parse_override

TUNNEL = "paper-tunnel-ellipse"


def _load(*argv: str):
    return load_from_args(build_parser().parse_args(["plan", TUNNEL, *argv]))


def test_flags_and_set_reach_the_scenario() -> None:
    s = _load(
        *("--count", "40", "--seed", "7", "--horizon", "12.5", "--time-limit", "30"),
        *("--set", "goal.mu=[48,23]", "--set", "planner.margin=0.05"),
    )
    assert (s.robots.count, s.robots.seed, s.time.horizon) == (40, 7, 12.5)
    assert s.planner.time_limit == 30.0 and s.planner.margin == 0.05
    assert s.goal.mu == (48.0, 23.0)
    assert s.initial_positions().shape == (40, 2)
    assert _load("--horizon", "free", "--set", "objective.time=1").time.horizon == "free"


def test_a_seed_sweep_needs_no_file() -> None:
    starts = [_load("--seed", str(seed)).initial_positions() for seed in (1, 2)]
    assert starts[0].shape == starts[1].shape == (100, 2)
    assert abs(starts[0] - starts[1]).max() > 0.1
    assert (
        _load("--seed", "1").initial_positions() == load_scenario(TUNNEL).initial_positions()
    ).all()


def test_verbose_sets_the_solver_log_unless_a_set_gives_it() -> None:
    assert _load().planner.print_level == 0
    assert _load("-v").planner.print_level == VERBOSE_PRINT_LEVEL
    assert _load("-v", "--set", "planner.print_level=3").planner.print_level == 3


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "2"], "robots.count: expected an integer >= 3, got 2 (from --count 2)"),
        (
            ["--set", "robots.cuont=5"],
            "robots.cuont: unknown key (did you mean 'count'?) (from --set robots.cuont=5)",
        ),
        (
            ["--horizon", "soon"],
            "time.horizon: expected a duration > 0 (seconds) or 'free', got a string ('soon') "
            "(from --horizon soon)",
        ),
        (
            ["--time-limit", "-1"],
            "planner.time_limit: expected a finite number > 0, got -1.0 (from --time-limit -1)",
        ),
        (["--set", "robots.count"], "--set: expected KEY=VALUE, e.g. robots.count=500, got "),
        (["--set", "robots..count=3"], "--set: expected a key path such as robots.count"),
        (["--set", "time.horizon="], "--set time.horizon: expected a value after '=', got nothing"),
        (["--set", "goal.mu=[1,"], "--set goal.mu: not valid YAML at line 1"),
        (
            ["--set", "world.bounds[4]=1"],
            "--set world.bounds[4]=1: expected an index in 0..3 (world.bounds has 4 items), got 4",
        ),
        (
            ["--set", "robots.count.x=1"],
            "--set robots.count.x=1: expected a mapping of keys at robots.count, got",
        ),
        (
            ["--count", "50", "--set", "robots.count=60"],
            "--count: expected one value for robots.count, got --count 50 and "
            "--set robots.count=60",
        ),
    ],
)
def test_bad_overrides_are_one_line_errors_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "o"
    code = main(["plan", TUNNEL, "--no-plots", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"swarmplan: {message}"), err
    assert err.count("\n") == 1
    assert not out.exists()


def test_apply_overrides_leaves_the_document_and_creates_sections() -> None:
    doc = {"robots": {"count": 5}, "world": {"obstacles": [[[0, 0], [1, 0], [1, 1]]]}}
    new = apply_overrides(
        doc,
        [
            parse_override("planner.time_limit=2"),
            parse_override("world.obstacles[0]=[[0,0],[2,0],[2,2]]"),
        ],
    )
    assert new["planner"] == {"time_limit": 2}
    assert new["world"]["obstacles"][0] == [[0, 0], [2, 0], [2, 2]]
    assert doc == {"robots": {"count": 5}, "world": {"obstacles": [[[0, 0], [1, 0], [1, 1]]]}}


def test_load_scenario_takes_overrides_for_a_mapping_too() -> None:
    s = load_scenario(TUNNEL)
    again = load_scenario(s, [parse_override("robots.count=30")])
    assert again.robots.count == 30 and s.robots.count == 100
    with pytest.raises(
        ScenarioError, match=r"robots\.count: expected an integer >= 3, got 1 \(from"
    ):
        load_scenario(s.model_dump(mode="json"), [parse_override("robots.count=1")])


def test_an_override_reaches_plan_json(tmp_path: Path) -> None:
    """--count on a plan that fails its precheck (fast): plan.json records the N planned."""
    argv = ["plan", TUNNEL, "--no-plots", "-q", "--out", str(tmp_path), "--count", "30"]
    code = main([*argv, "--set", "robots.max_speed=1"])
    assert code == 1
    data = json.loads((tmp_path / "plan.json").read_text())
    assert (data["n_robots"], data["problem"]["max_speed"]) == (30, 1.0)
    assert data["diagnosis_kind"] == "horizon_too_short"
