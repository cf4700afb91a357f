"""Every failure path of ``swarmplan plan`` has a machine-readable ``diagnosis_kind``.

Each kind is triggered with a bundled scenario and an override (no new files), and read
back from plan.json, from the warning line, and from ``Plan.from_json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import shapely

import planner
from planner.cli import main
from planner.plan_result import DIAGNOSIS_KINDS, Plan, diagnosis_kind_of
from planner.problem import Cell
from planner.scenario import load_scenario

TUNNEL = "paper-tunnel-ellipse"

CASES = {
    # the start ellipse around (-23, 12) crosses the left bound x = -25
    "invalid_start": (TUNNEL, ["--set", "robots.initial.normal.mean=[-23,12]"], "infeasible"),
    # the goal region of s = 20 around (69, 23) crosses the right bound x = 70
    "invalid_goal": (TUNNEL, ["--set", "goal.mu=[69,23]"], "infeasible"),
    # a 1-wide robot in a 5-wide tunnel (the bundled failing scenario)
    "too_narrow": ("radius-too-large", [], "infeasible"),
    # 55 length units in 10 s at speed 1
    "horizon_too_short": (TUNNEL, ["--set", "robots.max_speed=1"], "infeasible"),
    # the wall closed: the start is in a pocket of free space
    "no_route": (
        "auto-no-route",
        ["--set", "world.obstacles[1]=[[18,14.5],[22,14.5],[22,30],[18,30]]"],
        "infeasible",
    ),
    "solver_failed": (TUNNEL, ["--set", "planner.max_iterations=2"], "solver_failed"),
    # one interval per phase, no growth of the region, no refinement: clips between nodes
    "verification_failed": (
        TUNNEL,
        [
            *("--set", "planner.intervals_per_phase=1", "--set", "planner.region_inflation=0"),
            *("--set", "planner.max_refinements=0", "--set", "planner.max_mesh_refinements=0"),
        ],
        "verification_failed",
    ),
    "time_limit": (TUNNEL, ["--time-limit", "0.001"], "time_limit"),
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_each_kind_reaches_plan_json(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    scenario, extra, status = CASES[kind]
    out = tmp_path / "o"
    code = main(["plan", scenario, "--no-plots", "-q", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 1, err
    data = json.loads((out / "plan.json").read_text())
    assert (data["status"], data["diagnosis_kind"]) == (status, kind), data["diagnosis"]
    assert f": {status} [{kind}]: " in err
    assert Plan.from_json(data).diagnosis_kind == kind
    assert not (out / "plan.csv").exists()


def test_time_limit_names_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(
        ["plan", TUNNEL, "--no-plots", "-q", "--out", str(tmp_path), "--time-limit", "0.02"]
    )
    assert code == 1
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["status"] == "time_limit"
    assert "time limit of 0.02 s" in data["diagnosis"]
    # either IPOPT's max_wall_time stopped the first solve, or no solve started
    assert data["solver"]["return_status"] in ("Maximum_WallTime_Exceeded", "not_run")


def test_invalid_corridor_from_the_api() -> None:
    """A hand-made cell crossing an obstacle (the file refuses it; a problem can carry it)."""
    scenario = load_scenario(TUNNEL)
    left, _, right = scenario.corridor_cells()
    crossing = Cell(shapely.box(-10, 20, 62, 25.5), "crossing")  # into the wall y <= 20.5
    plan = planner.plan(scenario.to_problem(cells=(left, crossing, right)))
    assert plan.status == "infeasible"
    assert plan.diagnosis_kind == "invalid_corridor", plan.diagnosis


def test_kinds_of_the_findings_and_the_statuses() -> None:
    assert diagnosis_kind_of("verified", None) is None
    for status in ("solver_failed", "verification_failed", "time_limit"):
        assert diagnosis_kind_of(status, "anything") == status
    findings = {
        "start: the shape is degenerate (s1 = 0, s2 = 1)": "invalid_start",
        "separation: the start's closest robots are d0 = 0.1 apart": "invalid_start",
        "the start region is not inside free space": "invalid_start",
        "goal.s: min(s1, s2) = 0.001 is below s_min": "invalid_goal",
        "the goal region is not inside free space at any orientation": "invalid_goal",
        "horizon: 10 s is too short for max_speed = 1": "horizon_too_short",
        "cell 2: too narrow for the group: needs 3, is 1 wide": "too_narrow",
        "the overlap of a and b: too short for the group under the density limit": "too_narrow",
        "no route wide enough: the narrowest gap on the best route is 1 wide": "too_narrow",
        "a and b: consecutive cells do not overlap, so the group cannot pass": "no_route",
        "the goal region is in a pocket of free space not connected to the start": "no_route",
        "c: the cell leaves the world bounds (0, 0, 1, 1)": "invalid_corridor",
        "the map is too complex for the automatic corridor within 5 s": "time_limit",
    }
    for text, kind in findings.items():
        assert diagnosis_kind_of("infeasible", text) == kind, text
    assert set(findings.values()) | {"solver_failed", "verification_failed"} == set(DIAGNOSIS_KINDS)


def test_a_kind_must_be_known_and_is_derived_when_left_out() -> None:
    problem = load_scenario(TUNNEL).to_problem()
    with pytest.raises(ValueError, match=r"plan\.diagnosis_kind: expected one of"):
        Plan(status="infeasible", problem=problem, diagnosis="x", diagnosis_kind="oops")
    assert Plan(status="solver_failed", problem=problem, diagnosis="x").diagnosis_kind == (
        "solver_failed"
    )


def test_a_plan_verified_before_the_limit_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    """The limit passes after the first solve: its verified plan stands, unpolished."""
    import dataclasses

    import planner.solve

    calls = []

    def past() -> bool:
        calls.append(1)
        return len(calls) > 1

    monkeypatch.setattr(planner.solve, "_past_deadline", past)
    scenario = load_scenario(TUNNEL)
    options = dataclasses.replace(scenario.planner, time_limit=100.0)
    plan = planner.plan(scenario, options)
    assert plan.status == "verified" and plan.diagnosis_kind is None
    assert "time limit of 100 s" in plan.solver["mesh"]["stopped"]
    assert len(calls) == 2  # the first solve, then the continuation that did not start
