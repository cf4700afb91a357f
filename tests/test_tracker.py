"""Tests of controller.Tracker: the loop of [BK04] Fig. 1, (43) and (41), one step per call."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from conftest import ensemble_with_state

from controller import (
    Failure,
    SingleIntegrator,
    Tracker,
    TrackingOptions,
    Unicycle,
    abstract_state,
    track,
)
from controller.simulator import _step_times
from controller.unicycle import advance_poses


@dataclass(frozen=True)
class Curve:
    """An analytic reference a^d(t) with its exact derivative; theta unwrapped."""

    duration: float = 2.0
    offset: float = 0.0

    def sample(self, t):
        a = np.array(
            [
                np.cos(t) + self.offset,
                0.5 * t,
                0.3 + 0.8 * t,
                2.0 + np.sin(t),
                1.0 + 0.5 * np.cos(t),
            ]
        )
        a_dot = np.array([-np.sin(t), 0.5, 0.8, np.cos(t), -0.5 * np.sin(t)])
        return a, a_dot


def _robots(a, n=40, seed=0):
    return ensemble_with_state(np.asarray(a, dtype=float), n, np.random.default_rng(seed))


def _user_loop(tracker, q0, times, failures=()):
    """A user's loop: read positions, ask the tracker, hold the velocities over the step."""
    q = q0.copy()
    working = np.ones(q.shape[0], dtype=bool)
    trajectory = [q.copy()]
    for k in range(times.size - 1):
        t = times[k]
        for robot, when in failures:
            if when <= t + 1e-9:
                working[robot] = False
        u = tracker.step(t, q, working=working)
        q = q + (times[k + 1] - t) * u
        trajectory.append(q.copy())
    return np.array(trajectory)


def test_user_loop_reproduces_track_to_round_off():
    # track() runs the same Tracker inside simulate; a hand loop of Tracker.step with the
    # velocities held over each step (Euler) must give the same robots, failure and
    # saturation included ([BK04] Remark 8; the speed limit clips at 2.2, which binds).
    ref = Curve(offset=0.3)
    q0 = _robots(ref.sample(0.0)[0] + np.array([0.4, -0.2, 0.1, 0.3, -0.1]))
    options = TrackingOptions(
        dt=0.01, max_speed=2.2, failures=(Failure(robot=3, time=0.5),), record_robots=None
    )
    rollout = track(ref, q0, options, integrator="euler")
    assert rollout.saturated_steps > 0 and rollout.failures_applied == ((3, 0.5),)
    times = _step_times(ref.duration, options.dt)
    tracker = Tracker(
        ref, options.gains, dynamics=SingleIntegrator(max_speed=2.2), dt=options.dt, settle_time=0.0
    )
    trajectory = _user_loop(tracker, q0, times, failures=[(3, 0.5)])
    assert np.allclose(rollout.record_times, times)
    gap = np.max(np.abs(trajectory - rollout.positions))
    assert gap < 1e-14, gap  # measured 1.3e-15
    assert tracker.failures == [(3, 0.5)]


def test_layouts_give_the_same_commands():
    ref = Curve()
    q = _robots(ref.sample(0.0)[0] + 0.1)
    poses = np.column_stack([q, np.linspace(-3.0, 3.0, q.shape[0])])
    by_rows = Tracker(ref, dt=0.05).step(0.0, q)
    by_poses = Tracker(ref, dt=0.05).step(0.0, poses)
    robotarium = Tracker(ref, dt=0.05).step(0.0, poses.T)
    assert by_rows.shape == (q.shape[0], 2) and robotarium.shape == (2, q.shape[0])
    assert np.array_equal(by_rows, by_poses)
    assert np.array_equal(by_rows, robotarium.T)


def test_ambiguous_three_by_three_needs_a_layout():
    ref = Curve()
    q = _robots(ref.sample(0.0)[0], n=3)
    poses = np.column_stack([q, np.zeros(3)])
    with pytest.raises(ValueError, match="layout='rows' or 'robotarium'"):
        Tracker(ref).step(0.0, poses)
    rows = Tracker(ref, layout="rows").step(0.0, poses)
    columns = Tracker(ref, layout="robotarium").step(0.0, poses.T)
    assert np.array_equal(rows, columns.T)


def test_a_missing_robot_is_dropped_for_good():
    # [BK04] Remark 8: a NaN row is a failed robot; it gets no command, phi is of the rest.
    ref = Curve()
    q = _robots(ref.sample(0.0)[0], n=12)
    tracker = Tracker(ref, dt=0.05, keep_history=True)
    tracker.step(0.0, q)
    lost = q.copy()
    lost[5] = np.nan
    u = tracker.step(0.05, lost)
    assert np.all(u[5] == 0.0) and np.all(np.isfinite(u))
    assert tracker.failures == [(5, 0.05)]
    u_back = tracker.step(0.1, q)  # its position comes back: it stays dropped
    assert np.all(u_back[5] == 0.0)
    expected = Tracker(ref, dt=0.05).step(0.1, np.delete(q, 5, axis=0))
    # (43) is on phi of the 11 working robots (the description history differs only
    # through `previous`, which is the same here).
    assert np.allclose(np.delete(u_back, 5, axis=0), expected, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="leaving 2"):
        tracker.step(0.15, np.where(np.arange(12)[:, None] < 10, np.nan, q))


def test_switching_reference_with_a_blend_keeps_commands_continuous():
    # A replan: the new reference starts elsewhere. Without a blend the commands of (43)
    # jump; with one, the change across the switch shrinks with the time step (continuity).
    old, new = Curve(), Curve(offset=0.5, duration=3.0)
    q = _robots(old.sample(0.0)[0], n=30)
    at = 1.0

    def change(blend, dt):
        tracker = Tracker(old, dt=dt)
        before = tracker.step(at - dt, q)
        tracker.set_reference(new, at, blend=blend)
        return np.max(np.abs(tracker.step(at + dt, q) - before))

    assert change(0.0, 1e-5) > 0.9
    coarse, fine = change(0.5, 1e-4), change(0.5, 1e-5)
    assert fine < 6e-4 and 9.0 < coarse / fine < 11.0, (coarse, fine)
    # At the blend's end the reference is the new one (on its own clock) and stays so.
    tracker = Tracker(old, dt=0.01)
    tracker.set_reference(new, at, blend=0.5)
    for t in (1.5, 1.7):
        a, a_dot = tracker.sample(t)
        a_new, a_new_dot = new.sample(t - at)
        assert np.allclose(a, a_new, atol=1e-12) and np.allclose(a_dot, a_new_dot, atol=1e-12)


def test_blend_redescribes_a_reference_a_quarter_turn_away():
    # The new reference is the old one written theta + pi/2 with s swapped ((29)'s
    # symmetry): the blend must follow the same region, not swing through a quarter turn.
    class Turned:
        """Curve() from t = 1 s on, theta + pi/2 and s swapped."""

        duration = 3.0

        def sample(self, t):
            a, a_dot = Curve().sample(t + 1.0)
            a = a.copy()
            a[2] += np.pi / 2
            a[3], a[4] = a[4], a[3]
            a_dot = a_dot.copy()
            a_dot[3], a_dot[4] = a_dot[4], a_dot[3]
            return a, a_dot

    q = _robots(Curve().sample(1.0)[0], n=30)
    plain = Tracker(Curve(), dt=0.01)
    turned = Tracker(Curve(), dt=0.01)
    turned.set_reference(Turned(), 1.0, blend=0.4)
    for t in (1.0, 1.1, 1.25, 1.39):
        assert np.allclose(turned.step(t, q), plain.step(t, q), atol=1e-9)


def test_observer_measures_the_working_robots():
    ref = Curve()
    q = _robots(ref.sample(0.0)[0], n=10)
    tracker = Tracker(ref)
    tracker.step(0.0, q)
    described = tracker._previous
    assert np.allclose(described[:2], abstract_state(q)[:2])


def test_bad_inputs_name_the_argument():
    ref = Curve()
    with pytest.raises(ValueError, match="q: expected positions"):
        Tracker(ref).step(0.0, np.zeros((5, 4)))
    with pytest.raises(ValueError, match="dt: expected a control period"):
        Tracker(ref, dt=0.0)
    with pytest.raises(ValueError, match="unicycles need poses"):
        Tracker(ref, dynamics=Unicycle(0.1)).step(0.0, _robots(ref.sample(0.0)[0]))
    tracker = Tracker(ref)
    tracker.step(0.0, _robots(ref.sample(0.0)[0], n=10))
    with pytest.raises(ValueError, match="expected the 10 robots of the first step, got 9"):
        tracker.step(0.1, _robots(ref.sample(0.0)[0], n=9))


def _poses(points, lookahead, seed=1):
    """Unicycle poses whose control points (``lookahead`` ahead) are ``points``."""
    headings = np.random.default_rng(seed).uniform(-np.pi, np.pi, points.shape[0])
    return np.column_stack([Unicycle(lookahead).centres(points, headings), headings])


def test_unicycle_user_loop_reproduces_track_to_round_off():
    # The unicycles' commands (v, omega) of the point l ahead, clipped, held over each
    # step and integrated along the exact arc (controller.advance_poses): the same
    # object and the same maths as track(dynamics=Unicycle), with a failure.
    ref = Curve()
    robot = Unicycle(lookahead=0.2, max_speed=2.0, max_turn_rate=12.0)
    poses0 = _poses(_robots(ref.sample(0.0)[0] + np.array([0.2, 0.1, 0.0, 0.2, 0.0])), 0.2)
    options = TrackingOptions(dt=0.01, failures=(Failure(robot=2, time=0.3),), record_robots=None)
    rollout = track(ref, poses0, options, dynamics=robot)
    assert rollout.integrator == "unicycle-arc" and rollout.saturated_steps > 0
    tracker = Tracker(ref, options.gains, dynamics=robot, dt=options.dt, settle_time=0.0)
    times = _step_times(ref.duration, options.dt)
    poses = poses0.copy()
    for k in range(times.size - 1):
        working = np.arange(poses.shape[0]) != 2 if times[k] >= 0.3 - 1e-9 else None
        v, omega = tracker.step(times[k], poses, working=working).T
        poses = advance_poses(poses, v, omega, times[k + 1] - times[k])
    gap = np.max(np.abs(poses[:, :2] - rollout.final_positions))
    assert gap < 5e-14, gap  # measured 9.8e-15 (headings 6.7e-15)
    assert np.max(np.abs(poses[:, 2] - rollout.final_headings)) < 5e-14
    assert rollout.max_forward_speed > 2.0 and rollout.forward_speed_limit == 2.0


def test_unicycles_track_through_their_points():
    # (*) makes each point move at u_p up to the hold over a step: the abstract state of
    # the points follows the reference to O(dt) (no limits here; measured 5.1e-4 ..
    # 1.8e-3 at dt = 0.005, half that at 0.0025), and the bodies stay l behind them.
    ref = Curve()
    robot = Unicycle(lookahead=0.3)
    q0 = _robots(ref.sample(0.0)[0])
    rollout = track(ref, _poses(q0, 0.3), TrackingOptions(dt=0.005), dynamics=robot)
    error = np.max(np.abs(rollout.errors), axis=0)
    assert np.all(error < [6e-4, 1.1e-3, 1.3e-3, 1.2e-3, 2e-3]), error
    points = robot.control_points(
        np.column_stack([rollout.final_positions, rollout.final_headings])
    )
    assert np.allclose(abstract_state(points), rollout.exact[-1], atol=1e-9)
