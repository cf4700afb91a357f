"""Tests of planner.report: robot-level checks of a rollout against the world and the plan."""

from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest
import shapely
from conftest import ensemble_with_state

from controller import TrackingOptions, abstract_state, track
from planner.commands.simulate import simulate_into
from planner.output import OutputSet
from planner.pair_monitor import PairMonitor
from planner.plan_result import Plan
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.report import (
    ContainmentMonitor,
    build_report,
    check_stride,
    min_pairwise_distance,
    tracking_table,
)
from planner.rollout_plots import plot_robots, robots_figure

BOUNDS = (0.0, 0.0, 10.0, 10.0)
OBSTACLE = shapely.box(4.0, 4.0, 6.0, 6.0)


#: An open world around the origin, wide enough for the spanning rectangle (21) of the
#: grids below (N = 24 to 40): the plans to stay put there verify.
OPEN = (-40.0, -40.0, 40.0, 40.0)


def _problem(region="ellipse", n=6, radius=0.5, start=(2.0, 2.0, 0.0, 0.5, 0.2), world="room"):
    bounds, obstacles = (BOUNDS, (OBSTACLE,)) if world == "room" else (OPEN, ())
    cell = shapely.box(0.0, 0.0, 4.0, 10.0) if world == "room" else shapely.box(*OPEN)
    return PlanningProblem(
        start=np.array(start),
        goal=GoalSpec(mu=(2.0, 2.0)),
        region=region,
        n_robots=n,
        probability=0.99,
        radius=radius,
        cells=(Cell(cell, "left" if world == "room" else "open"),),
        bounds=bounds,
        obstacles=obstacles,
        horizon=1.0,
        name="hand-made",
    )


def _constant_plan(problem, state, duration=1.0):
    # Degree-1 polynomials through the same state at both nodes: a^d(t) = state, a^d' = 0.
    # "verified" only when planner.verify.verify_plan passes (Plan refuses it otherwise):
    # a plan to stay put, so its goal is where it stays.
    from dataclasses import replace

    from planner.plan_result import Phase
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
    status = "verified" if check.passed else draft.status
    # diagnosis_kind follows the status (None for a verified plan), so it is derived anew
    return replace(draft, status=status, verification=check, diagnosis_kind=None)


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
    # The start rectangle, grown by r, crosses the obstacle: the plan to stay there cannot
    # verify (planner.verify), so the plan part of the promise is broken too.
    assert plan.status == "verification_failed"
    assert report.promise_parts == {
        "plan": False,
        "containment": False,
        "separation": False,
        "speed": None,
    }
    line = report.summary_line()
    assert "promise broken" in line and "1 pair closer than 2r = 1" in line
    assert "1 of 5 left free space" in line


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


# -- bodies, speed, and the whole promise (issue 10, section 5) -----------------------------


def _brute_pairs(q, limit):
    """Pairs (i < j) with ||q_i - q_j|| < limit, by the O(N^2) definition (all distances)."""
    d = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < limit, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _grid(nx, ny, spacing, origin=(1.0, 1.0)):
    x, y = np.meshgrid(np.arange(nx) * spacing, np.arange(ny) * spacing)
    return np.column_stack([x.ravel(), y.ravel()]) + np.asarray(origin)


def _overlapping_start():
    # A 6 x 4 grid at spacing 0.5 (bodies of radius 0.2 clear, 2 r = 0.4), then three
    # robots moved so that exactly the pairs below overlap: (0, 1) at 0.1, (5, 6) at
    # 0.35, and (12, 13) and (13, 14) at 0.3.
    q = _grid(6, 4, 0.5)
    q[1] = q[0] + [0.1, 0.0]
    q[6] = q[5] + [0.35, 0.0]
    q[13] = q[12] + [0.3, 0.0]
    q[14] = q[13] + [0.3, 0.0]
    return q


def simulate_plan(args, scenario, plan, folder):
    """``swarmplan simulate``'s work on a plan object: (exit code, report), summary printed."""
    plan_bytes = json.dumps(plan.to_json_dict()).encode()
    # The scenario's own problem is the plan's (its digest then matches).
    scenario.corridor_cells = lambda: None
    scenario.to_problem = lambda cells=None: plan.problem
    with OutputSet(str(folder / "out"), "simulate") as out:
        code, report, summary = simulate_into(
            args, scenario, plan, out, folder / "plan.json", plan_bytes
        )
        if summary and not args.quiet:
            print(summary)
        out.commit()
    return code, report


def _scenario(q0, options, name="bodies"):
    # What simulate_plan reads of a scenario, with explicit positions.
    robots = types.SimpleNamespace(
        radius=0.2, max_speed=options.max_speed, max_acceleration=None, count=len(q0)
    )
    return types.SimpleNamespace(
        name=name, simulation=options, robots=robots, initial_positions=lambda: q0.copy()
    )


def test_overlapping_bodies_at_the_start_break_the_promise_and_exit_1(tmp_path, capsys):
    q0 = _overlapping_start()
    expected = _brute_pairs(q0, 0.4)
    assert expected == {(0, 1), (5, 6), (12, 13), (13, 14)}
    start = abstract_state(q0)
    problem = _problem(region="rectangle", n=len(q0), radius=0.2, start=tuple(start), world="open")
    plan = _constant_plan(problem, start)
    args = types.SimpleNamespace(quiet=False, animate=False)
    code, report = simulate_plan(args, _scenario(q0, TrackingOptions(dt=0.05)), plan, tmp_path)
    assert code == 1 and not report.promise_kept
    assert report.promise_parts["separation"] is False
    assert report.promise_parts["containment"] is True  # every body is in free space
    assert report.robots_left_free_space == 0
    assert report.colliding_pairs_at_start == 4 and report.colliding_pairs == 4
    assert report.max_instant_colliding_pairs == 4
    assert report.closest_pair["robots"] == [0, 1]
    assert report.closest_pair["distance"] == pytest.approx(0.1, rel=1e-9)
    assert report.min_pairwise_distance == pytest.approx(min_pairwise_distance(q0), rel=1e-9)
    line = capsys.readouterr().out
    assert "promise broken: 4 pairs closer than 2r = 0.4 (4 at t = 0), closest 0.1" in line
    data = report.to_json_dict()
    assert data["colliding_pairs"] == 4 and data["closest_pair"]["time"] == 0.0


def test_a_clean_run_keeps_the_whole_promise(tmp_path):
    q0 = _grid(6, 4, 0.5)
    start = abstract_state(q0)
    problem = _problem(region="rectangle", n=len(q0), radius=0.2, start=tuple(start), world="open")
    plan = _constant_plan(problem, start)
    options = TrackingOptions(dt=0.05, max_speed=1.0)
    args = types.SimpleNamespace(quiet=True, animate=False)
    code, report = simulate_plan(args, _scenario(q0, options), plan, tmp_path)
    assert code == 0 and report.promise_kept
    assert report.promise_parts == {
        "plan": True,
        "containment": True,
        "separation": True,
        "speed": True,
    }
    assert report.colliding_pairs == 0 and report.collisions is False
    assert report.min_pairwise_distance == pytest.approx(0.5, rel=1e-9)
    assert report.robots_over_speed_limit == 0 and report.speed_limit == 1.0
    assert "0 pairs closer than 2r = 0.4" in report.summary_line()
    assert "0 robots commanded above 1 per s" in report.summary_line()


def test_robots_commanded_above_the_speed_limit_break_the_promise():
    # The reference sits 2 to the right of the robots: (43) commands mu' = 2 (2, 0),
    # speed 4 per robot, against a limit of 1; the simulation saturates at 1.
    q0 = _grid(4, 3, 0.6)
    start = abstract_state(q0)
    target = start + np.array([2.0, 0.0, 0.0, 0.0, 0.0])
    problem = _problem(region="rectangle", n=len(q0), radius=0.0, start=tuple(start), world="open")
    plan = _constant_plan(problem, target)
    options = TrackingOptions(dt=0.05, max_speed=1.0)
    report, rollout, _ = _run(problem, plan, q0, options)
    report = build_report(plan, rollout, ContainmentMonitor.for_plan(plan, len(q0)), max_speed=1.0)
    assert rollout.max_speed == pytest.approx(1.0, rel=1e-12)  # saturated: nobody faster
    assert rollout.max_commanded_speed == pytest.approx(4.0, rel=1e-9)
    assert report.robots_over_speed_limit == len(q0)
    assert report.robots_over_speed_limit_ids == list(range(len(q0)))
    assert report.promise_parts["speed"] is False and not report.promise_kept
    assert f"{len(q0)} robots commanded above 1 per s" in report.summary_line()
    # The same run judged against a limit the simulation did not use is refused.
    with pytest.raises(ValueError, match=r"max_speed: expected the speed the simulation"):
        build_report(plan, rollout, ContainmentMonitor.for_plan(plan, len(q0)), max_speed=5.0)
    with pytest.raises(ValueError, match=r"radius: expected the radius the monitor checked"):
        build_report(plan, rollout, ContainmentMonitor.for_plan(plan, len(q0)), radius=0.3)


@pytest.mark.parametrize(("limit", "kept"), [(0.5, True), (0.3, False)])
def test_ellipse_speed_excess_is_split_by_the_planned_ellipse(limit, kept):
    # The reference gathers the group (s1, s2 a quarter of the start's): (43) commands
    # s' = 2 (s^d - s) < 0, so a robot's speed grows with its distance from mu and the
    # robots far out exceed the limit. Each is classified at its first excess: outside
    # the planned ellipse it is not covered by the plan's speed bound. At 0.5 all those
    # faster are outside (kept), at 0.3 some inside are too (broken).
    n = 300
    start = np.array([2.0, 5.0, 0.0, 0.1, 0.1])
    q0 = ensemble_with_state(start, n, np.random.default_rng(3))
    # The plan holds a smaller ellipse than the robots' (its own start, so it verifies):
    # (43) shrinks the group towards it, faster than the limit at the rim.
    planned = start * [1, 1, 1, 0.25, 0.25]
    problem = _problem(region="ellipse", n=n, radius=0.0, start=tuple(planned))
    plan = _constant_plan(problem, planned)
    report, rollout, _ = _run(problem, plan, q0, TrackingOptions(dt=0.05, max_speed=limit))
    report = build_report(plan, rollout, ContainmentMonitor.for_plan(plan, n), max_speed=limit)
    ids = rollout.over_limit_robots
    assert 0 < ids.size < n and report.robots_over_speed_limit == ids.size
    # Classification by hand: the planned ellipse (22) at each first-excess time.
    from controller import region_of

    outside = [
        not region_of(plan.sample(t)[0], "ellipse", p=0.99).contains(q[None])[0]
        for t, q in zip(rollout.over_limit_times, rollout.over_limit_positions, strict=True)
    ]
    assert 0 < sum(outside) and report.robots_over_speed_limit_outside_region == sum(outside)
    assert report.promise_parts["speed"] is kept and report.promise_kept is kept
    assert (sum(outside) == ids.size) is kept
    assert f"({sum(outside)} outside the ellipse)" in report.summary_line()


def test_pair_monitor_matches_brute_force_over_an_affine_and_a_non_affine_motion():
    # 10^4 robots, moved by a shrinking shear (law (41)'s affine structure) and then
    # with a few robots knocked off it (the KD-tree path); brute force over all pairs
    # of a 1500-robot window of them.
    rng = np.random.default_rng(7)
    n = 10_000
    q0 = rng.uniform(0.0, [20.0, 10.0], size=(n, 2))
    monitor = PairMonitor(radius=0.01)
    frames = []
    for k, t in enumerate(np.linspace(0.0, 1.0, 4)):
        A = (1.0 - t) * np.eye(2) + t * np.array([[0.6, 0.3], [0.0, 0.5]])
        q = q0 @ A.T + [3.0 * t, 0.0]
        if k == 3:
            q[:20] += rng.normal(scale=0.2, size=(20, 2))
        monitor(float(t), q, np.arange(n))
        frames.append(q)
    assert monitor.affine_instants == 3 and monitor.tree_instants == 1
    window = np.flatnonzero(q0[:, 0] < 3.0)
    assert window.size > 1400 and np.isin(np.arange(20), window).sum() > 0
    inside = set(window.tolist())
    found = {tuple(p) for p in monitor.colliding_pairs.tolist()}
    found_in_window = {(i, j) for i, j in found if i in inside and j in inside}
    brute = set()
    for q in frames:
        brute |= {(int(window[i]), int(window[j])) for i, j in _brute_pairs(q[window], 0.02)}
    assert len(brute) > 10 and found_in_window == brute
    # The smallest distance: no larger than the window's, and that of a real pair.
    assert monitor.min_distance <= min(min_pairwise_distance(q[window]) for q in frames)
    closest = monitor.closest
    k = int(np.flatnonzero(np.linspace(0.0, 1.0, 4) == closest["time"])[0])
    i, j = closest["robots"]
    assert np.linalg.norm(frames[k][i] - frames[k][j]) == pytest.approx(
        monitor.min_distance, rel=1e-12
    )


def test_pair_monitor_follows_the_working_robots_after_failures():
    # Robots 0..49 fail after the first instant: the rest, moved affinely, are checked
    # among themselves (columns re-mapped to the first instant's rows), as brute force.
    rng = np.random.default_rng(11)
    q0 = rng.uniform(0.0, 3.0, size=(600, 2))
    monitor = PairMonitor(radius=0.02)
    monitor(0.0, q0, np.arange(600))
    ids = np.arange(50, 600)
    q = q0[ids] @ np.array([[0.5, 0.1], [0.0, 0.7]]).T
    monitor(1.0, q, ids)
    expected = {(int(ids[a]), int(ids[b])) for a, b in _brute_pairs(q, 0.04)}
    expected |= _brute_pairs(q0, 0.04)
    assert monitor.affine_instants == 2
    assert {tuple(p) for p in monitor.colliding_pairs.tolist()} == expected
    assert monitor.colliding_at_start == len(_brute_pairs(q0, 0.04))
    assert monitor.max_instant_pairs == max(len(_brute_pairs(q0, 0.04)), len(_brute_pairs(q, 0.04)))


def test_robots_png_draws_bodies_rings_each_exit_once_and_marks_the_closest_pair(tmp_path):
    # 40 robots, 5 recorded; two leave free space (one robot is not recorded): both
    # are ringed once, where they first left, from the monitor's record of all robots.
    q0 = _grid(8, 5, 0.5, origin=(1.0, 1.0))
    q0[39] = [3.85, 4.6]  # its disc (r = 0.2) overlaps the obstacle (4, 4)-(6, 6)
    q0[0] = [0.1, 1.0]  # sticks out of the world
    start = abstract_state(q0)
    problem = _problem(region="rectangle", n=40, radius=0.2, start=tuple(start))
    plan = _constant_plan(problem, start)
    options = TrackingOptions(dt=0.05, record_robots=5, record_every=2)
    report, rollout, monitor = _run(problem, plan, q0, options)
    assert report.robots_left_free_space_ids == [0, 39]
    assert not set(rollout.recorded_robots.tolist()) >= {0, 39}
    fig, drawn = robots_figure(problem, rollout, monitor=monitor, title="t")
    assert drawn["bodies_at_radius"] is True
    assert len(drawn["bodies"]) == 6
    assert drawn["exit_robots"].tolist() == [0, 39]
    np.testing.assert_allclose(drawn["exits"].get_offsets(), q0[[0, 39]])
    closest = monitor.pairs.closest
    np.testing.assert_allclose(drawn["closest"].get_xydata(), closest["positions"])
    assert "2 robots where they first left free space" in fig.axes[0].get_title()
    path = plot_robots(problem, rollout, tmp_path / "robots.png", monitor=monitor)
    assert path.is_file() and path.stat().st_size > 10_000
    # Point robots are drawn as markers, with no closest pair.
    point = _problem(region="rectangle", n=40, radius=0.0, start=tuple(start))
    _, drawn = robots_figure(point, rollout, left_free=monitor.left_free)
    assert drawn["bodies_at_radius"] is False and drawn["closest"] is None


def _brute_over(frames, limit):
    """By the O(N^2) definition over (t, q, ids) frames (every pair's distance): pairs of
    robot ids closer than ``limit`` at some frame, the count at each frame, and the
    smallest distance with its pair of ids and time."""
    from scipy.spatial.distance import pdist

    ever, counts, best = set(), [], (math.inf, None, None)
    for t, q, ids in frames:
        d = pdist(q)  # the pairs (i < j) in np.triu_indices order
        i, j = np.triu_indices(len(q), k=1)
        close = d < limit
        ever |= set(zip(ids[i[close]].tolist(), ids[j[close]].tolist(), strict=True))
        counts.append(int(np.count_nonzero(close)))
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (float(d[k]), sorted((int(ids[i[k]]), int(ids[j[k]]))), t)
    return ever, counts, best


def _hard_core_start(n, spacing, seed):
    from planner.start_sampler import sample_hard_core

    rng = np.random.default_rng(seed)
    lo, hi = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    q, _ = sample_hard_core(
        lambda k: rng.uniform(lo, hi, size=(k, 2)),
        n,
        spacing,
        (lo + hi) / 2,
        np.diag((hi - lo) ** 2 / 12),
    )
    return np.array(q)


def _check_against_brute(monitor, frames, radius):
    ever, counts, (best, pair, when) = _brute_over(frames, 2.0 * radius)
    assert {tuple(p) for p in monitor.colliding_pairs.tolist()} == ever
    assert monitor.colliding_count == len(ever)
    assert monitor.colliding_at_start == counts[0]
    assert monitor.max_instant_pairs == max(counts)
    # The exact smallest distance over the checked instants, and its pair and time.
    assert monitor.min_distance == pytest.approx(best, rel=1e-12)
    assert monitor.closest["robots"] == pair and monitor.closest["time"] == when
    return ever, counts


def test_pair_monitor_is_exact_when_a_far_pair_closes_only_late_in_an_affine_squeeze():
    # 2000 robots of radius 0.02, hard-core start 2.5 r apart, turned and moved by law
    # (41)'s affine map ([BK04] Remark 6), squeezed across to sigma_min = 0.15 only at
    # the last instants: pairs that start far apart (beyond the candidates of t = 0)
    # close below 2 r late. Every pair, count and the smallest distance as brute force.
    radius, n = 0.02, 2000
    q0 = _hard_core_start(n, 2.5 * radius, seed=3)
    ids = np.arange(n)
    monitor = PairMonitor(radius)
    frames, times = [], np.linspace(0.0, 1.0, 9)
    for t in times:
        turn = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        A = turn @ np.diag([1.0 + 0.3 * t, 1.0 - 0.85 * t**4])
        q = q0 @ A.T + [4.0 * t, -2.0 * t]
        monitor(float(t), q, ids)
        frames.append((float(t), q, ids))
        if t == 0.0:
            first_candidates = monitor.candidate_count
    assert monitor.affine_instants == times.size and monitor.tree_instants == 0
    ever, counts = _check_against_brute(monitor, frames, radius)
    assert counts[0] == 0 and counts[-1] > 50 and sum(c > 0 for c in counts) <= 3
    # Some pair that collides starts further apart than 8 r (the candidates of t = 0
    # cover 4 r here: the first radius with a pair at spacing 2.5 r): found lazily.
    far = [p for p in ever if np.linalg.norm(q0[p[0]] - q0[p[1]]) > 8.0 * radius]
    assert far and monitor.candidate_count > first_candidates
    assert first_candidates == len(_brute_pairs(q0, 4.0 * radius))


def test_pair_monitor_is_exact_on_non_affine_motions_and_failures():
    # The same start moved by a smooth non-affine warp (the affine fit's residual eps
    # widens the candidates), then with robots knocked off the map (a KD-tree of the
    # positions), then with 300 robots failed: all as brute force over every pair.
    radius, n = 0.02, 2000
    q0 = _hard_core_start(n, 2.5 * radius, seed=5)
    rng = np.random.default_rng(6)
    monitor = PairMonitor(radius)
    frames, left = [], np.sort(rng.choice(n, size=n - 300, replace=False))
    for k, t in enumerate(np.linspace(0.0, 1.0, 7)):
        A = np.array([[1.0 - 0.4 * t, 0.3 * t], [0.1 * t, 1.0 - 0.7 * t]])
        q = q0 @ A.T + 0.02 * t * np.column_stack([np.sin(3 * q0[:, 1]), np.cos(2 * q0[:, 0])])
        ids = np.arange(n)
        if k == 4:
            q[:40] += rng.normal(scale=0.5, size=(40, 2))
        if k >= 5:
            ids, q = left, q[left]
        monitor(float(t), q, ids)
        frames.append((float(t), q, ids))
    assert monitor.tree_instants >= 1 and monitor.affine_instants >= 5
    assert monitor.max_residual > 1e-3
    _, counts = _check_against_brute(monitor, frames, radius)
    assert max(counts) > 10
