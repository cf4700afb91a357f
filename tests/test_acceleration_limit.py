"""robots.max_acceleration: the top acceleration of every robot, a limit on the plan.

Under law (41) a robot at q moves at u = mu' + M (q - mu), so it accelerates by
q'' = mu'' + (M' + M^2)(q - mu): affine in q like its velocity, so the rectangle's
corners bound every robot of (21) and the ellipse's boundary every robot inside (22).
The plan keeps that bound under the limit at every node, and imposes a' = a_dot at each
interval's start too, so the velocity the robots follow is continuous and starts from
rest; the run checks the change of every robot's command between its steps.
"""

from __future__ import annotations

import json
import math

import casadi
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from controller import Region, robot_velocities
from controller.speed_bound import (
    acceleration_bound,
    acceleration_margins,
    affine_peak_over_ellipse,
)
from planner.cli import main
from planner.diagnostics import check_limits, shortest_rest_to_rest_time
from planner.scenario import bundled_scenarios, validate_scenario
from tests.test_solve import _corridor_problem

finite = st.floats(-2.0, 2.0, allow_nan=False)
positive = st.floats(0.3, 4.0, allow_nan=False)


@st.composite
def motions(draw):
    """(a, a_dot, a_ddot) of an abstract motion at t = 0."""
    a = np.array([draw(finite), draw(finite), draw(finite), draw(positive), draw(positive)])
    a_dot = np.array([draw(finite) for _ in range(5)])
    a_ddot = np.array([draw(finite) for _ in range(5)])
    return a, a_dot, a_ddot


def _accelerations(q0: np.ndarray, a, a_dot, a_ddot, h: float = 2e-4) -> np.ndarray:
    """q''(0) of robots that start at q0 and follow law (41) along the abstract motion
    a(t) = a + a_dot t + a_ddot t^2 / 2: central differences of their velocities, the
    robots moved to t = +-h by RK4, Richardson-extrapolated from h and h / 2 (error
    ~h^4: measured at most 3.9e-12 relative on 400 random motions; the plain
    difference's ~h^2 reached 1.0e-6 where s changes fast, s2 = 0.3125 with s2' = 2)."""

    def velocity(q, t):
        return robot_velocities(q, a + a_dot * t + 0.5 * a_ddot * t * t, a_dot + a_ddot * t)

    def moved(t_end: float, steps: int = 8) -> np.ndarray:
        q, dt, t = q0.copy(), t_end / steps, 0.0
        for _ in range(steps):
            k1 = velocity(q, t)
            k2 = velocity(q + 0.5 * dt * k1, t + 0.5 * dt)
            k3 = velocity(q + 0.5 * dt * k2, t + 0.5 * dt)
            k4 = velocity(q + dt * k3, t + dt)
            q, t = q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), t + dt
        return velocity(q, t)

    def difference(step: float) -> np.ndarray:
        return (moved(step) - moved(-step)) / (2.0 * step)

    return (4.0 * difference(0.5 * h) - difference(h)) / 3.0


def _region_points(a, kappa: float, unit: np.ndarray) -> np.ndarray:
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[:2] + (unit * np.sqrt(kappa * a[3:])) @ np.array([[c, s], [-s, c]])


@settings(max_examples=40, deadline=None)
@given(motions(), st.integers(0, 2**32 - 1))
def test_acceleration_bound_is_exact_at_the_rectangles_corners(motion, seed):
    # (21): the corners of the spanning rectangle are its fastest-accelerating robots,
    # and every robot inside accelerates by at most the bound.
    a, a_dot, a_ddot = motion
    kappa = 9.0
    corners = _region_points(a, kappa, np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]))
    inside = _region_points(a, kappa, np.random.default_rng(seed).uniform(-1, 1, (200, 2)))
    bound = float(acceleration_bound(a, a_dot, a_ddot, kind="rectangle", kappa=kappa))
    at_corners = np.linalg.norm(_accelerations(corners, a, a_dot, a_ddot), axis=1).max()
    within = np.linalg.norm(_accelerations(inside, a, a_dot, a_ddot), axis=1).max()
    assert at_corners == pytest.approx(bound, rel=1e-9, abs=1e-9)
    assert within <= bound * (1 + 1e-9) + 1e-9


@settings(max_examples=30, deadline=None)
@given(motions())
def test_acceleration_bound_covers_every_robot_inside_the_ellipse_and_is_tight(motion):
    # (22): robots inside the concentration ellipse; the bound is rigorous and tight
    # (the same sampled-boundary bound as the speed's): measured at most 8.1e-5 above
    # the peak over 720 rim robots, on 400 random motions.
    a, a_dot, a_ddot = motion
    kappa = 9.2103
    phi = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    rim = _region_points(a, kappa, np.column_stack([np.cos(phi), np.sin(phi)]))
    peak = np.linalg.norm(_accelerations(rim, a, a_dot, a_ddot), axis=1).max()
    bound = float(acceleration_bound(a, a_dot, a_ddot, kind="ellipse", kappa=kappa))
    assert peak <= bound * (1 + 1e-6) + 1e-7
    assert bound <= peak * (1 + 1e-4) + 1e-7


@settings(max_examples=40, deadline=None)
@given(st.lists(finite, min_size=8, max_size=8), motions())
def test_affine_peak_over_an_ellipse_bounds_the_field_inside_it(entries, motion):
    a = motion[0]
    offset, matrix = np.array(entries[:2]), np.array(entries[2:6]).reshape(2, 2)
    axes = np.sqrt(np.array([a[3], a[4]]))
    phi = np.linspace(0.0, 2.0 * np.pi, 4000, endpoint=False)
    c, s = math.cos(a[2]), math.sin(a[2])
    rim = a[:2] + (np.column_stack([np.cos(phi), np.sin(phi)]) * axes) @ np.array([[c, s], [-s, c]])
    peak = np.linalg.norm(offset + rim @ matrix.T, axis=1).max()
    ellipse = Region("ellipse", center=(a[0], a[1]), theta=a[2], half_axes=tuple(axes))
    bound = affine_peak_over_ellipse(offset, matrix, ellipse)
    assert peak <= bound * (1 + 1e-12) + 1e-12 and bound <= peak * (1 + 1e-3) + 1e-9


def test_acceleration_margins_agree_between_casadi_and_numpy_and_hold_under_the_limit():
    x, v, w = casadi.SX.sym("x", 5), casadi.SX.sym("v", 5), casadi.SX.sym("w", 5)
    rng = np.random.default_rng(5)
    for kind in ("rectangle", "ellipse"):
        f = casadi.Function("f", [x, v, w], [casadi.vertcat(*acceleration_margins(
            x, v, w, kind=kind, kappa=2.5, max_acceleration=3.0, xp=casadi))])  # fmt: skip
        for _ in range(20):
            a = np.concatenate([rng.normal(size=3), rng.uniform(0.1, 3, 2)])
            a_dot, a_ddot = rng.normal(size=5), rng.normal(size=5)
            ref = acceleration_margins(a, a_dot, a_ddot, kind=kind, kappa=2.5, max_acceleration=3.0)
            np.testing.assert_allclose(np.asarray(f(a, a_dot, a_ddot)).ravel(), ref, rtol=1e-12)
            # for the rectangle the margins are exact: all >= 0 iff the bound is under
            if kind == "rectangle":
                peak = float(acceleration_bound(a, a_dot, a_ddot, kind=kind, kappa=2.5))
                assert (min(ref) >= 0.0) == (peak <= 3.0)


def test_rest_to_rest_time_accelerates_cruises_and_brakes():
    # 2 sqrt(L / a) without reaching the top speed; L / v + v / a when it is reached
    assert shortest_rest_to_rest_time(16.0, 4.0, None) == pytest.approx(4.0)
    assert shortest_rest_to_rest_time(16.0, 4.0, 10.0) == pytest.approx(4.0)  # peak 8 < 10
    assert shortest_rest_to_rest_time(16.0, 4.0, 2.0) == pytest.approx(8.5)  # 8 + 0.5
    # continuous where the top speed is just reached (L = v^2 / a)
    assert shortest_rest_to_rest_time(25.0, 4.0, 10.0) == pytest.approx(5.0)


def test_a_horizon_too_short_for_the_acceleration_is_infeasible_before_the_solve():
    # The corridor's centroid path is 64.0 (see test_bodies): from rest to rest with
    # |mu''| <= 1 it needs 2 sqrt(64) = 16 s, so 10 s is infeasible, and no solve runs.
    short = _corridor_problem(max_acceleration=1.0, horizon=10.0)
    (finding,) = check_limits(short)
    assert finding == (
        "horizon: 10 s is too short for max_acceleration = 1: from rest to rest, the "
        "centroid's shortest path through the corridor (64) takes at least 16 s"
    )
    result = planner.plan(short)
    assert result.status == "infeasible" and result.solver["iterations"] == 0
    assert "max_acceleration = 1" in result.diagnosis
    # with a top speed of 5 as well: 64 / 5 + 5 / 1 = 17.8 s
    both = _corridor_problem(max_acceleration=1.0, max_speed=5.0, horizon=17.0)
    assert check_limits(both) == [
        "horizon: 17 s is too short for max_acceleration = 1 and max_speed = 5: from "
        "rest to rest, the centroid's shortest path through the corridor (64) takes at "
        "least 17.8 s"
    ]


def _limited(max_acceleration: float) -> dict:
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["robots"]["max_acceleration"] = max_acceleration
    return data


@pytest.mark.slow
def test_paper_tunnel_bodies_keeps_an_acceleration_limit_in_the_plan_and_the_run(tmp_path):
    # max_acceleration 20 binds: the plan with a continuous rate reached 215.6 without it
    out = tmp_path / "run"
    path = tmp_path / "limited.yaml"
    path.write_text(yaml.safe_dump(_limited(20.0)))
    code = main(["run", str(path), "--out", str(out), "--no-plots"])
    plan_json = json.loads((out / "plan.json").read_text())
    report = json.loads((out / "report.json").read_text())
    assert code == 0
    assert plan_json["status"] == "verified"
    limits = plan_json["limits"]
    # measured 19.20 <= 20 and the peak speed 7.08 <= 8
    assert limits["max_acceleration"] == 20.0 and 18.5 <= limits["peak_acceleration"] <= 20.0
    assert limits["peak_speed"] <= 8.0
    assert report["promise_kept"] is True and report["promise_parts"]["acceleration"] is True
    push = report["acceleration"]
    assert push["acceleration_limit"] == 20.0 and push["acceleration_unchecked_steps"] == 0
    # every step checked, every robot inside the ellipse under 20 (measured 19.2)
    assert push["acceleration_checked_steps"] > 0
    assert push["max_commanded_acceleration_in_region"] <= 20.0
    # planner.acceleration_constraint: auto left it to the check first (with the speed
    # limit): that plan accelerated at 48.9, so it was planned again with both in the NLP
    solver = plan_json["solver"]
    assert solver["acceleration_constraint"] == solver["speed_constraint"] == "nlp"
    first = solver["acceleration_check_first"]
    assert first["status"] == "verification_failed" and first["peak_acceleration"] > 20.0

    # The velocity the robots follow is the derivative of a(t): continuous where an
    # interval starts, and 0 at t = 0 (rest to rest)
    result = planner.Plan.from_json(out / "plan.json")
    starts = np.asarray(result.breakpoints[1:-1], dtype=float)
    _, left = result.sample(starts - 1e-9)
    _, right = result.sample(starts + 1e-9)
    assert np.max(np.abs(left - right)) < 1e-4  # (the sampled rate's slope times 2e-9)
    assert np.max(np.abs(result.sample(np.array([0.0]))[1])) < 1e-9
    # measured: the largest jump of a robot's velocity 1.3e-12 (allowed 1e-9 x 20 x 15)
    assert limits["max_velocity_jump"] < 1e-10


def test_an_acceleration_limit_left_to_the_check_fails_saying_why():
    # planner.acceleration_constraint: check does not fall back (measured 146 IPOPT
    # iterations in all, 4.1 s)
    data = _limited(20.0)
    data["planner"] = {"acceleration_constraint": "check"}
    result = planner.plan(validate_scenario(data))
    assert result.status == "verification_failed"
    assert result.solver["acceleration_constraint"] == "check"
    # (the speed's auto left it to the check first too, then put it in the NLP)
    assert result.solver["speed_constraint"] == "nlp" and "speed_check_first" in result.solver
    assert result.diagnosis == (
        "the solved plan breaks the robots' limits with the acceleration limit left to "
        "the check (planner.acceleration_constraint: check): a robot may accelerate at "
        "48.89 at t = 11.32 s, more than max_acceleration = 20"
    )


@pytest.mark.slow
def test_without_an_acceleration_limit_the_rate_may_jump_and_the_energy_is_lower():
    # The continuity is imposed only with a limit: it costs energy (measured +0.20 % on
    # paper-tunnel-bodies, 23651.14 against 23603.92) and the limit bounds nothing
    # without it. A limit of 1000 does not bind: the same robots, the rate continuous.
    free = planner.plan(validate_scenario(yaml.safe_load(
        bundled_scenarios()["paper-tunnel-bodies"].read_text())))  # fmt: skip
    loose = planner.plan(validate_scenario(_limited(1000.0)))
    assert free.status == loose.status == "verified"
    # left to the check (measured 22 IPOPT iterations, 0.9 s, against 89 and 10.4 s in
    # the NLP), and that plan kept it
    assert loose.solver["acceleration_constraint"] == "check"
    assert "acceleration_check_first" not in loose.solver
    ratio = loose.cost["kinetic_energy"] / free.cost["kinetic_energy"]
    assert 1.0015 <= ratio <= 1.0025
    assert loose.limits.peak_acceleration == pytest.approx(215.56, rel=1e-3)
    starts = np.asarray(free.breakpoints[1:-1], dtype=float)
    jump = np.max(np.abs(free.sample(starts + 1e-9)[1] - free.sample(starts - 1e-9)[1]))
    assert jump > 0.1  # the free plan's rate jumps where an interval starts


@pytest.mark.slow
def test_simulate_refuses_a_plan_whose_velocity_jumps_under_an_acceleration_limit(tmp_path, capsys):
    # A plan of paper-tunnel-bodies made without the limit (its rate jumps by 6.39 at
    # t = 0, measured) simulated with a copy that sets robots.max_acceleration 1000,
    # which its accelerations inside the intervals would meet: refused in one line
    # before any robot moves (exit 2), the jump named.
    source = bundled_scenarios()["paper-tunnel-bodies"]
    out = tmp_path / "out"
    assert main(["plan", str(source), "--out", str(out), "--no-plots", "-q"]) == 0
    free = planner.Plan.from_json(out / "plan.json")
    times, _, jumps = free.rate_jumps()
    assert times[0] == 0.0 and np.max(np.abs(jumps[0])) > 1.0
    limited = tmp_path / "limited.yaml"
    limited.write_text(yaml.safe_dump(_limited(1000.0)))
    capsys.readouterr()
    code = main(["simulate", str(limited), "--plan", str(out / "plan.json"), "--out",
                 str(tmp_path / "run"), "--no-plots", "-q"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert (
        "--plan: the robots' limits, checked against the scenario's: the robots' "
        "velocities jump by up to 6.394 at t = 0 s" in err[0]
    )
    assert "max_acceleration = 1000 needs a plan made with it" in err[0]
    assert not (tmp_path / "run").exists()
