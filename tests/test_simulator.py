"""Tests of controller.simulate: the observer loop of [BK04] Fig. 1 and its exact affine step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ensemble_with_state, rotation
from hypothesis import assume, given
from hypothesis import strategies as st

from controller import (
    DegenerateShapeError,
    Failure,
    Gains,
    abstract_state,
    abstract_state_centroid_spread,
    robot_velocities,
    robot_velocities_centroid_spread,
    simulate,
    stabilizing_policy,
)
from controller.laws import affine_rate_centroid_spread
from controller.simulator import (
    _BLOCK,
    SPEED_TOLERANCE,
    _SpeedLog,
    group_step,
    group_step_centroid_spread,
)


@given(
    theta=st.floats(-3.0, 3.0),
    s1=st.floats(0.05, 20.0),
    ratio=st.floats(0.02, 1.5),
    rates=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
    h=st.floats(1e-3, 0.2),
)
def test_group_step_moves_phi_exactly_as_commanded(theta, s1, ratio, rates, h):
    # [BK04] (41) is the exact pre-image of a_dot under d(phi) (39): with the broadcast
    # state flowing along the command, phi after the step is a + a_dot h, for any
    # description of the state (s1 < s2 allowed, theta unwrapped).
    a = np.array([1.0, -2.0, theta, s1, s1 * ratio])
    a_dot = np.array(rates) * np.array([1.0, 1.0, 1.0, a[3], a[4]])  # relative shape rates
    q = ensemble_with_state(a, 40, np.random.default_rng(0))
    A = group_step(a, a_dot, h)
    moved = a[:2] + a_dot[:2] * h + (q - a[:2]) @ A.T
    expected = a + a_dot * h
    got = abstract_state(moved)

    # Compare as covariances, which do not depend on the description (29).
    def sigma(x):
        c, s = math.cos(x[2]), math.sin(x[2])
        R = np.array([[c, -s], [s, c]])
        return R @ np.diag(x[3:]) @ R.T

    np.testing.assert_allclose(got[:2], expected[:2], atol=1e-12)
    np.testing.assert_allclose(sigma(got), sigma(expected), rtol=1e-7, atol=1e-8 * s1)


def test_group_step_centroid_spread_is_the_closed_form_scaling():
    a, a_dot = np.array([0.0, 0.0, 4.0]), np.array([0.0, 0.0, 5.0])
    np.testing.assert_allclose(
        group_step_centroid_spread(a, a_dot, 0.3), math.sqrt(5.5 / 4.0) * np.eye(2)
    )


def test_group_step_refuses_a_command_that_collapses_the_group():
    a = np.array([0.0, 0.0, 0.0, 2.0, 0.1])
    with pytest.raises(DegenerateShapeError, match=r"drives s2 = 0.1 to zero within one step"):
        group_step(a, np.array([0.0, 0.0, 0.0, 0.0, -2.0]), 0.1)


def _goal_policy(goal):
    return stabilizing_policy(goal, Gains())


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 60))
def test_exact_step_keeps_remark6_affine_structure(seed, n):
    # [BK04] Remark 6: under law (41) q_i(t) = d(t) + A(t) q_i(0) for one affine map (d, A).
    rng = np.random.default_rng(seed)
    q0 = rng.normal(size=(n, 2)) * rng.uniform(0.5, 5.0, size=2) + rng.uniform(-10, 10, size=2)
    a0 = abstract_state(q0)
    # Nearly collinear draws are Remark 4's degenerate case, not this property.
    assume(a0[4] >= 1e-3 * a0[3])
    goal = np.array([5.0, -3.0, 1.2, 4.0, 0.5])
    sim = simulate(q0, _goal_policy(goal), 1.0, dt=0.05)
    # Fit (d, A) from three non-collinear robots and check every robot at every record.
    X0 = np.column_stack([q0, np.ones(n)])
    for qt in sim.positions:
        coef, *_ = np.linalg.lstsq(X0, qt, rcond=None)
        np.testing.assert_allclose(X0 @ coef, qt, atol=1e-9 * max(1.0, np.abs(qt).max()))
        assert abs(np.linalg.det(coef[:2])) > 0.0  # Remark 7: non-singular, no collisions


def test_stabilisation_42_converges_and_lyapunov_49_decreases():
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=(100, 2)) @ np.array([[3.0, 0.0], [1.0, 2.0]]) + [-5.0, 12.0]
    # [BK04] Section VII-A1: mu^d = [3, 23], theta^d = 0, s1^d = 10.8574, s2^d = 0.3518.
    goal = np.array([3.0, 23.0, 0.0, 10.8574, 0.3518])
    sim = simulate(q0, _goal_policy(goal), 6.0, dt=0.01)
    error = sim.described - goal
    V = 0.5 * np.sum(error**2, axis=1)  # (48)
    assert np.all(np.diff(V) <= 1e-12 * V[0])  # (49): V' <= 0
    np.testing.assert_allclose(sim.exact[-1], goal, atol=1e-4 * 23)
    assert sim.integrator == "exact-affine"
    assert sim.alive_count.tolist() == [100] * len(sim.times)


def test_abstract_state_follows_held_command_exactly():
    # One step of length h under a held a_dot: phi moves by a_dot h, for any h.
    rng = np.random.default_rng(0)
    a = np.array([1.0, 2.0, 0.4, 3.0, 1.0])
    q0 = ensemble_with_state(a, 200, rng)
    a_dot = np.array([0.5, -1.0, 0.7, 0.9, -0.3])
    for h in (0.1, 0.02, 0.005):
        sim = simulate(q0, lambda t, s: (s, a_dot), h, dt=h)
        np.testing.assert_allclose(sim.exact[-1], sim.exact[0] + a_dot * h, atol=1e-9)


def test_euler_and_exact_agree_to_first_order():
    rng = np.random.default_rng(1)
    q0 = ensemble_with_state(np.array([0.0, 0.0, 0.3, 4.0, 1.0]), 50, rng)
    goal = np.array([2.0, 1.0, -0.2, 1.0, 2.0])
    gaps = []
    for dt in (0.02, 0.01):
        exact = simulate(q0, _goal_policy(goal), 1.0, dt=dt)
        euler = simulate(q0, _goal_policy(goal), 1.0, dt=dt, integrator="euler")
        assert euler.integrator == "euler"
        gaps.append(np.max(np.abs(exact.final_positions - euler.final_positions)))
    assert gaps[1] < 0.6 * gaps[0]


def test_failure_drops_robot_and_rest_converge():
    # [BK04] Remark 8: the failed robot stops, the observer uses N - 1, the rest converge.
    rng = np.random.default_rng(5)
    q0 = rng.normal(size=(30, 2)) * [2.0, 1.0]
    goal = np.array([10.0, 5.0, 0.5, 3.0, 1.0])
    sim = simulate(q0, _goal_policy(goal), 8.0, dt=0.01, failures=[Failure(robot=4, time=1.0)])
    assert sim.failures_applied == ((4, 1.0),)
    k_fail = int(np.searchsorted(sim.times, 1.0))
    assert sim.alive_count[k_fail - 1] == 30 and sim.alive_count[k_fail] == 29
    # The failed robot stands still from then on.
    j = int(np.searchsorted(sim.recorded_robots, 4))
    after = sim.record_times >= 1.0
    assert not sim.alive[after, j].any() and sim.alive[~after, j].all()
    assert np.all(sim.positions[after, j] == sim.positions[after, j][0])
    # The working 29 reach the goal; their phi is what the observer reported.
    rest = np.delete(sim.final_positions, 4, axis=0)
    np.testing.assert_allclose(abstract_state(rest), goal, atol=1e-3)
    np.testing.assert_allclose(sim.exact[-1], abstract_state(rest), atol=1e-12)


def test_failures_leaving_too_few_robots_are_refused():
    q0 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    policy = _goal_policy(np.array([0.0, 0.0, 0.0, 1.0, 0.5]))
    with pytest.raises(ValueError, match="leaving 2; the observer needs at least 3"):
        simulate(q0, policy, 1.0, dt=0.1, failures=[(0, 0.1), (1, 0.2)])
    with pytest.raises(ValueError, match=r"failures\[0\].robot: expected 0 <= robot < 4, got 9"):
        simulate(q0, policy, 1.0, dt=0.1, failures=[(9, 0.1)])


def test_observer_noise_changes_measurement_not_truth_record():
    rng = np.random.default_rng(2)
    q0 = ensemble_with_state(np.array([0.0, 0.0, 0.3, 4.0, 1.0]), 200, rng)
    goal = np.array([1.0, 1.0, 0.3, 4.0, 1.0])
    sim = simulate(q0, _goal_policy(goal), 2.0, dt=0.01, observer_noise=0.1, rng=7)
    gap = np.abs(sim.observed - sim.exact)
    assert gap[:, :2].max() > 1e-3  # the noise is visible in what was measured
    assert gap[:, :2].max() < 0.1  # and of the expected size, ~ 0.1 / sqrt(200) per step
    # Robots use their true positions: the affine structure still holds exactly.
    X0 = np.column_stack([q0, np.ones(len(q0))])
    coef, *_ = np.linalg.lstsq(X0, sim.final_positions, rcond=None)
    np.testing.assert_allclose(X0 @ coef, sim.final_positions, atol=1e-9)


def test_saturation_clips_speed_and_is_reported():
    rng = np.random.default_rng(4)
    q0 = rng.normal(size=(40, 2))
    goal = np.array([20.0, 0.0, 0.0, 1.0, 0.5])
    free = simulate(q0, _goal_policy(goal), 1.0, dt=0.01)
    clipped = simulate(q0, _goal_policy(goal), 1.0, dt=0.01, max_speed=5.0)
    assert free.max_speed > 5.0 and free.saturated_steps == 0
    assert clipped.integrator == "euler"
    assert clipped.saturated_steps > 0 and clipped.saturated_robot_steps >= clipped.saturated_steps
    assert clipped.max_speed == pytest.approx(5.0)
    moved = np.linalg.norm(np.diff(clipped.positions, axis=0), axis=2)
    assert moved.max() <= 5.0 * 0.01 * (1 + 1e-12)


def test_actuation_noise_uses_euler_and_perturbs_robots():
    rng = np.random.default_rng(6)
    q0 = rng.normal(size=(40, 2))
    goal = np.array([1.0, 0.0, 0.0, 1.0, 0.5])
    base = simulate(q0, _goal_policy(goal), 1.0, dt=0.01, integrator="euler")
    noisy = simulate(q0, _goal_policy(goal), 1.0, dt=0.01, actuation_noise=0.5, rng=1)
    assert noisy.integrator == "euler"
    assert np.max(np.abs(noisy.final_positions - base.final_positions)) > 1e-3
    with pytest.raises(ValueError, match="'exact-affine' needs law"):
        simulate(
            q0, _goal_policy(goal), 1.0, dt=0.01, actuation_noise=0.5, integrator="exact-affine"
        )


def test_three_dimensional_abstraction_with_law_53():
    # [BK04] Section VI: law (53) keeps the shape's orientation, scales it by sqrt(s).
    rng = np.random.default_rng(8)
    q0 = rng.normal(size=(50, 2)) @ rotation(0.4).T * [3.0, 1.0]
    goal = np.array([4.0, -2.0, 9.0])

    def policy(t, a):
        return a, np.array([2.0, 2.0, 2.0]) * (goal - a)  # (42) on (mu, s)

    sim = simulate(
        q0,
        policy,
        5.0,
        dt=0.01,
        observe=abstract_state_centroid_spread,
        law=robot_velocities_centroid_spread,
    )
    assert sim.integrator == "exact-affine" and sim.observed.shape[1] == 3
    np.testing.assert_allclose(sim.exact[-1], goal, rtol=1e-3, atol=1e-3)
    d0 = q0 - q0.mean(axis=0)
    d1 = sim.final_positions - sim.final_positions.mean(axis=0)
    scale = math.sqrt(sim.exact[-1][2] / sim.exact[0][2])
    np.testing.assert_allclose(d1, scale * d0, atol=1e-9 * np.abs(d1).max())
    np.testing.assert_allclose(
        affine_rate_centroid_spread([0, 0, 2.0], [0, 0, 1.0]), 0.25 * np.eye(2)
    )


def test_custom_law_without_affine_rate_runs_euler():
    rng = np.random.default_rng(9)
    q0 = rng.normal(size=(20, 2))

    def my_law(q, a, a_dot):
        return robot_velocities(q, a, a_dot)

    goal = np.array([1.0, 1.0, 0.0, 1.0, 0.5])
    sim = simulate(q0, _goal_policy(goal), 0.5, dt=0.01, law=my_law)
    ref = simulate(q0, _goal_policy(goal), 0.5, dt=0.01, integrator="euler")
    assert sim.integrator == "euler"
    np.testing.assert_allclose(sim.final_positions, ref.final_positions, atol=1e-12)


def test_recording_is_bounded_and_monitor_sees_all():
    rng = np.random.default_rng(10)
    q0 = rng.normal(size=(5000, 2))
    seen = []

    def monitor(t, q, ids):
        assert not q.flags.writeable
        seen.append((t, q.shape[0], ids.shape[0]))

    goal = np.array([1.0, 0.0, 0.0, 1.0, 0.5])
    sim = simulate(
        q0,
        _goal_policy(goal),
        1.0,
        dt=0.1,
        record_every=3,
        record_robots=100,
        rng=0,
        monitor=monitor,
        monitor_every=5,
        failures=[(17, 0.3)],
    )
    assert sim.positions.shape == (len(sim.record_times), 100, 2)
    np.testing.assert_allclose(sim.record_times, [0.0, 0.3, 0.6, 0.9, 1.0])
    assert [s[0] for s in seen] == [0.0, 0.5, 1.0]
    assert seen[0][1] == 5000 and seen[-1][1] == 4999 == seen[-1][2]
    assert np.all(np.diff(sim.recorded_robots) > 0)
    np.testing.assert_allclose(sim.positions[0], q0[sim.recorded_robots])


def test_last_step_is_shortened_to_end_at_t_final():
    q0 = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0], [1.0, 3.0]])
    sim = simulate(q0, lambda t, a: (a, np.array([1.0, 0, 0, 0, 0])), 0.25, dt=0.1)
    np.testing.assert_allclose(sim.times, [0.0, 0.1, 0.2, 0.25])
    np.testing.assert_allclose(sim.exact[-1][0] - sim.exact[0][0], 0.25, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": 0.0}, r"dt: expected a time step > 0 s, got 0.0"),
        ({"dt": 0.1, "observer_noise": -1.0}, r"observer_noise: expected a standard deviation"),
        ({"dt": 0.1, "max_speed": 0.0}, r"max_speed: expected a speed > 0 or None, got 0.0"),
        ({"dt": 0.1, "record_every": 0}, r"record_every: expected an integer >= 1, got 0"),
        ({"dt": 0.1, "integrator": "rk4"}, r"integrator: expected 'auto', 'exact-affine'"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, message):
    q0 = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=message):
        simulate(q0, _goal_policy(np.array([0.0, 0, 0, 1, 0.5])), 1.0, **kwargs)


def test_policy_returning_nan_is_reported():
    q0 = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"policy: returned a non-finite command at t = 0 s"):
        simulate(q0, lambda t, a: (a, np.full(5, np.nan)), 1.0, dt=0.1)


@pytest.mark.slow
def test_hundred_thousand_robots_complete():
    rng = np.random.default_rng(11)
    q0 = rng.normal(size=(100_000, 2)) * [4.0, 3.0]
    goal = np.array([3.0, 23.0, 0.0, 10.8574, 0.3518])
    sim = simulate(q0, _goal_policy(goal), 2.0, dt=0.01, record_robots=500, rng=0)
    assert sim.positions.shape[1] == 500
    # (42) with K_mu = 2 I, k = 2, sampled every dt: the abstract state moves exactly as
    # commanded, so the error shrinks by (1 - 2 dt) per step (e^{-2 t} as dt -> 0).
    expected = goal + (1.0 - 2.0 * 0.01) ** 200 * (sim.exact[0] - goal)
    np.testing.assert_allclose(sim.exact[-1], expected, rtol=1e-7, atol=1e-9)


def _moment_vector(mu, sxx, sxy, syy):
    return np.array([mu[0], mu[1], sxx, sxy, syy])


@pytest.mark.parametrize("n", [3, 4, 9])
def test_noisy_moments_have_the_law_of_measuring_every_robot(n):
    # The observer's noise is drawn on the moments phi reads ((15), (19)), not per robot:
    # the draws must have the law of measuring each of n robots with N(0, std^2 I) noise.
    from controller.abstraction import _second_moments
    from controller.simulator import _noisy_moments

    rng = np.random.default_rng(20 + n)
    q = rng.normal(size=(n, 2)) * [2.0, 0.7] + [500.0, -300.0]
    std, m = 0.4, 20_000
    moments = _second_moments(q)
    drawn = np.array([_moment_vector(*_noisy_moments(n, moments, std, rng)) for _ in range(m)])
    p = q + std * rng.standard_normal(size=(m, n, 2))
    d = p - p.mean(axis=1, keepdims=True)
    measured = np.column_stack(
        [
            p.mean(axis=1),
            np.einsum("mi,mi->m", d[..., 0], d[..., 0]),
            np.einsum("mi,mi->m", d[..., 0], d[..., 1]),
            np.einsum("mi,mi->m", d[..., 1], d[..., 1]),
        ]
    )
    # Means: E[sum of centred squares] = C + (n - 1) std^2 I; within 3 standard errors
    # (2.5 measured with these seeds).
    exact_mean = _moment_vector(*moments) + np.array([0, 0, 1, 0, 1]) * (n - 1) * std**2
    sd = measured.std(axis=0)
    for sample in (drawn, measured):
        assert np.all(np.abs(sample.mean(axis=0) - exact_mean) < 3.0 * sd / math.sqrt(m))
    # Spread and correlations (the cross terms D^T Z and the Wishart part): 1.8 x twice the
    # standard error of a covariance (1.42 measured).
    cov_drawn, cov_measured = np.cov(drawn.T), np.cov(measured.T)
    scale = np.outer(sd, sd)
    assert np.all(np.abs(cov_drawn - cov_measured) < 1.8 * math.sqrt(2.0 / m) * 2.0 * scale)


def test_exact_step_top_speed_is_the_largest_over_every_robot():
    # The exact step evaluates the speeds of law (41) on the convex-hull robots only: it
    # must report the maximum over every robot and step, on a lattice (collinear hull
    # points), a cloud, and after a hull robot (hull recomputed) and an inner robot fail.
    grid = np.stack(np.meshgrid(np.arange(12.0), np.arange(7.0)), axis=-1).reshape(-1, 2)
    cloud = np.random.default_rng(12).normal(size=(300, 2)) * [3.0, 1.0] + [40.0, -7.0]
    goal = np.array([5.0, 2.0, 0.8, 6.0, 0.4])
    hull_robot = int(cloud[:, 0].argmax())
    inner_robot = int(np.linalg.norm(cloud - cloud.mean(axis=0), axis=1).argmin())
    cases = [(grid, ()), (cloud, ()), (cloud, [(hull_robot, 0.3), (inner_robot, 0.6)])]
    for q0, failures in cases:
        seen: list[np.ndarray] = []

        def monitor(t, q, ids, seen=seen):
            seen.append(q.copy())

        sim = simulate(
            q0,
            _goal_policy(goal),
            1.0,
            dt=0.05,
            monitor=monitor,
            monitor_every=1,
            failures=failures,
        )
        assert sim.integrator == "exact-affine" and len(seen) == len(sim.times)
        top = max(
            np.linalg.norm(robot_velocities(q, a, a_dot), axis=1).max()
            for q, a, a_dot in zip(seen[:-1], sim.described, sim.commanded, strict=False)
        )
        assert sim.max_speed == pytest.approx(top, rel=1e-15)  # equal as measured


def test_abstract_state_is_exact_far_from_the_origin():
    # The second moments are summed after a shift near the centroid, so a group 10^6
    # away from the origin has the shape of the same group at the origin (1.2e-13
    # measured; summing raw squares would lose ~1e-3).
    rng = np.random.default_rng(13)
    q = rng.normal(size=(100_000, 2)) * [3.0, 0.3] @ rotation(0.4).T
    offset = np.array([1e6, -2e6])
    near, far = abstract_state(q), abstract_state(q + offset)
    np.testing.assert_allclose(far[:2], near[:2] + offset, rtol=0, atol=1e-9)
    np.testing.assert_allclose(far[2:], near[2:], rtol=1e-12)


def _reference_clip(U, limit, flagged, t, ids, Q):
    """Straightforward numpy: clip ||u_i|| to the limit, count, note new robots over it."""
    speed2 = U[0] * U[0] + U[1] * U[1]
    over = speed2 > limit * limit
    scale = np.where(over, limit / np.sqrt(np.where(over, speed2, 1.0)), 1.0)
    above = speed2 > (limit * (1.0 + SPEED_TOLERANCE)) ** 2
    new = above & ~flagged[ids]
    flagged[ids[new]] = True
    records = (ids[new], np.full(int(new.sum()), t), Q[:, new].T)
    return U * scale, int(over.sum()), math.sqrt(speed2.max()), records


@pytest.mark.parametrize(
    ("ids_kind", "spread"),
    [
        ("shuffled", 1.0),  # most robots over the limit: the dense clip, ids in any order
        ("in order", 1.0),  # no failure yet: a block's flags are a slice
        ("in order", 0.3),  # about 1 robot in 50 over the limit: the sparse clip
        ("after failures", 0.3),  # increasing ids with gaps
    ],
)
def test_blocked_clip_matches_a_numpy_reference(ids_kind, spread):
    # N not a multiple of the block: the last block is short.
    n = 2 * _BLOCK + 1237
    rng = np.random.default_rng(11)
    limit = 1.3
    log = _SpeedLog(limit, n)  # the first-time rule: every robot recorded once
    flagged = np.zeros(n, dtype=bool)
    ids = {
        "shuffled": rng.permutation(n),
        "in order": np.arange(n),
        "after failures": np.sort(rng.choice(n + n // 7, size=n, replace=False)),
    }[ids_kind]
    if ids_kind == "after failures":
        log = _SpeedLog(limit, int(ids.max()) + 1)
        flagged = np.zeros(int(ids.max()) + 1, dtype=bool)
    expected_records = []
    clipped_steps, clipped_robots, top_commanded = 0, 0, 0.0
    for step, t in enumerate((0.0, 0.5, 1.0)):
        U = rng.normal(size=(2, n)) * spread * (1.0 + step)
        Q = rng.normal(size=(2, n))
        ref_U, count, top, records = _reference_clip(U, limit, flagged, t, ids, Q)
        expected_records.append(records)
        clipped_steps += count > 0
        clipped_robots += count
        top_commanded = max(top_commanded, top)
        assert log.clip(U, np.empty(n), np.empty(n), t=t, ids=ids, Q=Q) == (count > 0)
        np.testing.assert_array_equal(U, ref_U)
    assert (log.saturated_steps, log.saturated_robot_steps) == (clipped_steps, clipped_robots)
    assert log.top_commanded == top_commanded and log.top == limit
    got_ids, got_times, got_positions = log.over_limit()
    ref_ids = np.concatenate([r[0] for r in expected_records])
    order = np.argsort(ref_ids, kind="stable")
    np.testing.assert_array_equal(got_ids, ref_ids[order])
    np.testing.assert_array_equal(
        got_times, np.concatenate([r[1] for r in expected_records])[order]
    )
    np.testing.assert_array_equal(
        got_positions, np.concatenate([r[2] for r in expected_records])[order]
    )
    assert 0 < got_ids.size < n  # some robots never went over: the first-time rule is tested


def _squeeze_case():
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=(300, 2)) * [2.0, 1.0]
    return q0, np.array([6.0, 0.0, 0.5, 3.0, 0.5])


def test_exact_unless_saturating_is_exact_when_the_limit_is_never_reached():
    q0, goal = _squeeze_case()
    free = simulate(q0, _goal_policy(goal), 2.0, dt=0.01)
    bounded = simulate(
        q0, _goal_policy(goal), 2.0, dt=0.01, max_speed=free.max_commanded_speed * 1.0001
    )
    assert bounded.integrator == "exact-affine" and bounded.euler_steps == 0
    assert bounded.saturated_steps == 0 and bounded.over_limit_robots.size == 0
    np.testing.assert_array_equal(bounded.positions, free.positions)
    assert bounded.max_commanded_speed == free.max_commanded_speed


def test_exact_unless_saturating_is_euler_with_clip_on_the_saturating_steps():
    q0, goal = _squeeze_case()
    limit = 0.8 * simulate(q0, _goal_policy(goal), 2.0, dt=0.01).max_commanded_speed
    mixed = simulate(q0, _goal_policy(goal), 2.0, dt=0.01, max_speed=limit)
    euler = simulate(q0, _goal_policy(goal), 2.0, dt=0.01, max_speed=limit, integrator="euler")
    assert mixed.integrator == "exact-affine+euler" and euler.euler_steps == len(euler.times) - 1
    # The group starts fast and slows down: the first steps saturate, then one Euler step
    # that clips nobody ends the episode, and the rest are exact.
    k = mixed.euler_steps
    assert k == mixed.saturated_steps + 1 and 1 < k < len(mixed.times) - 1
    np.testing.assert_array_equal(mixed.positions[: k + 1], euler.positions[: k + 1])
    for name in ("saturated_steps", "saturated_robot_steps", "max_speed", "max_commanded_speed"):
        assert getattr(mixed, name) == getattr(euler, name), name
    for name in ("over_limit_robots", "over_limit_times", "over_limit_positions"):
        np.testing.assert_array_equal(getattr(mixed, name), getattr(euler, name))
    assert mixed.over_limit_robots.size > 0
    # From step k on the steps are exact: the same as a pure exact run started there.
    rest = simulate(mixed.positions[k], _goal_policy(goal), 2.0 - mixed.times[k], dt=0.01)
    assert rest.integrator == "exact-affine" and len(rest.times) == len(mixed.times) - k
    np.testing.assert_allclose(rest.positions, mixed.positions[k:], rtol=0, atol=1e-13)
    assert np.max(np.abs(mixed.final_positions - euler.final_positions)) > 1e-4


def test_fused_euler_pass_is_law_41_clipped_and_held():
    # One Euler step at N not a multiple of the block, against (41) clipped in plain numpy.
    rng = np.random.default_rng(12)
    q0 = rng.normal(size=(_BLOCK + 77, 2)) * [3.0, 1.0]
    goal = np.array([1.0, 0.5, 0.3, 4.0, 0.5])
    sim = simulate(q0, _goal_policy(goal), 0.05, dt=0.05, max_speed=4.0, integrator="euler")
    u = robot_velocities(q0, sim.described[0], sim.commanded[0])
    speed = np.linalg.norm(u, axis=1)
    over = speed > 4.0
    assert 0 < over.sum() < len(q0)
    clipped = u * np.where(over, 4.0 / speed, 1.0)[:, None]
    np.testing.assert_allclose(sim.final_positions, q0 + 0.05 * clipped, rtol=0, atol=1e-12)
    assert sim.saturated_robot_steps == over.sum() and sim.euler_steps == 1
    np.testing.assert_array_equal(sim.over_limit_robots, np.flatnonzero(speed > 4.0 * (1 + 1e-9)))
    np.testing.assert_array_equal(sim.over_limit_positions, q0[sim.over_limit_robots])
