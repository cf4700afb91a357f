"""Tests of planner.report: robot-level checks of a rollout against the world and the plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from conftest import ensemble_with_state

from controller import TrackingOptions, track
from planner.plan import Plan
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.report import (
    ContainmentMonitor,
    build_report,
    check_stride,
    min_pairwise_distance,
    tracking_table,
)

BOUNDS = (0.0, 0.0, 10.0, 10.0)
OBSTACLE = shapely.box(4.0, 4.0, 6.0, 6.0)


def _problem(region="ellipse", n=6, radius=0.5, start=(2.0, 2.0, 0.0, 0.5, 0.2)):
    return PlanningProblem(
        start=np.array(start),
        goal=GoalSpec(mu=(2.0, 2.0)),
        region=region,
        n_robots=n,
        probability=0.99,
        radius=radius,
        cells=(Cell(shapely.box(0.0, 0.0, 4.0, 10.0), "left"),),
        bounds=BOUNDS,
        obstacles=(OBSTACLE,),
        horizon=1.0,
        name="hand-made",
    )


def _constant_plan(problem, state, duration=1.0):
    # Degree-1 polynomials through the same state at both nodes: a^d(t) = state, a^d' = 0.
    # "verified" only when planner.verify.verify_plan passes (Plan refuses it otherwise):
    # a plan to stay put, so its goal is where it stays.
    from dataclasses import replace

    from planner.plan import Phase
    from planner.verify import verify_plan

    row = np.concatenate([state, np.zeros(5)])
    draft = Plan(
        status="verification_failed",
        problem=replace(problem, goal=GoalSpec(mu=(float(state[0]), float(state[1])))),
        duration=duration,
        cost={"total": 0.0},
        phases=(Phase(0, problem.cells[0].label, 0.0, duration),),
        nodes=np.array([0.0, 1.0]),
        breakpoints=np.array([0.0, duration]),
        states=np.array([[row, row]]),
        interval_phase=np.array([0]),
    )
    check = verify_plan(draft)
    return replace(draft, status="verified" if check.passed else draft.status, verification=check)


def _monitor(problem, n, reference=None):
    return ContainmentMonitor(
        problem.free_space,
        problem.bounds,
        problem.obstacles,
        problem.radius,
        n,
        reference=reference,
        region=problem.region,
        region_n=problem.n_robots,
        probability=problem.probability,
    )


def test_hand_made_robots_that_left_free_space_are_counted_exactly():
    problem = _problem(radius=0.5)
    q = np.array(
        [
            [3.6, 5.0],  # 0.4 from the obstacle's left edge: its disc overlaps -> left
            [3.4, 5.0],  # 0.6 away: fine
            [0.3, 5.0],  # 0.3 from the world's left edge: sticks out -> left
            [5.0, 5.0],  # inside the obstacle -> left
            [7.0, 7.0],  # fine
            [3.7, 3.7],  # 0.42 from the corner (4, 4) -> left (the round part of the erosion)
            [3.6, 3.6],  # 0.57 from the corner -> fine
            [11.0, 5.0],  # outside the world -> left
        ]
    )
    monitor = _monitor(problem, len(q))
    out = monitor.outside_free_space(q)
    assert np.flatnonzero(out).tolist() == [0, 2, 3, 5, 7]
    # Point robots: only the obstacle's interior and the outside count.
    point = _monitor(_problem(radius=0.0), len(q))
    assert np.flatnonzero(point.outside_free_space(q)).tolist() == [3, 7]
    # Boundary contact of a point robot is not a collision.
    assert not point.outside_free_space(np.array([[4.0, 5.0]]))[0]


def test_monitor_accumulates_over_instants_and_ids():
    problem = _problem(radius=0.0)
    monitor = _monitor(problem, 5)
    q = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [5.0, 5.0], [1.0, 9.0]])
    monitor(0.0, q, np.arange(5))
    q2 = q.copy()
    q2[0] = [4.5, 4.5]  # robot 0 enters the obstacle at the second instant
    monitor(0.1, q2[[0, 1, 2, 4]], np.array([0, 1, 2, 4]))  # robot 3 failed
    assert np.flatnonzero(monitor.left_free).tolist() == [0, 3]
    assert monitor.checked == [5, 4]
    assert monitor.instant_free == [pytest.approx(0.2), pytest.approx(0.25)]


def test_region_check_counts_robots_outside_the_planned_ellipse():
    state = np.array([2.0, 2.0, 0.0, 0.1, 0.1])  # a circle of radius sqrt(c 0.1) = 0.96
    problem = _problem(radius=0.0, start=tuple(state))
    plan = _constant_plan(problem, state)
    monitor = _monitor(problem, 4, reference=plan)
    q = np.array([[2.0, 2.0], [2.5, 2.0], [3.5, 2.0], [2.0, 0.5]])
    monitor(0.0, q, np.arange(4))
    assert np.flatnonzero(monitor.left_region).tolist() == [2, 3]
    assert monitor.instant_region == [0.5]


def _run(problem, plan, q0, options):
    steps = math.ceil(plan.duration / options.dt)
    stride = check_stride(len(q0), steps)
    monitor = ContainmentMonitor.for_plan(plan, len(q0))
    rollout = track(plan, q0, options, monitor=monitor, monitor_every=stride)
    return build_report(plan, rollout, monitor, stride_steps=stride), rollout, monitor


def test_report_of_a_rectangle_run_that_breaks_the_promise():
    # The robots start touching the obstacle: the rectangle promise (no robot ever
    # leaves free space) must fail, and name how many.
    state_q = np.array([[3.8, 5.0], [2.0, 6.0], [2.0, 4.0], [1.0, 5.0], [2.5, 5.5]])
    from controller import abstract_state

    start = abstract_state(state_q)
    problem = _problem(region="rectangle", n=5, radius=0.5, start=tuple(start))
    plan = _constant_plan(problem, start)
    report, rollout, _ = _run(problem, plan, state_q, TrackingOptions(dt=0.05))
    assert report.robots_left_free_space == 1
    assert report.robots_left_free_space_ids == [0]
    assert not report.promise_kept
    assert "1 of 5 did" in report.promise
    assert report.min_pairwise_distance == pytest.approx(min_pairwise_distance(state_q), rel=1e-9)
    assert report.collisions is True  # robots 1 and 4 are 0.71 apart, discs of radius 0.5
    assert report.checked["instants"] == len(rollout.times)
    data = report.to_json_dict()
    assert data["robots_left_free_space"] == 1 and data["region"] == "rectangle"
    assert "PROMISE BROKEN" in report.summary_line()


def test_ellipse_promise_uses_the_binomial_margin():
    n = 400
    state = np.array([2.0, 5.0, 0.0, 0.2, 0.2])
    problem = _problem(region="ellipse", n=n, radius=0.0, start=tuple(state))
    q0 = ensemble_with_state(state, n, np.random.default_rng(0))
    plan = _constant_plan(problem, state)
    report, _, monitor = _run(problem, plan, q0, TrackingOptions(dt=0.05))
    p = 0.99
    assert report.allowed_fraction == pytest.approx(1 - p + 3 * math.sqrt(p * (1 - p) / n))
    # Robots far inside the left cell: none leaves free space; some are outside the
    # ellipse (normal tails), counted but not a broken promise.
    assert report.robots_left_free_space == 0 and report.promise_kept
    assert report.robots_left_region == int(monitor.left_region.sum())
    assert report.max_instant_fraction_outside_region <= report.fraction_left_region
    assert any("per instant" in note or "each instant" in note for note in report.notes)


def test_min_pairwise_distance_matches_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 10, size=(300, 2))
    d = np.linalg.norm(pts[:, None] - pts[None, :], axis=2)
    d[np.diag_indices(300)] = np.inf
    assert min_pairwise_distance(pts) == pytest.approx(d.min(), rel=1e-12)
    assert min_pairwise_distance(pts[:1]) == math.inf


def test_check_stride_bounds_the_work():
    assert check_stride(10, 1000) == 1
    stride = check_stride(1_000_000, 1000, budget=50_000_000)
    instants = len(range(0, 1000, stride)) + 1
    assert instants * 1_000_000 <= 50_000_000 + 2_000_000
    assert stride >= 1


def test_tracking_table_columns():
    state = np.array([2.0, 5.0, 0.3, 0.4, 0.2])
    problem = _problem(radius=0.0, start=tuple(state))
    q0 = ensemble_with_state(state, 20, np.random.default_rng(2))
    rollout = track(_constant_plan(problem, state), q0, TrackingOptions(dt=0.1))
    header, rows = tracking_table(rollout)
    assert header[:2] == ["t", "mu_x"] and header[-1] == "alive" and len(header) == 17
    assert rows.shape == (len(rollout.times), 17)
    np.testing.assert_allclose(rows[:, 11:16], rollout.errors)
