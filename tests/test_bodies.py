"""Robots with a body and a top speed: the bounds of controller.affine_flow and
controller.speed_bound against the robots themselves, and the planner keeping them."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from controller import affine_rate, robot_velocities
from controller.affine_flow import (
    affine_flow,
    separation_margins,
    smallest_singular_value,
    variance_bound,
)
from controller.speed_bound import POLYGON_SIDES, body_frame_rate, speed_bound, speed_margins
from planner.diagnostics import check_limits
from planner.plan_result import Plan
from planner.solve import plan
from planner.transcription import clear_cache
from tests.test_solve import _corridor_problem

finite = st.floats(-3.0, 3.0, allow_nan=False)
positive = st.floats(0.2, 5.0, allow_nan=False)


def _state(draw) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([draw(finite), draw(finite), draw(finite), draw(positive), draw(positive)])
    a_dot = np.array([draw(finite) for _ in range(5)])
    return a, a_dot


@st.composite
def states(draw):
    return _state(draw)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(finite, min_size=4, max_size=4))
def test_pair_distances_under_an_affine_map_stay_above_sigma_min_d0(seed, entries):
    # [BK04] Remark 6: q_i - q_j = A (q_i(0) - q_j(0)), so every distance >= sigma_min d0.
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(40, 2)) * rng.uniform(0.1, 5.0, size=2)
    A = np.array(entries).reshape(2, 2)
    d0 = pdist(q).min()
    sigma = smallest_singular_value(A[None])[0]
    assert pdist(q @ A.T + rng.normal(size=2)).min() >= sigma * d0 * (1 - 1e-12) - 1e-12
    # The smooth margins hold exactly when lambda_min(A^T A) >= k (away from rounding).
    if sigma < 1e-6:
        return
    for k in (0.5 * sigma**2, 2.0 * sigma**2 + 1e-3):
        ok = all(m >= 0.0 for m in separation_margins(A.ravel(), k))
        assert ok == (sigma**2 >= k)


@settings(max_examples=40, deadline=None)
@given(states(), st.sampled_from(["rectangle", "ellipse"]), st.integers(0, 2**32 - 1))
def test_speed_bound_covers_every_robot_of_the_region(state, kind, seed):
    a, a_dot = state
    rng = np.random.default_rng(seed)
    kappa = 9.0 if kind == "rectangle" else 9.2103
    h = np.sqrt(kappa * a[3:])
    u = rng.uniform(-1.0, 1.0, size=(4000, 2))
    if kind == "ellipse":
        u = u[np.hypot(*u.T) <= 1.0]  # the robots inside the ellipse (22)
    else:
        u = np.vstack([u, [[1, 1], [-1, 1], [-1, -1], [1, -1]]])  # corners of (21)
    c, s = math.cos(a[2]), math.sin(a[2])
    q = a[:2] + (u * h) @ np.array([[c, s], [-s, c]])
    fastest = np.linalg.norm(robot_velocities(q, a, a_dot), axis=1).max()
    bound = float(speed_bound(a, a_dot, kind=kind, kappa=kappa))
    assert fastest <= bound * (1 + 1e-12)
    if kind == "rectangle":  # exact: a corner is the fastest robot
        assert fastest == pytest.approx(bound, rel=1e-12)
    else:  # a rigorous bound, tight: within 1e-3 of the boundary's peak from 20000 samples
        phi = np.linspace(0.0, 2.0 * np.pi, 20000, endpoint=False)
        rim = a[:2] + (np.column_stack([np.cos(phi), np.sin(phi)]) * h) @ np.array(
            [[c, s], [-s, c]]
        )
        peak = np.linalg.norm(robot_velocities(rim, a, a_dot), axis=1).max()
        assert peak <= bound * (1 + 1e-12)
        assert bound <= peak * (1 + 1e-3) + 1e-9
    if bound < 1e-9:  # a group at rest: no strict limit to test
        return
    # The smooth margins are all >= 0 only when the bound is under the limit (exactly so
    # for the rectangle); for the ellipse they hold once the limit covers the polygon
    # around it, the ellipse grown by 1 / cos(pi / POLYGON_SIDES).
    grown = 1.0 if kind == "rectangle" else 1.0 / math.cos(math.pi / POLYGON_SIDES)
    covered = float(speed_bound(a, a_dot, kind=kind, kappa=kappa * grown**2))
    for v_max, ok in ((covered * 1.001, True), (bound * 0.999, False)):
        margins = speed_margins(a, a_dot, kind=kind, kappa=kappa, max_speed=v_max)
        assert all(m >= 0.0 for m in margins) == ok


@settings(max_examples=30, deadline=None)
@given(states())
def test_body_frame_rate_is_law_41_in_the_group_frame(state):
    a, a_dot = state
    c, s = math.cos(a[2]), math.sin(a[2])
    R = np.array([[c, -s], [s, c]])
    b00, b01, b11 = body_frame_rate(a, a_dot)
    np.testing.assert_allclose(R.T @ affine_rate(a, a_dot) @ R, [[b00, b01], [b01, b11]],
                               atol=1e-12)  # fmt: skip


def test_speed_margins_agree_between_casadi_and_numpy():
    x, v = casadi.SX.sym("x", 5), casadi.SX.sym("v", 5)
    rng = np.random.default_rng(3)
    for kind in ("rectangle", "ellipse"):
        f = casadi.Function("f", [x, v], [casadi.vertcat(*speed_margins(
            x, v, kind=kind, kappa=2.5, max_speed=3.0, xp=casadi))])  # fmt: skip
        for _ in range(20):
            a = np.concatenate([rng.normal(size=3), rng.uniform(0.1, 3, 2)])
            a_dot = rng.normal(size=5)
            ref = speed_margins(a, a_dot, kind=kind, kappa=2.5, max_speed=3.0)
            np.testing.assert_allclose(np.asarray(f(a, a_dot)).ravel(), ref, rtol=1e-12)


def test_affine_flow_moves_the_covariance_like_the_plan():
    # Sigma(t) = A Sigma(0) A^T along a smooth a(t) (Remark 6); measured error 2e-6 at
    # 2000 samples, second order.
    t = np.linspace(0.0, 2.0, 2001)
    a = np.column_stack([t, 0 * t, 0.8 * t**2, 2.0 + np.sin(t), 1.0 + 0.5 * t])
    a_dot = np.column_stack([1 + 0 * t, 0 * t, 1.6 * t, np.cos(t), 0.5 + 0 * t])
    A = affine_flow(t, a, a_dot)

    def cov(x):
        c, s = math.cos(x[2]), math.sin(x[2])
        R = np.array([[c, -s], [s, c]])
        return R @ np.diag(x[3:]) @ R.T

    for i in (500, 1000, 2000):
        np.testing.assert_allclose(A[i] @ cov(a[0]) @ A[i].T, cov(a[i]), atol=1e-5)
    # and the variance bound is below sigma_min(A)^2
    assert np.all(variance_bound(a[:, 3:], tuple(a[0, 3:])) <= smallest_singular_value(A) ** 2
                  * (1 + 1e-6))  # fmt: skip


def test_affine_flow_is_the_ordered_product_of_its_steps():
    """The scan of affine_flow multiplies the Magnus steps E_i = exp(h (M_i + M_i+1) / 2)
    in time order, later on the left: A[i] = E[i - 1] ... E[0], against a plain loop
    (a reversed or shifted product fails; measured agreement 3e-15 relative at 325
    random steps)."""
    rng = np.random.default_rng(4)
    m = 325
    t = np.cumsum(rng.uniform(0.01, 0.05, m)) - 0.01
    a = np.column_stack([rng.normal(size=(m, 3)), rng.uniform(0.5, 2.0, (m, 2))])
    a_dot = rng.normal(size=(m, 5))
    rate = [affine_rate(a[i], a_dot[i]) for i in range(m)]  # M of law (41)
    loop = [np.eye(2)]
    for i in range(m - 1):
        w, V = np.linalg.eigh(0.5 * (rate[i] + rate[i + 1]) * (t[i + 1] - t[i]))
        loop.append(V @ np.diag(np.exp(w)) @ V.T @ loop[-1])
    A = affine_flow(t, a, a_dot)
    np.testing.assert_allclose(A, np.array(loop), rtol=0, atol=1e-14 * np.abs(A).max())


def test_problem_limits_are_checked():
    with pytest.raises(ValueError, match=r"PlanningProblem.max_speed: expected a number > 0, "
                       r"got -1"):  # fmt: skip
        _corridor_problem(max_speed=-1)
    with pytest.raises(ValueError, match=r"PlanningProblem.min_pair_distance"):
        _corridor_problem(min_pair_distance=0.0)
    with pytest.raises(
        ValueError, match=r"PlanningProblem.separation_clearance: expected a number >= 0"
    ):
        _corridor_problem(separation_clearance=-0.1)
    with pytest.raises(
        ValueError,
        match=r"^PlanningProblem.max_speed: expected a robot speed limit for a minimum-time",
    ):
        _corridor_problem(horizon=None, energy_weight=0.0, time_weight=1.0)


def test_prechecks_name_the_horizon_and_the_separation():
    # the centroid passes the corner (40.1, 14.9) of arm B eroded by r: 30.5 + 33.5 = 64.0
    short = _corridor_problem(max_speed=1.0, horizon=10.0)
    (finding,) = check_limits(short)
    assert "horizon: 10 s is too short for max_speed = 1" in finding
    assert (
        "travel 64 (its shortest path through the corridor), which needs at least 64 s" in finding
    )
    # d0 = 0.1 < 2 r = 0.2: the bodies overlap at t = 0, where A = I.
    tight = _corridor_problem(min_pair_distance=0.1)
    (finding,) = check_limits(tight)
    assert finding == (
        "separation: the start's closest robots are d0 = 0.1 apart, closer than "
        "2 r + clearance = 0.2: their bodies overlap before the plan starts"
    )
    result = plan(tight)
    assert result.status == "infeasible" and "separation" in result.diagnosis


def test_an_elongated_start_leaves_the_separation_to_the_exact_check():
    # start s = (3, 0.25), d0 = 0.5: k = (0.2 / 0.5)^2 = 0.16 > s_min / s_max = 1 / 12,
    # so the variance bound fails at t = 0 and the NLP does not impose it; the free
    # plan squeezes pairs to ~0.04 of their start distance, which the verification's
    # integrated A catches: not verified, and the diagnosis names the separation.
    problem = _corridor_problem(min_pair_distance=0.5)
    assert check_limits(problem) == []
    result = plan(problem)
    assert result.status == "verification_failed"
    assert "two robots may come" in result.diagnosis and "2 r + clearance = 0.2" in result.diagnosis
    assert result.limits.pair_distance_bound < 0.2


@pytest.mark.slow
def test_plan_keeps_speed_and_separation_and_round_trips(tmp_path):
    clear_cache()
    base = plan(_corridor_problem())
    assert base.success and base.limits.ok
    peak = base.limits.peak_speed
    # A spacing that allows the corridor's squeeze (the free plan compresses pairs to
    # 0.036 of their start distance), and a speed limit above the free peak (an active
    # one on this fixed-horizon corridor ends in a restoration failure: see the report).
    d0 = 2.0 * 0.1 / math.sqrt(0.5 * 0.25 / 3.0)
    problem = _corridor_problem(max_speed=1.5 * peak, min_pair_distance=d0)
    result = plan(problem)
    assert result.success, result.diagnosis
    limits = result.limits
    assert limits.ok and limits.peak_speed <= 1.5 * peak
    assert limits.pair_distance_bound >= limits.required_pair_distance == pytest.approx(0.2)
    assert result.cost["total"] >= base.cost["total"]
    result.write_json(tmp_path / "plan.json")
    again = Plan.from_json(tmp_path / "plan.json")
    assert again.problem.max_speed == problem.max_speed
    assert again.problem.min_pair_distance == d0
    assert again.limits == limits and again.warnings == result.warnings


def test_point_robots_report_their_compression():
    result = plan(replace(_corridor_problem(), radius=0.0))
    assert result.success
    # reported, not imposed: with no spacing given nothing keeps the pairs apart
    assert 0.0 < result.limits.min_area_ratio <= 1.0
    assert 0.0 < result.limits.min_stretch <= 1.0
    assert result.limits.required_pair_distance is None
    assert result.to_json_dict()["limits"]["min_stretch"] == result.limits.min_stretch


@pytest.mark.parametrize(("max_speed", "free"), [(20.0, False), (5.0, True)])
def test_speed_limited_guess_is_paced_under_the_limit(max_speed, free):
    # The geometric guess of the paper tunnel ([BK04] Section VII-A1) moved its fastest
    # robot at 314 in the 10 s horizon (its shape changes in short ramps); paced by the
    # speed bound along its path it stays under max_speed / 1.2 (measured 14.28 at
    # max_speed 20, horizon 10; 4.1666 at max_speed 5, free horizon: T = 33.47 s).
    from planner.initial_guess import geometric_guess
    from planner.scenario import load_scenario

    scenario = load_scenario("paper-tunnel-ellipse")
    problem = replace(scenario.to_problem(), max_speed=max_speed)
    if free:
        problem = replace(problem, horizon=None, energy_weight=0.0, time_weight=1.0)
    options = scenario.planner
    start = (float(problem.start[3]), float(problem.start[4]))
    guess = geometric_guess(
        problem, options.resolve_s_min(start, problem.goal.s),
        inflation=options.region_inflation, area_floor=options.area_floor(start),
    )  # fmt: skip
    a, a_dot = guess.states[:, :5], guess.states[:, 5:]
    peak = float(np.max(speed_bound(a, a_dot, kind=problem.region, kappa=problem.scale)))
    assert peak <= max_speed / 1.2 * (1.0 + 1e-6)
    if free:
        assert guess.duration == pytest.approx(33.47, rel=0.01)
    else:
        assert guess.duration == pytest.approx(10.0)
        assert peak <= 14.3
