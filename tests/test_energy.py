"""planner.energy: the closed-form ensemble energy rate against explicit robot sums.

Law (41) of [BK04] sends every robot at u_i; the planner's cost uses
sum_i ||u_i||^2 in closed form from (a, a_dot). Here it is compared with the sum over
an ensemble whose abstract state is exactly a, with controller.robot_velocities, and
(41) is checked to be the minimum-norm solution (12) of d(phi) q' = a_dot.
"""

from __future__ import annotations

import casadi
import numpy as np
import pytest
from conftest import abstract_rates, ensemble_with_state, states
from hypothesis import given
from hypothesis import strategies as st

from controller import abstract_state, differential, robot_velocities
from planner.energy import (
    ENERGY_TERMS,
    energy_rate,
    energy_rate_terms,
    symbolic_energy_rate,
)


def _region_cov(a):
    """Sigma = R(theta) diag(s1, s2) R(theta)^T of (19), the same for every description."""
    c, s = np.cos(a[2]), np.sin(a[2])
    rot = np.array([[c, -s], [s, c]])
    return np.concatenate([a[:2], (rot @ np.diag(a[3:5]) @ rot.T).ravel()])


def _explicit(q, a, a_dot):
    """sum_i ||u_i||^2 with u_i from (41)."""
    u = robot_velocities(q, a, a_dot)
    return float(np.sum(u * u))


@given(
    a=states(max_offset=50.0),
    a_dot=abstract_rates(),
    n=st.integers(3, 200),
    seed=st.integers(0, 2**32 - 1),
    circle=st.booleans(),
)
def test_closed_form_equals_sum_over_robots(a, a_dot, n, seed, circle):
    if circle:
        a = a.copy()
        a[4] = a[3]  # s1 = s2 exactly: the orientation term must vanish, not blow up
    q = ensemble_with_state(a, n, np.random.default_rng(seed))
    explicit = _explicit(q, a, a_dot)
    closed = float(energy_rate(a, a_dot, n))
    assert closed == pytest.approx(explicit, rel=1e-8, abs=1e-10)
    terms = energy_rate_terms(a, a_dot, n)
    assert terms.shape == (len(ENERGY_TERMS),)
    assert np.all(terms >= 0.0)
    assert float(terms.sum()) == pytest.approx(closed, rel=1e-14)
    if circle:
        assert terms[ENERGY_TERMS.index("theta")] == 0.0


@given(
    a=states(min_gap=0.05, max_offset=20.0),
    a_dot=abstract_rates(),
    n=st.integers(3, 40),
    seed=st.integers(0, 2**32 - 1),
    w=st.lists(st.floats(-10.0, 10.0), min_size=80, max_size=80),
)
def test_law_41_is_the_minimum_norm_solution(a, a_dot, n, seed, w):
    q = ensemble_with_state(a, n, np.random.default_rng(seed))
    # (39) in the description of a (any theta + k pi/2 with s swapped gives the same
    # matrix, since H3 flips sign with s1 - s2 and H1, H2 swap); q has phi(q) = a.
    np.testing.assert_allclose(
        _region_cov(abstract_state(q)), _region_cov(a), rtol=1e-8, atol=1e-9 * (1 + a[3] + a[4])
    )
    D = differential(q, a)  # shape (5, 2N)
    u41 = robot_velocities(q, a, a_dot).ravel()
    np.testing.assert_allclose(D @ u41, a_dot, rtol=1e-7, atol=1e-7 * (1 + np.abs(a_dot).max()))
    # (12): the minimum-norm solution d(phi)^T (d(phi) d(phi)^T)^-1 a_dot.
    u12 = np.linalg.lstsq(D, a_dot, rcond=None)[0]
    closed = float(energy_rate(a, a_dot, n))
    assert closed == pytest.approx(float(u12 @ u12), rel=1e-6, abs=1e-9)
    # Any other field with the same d(phi) q' (u41 plus a null-space vector) costs more.
    _, _, vt = np.linalg.svd(D)
    null = vt[5:]  # (2N - 5, 2N), orthonormal rows spanning ker d(phi)
    z = null.T @ np.resize(np.asarray(w), null.shape[0])
    other = u41 + z
    np.testing.assert_allclose(D @ other, a_dot, rtol=1e-6, atol=1e-6 * (1 + np.abs(a_dot).max()))
    assert float(other @ other) >= closed * (1.0 - 1e-9) - 1e-9
    assert float(other @ other) == pytest.approx(closed + float(z @ z), rel=1e-6, abs=1e-8)


def test_vectorised_over_samples_and_symbolic_agree():
    rng = np.random.default_rng(11)
    a = np.column_stack(
        [rng.normal(size=(7, 2)), rng.uniform(-3, 3, 7), rng.uniform(0.1, 3, (7, 2))]
    )
    a[0, 4] = a[0, 3]
    a_dot = rng.normal(size=(7, 5))
    n = 1000
    batch = energy_rate(a, a_dot, n)
    assert batch.shape == (7,)
    x, xd = casadi.SX.sym("a", 5), casadi.SX.sym("a_dot", 5)
    f = casadi.Function("rate", [x, xd], [symbolic_energy_rate(x, xd, n, n - 1)])
    for i in range(7):
        assert batch[i] == pytest.approx(float(energy_rate(a[i], a_dot[i], n)), rel=1e-15)
        assert float(f(a[i], a_dot[i])) == pytest.approx(batch[i], rel=1e-12)


def test_translation_energy_is_n_times_speed_squared():
    a = np.array([1.0, 2.0, 0.3, 2.0, 0.5])
    a_dot = np.array([3.0, -4.0, 0.0, 0.0, 0.0])
    assert float(energy_rate(a, a_dot, 10**6)) == pytest.approx(10**6 * 25.0, rel=1e-15)


def test_malformed_inputs_are_named():
    with pytest.raises(ValueError, match=r"a, a_dot: expected equal shapes"):
        energy_rate(np.ones(5), np.ones(4), 5)
    with pytest.raises(ValueError, match=r"n_robots: expected N >= 2, got 1"):
        energy_rate(np.ones(5), np.ones(5), 1)
