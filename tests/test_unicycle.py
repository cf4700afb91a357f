"""Unicycle robots: the map (*) of controller.unicycle, their exact arcs, the scenario keys,
and the bundled unicycle tunnel of [BK04] Fig. 3 (bodies in free space, v and omega kept).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller import Unicycle, advance_poses, load_ensemble, unicycle_commands
from planner.cli import main
from planner.scenario import ScenarioError, load_scenario, scenario_from

finite = st.floats(-10.0, 10.0, allow_nan=False)


@given(finite, finite, st.floats(-np.pi, np.pi), st.floats(0.01, 2.0))
def test_the_map_moves_the_point_at_u_and_respects_the_bounds(ux, uy, phi, lookahead):
    # (*): p' = v (cos, sin) + l omega (-sin, cos) = u_p, and |v| <= ||u_p||,
    # |omega| <= ||u_p|| / l, so a bound on ||u_p|| bounds both.
    v, omega = unicycle_commands(np.array([phi]), np.array([ux]), np.array([uy]), lookahead)
    p_dot = (
        v * np.array([np.cos(phi), np.sin(phi)]).ravel()
        + lookahead * omega * np.array([-np.sin(phi), np.cos(phi)]).ravel()
    )
    assert np.allclose(p_dot, [ux, uy], atol=1e-12)
    speed = np.hypot(ux, uy)
    assert abs(v[0]) <= speed * (1 + 1e-12) + 1e-300
    assert abs(omega[0]) <= speed / lookahead * (1 + 1e-12) + 1e-300


def test_point_speed_limit_is_the_tighter_bound():
    assert Unicycle(0.2, max_speed=15.0, max_turn_rate=50.0).point_speed_limit() == 10.0
    assert Unicycle(0.2, max_speed=5.0, max_turn_rate=50.0).point_speed_limit() == 5.0
    assert Unicycle(0.2, max_turn_rate=50.0).point_speed_limit() == 10.0
    assert Unicycle(0.2).point_speed_limit() is None


def test_arcs_are_exact():
    # Constant (v, omega): a circle of radius v / omega about the centre of turning, and a
    # straight segment for omega = 0 (sinc(0) = 1, no division by zero).
    poses = np.array([[1.0, 2.0, 0.3], [0.0, 0.0, -1.0], [5.0, -1.0, 2.0]])
    v, omega, h = np.array([1.5, 2.0, -0.7]), np.array([0.0, 3.0, -1.2]), 0.8
    moved = advance_poses(poses, v, omega, h)
    assert np.allclose(moved[0], [1.0 + 1.5 * 0.8 * np.cos(0.3), 2.0 + 1.2 * np.sin(0.3), 0.3])
    for k in (1, 2):
        radius = v[k] / omega[k]
        centre = poses[k, :2] + radius * np.array([-np.sin(poses[k, 2]), np.cos(poses[k, 2])])
        phi = poses[k, 2] + omega[k] * h
        expected = centre + radius * np.array([np.sin(phi), -np.cos(phi)])
        assert np.allclose(moved[k, :2], expected, atol=1e-14)
        assert moved[k, 2] == pytest.approx(phi)


def _unicycles(**robots):
    base = {
        "count": 5,
        "dynamics": "unicycle",
        "radius": 0.1,
        "lookahead": 0.2,
        "initial": {"positions": [[0, 0], [1, 0], [0, 1], [1, 1], [2, 0.5]]},
    }
    base.update(robots)
    return scenario_from(
        robots=base,
        world={"bounds": [-5, -5, 5, 5], "corridor": [[[-5, -5], [5, -5], [5, 5], [-5, 5]]]},
        goal={"mu": [1, 1]},
        time={"horizon": 5},
    )


def test_unicycle_scenario_plans_for_the_points_with_r_plus_l():
    scenario = _unicycles(max_speed=3.0, max_turn_rate=10.0)
    problem = scenario.to_problem()
    assert problem.radius == pytest.approx(0.3)  # r + l
    assert problem.max_speed == pytest.approx(2.0)  # min(3, 10 x 0.2)
    poses = scenario.initial_poses()
    assert np.all(poses[:, 2] >= -np.pi) and np.all(poses[:, 2] < np.pi)
    # The positions of robots.initial are the points: each body is 0.2 behind its point.
    points = scenario.robots.unicycle().control_points(poses)
    assert np.allclose(points, scenario.initial_positions())
    assert np.allclose(np.hypot(*(points - poses[:, :2]).T), 0.2)
    given_headings = _unicycles(
        initial={
            "positions": [[0, 0], [1, 0], [0, 1], [1, 1], [2, 0.5]],
            "headings": [0, 1, 2, 3, -1],
        }
    )
    assert np.array_equal(given_headings.initial_headings(), [0, 1, 2, 3, -1])


@pytest.mark.parametrize(
    ("robots", "message"),
    [
        ({"dynamics": "single_integrator"}, r"^robots\.lookahead: expected only with robots"),
        ({"lookahead": None}, r"^robots\.lookahead: expected a distance > 0 for unicycles"),
        (
            {
                "initial": {
                    "positions": [[0, 0], [1, 0], [0, 1], [1, 1], [2, 0.5]],
                    "headings": [0, 1],
                }
            },
            r"^robots\.initial\.headings: expected exactly robots\.count = 5 headings, got 2",
        ),
        (
            {"spacing": 0.5},
            r"^robots\.spacing: expected a centre distance >= 2 x \(robots\.radius \+ "
            r"robots\.lookahead\) = 0\.6",
        ),
        (
            {"initial": {"positions": [[0, 0], [0.5, 0], [0, 1], [1, 1], [2, 0.5]]}},
            r"^robots\.initial\.positions: robots 0 \[0, 0\] and 1 \[0\.5, 0\] are 0\.5 apart, "
            r"closer than 2 x \(robots\.radius \+ robots\.lookahead\) = 0\.6",
        ),
    ],
)
def test_bad_unicycle_keys_name_the_key(robots, message):
    with pytest.raises(ScenarioError, match=message):
        _unicycles(**robots)


@pytest.mark.slow
def test_bundled_unicycle_tunnel_keeps_bodies_free_and_v_omega_in_limits(tmp_path):
    # [BK04] Fig. 3 with unicycles: every body (radius r, centre l behind its point) in
    # free space at every checked instant, no two bodies overlapping, and no robot
    # commanded above v_max or omega_max (the plan's point speed bound guarantees both).
    out = tmp_path / "out"
    assert main(["run", "paper-tunnel-unicycle", "--out", str(out), "--quiet", "--no-plots"]) == 0
    report = json.loads((out / "report.json").read_text())
    scenario = load_scenario("paper-tunnel-unicycle")
    assert report["promise_kept"] is True and report["integrator"] == "unicycle-arc"
    assert report["robots_left_free_space"] == 0 and report["robots_left_region"] == 0
    assert report["colliding_pairs"] == 0 and report["radius"] == scenario.robots.radius
    assert report["robots_over_speed_limit"] == 0
    unicycle = report["unicycle"]
    assert unicycle["max_forward_speed"] <= scenario.robots.max_speed
    assert unicycle["max_turn_rate"] <= scenario.robots.max_turn_rate
    assert report["checked"]["stride_steps"] == 1  # every step of every robot checked
    robots = np.load(out / "robots.npz")
    assert robots["headings"].shape == robots["alive"].shape
    # ensemble.npz: every body at every step (the recorded ones equal bitwise), and each
    # step's arc ends at the next pose (measured 1.4e-14 at coordinates up to ~50).
    ensemble = load_ensemble(out / "ensemble.npz")
    q = ensemble.position(robots["recorded_robots"], robots["record_times"])
    assert np.array_equal(q, robots["positions"])
    assert np.array_equal(
        ensemble.heading(robots["recorded_robots"], robots["record_times"]), robots["headings"]
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["ensemble_error"] == ensemble.reconstruction_error < 5e-14
