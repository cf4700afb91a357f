"""Property tests of the robot laws (41), (53) and the abstract controllers (42), (43) of [BK04].

The minimum-norm solution (12) is computed here with ``numpy.linalg.pinv`` of d(phi)
built in the test from (39); closed-loop runs use a small RK4 integrator written here,
so that these tests need only :mod:`controller.abstraction` and :mod:`controller.laws`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from conftest import abstract_rates, ensemble_with_state, ensembles, shape_ok, states
from hypothesis import assume, given
from hypothesis import strategies as st
from test_abstraction import ref_dphi, ref_H, ref_law41

from controller import (
    DegenerateShapeError,
    Gains,
    abstract_state,
    abstract_state_centroid_spread,
    affine_rate,
    control_directions,
    nearest_description,
    robot_velocities,
    robot_velocities_centroid_spread,
    stabilizing_control,
    tracking_control,
)


def rk4(f: Callable[[np.ndarray], np.ndarray], q: np.ndarray, dt: float, steps: int):
    """Integrate q' = f(q) with the classical Runge-Kutta scheme; returns all states."""
    out = [q]
    for _ in range(steps):
        k1 = f(q)
        k2 = f(q + 0.5 * dt * k1)
        k3 = f(q + 0.5 * dt * k2)
        k4 = f(q + dt * k3)
        q = q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(q)
    return out


def closed_loop_42(a_goal: np.ndarray, gains: Gains) -> Callable[[np.ndarray], np.ndarray]:
    """q' of the observer loop: a = phi(q) (15), (28), (29); a' from (42); u from (41)."""

    def f(q: np.ndarray) -> np.ndarray:
        a = abstract_state(q)
        described, a_dot = tracking_control(a, a_goal, np.zeros(5), gains)
        return robot_velocities(q, described, a_dot)

    return f


def velocity_scale(q: np.ndarray, a: np.ndarray, a_dot: np.ndarray) -> float:
    """A size of the robot velocities of (41): |mu'| + |theta'| L + |s'|/L with L = sqrt(s)."""
    length = math.sqrt(a[3] + a[4]) * math.sqrt(len(q))
    spread = float(np.max(np.abs(q - a[:2])))
    return (
        1.0
        + float(np.abs(a_dot[:2]).max())
        + abs(a_dot[2]) * spread
        + (abs(a_dot[3]) / a[3] + abs(a_dot[4]) / a[4]) * max(spread, length)
    )


# ----------------------------------------------------------------------------- (41) and (12)


@given(ensembles(max_n=30), abstract_rates())
def test_law41_matches_sums_and_minimum_norm_12(q, a_dot):
    """(41) = the minimum-norm solution (12) d(phi)^+ a' with d(phi) of (39) (pinv in the test)."""
    assume(shape_ok(q, min_aspect=1e-3, min_gap=1e-3))
    a = abstract_state(q)
    u = robot_velocities(q, a, a_dot)
    scale = velocity_scale(q, a, a_dot)
    np.testing.assert_allclose(u, ref_law41(q, a, a_dot), rtol=0, atol=1e-9 * scale)
    D = ref_dphi(q, a)
    u12 = (np.linalg.pinv(D) @ a_dot).reshape(-1, 2)  # (12)
    np.testing.assert_allclose(u, u12, rtol=0, atol=1e-9 * scale)
    # and it produces the commanded abstract velocity: d(phi) u = a'  (11)
    np.testing.assert_allclose(D @ u.ravel(), a_dot, rtol=0, atol=1e-9 * scale)


@given(ensembles(max_n=30), abstract_rates())
def test_law41_in_span_of_37_38_with_coefficients_40(q, a_dot):
    """(41) lies in the span of (37), (38) with the coefficients of (40).

    q' = X^mu mu' + (s1-s2)/(s1+s2) theta' X^theta + s1'/(4 s1) X^s1 + s2'/(4 s2) X^s2.
    """
    assume(shape_ok(q, min_aspect=1e-3, min_gap=1e-3))
    a = abstract_state(q)
    s1, s2 = a[3], a[4]
    X = control_directions(q, a)
    basis = np.column_stack([X["mu"], X["theta"], X["s1"], X["s2"]])
    u = robot_velocities(q, a, a_dot).ravel()
    coef, *_ = np.linalg.lstsq(basis, u, rcond=None)
    scale = velocity_scale(q, a, a_dot)
    np.testing.assert_allclose(basis @ coef, u, rtol=0, atol=1e-9 * scale)  # in the span
    expected = np.array(
        [
            a_dot[0],
            a_dot[1],
            (s1 - s2) / (s1 + s2) * a_dot[2],
            a_dot[3] / (4.0 * s1),
            a_dot[4] / (4.0 * s2),
        ]
    )
    np.testing.assert_allclose(coef, expected, rtol=1e-7, atol=1e-9 * scale)


@given(ensembles(max_n=30), abstract_rates(), st.integers(0, 2**32 - 1))
def test_law41_is_the_minimum_norm_among_solutions(q, a_dot, seed):
    """Any other q' with d(phi) q' = a' (11) is at least as long as (41), (12)."""
    assume(shape_ok(q, min_aspect=1e-3, min_gap=1e-3))
    a = abstract_state(q)
    D = ref_dphi(q, a)
    u = robot_velocities(q, a, a_dot).ravel()
    # add a non-detectable motion: a vector of the null space of d(phi)
    v = np.random.default_rng(seed).standard_normal(u.size)
    v -= np.linalg.pinv(D) @ (D @ v)
    other = u + v
    scale = velocity_scale(q, a, a_dot)
    np.testing.assert_allclose(D @ other, a_dot, rtol=0, atol=1e-8 * scale * (1 + np.abs(v).max()))
    assert other @ other >= u @ u - 1e-9 * scale**2 * len(q)
    assert abs(u @ v) <= 1e-8 * scale * (1.0 + np.linalg.norm(v)) * math.sqrt(len(q))


@given(ensembles(max_n=30), abstract_rates())
def test_affine_rate_is_the_matrix_of_remark_6(q, a_dot):
    """(41) is u_i = mu' + A'A^-1 (q_i - mu) with A'A^-1 of Remark 6 built from (24)."""
    assume(shape_ok(q, min_aspect=1e-3))
    a = abstract_state(q)
    s1, s2 = a[3], a[4]
    H1, H2, H3 = ref_H(a[2])
    M = (s1 - s2) / (s1 + s2) * H3 * a_dot[2] + H1 * a_dot[3] / (4 * s1) + H2 * a_dot[4] / (4 * s2)
    np.testing.assert_allclose(affine_rate(a, a_dot), M, rtol=1e-12, atol=1e-12 * np.abs(M).max())


# ----------------------------------------------------------------------------- d/dt phi = a'


@given(ensembles(min_n=4, max_n=25, max_scale=20.0), abstract_rates(scale=3.0))
def test_phi_rate_equals_commanded_by_finite_differences(q, a_dot):
    """d/dt phi(q(t)) = a' under (41): central differences of phi along u ([BK04] (11), (41)).

    A slip such as ds1/4*s1 for ds1/(4 s1), or a stale theta in H1, H2, H3, breaks it.
    """
    assume(shape_ok(q, min_aspect=1e-2, min_gap=2e-2))
    a = abstract_state(q)
    u = robot_velocities(q, a, a_dot)
    # A step that moves every robot by at most 1e-4 of the smaller spread sqrt(s2).
    h = 1e-4 * min(1.0, math.sqrt(a[4]) / max(float(np.abs(u).max()), 1e-300))
    plus = nearest_description(abstract_state(q + h * u), a)
    minus = nearest_description(abstract_state(q - h * u), a)
    rate = (plus - minus) / (2.0 * h)
    length = math.sqrt(a[3] + a[4])
    # Truncation is O(1e-8) relative; rounding of the positions (eps |q|) is amplified by 1/h.
    rounding = 1e2 * np.finfo(float).eps * (1.0 + float(np.abs(q).max())) / h
    size = 1.0 + float(np.abs(a_dot).max())
    np.testing.assert_allclose(rate[:2], a_dot[:2], rtol=0, atol=1e-6 * size + rounding)
    np.testing.assert_allclose(
        rate[2], a_dot[2], rtol=0, atol=1e-6 * size + rounding * length / (a[3] - a[4])
    )
    np.testing.assert_allclose(rate[3:], a_dot[3:], rtol=0, atol=1e-6 * size + rounding * length)


@given(
    st.integers(5, 60),
    st.integers(0, 2**32 - 1),
    states(min_gap=0.2, max_offset=10.0, theta_range=1.2),
    abstract_rates(scale=0.5),
)
def test_simulated_ensemble_moves_along_commanded_rate(n, seed, a0, a_dot):
    """A feedback run under (41) with a constant a' gives phi(q(t)) = phi(q(0)) + t a'.

    The observer recomputes a = phi(q) at every stage (Fig. 1); the run lasts 0.5 s.
    """
    a0 = a0.copy()
    a0[3:] = np.clip(a0[3:], 1.0, 50.0)
    a0[3], a0[4] = max(a0[3:]) * 3.0, min(a0[3:])  # s1 > s2, and still after 0.5 s
    a_dot = a_dot.copy()
    a_dot[3:] *= a0[3:]  # relative shape rates, bounded by 0.5/s: no collapse within 0.5 s
    q0 = ensemble_with_state(a0, n, np.random.default_rng(seed))
    start = abstract_state(q0)

    def f(q):
        a = nearest_description(abstract_state(q), start)
        return robot_velocities(q, a, a_dot)

    t_end, steps = 0.5, 50
    path = rk4(f, q0, t_end / steps, steps)
    for k in (10, 25, 50):
        got = nearest_description(abstract_state(path[k]), start)
        want = start + (k * t_end / steps) * a_dot
        np.testing.assert_allclose(
            got[:2], want[:2], rtol=0, atol=1e-7 * (1 + np.abs(want[:2]).max())
        )
        np.testing.assert_allclose(got[2], want[2], rtol=0, atol=1e-7)
        np.testing.assert_allclose(got[3:], want[3:], rtol=1e-7, atol=0)


# ----------------------------------------------------------------------------- (42), (48), (49)


@given(
    ensembles(min_n=4, max_n=25, max_scale=20.0),
    states(min_gap=0.05, max_offset=30.0),
    st.floats(0.1, 5.0),
    st.floats(0.1, 5.0),
    st.floats(0.1, 5.0),
    st.floats(0.1, 5.0),
)
def test_lyapunov_decrease_49_along_42(q, a_goal, k_mu, k_theta, k_s1, k_s2):
    """V of (48) decreases at the rate (49) along (42), (41), with K_mu = k I.

    V' = -k ||mu^d - mu||^2 - k_theta (theta^d - theta)^2 - k_s1 (s1^d - s1)^2 - k_s2 (s2^d - s2)^2,
    with the measured state described nearest the goal (see tracking_control).
    """
    assume(shape_ok(q, min_aspect=1e-2, min_gap=5e-2))
    gains = Gains(K_mu=((k_mu, 0.0), (0.0, k_mu)), k_theta=k_theta, k_s1=k_s1, k_s2=k_s2)
    a = abstract_state(q)
    described, a_dot = tracking_control(a, a_goal, np.zeros(5), gains)
    np.testing.assert_allclose(a_dot, stabilizing_control(a, a_goal, gains), rtol=0, atol=0)
    u = robot_velocities(q, described, a_dot)

    def V(qq):  # (48), described continuously from the current description
        e = a_goal - nearest_description(abstract_state(qq), described)
        return 0.5 * float(e @ e)

    h = 1e-4 * min(1.0, math.sqrt(a[4]) / max(float(np.abs(u).max()), 1e-300))
    v_dot = (V(q + h * u) - V(q - h * u)) / (2.0 * h)
    e = a_goal - described
    rate49 = -(k_mu * e[:2] @ e[:2] + k_theta * e[2] ** 2 + k_s1 * e[3] ** 2 + k_s2 * e[4] ** 2)
    # Truncation O(1e-8) relative; rounding of positions (eps |q|) amplified by |e| / h.
    length = math.sqrt(a[3] + a[4])
    sensitivity = 1.0 + length + length / (a[3] - a[4])
    rounding = 1e2 * np.finfo(float).eps * (1.0 + float(np.abs(q).max())) / h
    tol = 1e-6 * abs(rate49) + rounding * sensitivity * (1.0 + float(np.abs(e).max()))
    assert abs(v_dot - rate49) <= tol


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_lyapunov_rate_49_along_a_simulated_run(seed):
    """dV/dt of (48) measured along a simulated closed loop of (42), (41) equals (49).

    V(t) is evaluated on an RK4 run (dt = 0.01 s) of the observer loop with distinct gains
    per component, and differentiated by central differences; (49) is evaluated at the
    same states: V' = -k_mu ||e_mu||^2 - k_theta e_theta^2 - k_s1 e_s1^2 - k_s2 e_s2^2 < 0.
    The central difference of V = sum e_j^2 e^(-2 k_j t) / 2 errs by (2 k dt)^2 / 6
    relative, 4e-4 for k = 2.5 (measured 1.5e-4 to 2.1e-4 on seeds 0-3): tolerance 3e-4.
    A gain applied to the wrong component, or a sign slip in (42), breaks it.
    """
    rng = np.random.default_rng(seed)
    q0 = rng.normal([-5.0, 12.0], [4.0, 3.0], size=(30, 2))
    a_goal = np.array([3.0, 23.0, 0.4, 10.8574, 0.3518])
    k = np.array([1.5, 1.5, 0.7, 2.5, 1.1])
    gains = Gains(K_mu=((k[0], 0.0), (0.0, k[1])), k_theta=k[2], k_s1=k[3], k_s2=k[4])
    dt = 0.01
    path = rk4(closed_loop_42(a_goal, gains), q0, dt, 300)
    e = np.array([a_goal - nearest_description(abstract_state(q), a_goal) for q in path])
    V = 0.5 * np.sum(e**2, axis=1)  # (48)
    rate49 = -np.sum(k * e**2, axis=1)  # (49)
    v_dot = (V[2:] - V[:-2]) / (2.0 * dt)
    assert np.all(rate49 < 0.0)
    np.testing.assert_array_less(np.abs(v_dot - rate49[1:-1]), 3e-4 * np.abs(rate49[1:-1]))
    assert V[-1] < 1e-3 * V[0]  # measured 1.8e-4 to 5.3e-4 after 3 s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_proposition_3_convergence_and_proposition_2_bound(seed):
    """(42), (41) converge (Proposition 3), and along the way every robot obeys the bound of
    Propositions 2, 3: ||q_i - mu^d|| <= sqrt((N - 1)(s1^d + s2^d + 2 sqrt(2 L))) + sqrt(2 L),
    with L = V(q(0)) of (48) (V is non-increasing, (49))."""
    rng = np.random.default_rng(seed)
    n = 30
    q0 = rng.normal([-5.0, 12.0], [4.0, 3.0], size=(n, 2))
    a_goal = np.array([3.0, 23.0, 0.4, 10.8574, 0.3518])
    gains = Gains()
    f = closed_loop_42(a_goal, gains)
    path = rk4(f, q0, 0.01, 600)  # 6 s, k = 2: errors shrink by e^-12
    a0 = nearest_description(abstract_state(q0), a_goal)
    L = 0.5 * float((a_goal - a0) @ (a_goal - a0))
    bound = math.sqrt((n - 1) * (a_goal[3] + a_goal[4] + 2 * math.sqrt(2 * L))) + math.sqrt(2 * L)
    values = []
    for q in path:
        a = nearest_description(abstract_state(q), a_goal)
        values.append(0.5 * float((a_goal - a) @ (a_goal - a)))
        assert np.linalg.norm(q - a_goal[:2], axis=1).max() <= bound
    assert np.all(np.diff(values) <= 1e-12)  # (49)
    final = nearest_description(abstract_state(path[-1]), a_goal)
    np.testing.assert_allclose(final, a_goal, rtol=0, atol=1e-4)
    # robots stop with the abstract state (requirement 1 of Problem 1)
    assert np.abs(f(path[-1])).max() < 1e-3


@given(ensembles(min_n=3, max_n=40), states(max_offset=50.0))
def test_proposition_2_bound_static(q, a_d):
    """Proposition 2, from (44)-(47): every robot obeys

    ||q_i - mu^d|| <= sqrt((N - 1)(M_s1 + M_s2 + s1^d + s2^d)) + M_mu.
    """
    assume(shape_ok(q, min_aspect=1e-6))
    n = len(q)
    a = abstract_state(q)
    M_mu = float(np.linalg.norm(a[:2] - a_d[:2]))
    M_s1, M_s2 = abs(a[3] - a_d[3]), abs(a[4] - a_d[4])
    bound = math.sqrt((n - 1) * (M_s1 + M_s2 + a_d[3] + a_d[4])) + M_mu
    assert np.linalg.norm(q - a_d[:2], axis=1).max() <= bound * (1 + 1e-12)


# ----------------------------------------------------------------------------- Remark 6


@given(
    st.integers(4, 40),
    st.integers(0, 2**32 - 1),
    states(min_gap=0.1, max_offset=20.0, theta_range=1.5),
    states(min_gap=0.1, max_offset=20.0, theta_range=1.5),
)
def test_remark_6_affine_motion(n, seed, a0, a_goal):
    """Remark 6: under (41), q_i(t) = d(t) + A(t) q_i(0), with A' = (A'A^-1) A and
    d' = mu' + A'A^-1 (d - mu); A'A^-1 from controller.affine_rate."""
    a0 = a0.copy()
    a0[3:] = np.clip(a0[3:], 0.5, 50.0)
    a_goal = a_goal.copy()
    a_goal[3:] = np.clip(a_goal[3:], 0.5, 50.0)
    q0 = ensemble_with_state(a0, n, np.random.default_rng(seed))
    gains = Gains()
    dt, steps = 0.01, 100

    def f(state):  # robots and (d, A) together: the observer drives both
        q, d, A = state[:n], state[n], state[n + 1 :].T
        described, a_dot = tracking_control(abstract_state(q), a_goal, np.zeros(5), gains)
        M = affine_rate(described, a_dot)
        u = robot_velocities(q, described, a_dot)
        d_dot = a_dot[:2] + M @ (d - described[:2])
        return np.vstack([u, d_dot, (M @ A).T])  # rows of A^T

    state0 = np.vstack([q0, np.zeros(2), np.eye(2)])
    path = rk4(f, state0, dt, steps)
    for state in path[:: steps // 4]:
        q, d, A = state[:n], state[n], state[n + 1 :].T
        assert abs(np.linalg.det(A)) > 0.0  # nonsingular, Remark 7
        length = 1.0 + float(np.abs(q).max())
        np.testing.assert_allclose(q, d + q0 @ A.T, rtol=0, atol=1e-9 * length)
    # The fit from q(0) alone (no knowledge of A) is affine too: least squares residual.
    q_end = path[-1][:n]
    X = np.column_stack([np.ones(n), q0])
    coef, *_ = np.linalg.lstsq(X, q_end, rcond=None)
    np.testing.assert_allclose(X @ coef, q_end, rtol=0, atol=1e-9 * (1 + np.abs(q_end).max()))


# ----------------------------------------------------------------------------- (53)


@given(
    st.integers(3, 40),
    st.integers(0, 2**32 - 1),
    st.floats(0.5, 50.0),
    st.floats(1.0, 500.0),
    st.floats(0.2, 4.0),
    st.tuples(st.floats(-20, 20), st.floats(-20, 20)),
)
def test_law53_preserves_orientation_scales_distances(n, seed, scale, s_goal, k_s, mu_goal):
    """(53) preserves orientation and scales all pairwise distances by sqrt(s(t)/s(0)).

    mu' = K (mu^d - mu), s' = k_s (s^d - s) ([BK04] Section VI, VII-B).
    """
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-scale, scale, size=(n, 2))
    assume(abstract_state_centroid_spread(q0)[2] > 1e-6 * scale**2)
    a_goal = np.array([mu_goal[0], mu_goal[1], s_goal])

    def f(q):
        a = abstract_state_centroid_spread(q)
        a_dot = np.array(
            [2.0 * (a_goal[0] - a[0]), 2.0 * (a_goal[1] - a[1]), k_s * (s_goal - a[2])]
        )
        return robot_velocities_centroid_spread(q, a, a_dot)

    path = rk4(f, q0, 0.02, 100)
    a_start = abstract_state_centroid_spread(q0)
    for q in path[::25]:
        a = abstract_state_centroid_spread(q)
        factor = math.sqrt(a[2] / a_start[2])
        # q_i(t) - mu(t) = sqrt(s(t)/s(0)) (q_i(0) - mu(0)): same directions, scaled lengths
        np.testing.assert_allclose(
            q - a[:2], factor * (q0 - a_start[:2]), rtol=0, atol=1e-9 * (1 + np.abs(q).max())
        )


# ----------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("s1", "s2"), [(1.0, 0.0), (0.0, 1.0), (1.0, -2.0)])
def test_law41_degenerate_shape_raises(s1, s2):
    """Remark 4: (41) is undefined at s1 = 0 or s2 = 0: DegenerateShapeError, no division."""
    q = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(DegenerateShapeError, match=r"law \(41\).*Remark 4"):
        robot_velocities(q, np.array([0.0, 0.0, 0.0, s1, s2]), np.ones(5))


def test_law53_degenerate_raises():
    """(53) needs s > 0."""
    with pytest.raises(DegenerateShapeError, match=r"law \(53\): needs s > 0"):
        robot_velocities_centroid_spread(np.ones((3, 2)), np.array([0.0, 0.0, 0.0]), np.ones(3))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"K_mu": ((1.0, 0.0), (0.0, -1.0))}, r"gains.K_mu: expected a positive definite matrix"),
        ({"K_mu": ((1.0, 0.0),)}, r"gains.K_mu: expected a finite 2 x 2 matrix"),
        ({"k_theta": 0.0}, r"gains.k_theta: expected a number > 0, got 0.0"),
        ({"k_s2": float("nan")}, r"gains.k_s2: expected a number > 0, got nan"),
    ],
)
def test_gains_validation_messages(kwargs, message):
    """Gains of (42) are checked when built, with the field, expectation and value named."""
    with pytest.raises(ValueError, match=message):
        Gains(**kwargs)


@pytest.mark.parametrize("bad", [np.zeros(4), np.zeros((5, 1))])
def test_law41_shape_errors(bad):
    """Abstract states of the wrong shape are rejected with the expected shape named."""
    q = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"expected an abstract state of shape \(5,\)"):
        robot_velocities(q, bad, np.zeros(5))
