"""Tests of planner.verify: independent shapely verification of sampled plans.

The regions are the spanning rectangle (21) and the concentration ellipse (22) of
[BK04], grown by the robot radius; clearances are compared with analytic distances
(the support function of the grown region against a straight obstacle face).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from controller import region_of
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.verify import (
    Verification,
    containment_margins,
    region_polygons,
    verify_plan,
    verify_trajectory,
)

#: Excess of the circumscribed polygons at the default resolution 64 (ellipse) and
#: 16 segments per quarter circle (radius): 1/cos(pi/64) - 1, relative.
EXCESS = 1.0 / math.cos(math.pi / 64) - 1.0


def _problem(
    obstacles=(),
    cells=None,
    *,
    region="ellipse",
    radius=0.1,
    bounds=(0.0, 0.0, 20.0, 10.0),
    n_robots=50,
) -> PlanningProblem:
    if cells is None:
        cells = (
            Cell(shapely.box(0.0, 0.0, 12.0, 10.0), "world.corridor[0]"),
            Cell(shapely.box(8.0, 0.0, 20.0, 10.0), "world.corridor[1]"),
        )
    return PlanningProblem(
        start=np.array([2.0, 5.0, 0.0, 0.1, 0.1]),
        goal=GoalSpec(mu=(18.0, 5.0)),
        region=region,
        n_robots=n_robots,
        probability=0.99,
        radius=radius,
        cells=tuple(cells),
        bounds=bounds,
        obstacles=tuple(obstacles),
        horizon=10.0,
    )


def _s_for_radius(problem: PlanningProblem, semi_axis: float) -> float:
    """Variance s with sqrt(kappa s) = semi_axis, [BK04] (21)/(22)."""
    return semi_axis**2 / problem.scale


def _line(x0: float, x1: float, y: float, s: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    times = np.linspace(0.0, 1.0, m)
    states = np.column_stack(
        [x0 + (x1 - x0) * times, np.full(m, y), np.zeros(m), np.full(m, s), np.full(m, s)]
    )
    return times, states


def test_clip_between_nodes_is_caught_with_time_and_phase():
    # A triangle whose apex (12, 4) points up into the path of a disc-shaped ellipse of
    # semi-axis 1 moving along y = 4.5 from x = 5 to x = 15: clear at both ends (the
    # "nodes"), crossing by 1 + r - 0.5 when the centre is above the apex, at t = 0.7.
    apex = shapely.Polygon([(11.0, 0.0), (13.0, 0.0), (12.0, 4.0)])
    problem = _problem([apex])
    s = _s_for_radius(problem, 1.0)
    nodes_t, nodes = _line(5.0, 15.0, 4.5, s, 2)
    at_nodes = verify_trajectory(problem, nodes_t, nodes, np.array([0, 1]))
    assert at_nodes.ok  # what a node-only check would see

    times, states = _line(5.0, 15.0, 4.5, s, 201)
    phases = (times >= 0.5).astype(int)
    result = verify_trajectory(problem, times, states, phases)
    assert not result.ok
    assert result.samples_checked == 201
    assert result.worst_time == pytest.approx(0.7, abs=1e-9)
    assert result.worst_phase == 1
    depth = 1.0 + problem.radius - 0.5  # apex to the boundary of the grown disc
    assert -result.min_clearance == pytest.approx(depth, rel=0, abs=3 * EXCESS * 1.1 + 1e-9)
    assert -result.min_clearance >= depth - 1e-9  # outer polygon: never shallower
    assert "t = 0.700 s (phase 1, world.corridor[1])" in result.detail
    assert "crosses obstacle 0" in result.detail


def test_leaving_the_bounds_is_named():
    problem = _problem()
    s = _s_for_radius(problem, 1.0)
    times, states = _line(18.0, 19.5, 5.0, s, 16)
    result = verify_trajectory(problem, times, states, np.ones(16, dtype=int))
    assert not result.ok
    assert result.worst_time == pytest.approx(1.0)
    assert -result.min_clearance == pytest.approx(19.5 + 1.1 - 20.0, abs=0.01)
    assert "leaves the world bounds" in result.detail


@given(
    theta=st.floats(-math.pi, math.pi),
    h1=st.floats(0.05, 3.0),
    h2=st.floats(0.05, 3.0),
    radius=st.floats(0.0, 0.5),
    gap=st.floats(0.05, 2.0) | st.floats(-1.5, -0.05),
    kind=st.sampled_from(["ellipse", "rectangle"]),
)
def test_clearance_matches_analytic_distance(theta, h1, h2, radius, gap, kind):
    # A wide obstacle slab 7 <= y <= 20 (its face far longer than the region), bounds far
    # away: the signed distance of the grown region to it is 7 - (mu_y + h_y + r), with
    # h_y the support of the bare region in direction (0, 1) -- analytic from (21)/(22).
    # A negative gap is a penetration of that depth (less than half the slab's thickness).
    slab = shapely.box(-50.0, 7.0, 70.0, 20.0)
    problem = _problem(
        [slab],
        cells=(Cell(shapely.box(-60.0, -60.0, 80.0, 7.0), "world.corridor[0]"),),
        bounds=(-60.0, -60.0, 80.0, 60.0),
        region=kind,
        radius=radius,
    )
    c, s = math.cos(theta), math.sin(theta)
    if kind == "ellipse":
        h_y = math.sqrt((h1 * s) ** 2 + (h2 * c) ** 2)
    else:
        h_y = h1 * abs(s) + h2 * abs(c)
    y = 7.0 - gap - h_y - radius
    m = 12
    times = np.linspace(0.0, 3.0, m)
    states = np.column_stack(
        [
            np.linspace(0.0, 20.0, m),
            np.full(m, y),
            np.full(m, theta),
            np.full(m, _s_for_radius(problem, h1)),
            np.full(m, _s_for_radius(problem, h2)),
        ]
    )
    result = verify_trajectory(problem, times, states, np.zeros(m, dtype=int))
    assert result.ok == (gap > 0), result.detail
    assert result.samples_checked == m
    # Outer approximation: the measured clearance errs low, by at most the polygon excess.
    tol = EXCESS * (max(h1, h2) + radius) * 1.05 + 1e-9
    assert result.min_clearance <= gap + 1e-9
    assert result.min_clearance >= gap - tol
    # The NLP's own constraint (exact support function) has margin gap in the cell.
    assert result.cells_ok == (gap > 0)
    assert result.min_cell_margin == pytest.approx(gap, abs=1e-9)
    if gap > 0:
        assert "comes within" in result.detail and "of obstacle 0" in result.detail
    else:
        assert "crosses obstacle 0 by" in result.detail


def _loop_clearance(problem, state, complement, free):
    """The definition of verify.py, one region at a time with controller.region_of."""
    poly = region_of(
        state, problem.region, n=problem.n_robots, p=problem.probability, radius=problem.radius
    ).polygon()
    if free.contains(poly):
        return True, poly.distance(complement)
    depth = 0.0
    for x, y in poly.exterior.coords:
        point = shapely.Point(x, y)
        if complement.intersects(point):
            depth = max(depth, point.distance(complement.boundary))
    for x, y in shapely.get_coordinates(complement):
        point = shapely.Point(x, y)
        if poly.contains(point):
            depth = max(depth, poly.boundary.distance(point))
    return False, -depth


@pytest.mark.parametrize("kind", ["ellipse", "rectangle"])
def test_vectorised_equals_per_sample_loop(kind):
    rng = np.random.default_rng(7)
    obstacles = [shapely.box(6.0, 3.0, 8.0, 6.0), shapely.Polygon([(12, 6), (15, 9), (11, 9)])]
    problem = _problem(obstacles, region=kind, radius=0.15)
    m = 25
    states = np.column_stack(
        [
            rng.uniform(1.0, 19.0, m),
            rng.uniform(1.0, 9.0, m),
            rng.uniform(-3.0, 3.0, m),
            rng.uniform(0.002, 0.08, m),
            rng.uniform(0.002, 0.08, m),
        ]
    )
    times = np.sort(rng.uniform(0.0, 5.0, m))
    phases = (states[:, 0] > 10.0).astype(int)

    free = problem.free_space
    span = 100.0 * 20.0
    outer = shapely.box(-span, -span, 20.0 + span, 10.0 + span).difference(
        shapely.box(*problem.bounds)
    )
    complement = shapely.union_all([outer, *obstacles])
    loop = [_loop_clearance(problem, a, complement, free) for a in states]
    inside = np.array([ok for ok, _ in loop])
    clearance = np.array([c for _, c in loop])
    assert 0 < inside.sum() < m  # the draw covers both cases

    result = verify_trajectory(problem, times, states, phases)
    i = int(np.argmin(np.where(inside, np.inf, clearance)))
    assert not result.ok
    assert result.min_clearance == pytest.approx(clearance[i], abs=1e-9)
    assert result.worst_time == times[i]
    assert result.worst_phase == phases[i]
    assert f"{int((~inside).sum())} of {m} sampled regions leave free space" in result.detail

    safe = verify_trajectory(problem, times[inside], states[inside], phases[inside])
    assert safe.ok
    assert safe.min_clearance == pytest.approx(clearance[inside].min(), abs=1e-9)


@pytest.mark.parametrize("kind", ["ellipse", "rectangle"])
@pytest.mark.parametrize("radius", [0.0, 0.3])
def test_region_polygons_equal_controller_polygons(kind, radius):
    problem = _problem(region=kind, radius=radius)
    states = np.array([[3.0, 4.0, 0.3, 0.05, 0.01], [5.0, 6.0, -2.0, 0.02, 0.09]])
    polys = region_polygons(problem, states)
    for a, poly in zip(states, polys, strict=True):
        ref = region_of(a, kind, n=problem.n_robots, p=0.99, radius=radius).polygon()
        assert poly.symmetric_difference(ref).area <= 1e-12 * ref.area


def test_containment_margins_match_region_support():
    problem = _problem(region="ellipse", radius=0.2)
    states = np.array([[3.0, 4.0, 0.3, 0.05, 0.01], [10.0, 6.0, -2.0, 0.02, 0.09]])
    margins = containment_margins(problem, states, [0, 1])
    for k, a in enumerate(states):
        region = region_of(a, "ellipse", p=0.99, radius=0.2)
        normals, offsets = problem.cells[k].halfplanes
        np.testing.assert_allclose(margins[k], offsets - region.support(normals), atol=1e-12)


def test_cell_exit_is_information_not_failure():
    # Inside free space but outside its phase's cell: ok, with cells_ok False.
    problem = _problem()
    s = _s_for_radius(problem, 1.0)
    times, states = _line(11.5, 11.5, 5.0, s, 3)
    result = verify_trajectory(problem, times, states, np.zeros(3, dtype=int))
    assert result.ok
    assert not result.cells_ok
    assert result.min_cell_margin == pytest.approx(12.0 - 11.5 - 1.1, abs=1e-12)
    assert "world.corridor[0]" in result.detail


def test_degenerate_shape_fails_with_a_sentence():
    problem = _problem()
    states = np.array([[5.0, 5.0, 0.0, 0.1, 0.1], [5.0, 5.0, 0.0, -0.01, 0.1]])
    result = verify_trajectory(problem, [0.0, 1.0], states, [0, 0])
    assert not result.ok
    assert math.isnan(result.min_clearance)
    assert "degenerate" in result.detail and "t = 1.000 s" in result.detail
    assert json.loads(json.dumps(result.to_json_dict()))["min_clearance"] is None


def test_to_json_dict_round_trips_through_json():
    problem = _problem()
    times, states = _line(3.0, 5.0, 5.0, 0.05, 5)
    result = verify_trajectory(problem, times, states, np.zeros(5, dtype=int))
    data = json.loads(json.dumps(result.to_json_dict()))
    assert data["ok"] is True
    assert data["samples_checked"] == 5
    assert Verification(**data) == result


@pytest.mark.parametrize(
    ("times", "states", "phases", "message"),
    [
        (
            np.zeros(3),
            np.zeros((2, 5)),
            np.zeros(3, int),
            r"states: expected an array of shape \(3, 5\)",
        ),
        (
            np.zeros(2),
            np.ones((2, 5)),
            np.zeros(3, int),
            r"phase_index: expected an array of shape \(2,\)",
        ),
        (
            np.zeros(2),
            np.ones((2, 5)),
            np.array([0, 2]),
            r"phase_index: expected integers in \[0, 1\]",
        ),
        (np.zeros(2), np.ones((2, 5)), np.array([0.0, 0.5]), r"phase_index: expected integers"),
    ],
)
def test_malformed_samples_are_named(times, states, phases, message):
    with pytest.raises(ValueError, match=message):
        verify_trajectory(_problem(), times, states, phases)


def test_verify_plan_catches_a_polynomial_bump_between_nodes():
    from planner.plan_result import Phase, Plan

    # One cubic interval per phase on nodes 0, 1/3, 2/3, 1: y = 5 + (0, 1, 1, 0) at the
    # nodes overshoots to 5 + 1.125 at tau = 1/2 (the cubic 4.5 tau (1 - tau)). The
    # obstacle's bottom is 0.06 above the region at the nodes, so only the bump clips.
    obstacle_bottom = 6.0 + 1.1 + 0.06  # node top: y = 6 plus semi-axis 1 plus r = 0.1
    problem = _problem([shapely.box(0.0, obstacle_bottom, 20.0, 10.0)])
    problem = PlanningProblem(**{**problem.__dict__, "bounds": (0.0, 0.0, 20.0, 12.0)})
    s = _s_for_radius(problem, 1.0)
    nodes = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
    bump = np.array([0.0, 1.0, 1.0, 0.0])
    x = np.array([[2.0, 3.0, 4.0, 5.0], [5.0, 7.0, 9.0, 11.0]])
    states = np.zeros((2, 4, 10))
    states[:, :, 0] = x
    states[:, :, 1] = 5.0 + bump
    states[:, :, 3] = s
    states[:, :, 4] = s
    plan = Plan(
        status="verification_failed",
        problem=problem,
        duration=2.0,
        phases=(Phase(0, "world.corridor[0]", 0.0, 1.0), Phase(1, "world.corridor[1]", 1.0, 2.0)),
        nodes=nodes,
        breakpoints=np.array([0.0, 1.0, 2.0]),
        states=states,
        interval_phase=np.array([0, 1]),
    )
    at_nodes = verify_trajectory(
        problem, np.repeat([0.0, 1.0], 4), states[:, :, :5].reshape(-1, 5), np.repeat([0, 1], 4)
    )
    assert at_nodes.ok
    assert at_nodes.min_clearance == pytest.approx(0.06, abs=3 * EXCESS * 1.1)

    result = verify_plan(plan, samples_per_interval=12)
    assert result.samples_checked == 2 * 12 + 1
    assert not result.ok
    assert result.worst_time in (0.5, 1.5)
    assert result.worst_phase == (0 if result.worst_time < 1.0 else 1)
    assert -result.min_clearance == pytest.approx(1.125 - 1.0 - 0.06, abs=3 * EXCESS * 1.1)
    with pytest.raises(ValueError, match="samples_per_interval: expected an integer >= 2, got 1"):
        verify_plan(plan, samples_per_interval=1)


# --- claims besides containment (check_claims), in the user's units ---------------


def _smooth_plan(problem: PlanningProblem, end_state, *, duration: float = 2.0, cost=None):
    """A rest-to-rest plan from problem.start to ``end_state`` along the smoothstep
    3 u^2 - 2 u^3 (u = t / T), one cubic interval per cell: exact on 4 nodes, so the
    (a, a_dot) polynomials are continuous and a_dot is the exact derivative."""
    from planner.plan_result import Phase, Plan

    nodes = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
    k = len(problem.cells)
    breaks = np.linspace(0.0, duration, k + 1)
    t = breaks[:-1, None] + np.diff(breaks)[:, None] * nodes[None, :]  # (k, 4)
    u = t / duration
    a0, a1 = np.asarray(problem.start), np.asarray(end_state, dtype=float)
    step = 3 * u**2 - 2 * u**3
    rate = (6 * u - 6 * u**2) / duration
    states = np.concatenate(
        [a0 + step[..., None] * (a1 - a0), rate[..., None] * (a1 - a0)], axis=-1
    )
    return Plan(
        status="solver_failed",
        problem=problem,
        duration=duration,
        cost={"total": 1.0} if cost is None else cost,
        phases=tuple(
            Phase(i, problem.cells[i].label, float(breaks[i]), float(breaks[i + 1]))
            for i in range(k)
        ),
        nodes=nodes,
        breakpoints=breaks,
        states=states,
        interval_phase=np.arange(k),
    )


def _claims(plan) -> dict:
    from planner.verify import check_claims

    return {c.name: c for c in check_claims(plan)}


def _goal_problem(goal: GoalSpec, **kw) -> PlanningProblem:
    problem = _problem()
    return PlanningProblem(**{**problem.__dict__, "goal": goal, **kw})


def test_a_plan_that_keeps_its_claims_passes_every_claim():
    from planner.verify import REQUIRED_CLAIMS

    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0), theta=0.4, s=(0.2, 0.05)))
    plan = _smooth_plan(problem, [18.0, 5.0, 0.4, 0.2, 0.05], duration=10.0)
    claims = _claims(plan)
    assert tuple(claims) == REQUIRED_CLAIMS
    assert all(c.ok for c in claims.values()), [c.detail for c in claims.values() if not c.ok]
    # Exact polynomials: every error at rounding level.
    assert max(c.error for c in claims.values()) < 1e-13
    result = verify_plan(plan)
    assert result.passed and result.contained and result.claims_checked


def test_goal_centroid_missed_in_user_units_fails_and_names_the_distance():
    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0)), horizon=2.0)
    size = 20.0  # world 20 x 10
    # A miss just above the tolerance fails; just below passes.
    for miss, ok in ((2e-9 * size, False), (0.5e-9 * size, True)):
        plan = _smooth_plan(problem, [18.0 + miss, 5.0, 0.0, 0.1, 0.1])
        claim = _claims(plan)["goal.mu"]
        assert claim.ok is ok, claim.detail
        assert claim.error == pytest.approx(miss, rel=1e-6)
        assert claim.tolerance == pytest.approx(1e-9 * size)
    assert "goal.mu: the plan ends at mu = [18, 5]" in claim.detail


@pytest.mark.parametrize(
    ("end", "ok"),
    [
        ((0.4, 0.2, 0.05), True),
        ((0.4 + math.pi / 2, 0.05, 0.2), True),  # the same covariance (19)
        ((0.4 + math.pi, 0.2, 0.05), True),
        ((0.4 - 3 * math.pi / 2, 0.05, 0.2), True),
        ((0.4 + math.pi / 2, 0.2, 0.05), False),  # major axis across the goal's
        ((0.4, 0.125, 0.125), False),  # the trace kept, the shape lost
        ((0.4, 0.2 * (1 + 3e-9), 0.05), False),
    ],
)
def test_goal_shape_is_compared_on_the_covariance(end, ok):
    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0), theta=0.4, s=(0.2, 0.05)), horizon=2.0)
    claim = _claims(_smooth_plan(problem, [18.0, 5.0, *end]))["goal.shape"]
    assert claim.ok is ok, claim.detail


@pytest.mark.parametrize(
    ("goal", "end", "ok"),
    [
        # s1 = s2: theta is free.
        (GoalSpec(mu=(18.0, 5.0), theta=0.3, s=(0.1, 0.1)), (2.1, 0.1, 0.1), True),
        (GoalSpec(mu=(18.0, 5.0), s=(0.1, 0.1)), (-1.0, 0.1, 0.1), True),
        (GoalSpec(mu=(18.0, 5.0), s=(0.1, 0.1)), (0.0, 0.12, 0.08), False),
        # s only: {s1, s2} as a set, any theta.
        (GoalSpec(mu=(18.0, 5.0), s=(0.37, 0.222)), (1.0, 0.222, 0.37), True),
        (GoalSpec(mu=(18.0, 5.0), s=(0.37, 0.222)), (1.0, 0.296, 0.296), False),
        # theta only: the major axis along it.
        (GoalSpec(mu=(18.0, 5.0), theta=0.5), (0.5 + math.pi / 2, 0.05, 0.2), True),
        (GoalSpec(mu=(18.0, 5.0), theta=0.5), (0.5 + math.pi / 2, 0.2, 0.05), False),
        (GoalSpec(mu=(18.0, 5.0), theta=0.5), (0.6, 0.2, 0.05), False),
        # mu only: any shape.
        (GoalSpec(mu=(18.0, 5.0)), (0.6, 0.2, 0.05), True),
    ],
)
def test_what_a_goal_specifies_is_what_is_checked(goal, end, ok):
    problem = _goal_problem(goal, horizon=2.0)
    claim = _claims(_smooth_plan(problem, [18.0, 5.0, *end]))["goal.shape"]
    assert claim.ok is ok, claim.detail


def test_start_duration_continuity_and_cost_are_checked():
    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0)), horizon=2.0)
    good = _smooth_plan(problem, [18.0, 5.0, 0.0, 0.1, 0.1])
    assert all(c.ok for c in _claims(good).values())

    moved = _smooth_plan(
        PlanningProblem(**{**problem.__dict__, "start": np.array([2.0, 5.001, 0, 0.1, 0.1])}),
        [18.0, 5.0, 0.0, 0.1, 0.1],
    )
    moved = _replaced(moved, problem=problem)
    claim = _claims(moved)["start.state"]
    assert not claim.ok and "centroid 0.001 apart" in claim.detail

    longer = _smooth_plan(problem, [18.0, 5.0, 0.0, 0.1, 0.1], duration=2.5)
    claim = _claims(longer)["duration"]
    assert not claim.ok and "against the horizon 2 s" in claim.detail

    states = np.array(good.states)
    states[1, 0, 1] += 1e-3  # a jump of mu_y at the phase switch t = 1
    jumped = _replaced(good, states=states)
    claim = _claims(jumped)["continuity"]
    assert not claim.ok and "mu_y at t = 1.0000 s: 0.001" in claim.detail

    states = np.array(good.states)
    states[0, 0, 5] = 0.3  # the velocity state at t = 0 is not at rest
    claim = _claims(_replaced(good, states=states))["start.rest"]
    assert not claim.ok

    nan_cost = _replaced(good, cost={"total": math.nan, "energy": 1.0})
    claim = _claims(nan_cost)["cost"]
    assert not claim.ok and "not finite: total" in claim.detail
    assert not verify_plan(nan_cost).passed


def _replaced(plan, **changes):
    from dataclasses import replace

    return replace(plan, **changes)


def test_verification_record_round_trips_with_its_claims():
    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0)), horizon=2.0)
    result = verify_plan(_smooth_plan(problem, [18.0, 5.0, 0.0, 0.1, 0.1]))
    data = json.loads(json.dumps(result.to_json_dict()))
    assert Verification(**data) == result
    assert {c["name"] for c in data["claims"]} >= {"goal.mu", "continuity"}
    with pytest.raises(ValueError, match=r"verification\.ok: expected False"):
        Verification(**{**data, "contained": False})


# --- a plan checked against another problem (simulate) ----------------------------


def test_check_plan_against_names_each_difference_with_both_values():
    from dataclasses import replace

    from planner.verify import check_plan_against

    problem = _goal_problem(GoalSpec(mu=(18.0, 5.0)), horizon=2.0)
    plan = _smooth_plan(problem, [18.0, 5.0, 0.0, 0.1, 0.1])
    assert check_plan_against(plan, problem) == []
    wall = shapely.box(9.0, 3.0, 10.0, 7.0)  # across the path y = 5
    found = check_plan_against(plan, replace(problem, obstacles=(wall,)))
    assert found[0] == (
        "the plan was made for world.obstacles with 0 polygons, the scenario has 1 polygon"
    )
    assert any("crosses obstacle 0 by" in f for f in found), found
    found = check_plan_against(plan, replace(problem, radius=0.3))
    assert found[0] == "the plan was made for robots.radius = 0.1, the scenario has 0.3"
    found = check_plan_against(plan, replace(problem, goal=GoalSpec(mu=(18.0, 6.0))))
    assert "the scenario's goal is mu = (18.0, 6.0)" in found[0]
    assert any("goal.mu: the plan ends at mu = [18, 5], 1 from the goal" in f for f in found)
    found = check_plan_against(plan, replace(problem, horizon=3.0))
    assert found[0] == "the plan was made for horizon = 2.0 s, the scenario has 3.0 s"
    found = check_plan_against(plan, replace(problem, bounds=(0.0, 0.0, 20.0, 8.0)))
    assert found[0].startswith("the plan was made for world.bounds [0.0, 0.0, 20.0, 10.0]")
    moved = shapely.box(9.0, 3.0, 10.0, 7.0)
    with_wall = replace(problem, obstacles=(shapely.box(9.0, 0.0, 10.0, 1.0),))
    found = check_plan_against(
        _smooth_plan(with_wall, [18.0, 5.0, 0.0, 0.1, 0.1]), replace(with_wall, obstacles=(moved,))
    )
    assert found[0] == (
        "the plan's world.obstacles[0] is a polygon of 4 vertices in [9, 10] x [0, 1], the "
        "scenario's is a polygon of 4 vertices in [9, 10] x [3, 7]"
    )
    cell, *others = problem.cells
    smaller = replace(cell, polygon=shapely.box(0.0, 0.0, 19.0, 10.0))
    found = check_plan_against(plan, replace(problem, cells=(smaller, *others)))
    assert found[0].startswith(f"the plan's cell {cell.label} is a polygon of")
    assert found[0].endswith("the scenario's is a polygon of 4 vertices in [0, 19] x [0, 10]")
    found = check_plan_against(plan, replace(problem, cells=(cell,)))
    assert found[0] == "the plan was made for a corridor of 2 cells, the scenario has 1 cell"


def test_energy_of_a_plan_that_does_not_move_compares_against_the_energy_scale():
    from dataclasses import replace

    problem = _problem()
    still = tuple(float(v) for v in problem.start)
    problem = _goal_problem(GoalSpec(mu=still[:2], theta=still[2], s=still[3:]), horizon=2.0)
    plan = _smooth_plan(problem, list(still))
    scale = problem.n_robots * 20.0**2 / 2.0  # N L^2 / T of the 20 x 10 world
    # Round-off against the scale passes (its relative error to a dense 0 means nothing)
    claim = _claims(replace(plan, cost={"total": 1.0, "kinetic_energy": 1e-14}))["energy"]
    assert claim.ok and claim.error == pytest.approx(1e-14 / (1e-12 * scale))
    assert f"of at least 1e-12 x N L^2 / T = {1e-12 * scale:.4g}" in claim.detail
    # An energy the plan does not have fails, however small the plan's own.
    claim = _claims(replace(plan, cost={"total": 1.0, "kinetic_energy": 1e-6 * scale}))["energy"]
    assert not claim.ok
