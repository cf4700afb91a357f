"""Property tests of the abstraction phi of [BK04] Section IV: (15), (28), (29), (37)-(39).

The reference implementation below is written from the paper, independently of
:mod:`controller`: explicit per-robot sums, the matrices H1, H2, H3 of (24) built as
written (R^2 = R R, not the closed form in 2 theta), atan2 of (29), and d(phi) of (39).
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
from conftest import ensemble_with_state, ensembles, rotation, shape_ok, states
from hypothesis import assume, example, given
from hypothesis import strategies as st

import controller
from controller import (
    E1,
    E2,
    E3,
    DegenerateShapeError,
    H_matrices,
    abstract_state,
    abstract_state_centroid_spread,
    control_directions,
    covariance,
    differential,
    region_of,
)

I2 = np.eye(2)


# ----------------------------------------------------------------------------- reference


def ref_H(theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[BK04] (24): H1 = I + R^2 E2, H2 = I - R^2 E2, H3 = R^2 E1 with R^2 = R R."""
    R = rotation(theta)
    R2 = R @ R
    return I2 + R2 @ E2, I2 - R2 @ E2, R2 @ E1


def ref_phi(q: np.ndarray) -> np.ndarray:
    """phi(q) from [BK04] (15), (29), (28) with explicit sums over robots."""
    n = len(q)
    mu = np.zeros(2)
    for qi in q:  # (15)
        mu += qi
    mu /= n
    sum_e1 = sum(float((qi - mu) @ E1 @ (qi - mu)) for qi in q)
    sum_e2 = sum(float((qi - mu) @ E2 @ (qi - mu)) for qi in q)
    theta = 0.5 * math.atan2(sum_e1, sum_e2)  # (29)
    H1, H2, _ = ref_H(theta)
    s1 = sum(float((qi - mu) @ H1 @ (qi - mu)) for qi in q) / (2.0 * (n - 1))  # (28)
    s2 = sum(float((qi - mu) @ H2 @ (qi - mu)) for qi in q) / (2.0 * (n - 1))
    return np.array([mu[0], mu[1], theta, s1, s2])


def ref_dphi(q: np.ndarray, a: np.ndarray) -> np.ndarray:
    """d(phi) of [BK04] (39), shape (5, 2N), columns (x_1, y_1, x_2, y_2, ...)."""
    n = len(q)
    mu, theta, s1, s2 = a[:2], a[2], a[3], a[4]
    H1, H2, H3 = ref_H(theta)
    D = np.zeros((5, 2 * n))
    for i, qi in enumerate(q):
        d = qi - mu
        block = np.vstack(
            [
                (n - 1) / n * I2,
                (d @ H3)[None, :] / (s1 - s2),
                (d @ H1)[None, :],
                (d @ H2)[None, :],
            ]
        )
        D[:, 2 * i : 2 * i + 2] = block / (n - 1)
    return D


def ref_law41(q: np.ndarray, a: np.ndarray, a_dot: np.ndarray) -> np.ndarray:
    """[BK04] (41) robot by robot."""
    mu, theta, s1, s2 = a[:2], a[2], a[3], a[4]
    H1, H2, H3 = ref_H(theta)
    mu_dot, theta_dot, s1_dot, s2_dot = a_dot[:2], a_dot[2], a_dot[3], a_dot[4]
    u = np.zeros_like(q)
    for i, qi in enumerate(q):
        d = qi - mu
        u[i] = (
            mu_dot
            + (s1 - s2) / (s1 + s2) * (H3 @ d) * theta_dot
            + (H1 @ d) * s1_dot / (4.0 * s1)
            + (H2 @ d) * s2_dot / (4.0 * s2)
        )
    return u


def wrap_pi(x: float) -> float:
    """x modulo pi into [-pi/2, pi/2): theta and theta + pi describe the same frame."""
    return (x + math.pi / 2.0) % math.pi - math.pi / 2.0


def assert_state_close(a: np.ndarray, b: np.ndarray, scale: float, rtol: float = 1e-9) -> None:
    """Compare two abstract states: mu to rtol * (|mu| + sqrt(s)), s to rtol * s, theta mod pi."""
    length = max(1.0, float(np.max(np.abs(b[:2]))), math.sqrt(scale))
    np.testing.assert_allclose(a[:2], b[:2], rtol=0, atol=rtol * length)
    np.testing.assert_allclose(a[3:], b[3:], rtol=0, atol=rtol * scale)


# ----------------------------------------------------------------------------- phi


@given(ensembles())
def test_abstract_state_matches_independent_sums(q):
    """abstract_state equals (15), (28), (29) computed robot by robot with H of (24)."""
    assume(shape_ok(q, min_aspect=1e-6))
    a = abstract_state(q)
    ref = ref_phi(q)
    scale = ref[3] + ref[4]
    assert_state_close(a, ref, scale)
    assert -math.pi / 2.0 < a[2] <= math.pi / 2.0
    assert a[3] >= a[4] > 0.0
    # theta is meant only where the shape has an orientation (Remark 5).
    if (a[3] - a[4]) > 1e-6 * scale:
        assert abs(wrap_pi(a[2] - ref[2])) <= 1e-9 * scale / (a[3] - a[4])


@given(ensembles())
def test_rotated_frame_satisfies_17_and_18(q):
    """In the frame {M} of (16), sum x_i y_i = 0 (17) and s_k are the variances (18)."""
    assume(shape_ok(q, min_aspect=1e-6))
    a = abstract_state(q)
    n = len(q)
    r = (q - a[:2]) @ rotation(a[2])  # r_i = R^T (q_i - mu), (16)
    scale = a[3] + a[4]
    assert abs(float(r[:, 0] @ r[:, 1])) / (n - 1) <= 1e-9 * scale  # (17)
    assert abs(float(r[:, 0] @ r[:, 0]) / (n - 1) - a[3]) <= 1e-9 * scale  # (18)
    assert abs(float(r[:, 1] @ r[:, 1]) / (n - 1) - a[4]) <= 1e-9 * scale


@given(ensembles())
def test_covariance_eigenstructure(q):
    """Sigma of (19) = R(theta) diag(s1, s2) R(theta)^T; s1 + s2 = s of (50)."""
    assume(shape_ok(q, min_aspect=1e-6))
    a = abstract_state(q)
    R = rotation(a[2])
    sigma = covariance(q)
    scale = a[3] + a[4]
    np.testing.assert_allclose(sigma, R @ np.diag(a[3:]) @ R.T, rtol=0, atol=1e-9 * scale)
    a3 = abstract_state_centroid_spread(q)
    np.testing.assert_allclose(a3[:2], a[:2], rtol=1e-12, atol=1e-12)
    assert abs(a3[2] - scale) <= 1e-9 * scale


@given(st.floats(-math.pi, math.pi))
def test_H_matrices_match_24_and_identities_25(theta):
    """H_matrices agrees with (24) as written and satisfies the identities (25)."""
    H1, H2, H3 = H_matrices(theta)
    R1, R2, R3 = ref_H(theta)
    for got, want in ((H1, R1), (H2, R2), (H3, R3)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got, got.T, rtol=0, atol=1e-15)  # symmetric
    np.testing.assert_allclose(H1 @ H1, 2.0 * H1, atol=1e-12)
    np.testing.assert_allclose(H2 @ H2, 2.0 * H2, atol=1e-12)
    np.testing.assert_allclose(H3 @ H3, I2, atol=1e-12)
    np.testing.assert_allclose(H1 @ H2, np.zeros((2, 2)), atol=1e-12)
    np.testing.assert_allclose(H1 @ H3, H3 - E3, atol=1e-12)
    np.testing.assert_allclose(H2 @ H3, H3 + E3, atol=1e-12)


@given(ensembles(), st.randoms(use_true_random=False))
def test_permutation_invariance(q, random):
    """phi is invariant to permutations of the robots ([BK04] Definition 2, Section IV)."""
    assume(shape_ok(q, min_aspect=1e-6, min_gap=1e-6))
    order = list(range(len(q)))
    random.shuffle(order)
    a = abstract_state(q)
    b = abstract_state(q[order])
    scale = a[3] + a[4]
    assert_state_close(b, a, scale)
    assert abs(wrap_pi(b[2] - a[2])) <= 1e-9 * scale / (a[3] - a[4])


@given(
    ensembles(),
    st.floats(-math.pi, math.pi),
    st.floats(-1e3, 1e3),
    st.floats(-1e3, 1e3),
)
def test_left_invariance_proposition_1(q, alpha, bx, by):
    """[BK04] (5), Proposition 1: phi(g q) = (g g_a, s) for g = (R(alpha), b) in SE(2).

    mu -> R(alpha) mu + b, theta -> theta + alpha (mod pi), s unchanged.
    """
    assume(shape_ok(q, min_aspect=1e-6, min_gap=1e-6))
    b = np.array([bx, by])
    R = rotation(alpha)
    a = abstract_state(q)
    moved = abstract_state(q @ R.T + b)
    expected = a.copy()
    expected[:2] = R @ a[:2] + b
    scale = a[3] + a[4]
    assert_state_close(moved, expected, scale)
    length = max(1.0, float(np.max(np.abs(q))), abs(bx), abs(by))
    assert abs(wrap_pi(moved[2] - a[2] - alpha)) <= 1e-9 * length**2 / (a[3] - a[4])


# ----------------------------------------------------------------------------- d(phi)


@given(ensembles(max_n=25))
def test_differential_matches_39(q):
    """controller.differential equals d(phi) of (39) built from (24) in the test."""
    assume(shape_ok(q, min_aspect=1e-4, min_gap=1e-3))
    a = abstract_state(q)
    D = differential(q)
    R = ref_dphi(q, a)
    np.testing.assert_allclose(D, R, rtol=0, atol=1e-9 * np.max(np.abs(R)))


@given(ensembles(max_n=25), st.integers(0, 2**32 - 1))
def test_differential_by_finite_differences(q, seed):
    """(39) is the derivative of phi: phi(q + h v) - phi(q - h v) = 2 h d(phi) v + O(h^3)."""
    assume(shape_ok(q, min_aspect=1e-2, min_gap=1e-2))
    a = abstract_state(q)
    length = math.sqrt(a[3] + a[4])
    v = np.random.default_rng(seed).standard_normal(q.shape) * length
    h = 1e-5
    fd = (abstract_state(q + h * v) - abstract_state(q - h * v)) / (2.0 * h)
    exact = differential(q, a) @ v.ravel()
    # Second-order accurate in h: the relative error is O(h^2 / gap), far below 1e-5.
    np.testing.assert_allclose(fd[:2], exact[:2], rtol=0, atol=1e-6 * length)
    np.testing.assert_allclose(fd[2], exact[2], rtol=0, atol=1e-5 * max(1.0, abs(exact[2])))
    np.testing.assert_allclose(fd[3:], exact[3:], rtol=0, atol=1e-6 * length**2)


@given(ensembles(max_n=25))
@example(  # a small group far from the origin: rounding of q_i - mu dominates
    q=np.array([[16.0, 0.0]] * 6 + [[16.0, 2.5e-3], [16.001875, 0.0]]),
)
def test_control_directions_orthogonal_and_decoupled(q):
    """(37), (38) are mutually orthogonal and d(phi) X^k moves only component k.

    d(phi) X^mu = I (mu only), d(phi) X^theta = (s1 + s2)/(s1 - s2) e_theta,
    d(phi) X^s1 = 4 s1 e_s1, d(phi) X^s2 = 4 s2 e_s2 ([BK04] Section IV-B, (39)).
    """
    assume(shape_ok(q, min_aspect=1e-3, min_gap=1e-3))
    n = len(q)
    a = abstract_state(q)
    s1, s2 = a[3], a[4]
    X = control_directions(q, a)
    basis = np.column_stack([X["mu"], X["theta"], X["s1"], X["s2"]])  # (2N, 5)
    gram = basis.T @ basis
    expected_gram = np.diag([n, n, (n - 1) * (s1 + s2), 4 * (n - 1) * s1, 4 * (n - 1) * s2])
    # Rounding: q_i - mu carries an error of eps |q| (a small group far from the origin),
    # summed over N robots and multiplied by the other factor of each product.
    rounding = 1e2 * np.finfo(float).eps * n * (1.0 + float(np.abs(q).max()))
    scale = float(np.max(np.abs(expected_gram)))
    big = float(np.abs(basis).max())
    np.testing.assert_allclose(gram, expected_gram, rtol=0, atol=1e-9 * scale + rounding * big)
    D = ref_dphi(q, a)
    image = D @ basis  # column k: abstract velocity produced by direction k
    expected = np.diag([1.0, 1.0, (s1 + s2) / (s1 - s2), 4.0 * s1, 4.0 * s2])
    tol = 1e-9 * np.max(np.abs(expected)) + rounding * float(np.abs(D).max()) * max(1.0, big)
    np.testing.assert_allclose(image, expected, rtol=0, atol=tol)


# ----------------------------------------------------------------------------- bounds


@given(ensembles(max_n=60))
def test_spanning_rectangle_bound_21(q):
    """(21): |x_i| <= sqrt((N - 1) s1), |y_i| <= sqrt((N - 1) s2) for any distribution."""
    assume(shape_ok(q, min_aspect=1e-8))
    n = len(q)
    a = abstract_state(q)
    r = (q - a[:2]) @ rotation(a[2])  # (16)
    h1, h2 = math.sqrt((n - 1) * a[3]), math.sqrt((n - 1) * a[4])
    tol = 1e-9 * (h1 + h2)
    assert np.all(np.abs(r[:, 0]) <= h1 + tol)
    assert np.all(np.abs(r[:, 1]) <= h2 + tol)
    assert np.all(region_of(a, "rectangle", n=n).contains(q))


@given(ensembles(max_n=60))
def test_circle_bound_51(q):
    """(51): ||q_i - mu|| <= sqrt((N - 1) s) with s = s1 + s2 of (50)."""
    # A spread whose square underflows (hypothesis found robots 5e-300 apart, s = 0) is
    # the degenerate shape (50) refuses, not a counterexample to (51).
    assume(shape_ok(q, min_aspect=0.0) and np.ptp(q, axis=0).max() > 1e-100)
    n = len(q)
    mu_x, mu_y, s = abstract_state_centroid_spread(q)
    dist = np.linalg.norm(q - [mu_x, mu_y], axis=1)
    assert np.all(dist <= math.sqrt((n - 1) * s) * (1.0 + 1e-12))


def test_bounds_21_51_nearly_attained_by_one_outlier():
    """(21) and (51) are sharp up to sqrt((N - 1)/N): N - 1 robots at one point, one far away.

    With x_1 = L and the others at 0, sum x_i^2 = L^2 N/(N - 1) after centring, so
    |x_1 - mu_x| / sqrt((N - 1) s1) = sqrt((N - 1)/N), the largest ratio possible.
    """
    n = 10
    q = np.zeros((n, 2))
    q[0] = [9.0, 0.0]
    q[1:, 1] = np.linspace(-1e-4, 1e-4, n - 1)  # off the line, Remark 4
    a = abstract_state(q)
    r = (q - a[:2]) @ rotation(a[2])
    sharp = math.sqrt((n - 1) / n)
    assert abs(abs(r[0, 0]) / math.sqrt((n - 1) * a[3]) - sharp) < 1e-6
    mu_x, mu_y, s = abstract_state_centroid_spread(q)
    assert abs(np.linalg.norm(q[0] - [mu_x, mu_y]) / math.sqrt((n - 1) * s) - sharp) < 1e-6


@given(st.integers(3, 50), st.integers(0, 2**32 - 1), states(min_gap=1e-2))
def test_ensemble_with_state_helper_is_exact(n, seed, a):
    """The test helper builds robots with a prescribed abstract state (used by other tests)."""
    q = ensemble_with_state(a, n, np.random.default_rng(seed))
    got = abstract_state(q)
    canonical = controller.nearest_description(got, a)
    scale = a[3] + a[4]
    assert_state_close(canonical, a, scale, rtol=1e-8)
    assert abs(canonical[2] - a[2]) <= 1e-7


# ----------------------------------------------------------------------------- errors


@given(
    st.integers(3, 50),
    st.floats(-math.pi, math.pi),
    st.floats(1e-3, 1e3),
    st.integers(0, 2**32 - 1),
)
def test_collinear_robots_raise_degenerate_shape(n, angle, length, seed):
    """Remark 4: all robots on one line (s2 = 0) raise DegenerateShapeError, not a NaN."""
    t = np.random.default_rng(seed).uniform(-length, length, n)
    t[0], t[1] = -length, length  # at least two distinct points
    q = np.outer(t, [math.cos(angle), math.sin(angle)]) + np.array([3.0, -2.0])
    with pytest.raises(DegenerateShapeError, match=r"one line.*Remark 4"):
        abstract_state(q)


def test_coincident_robots_raise_for_centroid_spread():
    """(50) with all robots at one point (s = 0) raises DegenerateShapeError."""
    with pytest.raises(DegenerateShapeError, match=r"s = 0"):
        abstract_state_centroid_spread(np.ones((5, 2)))


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros((4, 3)), r"q: expected robot positions of shape \(N, 2\), got \(4, 3\)"),
        (np.zeros((1, 2)), r"q: expected at least 2 robots, got 1"),
        (np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 1.0]]), r"q: positions must be finite"),
    ],
)
def test_malformed_positions_are_named(q, message):
    """Malformed robot positions raise ValueError naming the argument, expectation and input."""
    with pytest.raises(ValueError, match=message):
        abstract_state(q)


@pytest.mark.parametrize(
    ("module", "old", "new"),
    [
        ("controller", "abstract_state_3d", "abstract_state_centroid_spread"),
        ("controller", "affine_rate_3d", "affine_rate_centroid_spread"),
        ("controller", "robot_velocities_3d", "robot_velocities_centroid_spread"),
        ("controller.abstraction", "abstract_state_3d", "abstract_state_centroid_spread"),
        ("controller.laws", "affine_rate_3d", "affine_rate_centroid_spread"),
        ("controller.laws", "robot_velocities_3d", "robot_velocities_centroid_spread"),
        ("controller.simulator", "group_step_3d", "group_step_centroid_spread"),
    ],
)
def test_old_3d_names_are_deprecated_aliases_of_the_centroid_spread_names(module, old, new):
    # Issue 12: the (mu, s) abstraction of [BK04] Section VI is planar; the old names
    # stay one release, as the very same function, and warn when looked up.
    mod = importlib.import_module(module)
    with pytest.warns(DeprecationWarning, match=rf"{module}\.{old} is deprecated.*{module}\.{new}"):
        alias = getattr(mod, old)
    assert alias is getattr(mod, new)
    assert old not in mod.__all__ and new in mod.__all__
    with pytest.raises(AttributeError, match="no attribute 'abstract_state_4d'"):
        mod.abstract_state_4d  # noqa: B018
