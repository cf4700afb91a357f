"""plan(): a verified corridor, an infeasible gap, solver failure, warm start, cache, auto routes.

Every plan a test gets back verified is also checked here with shapely, independently
of the NLP and of ``planner.verify``.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import region_of
from planner.diagnostics import precheck
from planner.options import PlannerOptions
from planner.plan_result import Plan
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.scenario import bundled_scenarios, load_scenario
from planner.solve import plan
from planner.transcription import clear_cache

# An L-shaped corridor 10 wide (x in 0..50 at y in 5..15, then x in 40..50 up to y = 60).
BOUNDS = (0.0, 0.0, 60.0, 60.0)
OBSTACLES = (
    shapely.Polygon([(0, 15), (40, 15), (40, 60), (0, 60)]),
    shapely.Polygon([(0, 0), (60, 0), (60, 5), (0, 5)]),
    shapely.Polygon([(50, 5), (60, 5), (60, 60), (50, 60)]),
)


def _corridor_problem(*, width: float = 10.0, goal_mu=(45.0, 48.0), horizon=10.0, **kw):
    top = 5.0 + width
    cells = (
        Cell(shapely.box(0, 5, 40 + width, top), "arm A"),
        Cell(shapely.box(40, 5, 40 + width, 60), "arm B"),
    )
    obstacles = (
        shapely.Polygon([(0, top), (40, top), (40, 60), (0, 60)]),
        OBSTACLES[1],
        shapely.Polygon([(40 + width, 5), (60, 5), (60, 60), (40 + width, 60)]),
    )
    args = {
        "start": np.array([10.0, 5.0 + width / 2, 0.0, 3.0, 0.25]),
        "goal": GoalSpec(mu=goal_mu, theta=math.pi / 2, s=(3.0, 0.25)),
        "region": "ellipse",
        "n_robots": 50,
        "probability": 0.99,
        "radius": 0.1,
        "cells": cells,
        "bounds": BOUNDS,
        "obstacles": obstacles,
        "horizon": horizon,
    }
    args.update(kw)
    return PlanningProblem(**args)


def _check_with_shapely(result: Plan, per_interval: int = 8) -> float:
    """Every sampled region (grown by r) inside free space; returns the minimum clearance."""
    problem = result.problem
    free = problem.free_space
    walls = shapely.box(*problem.bounds).buffer(1.0).difference(free)
    times = result.sample_times(per_interval)
    a, _ = result.sample(times)
    polys = [
        region_of(s, problem.region, n=problem.n_robots, p=problem.probability,
                  radius=problem.radius).polygon()
        for s in a
    ]  # fmt: skip
    assert all(free.contains(p) for p in polys)
    # The goal and the start, in the user's units (not through planner.verify).
    end, start = result.sample(result.duration)[0], result.sample(0.0)[0]
    size = max(problem.bounds[2] - problem.bounds[0], problem.bounds[3] - problem.bounds[1])
    np.testing.assert_allclose(start, problem.start, rtol=0, atol=1e-12 * size)
    goal = problem.goal
    if goal.mu is not None:
        assert math.dist(end[:2], goal.mu) <= 1e-9 * size
    if goal.s is not None:

        def cov(theta, s1, s2):
            rot = np.array(
                [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
            )
            return rot @ np.diag([s1, s2]) @ rot.T

        if goal.theta is not None or goal.s[0] == goal.s[1]:
            want = cov(goal.theta or 0.0, *goal.s)
            assert np.linalg.norm(cov(*end[2:]) - want) <= 1e-9 * np.linalg.norm(want)
        else:
            np.testing.assert_allclose(sorted(end[3:]), sorted(goal.s), rtol=1e-9)
    if problem.horizon is not None:
        assert result.duration == pytest.approx(problem.horizon, rel=1e-12)
    return float(min(walls.distance(p) for p in polys))


def test_corridor_problem_verifies():
    result = plan(_corridor_problem())
    assert result.status == "verified" and result.success, result.diagnosis
    assert result.diagnosis is None
    assert result.verification.ok and result.verification.samples_checked > 0
    assert result.verification.min_clearance >= 0.0
    assert _check_with_shapely(result) >= 0.0
    a_end, _ = result.sample(result.duration)
    np.testing.assert_allclose(a_end[:2], [45.0, 48.0], atol=1e-6)
    np.testing.assert_allclose(result.states[-1, -1, 5:], 0.0, atol=1e-6)  # at rest
    np.testing.assert_allclose(result.states[0, 0, 5:], 0.0, atol=1e-12)
    for key in ("iterations", "return_status", "t_build", "t_solve", "t_verify", "cache_hit"):
        assert key in result.solver
    for key in ("energy", "kinetic_energy", "kinetic_energy_mu", "kinetic_energy_theta",
                "kinetic_energy_s1", "kinetic_energy_s2", "time", "duration",
                "regularization", "total"):  # fmt: skip
        assert math.isfinite(result.cost[key])
    # The region is in both cells at the switch.
    switch = result.phases[0].end
    a_switch, _ = result.sample(switch)
    region = region_of(a_switch, "ellipse", p=0.99, radius=0.1).polygon()
    overlap = result.problem.cells[0].polygon.intersection(result.problem.cells[1].polygon)
    assert overlap.buffer(1e-6).contains(region)


def test_velocity_is_continuous_across_the_phase_switch():
    result = plan(_corridor_problem())
    assert result.success
    i = int(np.searchsorted(result.interval_phase, 1))  # first interval of phase 1
    end_prev = result.states[i - 1].T @ np.asarray(_end_weights(result))
    np.testing.assert_allclose(end_prev, result.states[i, 0], atol=1e-7)


def _end_weights(result: Plan) -> np.ndarray:
    from planner.collocation import lagrange_basis

    values, _ = lagrange_basis(result.nodes, [1.0])
    return values[0]


def test_gap_narrower_than_the_thinnest_region_is_infeasible_and_names_the_cell():
    # A 1-wide corridor: the thinnest allowed ellipse (s_min) plus the radius is wider.
    problem = _corridor_problem(width=1.0, start=np.array([10.0, 5.5, 0.0, 3.0, 0.25]),
                                goal_mu=(40.5, 48.0))  # fmt: skip
    result = plan(problem)
    assert result.status == "infeasible" and not result.success
    assert "arm A" in result.diagnosis or "arm B" in result.diagnosis
    assert not result.has_trajectory
    assert result.solver["iterations"] == 0


def test_solver_failure_is_reported_in_words_with_the_violation():
    result = plan(_corridor_problem(), PlannerOptions(max_iterations=3, cache=False))
    assert result.status == "solver_failed"
    assert "Maximum_Iterations_Exceeded" in result.diagnosis
    assert "iteration limit" in result.diagnosis
    assert result.has_trajectory  # the last iterate, for plots and diagnosis


def test_warm_start_converges_in_fewer_iterations():
    cold = plan(_corridor_problem())
    assert cold.success
    # The same problem with the goal moved a little: same structure.
    moved = _corridor_problem(goal_mu=(44.0, 47.0))
    cold_moved = plan(moved)
    warm_moved = plan(moved, warm_start=cold)
    assert cold_moved.success and warm_moved.success
    assert warm_moved.solver["warm_started"]
    assert warm_moved.solver["iterations"] < cold_moved.solver["iterations"]
    assert warm_moved.cost["total"] == pytest.approx(cold_moved.cost["total"], rel=1e-4)
    # Re-solving the very same problem from its own solution and multipliers is quicker still.
    again = plan(moved, warm_start=warm_moved)
    assert again.success and again.solver["iterations"] < cold_moved.solver["iterations"] / 2


def test_built_solver_is_cached_by_structure():
    clear_cache()
    first = plan(_corridor_problem())
    second = plan(_corridor_problem(goal_mu=(46.0, 50.0), horizon=12.0))
    assert not first.solver["cache_hit"]
    assert second.solver["cache_hit"]  # other data, same structure: no rebuild
    other = plan(_corridor_problem(), PlannerOptions(intervals_per_phase=5))
    assert not other.solver["cache_hit"]  # another mesh is another structure
    assert first.success and second.success and other.success
    uncached = plan(_corridor_problem(), PlannerOptions(cache=False))
    assert not uncached.solver["cache_hit"]
    assert uncached.cost["total"] == pytest.approx(first.cost["total"], rel=1e-6)


def test_free_horizon_trades_energy_against_time():
    slow = plan(_corridor_problem(horizon=None, time_weight=50.0))
    fast = plan(_corridor_problem(horizon=None, time_weight=5000.0))
    assert slow.success and fast.success, (slow.diagnosis, fast.diagnosis)
    assert fast.duration < slow.duration
    for r in (slow, fast):
        # Each term is its weighted contribution; the raw quantities are kept apart.
        assert r.cost["energy"] == pytest.approx(r.problem.energy_weight * r.cost["kinetic_energy"])
        assert r.cost["time"] == pytest.approx(r.problem.time_weight * r.duration)
        assert r.cost["duration"] == pytest.approx(r.duration)
        assert r.cost["total"] == pytest.approx(
            r.cost["energy"] + r.cost["time"] + r.cost["regularization"]
        )
    _check_with_shapely(fast)


def test_rectangle_with_a_million_robots_plans_like_ten():
    results = []
    for n in (10, 10**6):
        scale = math.sqrt(9.0 / (n - 1))  # the same spanning rectangle (21) for both N
        start = np.array([10.0, 10.0, 0.0, 3.0 * scale**2, 0.25 * scale**2])
        problem = _corridor_problem(
            region="rectangle", n_robots=n, start=start,
            goal=GoalSpec(mu=(45.0, 48.0), theta=math.pi / 2, s=(3.0 * scale**2, 0.25 * scale**2)),
        )  # fmt: skip
        # On one fixed mesh at the cold weight 1e-4: the shape terms
        # of the energy are weighted 1/N apart, and the regulariser masks that; at the
        # final weight 1e-7 (issue 11) the two plans are different optima (0.4 % apart
        # in energy per robot) and may refine differently, so compare the first solve.
        options = PlannerOptions(final_regularization=None, max_mesh_refinements=0)
        results.append(plan(problem, options))
    assert all(r.success for r in results), [r.diagnosis for r in results]
    times = np.linspace(0, 10, 41)
    mu10 = results[0].sample(times)[0][:, :2]
    mu6 = results[1].sample(times)[0][:, :2]
    # The two centroid paths agree to 4.5e-3 (measured): N enters only as a weight.
    assert np.max(np.abs(mu10 - mu6)) < 6e-3
    _check_with_shapely(results[1])


def test_options_from_the_scenario_are_used():
    scenario = load_scenario("paper-tunnel-ellipse")
    result = plan(scenario)
    assert result.success, result.diagnosis
    # The mesh is the scenario's: the error-driven refinement (issue 11) leaves it, the
    # collocation defect being 3.8e-3 < planner.mesh_tolerance = 2e-2 on this tunnel.
    assert result.solver["mesh"]["rounds"] == 0
    assert result.solver["intervals"] == [scenario.planner.intervals_per_phase] * 3
    assert result.solver["degree"] == scenario.planner.degree
    _check_with_shapely(result)


@pytest.mark.skipif("auto-paper-tunnel" not in bundled_scenarios(), reason="no auto scenario")
def test_automatic_corridor_records_the_routes():
    result = plan(load_scenario("auto-paper-tunnel"))
    assert result.success, result.diagnosis
    info = result.corridor
    assert info["graph"]["cells"] >= len(result.problem.cells)
    assert info["route"] == info["routes_tried"][-1]["indices"]
    assert info["routes_tried"][-1]["status"] == "verified"
    _check_with_shapely(result)


def test_automatic_corridor_without_a_route_is_infeasible(tmp_path: Path):
    data = yaml.safe_load(bundled_scenarios()["auto-paper-tunnel"].read_text())
    # Close the tunnel down to 0.5: narrower than the thinnest allowed ellipse.
    data["name"] = "auto-closed-tunnel"
    data["world"]["obstacles"] = [
        [[14, -5], [34, -5], [34, 22.75], [14, 22.75]],
        [[14, 23.25], [34, 23.25], [34, 45], [14, 45]],
    ]
    path = tmp_path / "closed.yaml"
    path.write_text(yaml.safe_dump(data))
    result = plan(load_scenario(path))
    assert result.status == "infeasible"
    assert result.diagnosis
    assert result.corridor is not None and result.corridor["routes_tried"] == []


def test_refinement_fixes_clipping_between_nodes():
    # One interval per phase: the cubic between nodes cuts the corner (at the default
    # degree 5 the single interval no longer does).
    options = PlannerOptions(intervals_per_phase=1, degree=3, max_refinements=4)
    result = plan(_corridor_problem(), options)
    assert result.success, result.diagnosis
    assert result.solver["refinements"] >= 1
    assert sum(result.solver["intervals"]) > 2
    _check_with_shapely(result)


def test_plan_rejects_other_inputs():
    with pytest.raises(
        TypeError, match="plan: expected a Scenario or a PlanningProblem, got a str"
    ):
        plan("paper-tunnel-ellipse")


# ---- density limit (PlannerOptions.min_area_ratio) --------------------------------------

TUNNEL_ANGLE = math.radians(35.0)  # tunnel-angled.yaml: the tunnel axis at 35 degrees


def _area_ratio(result: Plan, times: np.ndarray) -> np.ndarray:
    """sqrt(s1 s2) / sqrt(s1(0) s2(0)) of the sampled plan: the area relative to the start."""
    a, _ = result.sample(times)
    start = result.problem.start
    return np.sqrt(a[:, 3] * a[:, 4]) / math.sqrt(start[3] * start[4])


def _major_axis_angle(a: np.ndarray) -> np.ndarray:
    """Direction of the major axis modulo pi, from theta and which variance is larger."""
    return np.mod(a[:, 2] + np.where(a[:, 3] >= a[:, 4], 0.0, math.pi / 2), math.pi)


@pytest.fixture(scope="module")
def angled() -> Plan:
    return plan(load_scenario("tunnel-angled"))


@pytest.fixture(scope="module")
def paper_ellipse() -> Plan:
    return plan(load_scenario("paper-tunnel-ellipse"))


def test_angled_tunnel_group_turns_to_the_tunnel_instead_of_shrinking(angled: Plan):
    assert angled.success, angled.diagnosis
    _check_with_shapely(angled)
    times = np.linspace(0.0, angled.duration, 4001)
    a, _ = angled.sample(times)
    tunnel = angled.phase_of(times) == 1
    off = np.abs(np.angle(np.exp(2j * (_major_axis_angle(a) - TUNNEL_ANGLE)))) / 2  # mod pi
    # While in the tunnel cell the major axis reaches the tunnel's 35 degrees ...
    assert np.degrees(off[tunnel].min()) < 3.0
    # ... and between the walls (centroid x in [40, 60]) it stays near it: an ellipse of
    # at least 0.8 of the start's area (semi-axes product >= c 0.8 sqrt(s1(0) s2(0)))
    # tilted more than about 10 degrees does not fit the 5-wide tunnel.
    walls = (a[:, 0] >= 40.0) & (a[:, 0] <= 60.0)
    assert walls.sum() > 100
    assert np.degrees(off[walls].max()) < 12.0
    # It did not collapse: the shape between the walls is elongated, not a blob.
    big, small = np.maximum(a[walls, 3], a[walls, 4]), np.minimum(a[walls, 3], a[walls, 4])
    assert np.all(big / small > 5.0)


@pytest.mark.parametrize("name", ["tunnel-angled", "paper-tunnel-ellipse"])
def test_area_limit_holds_at_every_sampled_point(name: str, angled: Plan, paper_ellipse: Plan):
    result = {"tunnel-angled": angled, "paper-tunnel-ellipse": paper_ellipse}[name]
    ratio = load_scenario(name).planner.min_area_ratio
    assert result.success and ratio is not None
    times = np.linspace(0.0, result.duration, 20001)
    area = _area_ratio(result, times)
    # Imposed at the nodes and midway between them; the polynomials may dip by a
    # rounding-sized amount elsewhere.
    assert area.min() >= ratio * (1.0 - 1e-4)
    assert area.min() <= ratio * (1.0 + 1e-3)  # the limit is what shapes the pass
    data = result.to_json_dict()
    assert data["min_area_ratio"] == pytest.approx(area.min(), rel=1e-4)
    assert data["solver"]["min_area_ratio"] == ratio


def test_paper_tunnel_passes_elongated_like_the_paper(paper_ellipse: Plan):
    # [BK04] Fig. 2 passes the tunnel as a 10 x 1.8 ellipse (s1 / s2 = 31); without a
    # density limit the plan shrank to a disc of s ~ 0.1 instead.
    assert paper_ellipse.success, paper_ellipse.diagnosis
    _check_with_shapely(paper_ellipse)
    times = np.linspace(0.0, paper_ellipse.duration, 4001)
    a, _ = paper_ellipse.sample(times)
    inside = (a[:, 0] >= 14.0) & (a[:, 0] <= 34.0)  # centroid between the tunnel walls
    assert inside.sum() > 100
    big, small = np.maximum(a[inside, 3], a[inside, 4]), np.minimum(a[inside, 3], a[inside, 4])
    assert np.all(big / small > 10.0)
    # The semi-major axis sqrt(c s1) is of the paper's size (10), not a collapsed blob.
    assert np.all(np.sqrt(9.2103 * big) > 8.0)


def test_goal_below_the_area_limit_is_infeasible_before_solving():
    problem = _corridor_problem()  # start s = (3, 0.25), sqrt(s1 s2) = 0.866
    small_goal = _corridor_problem(goal=GoalSpec(mu=(45.0, 48.0), s=(0.5, 0.25)))
    result = plan(small_goal, PlannerOptions(min_area_ratio=0.5))
    assert result.status == "infeasible"
    assert result.solver["return_status"] == "not_run"
    assert "goal.s: sqrt(s1 s2) = 0.354 is below the density limit sqrt(s1 s2) >= 0.433" in (
        result.diagnosis
    )
    assert plan(problem, PlannerOptions(min_area_ratio=0.5)).success


@pytest.mark.parametrize(("length", "short"), [(12.0, True), (16.0, False)])
def test_cell_too_short_for_the_area_limit_is_a_precheck_finding(length: float, short: bool):
    # A box 2.6 high: the thinnest region allowed by s_min = 0.01 fits it (width 0.81),
    # but under s1 s2 >= 0.75 the semi-axes have a b >= c sqrt(0.75) = 7.98 with
    # b <= 1.3 - r = 1.2, so a >= 6.65 and the region needs a chord of 2 (a + r) = 13.5:
    # longer than the 12-long box's diagonal (12.3), shorter than the 16-long one's.
    cells = (Cell(shapely.box(0, 0, length, 2.6), "box"),)
    problem = PlanningProblem(
        start=np.array([3.0, 1.3, 0.0, 0.5, 0.1]), goal=GoalSpec(mu=(length - 3.0, 1.3)),
        region="ellipse", n_robots=50, probability=0.99, radius=0.1, cells=cells,
        bounds=(0.0, 0.0, length, 2.6), obstacles=(), horizon=5.0,
    )  # fmt: skip
    assert precheck(problem, 0.01) == []
    findings = precheck(problem, 0.01, area_floor=0.75)
    expected = ["box: too short for the group under the density limit (planner.min_area_ratio): "
                "a concentration ellipse no wider than the 2.6 the cell allows needs a length "
                "of at least 13.5, the longest chord is 12.3"]  # fmt: skip
    assert findings == (expected if short else [])


@settings(max_examples=40, deadline=None)
@given(
    ratio=st.floats(0.05, 1.0),
    shrink=st.floats(0.02, 1.5),
)
def test_goal_area_finding_exactly_when_the_goal_is_below_the_limit(ratio: float, shrink: float):
    problem = _corridor_problem()
    start = problem.start
    goal_s = (3.0 * shrink, 0.25 * shrink)  # sqrt(s1 s2) scales by shrink
    goal = GoalSpec(mu=(45.0, 48.0), theta=math.pi / 2, s=goal_s)
    problem = _corridor_problem(goal=goal)
    floor = PlannerOptions(min_area_ratio=ratio).area_floor((start[3], start[4]))
    found = [f for f in precheck(problem, 1e-4, area_floor=floor) if "density limit" in f]
    below = shrink < ratio * (1.0 - 1e-9)
    assert bool(found) == below, (found, shrink, ratio)


def test_initial_guess_elongates_at_the_area_floor_instead_of_shrinking():
    from planner.initial_guess import geometric_guess

    scenario = load_scenario("paper-tunnel-ellipse")
    problem = scenario.to_problem()
    start = problem.start
    floor = PlannerOptions(min_area_ratio=0.25).area_floor((start[3], start[4]))
    free = geometric_guess(problem, 0.05)
    dense = geometric_guess(problem, 0.05, area_floor=floor)
    product = dense.states[:, 3] * dense.states[:, 4]
    assert product.min() >= floor * (1.0 - 1e-9)
    assert (free.states[:, 3] * free.states[:, 4]).min() < floor  # it would have shrunk
    # In the middle of the tunnel the shape is elongated (not a disc) at the floor's area.
    inside = (dense.states[:, 0] > 20.0) & (dense.states[:, 0] < 28.0)
    assert inside.sum() > 5
    big = np.maximum(dense.states[inside, 3], dense.states[inside, 4])
    small = np.minimum(dense.states[inside, 3], dense.states[inside, 4])
    assert np.all(big / small > 5.0)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, math.nan, True, "half"])
def test_min_area_ratio_is_validated(bad):
    with pytest.raises(ValueError, match=r"planner.min_area_ratio: expected a number in \(0, 1\]"):
        PlannerOptions(min_area_ratio=bad)


def test_disk_cache_saves_reuses_and_survives_a_corrupt_file(tmp_path: Path, monkeypatch):
    monkeypatch.setenv("SWARMPLAN_CACHE_DIR", str(tmp_path))
    options = PlannerOptions(disk_cache=True, intervals_per_phase=3)
    problem = _corridor_problem()
    clear_cache()
    first = plan(problem, options)
    files = sorted(tmp_path.glob("nlp-*.casadi"))
    assert first.success and len(files) >= 1  # one per structure (refinements add one)
    assert not list(tmp_path.glob("*.tmp"))  # written atomically, nothing left over
    stamps = [f.stat().st_mtime_ns for f in files]
    clear_cache()
    again = plan(problem, options)  # loaded from disk in a fresh in-memory cache
    assert again.success and not again.solver["cache_hit"]
    assert again.cost["total"] == pytest.approx(first.cost["total"], rel=1e-8)
    assert sorted(tmp_path.glob("nlp-*.casadi")) == files  # reused, nothing new
    assert [f.stat().st_mtime_ns for f in files] == stamps  # loaded, not rewritten
    for f in files:
        f.write_bytes(b"not a casadi function")
    clear_cache()
    rebuilt = plan(problem, options)
    assert rebuilt.success
    assert rebuilt.cost["total"] == pytest.approx(first.cost["total"], rel=1e-8)
    assert all(f.stat().st_size > 1000 for f in files)  # the corrupt files were replaced
    clear_cache()


def test_corner_too_short_under_the_density_limit_is_infeasible_before_solving():
    # The L corridor with 4.2-wide arms: without a density limit the group shrinks and
    # turns the 4.2 x 4.2 corner; with ratio 1 its region keeps a b >= c sqrt(0.75) =
    # 7.98, so with b <= 2.1 - r it needs a chord of 8.18 > the corner's diagonal 5.94.
    problem = _corridor_problem(width=4.2, goal_mu=(42.1, 48.0))
    assert plan(problem).success
    result = plan(problem, PlannerOptions(min_area_ratio=1.0))
    assert result.status == "infeasible"
    assert result.diagnosis == (
        "the overlap of arm A and arm B: too short for the group under the density limit "
        "(planner.min_area_ratio): a concentration ellipse no wider than the 4.2 the cell "
        "allows needs a length of at least 8.18, the longest chord is 5.94."
    )


def _switch_states(problem: PlanningProblem, options: PlannerOptions):
    from planner.initial_guess import geometric_guess

    start = problem.start
    s_min = options.resolve_s_min((start[3], start[4]), problem.goal.s)
    guess = geometric_guess(
        problem, s_min, inflation=options.region_inflation,
        area_floor=options.area_floor((start[3], start[4])),
    )  # fmt: skip
    return guess, guess.at(np.cumsum(guess.durations)[:-1])


@settings(max_examples=15, deadline=None)
@given(
    strip_left=st.floats(-25.0, -10.0),
    strip_right=st.floats(62.0, 70.0),
    room_right=st.floats(70.0, 120.0),
)
def test_guess_switches_do_not_depend_on_how_far_cells_extend(
    strip_left: float, strip_right: float, room_right: float
):
    # Widening the paper tunnel's cells beyond where the path needs them (the strip
    # towards both rooms, the right room away from the tunnel) leaves the guess's
    # switch points, shapes and phase times unchanged: they come from the pulled string
    # through the eroded overlaps, not from the overlaps' centroids.
    scenario = load_scenario("paper-tunnel-ellipse")
    left = scenario.corridor_cells()[0]
    base = scenario.to_problem()
    wide = scenario.to_problem(
        cells=(
            left,
            Cell(shapely.box(strip_left, 20.5, strip_right, 25.5), "strip"),
            Cell(shapely.box(34, -5, room_right, 45), "right room"),
        )
    )
    g0, at0 = _switch_states(base, scenario.planner)
    g1, at1 = _switch_states(wide, scenario.planner)
    np.testing.assert_allclose(g1.durations, g0.durations, rtol=1e-9)
    np.testing.assert_allclose(at1[:, :5], at0[:, :5], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g1.states, g0.states, rtol=1e-9, atol=1e-9)
    # The path enters the strip where the elongated group first fits in front of the
    # tunnel (x + semi-major <= 14) and leaves it where it first fits the right room.
    assert at0[0, 0] < 14.0 and at0[1, 0] > 34.0
    np.testing.assert_allclose(at0[:, 1], 23.0, atol=0.05)


def test_widening_an_l_corridor_arm_beyond_the_path_keeps_the_plan():
    # The horizontal arm extended back behind the start, the vertical one up beyond the
    # goal (and the world with them): same switch, same phase times, same optimum.
    base = _corridor_problem()
    wide = replace(
        base,
        bounds=(-30.0, 0.0, 60.0, 90.0),
        cells=(
            Cell(shapely.box(-30, 5, 50, 15), "arm A"),
            Cell(shapely.box(40, 5, 50, 90), "arm B"),
        ),
    )
    g0, at0 = _switch_states(base, PlannerOptions())
    g1, at1 = _switch_states(wide, PlannerOptions())
    np.testing.assert_allclose(at1[:, :5], at0[:, :5], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g1.durations, g0.durations, rtol=1e-9)
    p0, p1 = plan(base), plan(wide)
    assert p0.success and p1.success
    # The energy is the same optimum; the regulariser's weight is scaled by the cells'
    # bounding box (planner.transcription.scaling_for), so ``total`` is not compared.
    assert p1.cost["energy"] == pytest.approx(p0.cost["energy"], rel=1e-5)


# Bundled scenarios with a hand-made corridor that is wide enough for the group.
_HAND_MADE = [
    n for n in bundled_scenarios() if not n.startswith("auto-") and n != "radius-too-large"
]


@pytest.mark.parametrize("name", _HAND_MADE)
def test_guess_region_fits_both_cells_at_every_switch(name: str):
    from planner.containment import halfplane_margins

    scenario = load_scenario(name)
    assert scenario.corridor_cells() is not None
    problem = scenario.to_problem()
    _, at = _switch_states(problem, scenario.planner)
    for k, state in enumerate(at):
        for cell in problem.cells[k : k + 2]:
            n, b = cell.halfplanes
            margins = halfplane_margins(
                state[:5], n, b, kind=problem.region, kappa=problem.scale,
                radius=problem.radius,
            )  # fmt: skip
            # Worst measured: paper-tunnel-ellipse pokes out by 9.9e-4 at a switch.
            assert float(np.min(margins)) >= -1.2e-3, (name, k, cell.label)


@settings(max_examples=60, deadline=None)
@given(
    box=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.1, 5), st.floats(0.1, 5)),
    a=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    b=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    prefer=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_best_pass_minimises_the_two_legs_over_the_polygon(box, a, b, prefer):
    # The point of a convex polygon minimising |p - a| + |p - b| (one step of the
    # pulled string) against a dense grid of the polygon.
    from planner.initial_guess import _best_pass

    x0, y0, w, h = box
    cell = Cell(shapely.box(x0, y0, x0 + w, y0 + h), "box")
    verts = np.asarray(cell.polygon.exterior.coords)[:-1]
    a, b = np.asarray(a), np.asarray(b)
    p = _best_pass(verts, cell.normals, cell.offsets, a, b, prefer, 1e-12)
    assert np.all(cell.normals @ p <= cell.offsets + 1e-9)
    gx, gy = np.meshgrid(np.linspace(x0, x0 + w, 201), np.linspace(y0, y0 + h, 201))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    f = np.linalg.norm(grid - a, axis=1) + np.linalg.norm(grid - b, axis=1)
    best = np.linalg.norm(p - a) + np.linalg.norm(p - b)
    assert best <= f.min() + 1e-9
    if np.linalg.norm(b - a) > 1e-6 and shapely.LineString([a, b]).intersects(cell.polygon):
        # A straight pass: the chord's entry, middle or exit, as preferred.
        assert best == pytest.approx(np.linalg.norm(b - a), abs=1e-9)
        chord = shapely.LineString([a, b]).intersection(cell.polygon)
        ends = (
            np.asarray(chord.coords)
            if chord.geom_type != "Point"
            else np.asarray([chord.coords[0]] * 2)
        )
        t = np.linalg.norm(ends - a, axis=1)
        want = (1 - prefer) * t.min() + prefer * t.max()
        # A line that grazes an edge (found: a = (0, 0), b = (1, -4.2e-11) on the unit
        # box) meets the box in a point for shapely, but in a chord 0.024 long within
        # _best_pass's tolerance of 1e-12: where along it the preference puts p is then
        # the tolerance's choice. Checked wherever that band moves the chord by less
        # than the assertion's 1e-7.
        band = shapely.LineString([a, b]).intersection(cell.polygon.buffer(1e-12))
        if band.length - chord.length < 1e-7:
            assert np.linalg.norm(p - a) == pytest.approx(want, abs=1e-7)


def test_nlp_success_that_misses_the_goal_in_user_units_is_not_verified(monkeypatch):
    # Issue 8 item 1: IPOPT "succeeds" while the plan ends at s = [0.296, 0.296] against
    # the goal {0.37, 0.222} (the scaled residual hid it). Reproduced deterministically:
    # the NLP is handed the circle of the same trace in place of the user's goal shape;
    # the independent check, which reads only the plan and the user's problem, fails.
    from planner.transcription import Transcription

    original = Transcription.parameters

    def lossy(self, problem, scaling, options, margin, goal_shape, *margins):
        lost = np.array([0.0, 0.296, 0.296])
        return original(self, problem, scaling, options, margin, lost, *margins)

    monkeypatch.setattr(Transcription, "parameters", lossy)
    problem = _corridor_problem(
        start=np.array([10.0, 10.0, 0.0, 0.3, 0.3]), goal=GoalSpec(mu=(45.0, 48.0), s=(0.37, 0.222))
    )
    result = plan(problem)
    assert result.solver["return_status"] == "Solve_Succeeded"
    assert result.status == "verification_failed"
    end = result.sample(result.duration)[0]
    np.testing.assert_allclose(end[3:], [0.296, 0.296], rtol=1e-6)
    assert result.verification.contained and not result.verification.ok
    shape = next(c for c in result.verification.claims if c.name == "goal.shape")
    assert not shape.ok and shape.error == pytest.approx(0.074 / 0.37, rel=1e-5)
    assert "IPOPT reported Solve_Succeeded" in result.diagnosis
    assert "the final variances {0.296, 0.296} differ from goal.s {0.37, 0.222}" in (
        result.diagnosis
    )


def test_start_that_fits_its_cell_by_less_than_the_inflation_plans_and_verifies():
    # Issue 8 item 3: the start ellipse (semi-axes 4.995 x 2) fits its first cell with
    # 5e-3 of room; the NLP grows regions by region_inflation = 2e-3 (1e-2 here) at
    # every node, the fixed start included, so it used to be locally infeasible.
    from planner.verify import verify_plan

    c = 9.21034037197618  # c(0.99), [BK04] (22)
    problem = PlanningProblem(
        start=np.array([7.0, 5.0, 0.0, 4.995**2 / c, 4.0 / c]),
        goal=GoalSpec(mu=(30.0, 5.0)),
        region="ellipse",
        n_robots=20,
        probability=0.99,
        radius=0.0,
        cells=(Cell(shapely.box(2, 0, 12, 10), "cell 0"), Cell(shapely.box(8, 0, 40, 10), "c1")),
        bounds=(0.0, 0.0, 40.0, 10.0),
        horizon=10.0,
    )
    assert precheck(problem, 1e-3) == []
    result = plan(problem)
    assert result.success, result.diagnosis
    # Half the room left by the start: 0.5 x 5e-3 / 4.995.
    assert result.solver["region_inflation"] == pytest.approx(0.5 * 0.005 / 4.995, rel=1e-6)
    assert verify_plan(result).passed
    _check_with_shapely(result)
