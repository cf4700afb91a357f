"""Prechecks and summaries of the robots' bodies and speed limit (issue 10).

The separation's variance bound ([BK04] Remark 6 with sigma_min(A)^2 >= min s(t) /
max s(0)) sets a floor of s1, s2, so a cell narrower than the thinnest region at that
floor is infeasible before any solve; the speed limit bounds the centroid's speed, so
the shortest centroid path through the corridor bounds the horizon.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import shapely

import planner
from planner.diagnostics import (
    check_limits,
    horizon_hint,
    limits_summary,
    plan_notes,
    precheck,
    shortest_centroid_path,
    speed_limit_hint,
)
from planner.problem import Cell
from planner.solve import plan
from planner.verify import LimitsCheck
from tests.test_solve import _corridor_problem


def _tunnel(**changes):
    problem = planner.load_scenario("paper-tunnel-ellipse").to_problem()
    return dataclasses.replace(problem, **changes)


def test_a_spacing_too_tight_for_the_tunnel_is_infeasible_before_the_solve():
    # Tunnel 5 wide: half-axis 2.5 - r = 2.4, s <= 2.4^2 / c = 0.625 (c = 9.21, p = 0.99),
    # sigma_min = sqrt(0.625 / 16.2) = 0.196 < 2 r / d0 = 0.4; d0 >= 0.2 / 0.196 = 1.02.
    result = plan(_tunnel(radius=0.1, min_pair_distance=0.5))
    assert result.status == "infeasible"
    assert result.solver["return_status"] == "not_run"
    assert result.diagnosis == (
        "world.corridor[1]: too narrow to keep the bodies apart: the cell is 5 wide, so the "
        "group must be compressed there to min(s1, s2) <= 0.625, where the planner's "
        "variance bound guarantees only sigma_min(A) >= sqrt(0.625 / max(s1, s2)(0) = 16.2) "
        "= 0.196, but the separation needs sigma_min(A) >= (2 r + clearance) / d0 = "
        "0.2 / 0.5 = 0.4 (r = 0.1, clearance = 0, start spacing d0 = 0.5); nor can any "
        "plan: there sigma_min(A) <= sqrt(0.625 / min(s1, s2)(0) = 5.78) = 0.329; it would "
        "fit with a start spacing d0 >= 1.02, or a radius of at most 0.0501."
    )


def test_the_spacing_and_radius_the_finding_offers_do_fit():
    tight = _tunnel(radius=0.1, min_pair_distance=0.5)
    assert precheck(dataclasses.replace(tight, min_pair_distance=1.02), 1e-3) == []
    assert precheck(dataclasses.replace(tight, radius=0.0501), 1e-3) == []
    assert precheck(dataclasses.replace(tight, min_pair_distance=1.01), 1e-3) != []
    assert precheck(_tunnel(radius=0.1, min_pair_distance=2.0), 1e-3) == []


def test_an_overlap_too_narrow_for_the_separation_is_named():
    # Cells 10 wide overlapping in a strip 4 wide: half-axis 1.9, s <= 1.9^2 / 9.21 = 0.392,
    # sigma_min = sqrt(0.392 / 3) = 0.361 < 0.2 / 0.4; radius <= 0.0761 * 2 / 2.0761.
    cells = (Cell(shapely.box(0, 5, 50, 15), "arm A"), Cell(shapely.box(46, 5, 56, 60), "arm B"))
    kw = {"cells": cells, "obstacles": (), "goal_mu": (51.0, 48.0)}

    # A rounder start and goal (s = (3, 2.5)), which the variance bound holds at both
    # ends, so the NLP imposes it (an elongated start or goal leaves the separation to
    # the exact verification).
    def round_start(problem):
        goal = dataclasses.replace(problem.goal, s=(3.0, 2.5))
        return dataclasses.replace(problem, start=problem.start * [1, 1, 1, 1, 10], goal=goal)

    found = precheck(round_start(_corridor_problem(min_pair_distance=0.4, **kw)), 1e-3)
    assert found == [
        "the overlap of arm A and arm B: too narrow to keep the bodies apart: the overlap is 4 "
        "wide, so the group must be compressed there to min(s1, s2) <= 0.392, where the "
        "planner's variance bound guarantees only sigma_min(A) >= sqrt(0.392 / max(s1, s2)(0) "
        "= 3) = 0.361, but the separation needs sigma_min(A) >= (2 r + clearance) / d0 = "
        "0.2 / 0.4 = 0.5 (r = 0.1, clearance = 0, start spacing d0 = 0.4); nor can any plan: "
        "there sigma_min(A) <= sqrt(0.392 / min(s1, s2)(0) = 2.5) = 0.396; it would fit with "
        "a start spacing d0 >= 0.553, or a radius of at most 0.0733"
    ]
    assert precheck(round_start(_corridor_problem(min_pair_distance=0.6, **kw)), 1e-3) == []


def test_the_centroid_path_goes_round_the_corner_of_the_eroded_corridor():
    # L corridor: mu stays r = 0.1 inside the cells, so it bends at (40.1, 14.9).
    problem = _corridor_problem(max_speed=1.0, horizon=10.0)
    expected = math.dist((10, 10), (40.1, 14.9)) + math.dist((40.1, 14.9), (45, 48))
    assert shortest_centroid_path(problem) == pytest.approx(expected, rel=1e-9)
    # A larger planner floor of s erodes more: sqrt(9.21 * 0.25) + 0.1 = 1.617.
    h = math.sqrt(problem.scale * 0.25) + 0.1
    corner = (40.0 + h, 15.0 - h)
    deeper = math.dist((10, 10), corner) + math.dist(corner, (45, 48))
    assert shortest_centroid_path(problem, 0.25) == pytest.approx(deeper, rel=1e-9)
    assert shortest_centroid_path(_corridor_problem(goal_mu=None)) is None


def test_a_horizon_too_short_for_the_speed_limit_names_path_horizon_and_speed():
    problem = _tunnel(radius=0.1, min_pair_distance=2.0, max_speed=5.0)
    straight = math.dist(problem.start[:2], problem.goal.mu)  # 55.7 < the path 57.3
    assert shortest_centroid_path(problem) > straight
    assert check_limits(problem) == [
        "horizon: 10 s is too short for max_speed = 5: the centroid must travel 57.3 (its "
        "shortest path through the corridor), which needs at least 11.5 s, or a speed of 5.73"
    ]
    assert horizon_hint(problem) == (
        "with max_speed = 5 the centroid's shortest path through the corridor (57.3) takes "
        "at least 11.5 s of the 10 s horizon: an average speed of 5.73, 115 % of max_speed"
    )
    # 57.3 / 10 = 5.73 < 6: no finding, but the hint still gives the share.
    fast = dataclasses.replace(problem, max_speed=6.0)
    assert check_limits(fast) == []
    assert horizon_hint(fast).endswith("an average speed of 5.73, 95 % of max_speed")
    assert horizon_hint(dataclasses.replace(problem, max_speed=None)) is None
    free = dataclasses.replace(problem, horizon=None, time_weight=1.0)
    assert horizon_hint(free) is None and check_limits(free) == []


def _limits(**changes) -> SimpleNamespace:
    values = {
        "ok": True, "samples_checked": 100, "min_area_ratio": 0.12, "min_stretch": 0.35,
        "pair_distance_bound": 0.1225, "required_pair_distance": 0.1, "peak_speed": 4.9,
        "max_speed": 5.0,
    }  # fmt: skip
    values.update(changes)
    return SimpleNamespace(limits=LimitsCheck(**values))


def test_limits_summary_states_compression_separation_and_speed():
    assert limits_summary(_limits()) == (
        "compressed to 12 % of the start area (pairs >= 0.35 x their start distance: "
        ">= 0.122, bodies need 0.1); peak speed 4.9 <= 5"
    )
    point = _limits(
        min_area_ratio=0.0061, pair_distance_bound=None, required_pair_distance=None,
        max_speed=None, peak_speed=10.3,
    )  # fmt: skip
    assert limits_summary(point) == (
        "compressed to 0.61 % of the start area (pairs >= 0.35 x their start distance); "
        "peak speed 10.3"
    )
    assert limits_summary(_limits(peak_speed=5.2, ok=False)).endswith("peak speed 5.2 > 5")
    assert limits_summary(_limits(min_area_ratio=1.5)).startswith(
        "never compressed below the start area"
    )
    assert limits_summary(SimpleNamespace(limits=None)) == ""


@pytest.mark.slow
def test_limits_summary_of_a_planned_tunnel_with_bodies():
    result = plan(_tunnel(radius=0.1, min_pair_distance=2.0))
    assert result.status == "verified", result.diagnosis
    summary = limits_summary(result)
    limits = result.limits
    assert limits.pair_distance_bound >= 0.2
    assert summary.startswith(f"compressed to {100 * limits.min_area_ratio:.2g} % ")
    assert "bodies need 0.2); peak speed" in summary


def test_a_goal_shape_too_small_for_the_bodies_is_infeasible_before_the_solve():
    # Start s = (16.2, 5.78), d0 = 2, r = 0.1: the separation needs sigma_min(A) >= 0.1.
    # Sigma_g = A Sigma_0 A^T caps sigma_min(A(T)) at sqrt(min(0.05 / 5.78, 0.1 / 16.2))
    # = 0.0786 for the goal s = (0.1, 0.05), whatever the path ([BK04] Remark 6).
    tight = _tunnel(
        radius=0.1, min_pair_distance=2.0, goal=planner.GoalSpec((50, 23), s=(0.1, 0.05))
    )
    result = plan(tight)
    assert result.status == "infeasible" and result.diagnosis_kind == "invalid_goal"
    assert result.solver["return_status"] == "not_run"
    assert result.diagnosis == (
        "goal.s: too small for the separation of the bodies: the goal shape s = (0.1, 0.05) "
        "compresses the group too far: from the start's s = (16.2, 5.78) every plan ends "
        "with sigma_min(A) <= "
        "sqrt(min(0.05 / 5.78, 0.1 / 16.2)) = 0.0786, but the separation needs "
        "sigma_min(A) >= (2 r + clearance) / d0 = 0.2 / 2 = 0.1: no plan can guarantee that "
        "every pair of bodies stays apart; a goal with both variances at least 0.01 times "
        "the start's (s >= (0.162, 0.0579)) would do."
    )
    # The goal it offers passes; the aligned map then ends at sigma_min(A) >= 0.1.
    offered = dataclasses.replace(tight, goal=planner.GoalSpec((50, 23), s=(0.162, 0.0579)))
    assert check_limits(offered) == []
    assert check_limits(dataclasses.replace(tight, radius=0.0, min_pair_distance=None)) == []


def _moving(speed: float, n: int = 20):
    # A group moving right at ``speed`` without changing shape: every robot moves at it.
    a = np.tile([0.0, 0.0, 0.0, 4.0, 1.0], (n, 1))
    a_dot = np.tile([speed, 0.0, 0.0, 0.0, 0.0], (n, 1))
    return a, a_dot


def test_a_failed_solve_on_the_speed_limit_gives_the_horizon_or_speed_needed():
    problem = _tunnel(radius=0.1, min_pair_distance=2.0, max_speed=6.0)
    a, a_dot = _moving(6.0)
    assert speed_limit_hint(problem, a, a_dot) == (
        "the speed limit binds: the last iterate moves a robot at 6 against max_speed = 6; "
        "with max_speed = 6 "
        "the centroid's shortest path through the corridor (57.3) takes at least 9.54 s of "
        "the 10 s horizon: an average speed of 5.73, 95 % of max_speed; a longer horizon or "
        "a higher max_speed may make it feasible"
    )
    assert speed_limit_hint(problem, *_moving(5.9)) == ""  # not pressing on the limit
    assert speed_limit_hint(dataclasses.replace(problem, max_speed=None), a, a_dot) == ""
    free = dataclasses.replace(problem, horizon=None, time_weight=1.0)
    assert speed_limit_hint(free, a, a_dot) == (
        "the speed limit binds: the last iterate moves a robot at 6 against max_speed = 6; "
        "a higher max_speed may make it feasible"
    )


def test_plan_notes_give_the_limits_line_then_the_warnings():
    result = _limits(min_area_ratio=0.0061)
    result.warnings = ("the group's region shrinks to 0.61 % of its start area",)
    assert plan_notes(result) == [
        "limits: compressed to 0.61 % of the start area (pairs >= 0.35 x their start "
        "distance: >= 0.122, bodies need 0.1); peak speed 4.9 <= 5",
        "warning: the group's region shrinks to 0.61 % of its start area",
    ]
    assert plan_notes(SimpleNamespace(limits=None, warnings=())) == []


def test_a_group_compressed_below_one_percent_of_its_start_area_warns():
    # Point robots (no separation): s shrinks from (4, 1) to (0.02, 0.02), area ratio
    # sqrt(0.02 * 0.02) / sqrt(4 * 1) = 1 %, then below it.
    from planner.verify import verify_limits

    problem = _tunnel(radius=0.0, start=np.array([0.0, 0.0, 0.0, 4.0, 1.0]))
    t = np.linspace(0.0, 1.0, 11)
    s = np.column_stack([np.geomspace(4.0, 0.018, 11), np.geomspace(1.0, 0.018, 11)])
    a = np.column_stack([np.zeros((11, 3)), s])
    a_dot = np.gradient(a, t, axis=0)
    check = verify_limits(problem, t, a, a_dot, np.zeros(11, dtype=int))
    assert check.ok and check.min_area_ratio == pytest.approx(0.009, rel=1e-9)
    assert check.warnings == (
        "the group's region shrinks to 0.9 % of its start area at t = 1 s (pairs as close "
        f"as {check.min_stretch:.4g} times their start distance); give the robots a radius "
        "and the start spacing to keep them apart",
    )
    roomy = verify_limits(problem, t[:6], a[:6], a_dot[:6], np.zeros(6, dtype=int))
    assert roomy.warnings == () and roomy.min_area_ratio > 0.01


def test_a_spacing_only_the_variance_bound_rules_out_says_so():
    # d0 = 0.8: the separation needs sigma_min(A) >= 0.25; the variance bound guarantees
    # only 0.196 in the tunnel, but Sigma(t) = A Sigma(0) A^T caps sigma_min(A) there at
    # sqrt(0.625 / 5.78) = 0.329 only, so a plan beyond the bound is not excluded.
    (finding,) = precheck(_tunnel(radius=0.1, min_pair_distance=0.8), 1e-3)
    assert "= 0.2 / 0.8 = 0.25 (r = 0.1" in finding
    assert (
        "; a plan beyond that bound is not excluded (sigma_min(A) <= sqrt(0.625 / "
        "min(s1, s2)(0) = 5.78) = 0.329 there); it would fit with a start spacing d0 >= 1.02"
    ) in finding
