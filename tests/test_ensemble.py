"""Tests of controller.Ensemble: every robot as q_i(t) = d(t) + A(t) q_i(0) ([BK04] Remark 6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from controller import (
    Ensemble,
    Failure,
    TrackingOptions,
    abstract_state,
    abstract_state_centroid_spread,
    robot_velocities,
    robot_velocities_centroid_spread,
    simulate,
    track,
)
from controller.ensemble import NotAffineError


@dataclass(frozen=True)
class Curve:
    """An analytic reference a^d(t) that turns, stretches and translates the group."""

    duration: float = 3.0

    def sample(self, t):
        a = np.array([t, 0.5 * np.sin(t), 0.3 * t, 2.0 + np.cos(t), 1.0 + 0.2 * t])
        a_dot = np.array([1.0, 0.5 * np.cos(t), 0.3, -np.sin(t), 0.2])
        return a, a_dot


N = 40
START = np.random.default_rng(1).normal(size=(N, 2)) * [1.5, 1.0]
FAILED, FAIL_TIME = 3, 1.234


@pytest.fixture(scope="module")
def rollout():
    options = TrackingOptions(dt=0.01, record_robots=None, failures=(Failure(FAILED, FAIL_TIME),))
    return track(Curve(), START, options)


@pytest.fixture(scope="module")
def ensemble(rollout):
    return Ensemble.from_simulation(rollout, START)


@pytest.mark.parametrize("observer_noise", [0.0, 0.01])
def test_positions_equal_the_simulated_robots_at_every_step(observer_noise):
    # Remark 6: q_i(t_k) = d(t_k) + A(t_k) q_i(0) for every robot and step, including
    # the one that failed (Remark 8), also with a noisy observer (still one map per step).
    # Measured 1.6e-14 over 300 steps; the issue asks for 1e-9.
    options = TrackingOptions(
        dt=0.01,
        record_robots=None,
        failures=(Failure(FAILED, FAIL_TIME),),
        observer_noise=observer_noise,
    )
    rollout = track(Curve(), START, options)
    ensemble = Ensemble.from_simulation(rollout, START)
    assert rollout.integrator == "exact-affine"
    q = ensemble.position(np.arange(N), rollout.record_times)
    assert q.shape == (rollout.record_times.size, N, 2)
    assert np.max(np.abs(q - rollout.positions)) < 1e-13
    assert ensemble.reconstruction_error < 1e-13
    assert np.array_equal(ensemble.alive(np.arange(N), rollout.record_times), rollout.alive)


def test_velocity_is_law_41_as_the_simulator_applied_it(rollout, ensemble):
    # At t_k the command of step k: u_i = mu' + M (q_i - mu) with the described state.
    k = 200  # t = 2.0, after the failure
    alive = rollout.alive[k]
    u = ensemble.velocity(np.arange(N), rollout.times[k])
    expected = robot_velocities(
        rollout.positions[k][alive], rollout.described[k], rollout.commanded[k]
    )
    assert np.max(np.abs(u[alive] - expected)) < 1e-13  # measured 1.3e-15
    assert np.all(u[~alive] == 0.0)
    assert not alive[FAILED] and rollout.alive[100][FAILED]


def test_inside_a_step_phi_moves_as_commanded_and_velocity_is_the_derivative(rollout, ensemble):
    # Inside step k the broadcast state flows, a(tau) = a_k + a_k' tau, and (41) is its
    # exact pre-image: phi of the reconstructed robots is a_k + a_k' tau.
    k, tau = 150, 0.0037
    t = rollout.times[k] + tau
    working = np.flatnonzero(rollout.alive[k])
    phi = abstract_state(ensemble.position(working, t))
    assert np.max(np.abs(phi - (rollout.described[k] + tau * rollout.commanded[k]))) < 1e-12
    h = 1e-6  # central difference of the positions; measured 4e-10
    fd = (ensemble.position(working, t + h) - ensemble.position(working, t - h)) / (2 * h)
    assert np.max(np.abs(fd - ensemble.velocity(working, t))) < 2e-9


def test_a_failed_robot_stands_still_from_its_failure():
    options = TrackingOptions(dt=0.01, record_robots=None, failures=(Failure(FAILED, FAIL_TIME),))
    rollout = track(Curve(), START, options)
    ensemble = Ensemble.from_simulation(rollout, START)
    ((robot, when),) = rollout.failures_applied
    late = np.linspace(when, ensemble.duration, 7)
    q = ensemble.position(robot, late)
    assert np.all(q == q[0])
    assert np.all(ensemble.velocity(robot, late) == 0.0)
    assert ensemble.failed_robots.tolist() == [FAILED]


def test_shapes_broadcast_over_robots_and_times(ensemble):
    assert ensemble.position(5, 1.0).shape == (2,)
    assert ensemble.position([1, 2, 3], 1.0).shape == (3, 2)
    assert ensemble.position(5, [0.0, 0.5, 1.0, 3.0]).shape == (4, 2)
    assert ensemble.velocity([1, 2], [0.0, 0.5, 3.0]).shape == (3, 2, 2)
    assert np.allclose(ensemble.position(np.arange(N), 0.0), START, rtol=0, atol=0)


def test_save_load_round_trip_is_bitwise(tmp_path, ensemble):
    path = tmp_path / "ensemble.npz"
    ensemble.save(path)
    back = Ensemble.load(path)
    for name, value in ensemble.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], value)
    t = np.linspace(0.0, ensemble.duration, 41)
    assert np.array_equal(back.position([0, 7], t), ensemble.position([0, 7], t))


def test_load_refuses_other_files_in_one_line(tmp_path, ensemble):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    with pytest.raises(ValueError, match=r"bad\.npz: expected an ensemble\.npz") as err:
        Ensemble.load(bad)
    assert "\n" not in str(err.value)
    arrays = ensemble.arrays()
    del arrays["linear"]
    np.savez(tmp_path / "partial.npz", **arrays)
    with pytest.raises(ValueError, match="missing linear"):
        Ensemble.load(tmp_path / "partial.npz")
    arrays = ensemble.arrays() | {"format": np.array(99)}
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(ValueError, match="expected ensemble format 2, got 99"):
        Ensemble.load(tmp_path / "future.npz")
    # Format 1 (affine only, no kind) is still read; a unicycle record is not an Ensemble.
    arrays = ensemble.arrays() | {"format": np.array(1)}
    del arrays["kind"]
    np.savez(tmp_path / "v1.npz", **arrays)
    t = np.linspace(0.0, ensemble.duration, 7)
    assert np.array_equal(Ensemble.load(tmp_path / "v1.npz").position([0, 5], t),
                          ensemble.position([0, 5], t))  # fmt: skip
    np.savez(tmp_path / "uni.npz", **(ensemble.arrays() | {"kind": np.array("unicycle")}))
    with pytest.raises(ValueError, match="expected an affine ensemble, got kind 'unicycle'"):
        Ensemble.load(tmp_path / "uni.npz")


def test_queries_outside_the_run_are_refused(ensemble):
    with pytest.raises(ValueError, match=r"t: expected times in \[0, 3\] s"):
        ensemble.position(0, 3.5)
    with pytest.raises(ValueError, match=r"robots: expected indices in 0 \.\. 39, got 40"):
        ensemble.position(40, 1.0)


@pytest.mark.parametrize(
    ("options", "why"),
    [
        (
            TrackingOptions(dt=0.01, actuation_noise=0.01),
            "300 of 300 steps moved each robot by its own step",
        ),
        (
            TrackingOptions(dt=0.01, max_speed=0.5),
            "not by one affine map of the group",
        ),
    ],
)
def test_runs_that_are_not_one_affine_map_are_refused(options, why):
    rollout = track(Curve(), START, options)
    assert rollout.euler_steps > 0
    assert np.isnan(rollout.step_maps[:-1]).any()
    with pytest.raises(NotAffineError, match=why):
        Ensemble.from_simulation(rollout, START)


def test_law_53_ensemble_matches_the_simulation():
    # (53): the group only translates and scales, A(t) = sqrt(s(t)/s(0)) I.
    def policy(t, a):
        return a, np.array([0.4, -0.2, 0.3])

    sim = simulate(
        START,
        policy,
        2.0,
        dt=0.02,
        observe=abstract_state_centroid_spread,
        law=robot_velocities_centroid_spread,
    )
    ensemble = Ensemble.from_simulation(sim, START)
    assert ensemble.law == "53"
    assert np.max(np.abs(ensemble.position(np.arange(N), 2.0) - sim.final_positions)) < 1e-13
    A = ensemble.linear[-1]
    assert abs(A[0, 1]) < 1e-15 and abs(A[0, 0] - A[1, 1]) < 1e-15
    u = ensemble.velocity(np.arange(N), 1.0)
    k = 50
    q = ensemble.position(np.arange(N), sim.times[k])
    expected = robot_velocities_centroid_spread(q, sim.described[k], sim.commanded[k])
    assert np.max(np.abs(u - expected)) < 1e-13


def test_velocity_jumps_where_the_command_is_renewed(rollout, ensemble):
    # Inside a step the velocity is continuous; at an observation the renewed command
    # makes it jump a little, and a failing robot's jump is its speed when it stopped.
    jumps = ensemble.velocity_jumps(np.arange(N))
    assert jumps.shape == (rollout.times.size - 2, N)
    k = int(np.searchsorted(rollout.times, FAIL_TIME))  # the observation that drops it
    tau = rollout.times[k] - rollout.times[k - 1]
    before = ensemble.velocity(FAILED, rollout.times[k - 1] + tau * (1 - 1e-9))
    assert jumps[k - 1, FAILED] == pytest.approx(
        np.linalg.norm(before), rel=1e-8
    )  # measured 1.3e-12
    others = np.delete(jumps, FAILED, axis=1)
    # Measured: the median jump is 5.5e-3 of the median speed.
    assert np.median(others) < 1e-2 * np.median(
        np.linalg.norm(ensemble.velocity(0, rollout.times), axis=-1)
    )


def test_step_maps_are_the_exact_steps_the_simulator_took(rollout):
    # Row k is [E_k | b_k] with E_k = group_step(a_k, a_k', h) and b_k = mu + mu' h - E_k mu;
    # the last row (t_final) has no step and is NaN.
    from controller.simulator import group_step

    maps = rollout.step_maps
    assert maps.shape == (rollout.times.size, 2, 3)
    assert np.all(np.isnan(maps[-1])) and np.all(np.isfinite(maps[:-1]))
    k = 77
    h = rollout.times[k + 1] - rollout.times[k]
    a, a_dot = rollout.described[k], rollout.commanded[k]
    E = group_step(a, a_dot, h)
    assert np.array_equal(maps[k, :, :2], E)
    assert np.array_equal(maps[k, :, 2], a[:2] + h * a_dot[:2] - E @ a[:2])
