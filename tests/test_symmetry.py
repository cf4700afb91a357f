"""The symmetry of the description (theta, s1, s2) and the singular shapes of [BK04].

(theta, s1, s2), (theta + pi/2, s2, s1) and (theta + pi, s1, s2) are one group region
and one covariance (19); law (41) must not care which one it is handed (with a_dot
redescribed the same way). At s1 = s2 the orientation is undefined (Remark 5); at
s1 = 0 or s2 = 0 the abstraction is not a submersion (Remark 4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import abstract_rates, ensemble_with_state, rotation, states
from hypothesis import given
from hypothesis import strategies as st

from controller import (
    INDEX,
    AbstractState,
    DegenerateShapeError,
    Gains,
    abstract_state,
    differential,
    equivalent_descriptions,
    nearest_description,
    region_of,
    robot_velocities,
    tracking_control,
)


def sigma_of(a: np.ndarray) -> np.ndarray:
    """Sigma = R(theta) diag(s1, s2) R(theta)^T, [BK04] (19)."""
    R = rotation(a[INDEX["theta"]])
    return R @ np.diag([a[INDEX["s1"]], a[INDEX["s2"]]]) @ R.T


def redescribe_rate(a_dot: np.ndarray, k: int) -> np.ndarray:
    """a_dot in the description theta + k pi/2: s1', s2' swapped for odd k, theta' kept."""
    out = a_dot.copy()
    if k % 2:
        out[3], out[4] = a_dot[4], a_dot[3]
    return out


@given(states(), st.integers(-6, 6))
def test_equivalent_descriptions_same_covariance(a, k):
    """(19): all quarter-turn descriptions give the same Sigma."""
    b = equivalent_descriptions(a, [k])[0]
    scale = a[3] + a[4]
    np.testing.assert_allclose(sigma_of(b), sigma_of(a), rtol=0, atol=1e-12 * scale)
    assert b[INDEX["theta"]] == pytest.approx(a[INDEX["theta"]] + k * math.pi / 2, abs=1e-12)


@given(
    states(max_offset=20.0),
    st.integers(-4, 4),
    st.sampled_from(["rectangle", "ellipse"]),
    st.integers(0, 2**32 - 1),
)
def test_equivalent_descriptions_same_region(a, k, kind, seed):
    """(21), (22): the region of each description is the same set (contains, support, area)."""
    b = equivalent_descriptions(a, [k])[0]
    ra = region_of(a, kind, n=10, p=0.99, radius=0.3)
    rb = region_of(b, kind, n=10, p=0.99, radius=0.3)
    rng = np.random.default_rng(seed)
    spread = 3.0 * math.sqrt(9.0 * max(a[3], a[4]))
    points = a[:2] + rng.uniform(-spread, spread, size=(400, 2))
    inside_a, inside_b = ra.contains(points), rb.contains(points)
    # points on the boundary to rounding may differ; none here is that close by chance
    assert np.array_equal(inside_a, inside_b)
    directions = rng.standard_normal((50, 2))
    np.testing.assert_allclose(
        ra.support(directions), rb.support(directions), rtol=1e-12, atol=1e-9 * spread
    )
    pa, pb = ra.polygon(), rb.polygon()
    assert pa.symmetric_difference(pb).area <= 1e-2 * pa.area


@given(st.integers(3, 30), st.integers(0, 2**32 - 1), states(min_gap=1e-2), abstract_rates())
def test_law41_same_velocities_in_every_description(n, seed, a, a_dot):
    """(41) gives the same u_i for (theta, s1, s2), (theta + pi/2, s2, s1), theta + pi."""
    q = ensemble_with_state(a, n, np.random.default_rng(seed))
    u = robot_velocities(q, a, a_dot)
    scale = 1.0 + np.abs(u).max()
    for k in (1, 2, 3, -1):
        b = equivalent_descriptions(a, [k])[0]
        v = robot_velocities(q, b, redescribe_rate(a_dot, k))
        np.testing.assert_allclose(v, u, rtol=0, atol=1e-10 * scale)


@given(states(min_gap=0.05), st.integers(-5, 5), st.floats(-0.3, 0.3), st.floats(0.9, 1.1))
def test_nearest_description_picks_the_matching_one(a, k, dtheta, ds):
    """A reference near description k of a (theta within 0.3 rad, s within 10 %) selects k."""
    target = equivalent_descriptions(a, [k])[0]
    reference = target.copy()
    reference[INDEX["theta"]] += dtheta
    reference[3:] *= ds
    got = nearest_description(a, reference)
    np.testing.assert_allclose(got, target, rtol=0, atol=1e-12 * (1 + np.abs(target).max()))


@pytest.mark.parametrize("reference_gap", [0.05, 0.0])
def test_nearest_description_continuous_through_circle(reference_gap):
    """Remark 5: a shape passing through s1 = s2 is redescribed continuously.

    The true group has theta = 0.3 and s1 - s2 = 2 lam; measured canonically
    (s1 >= s2), its theta jumps by pi/2 at lam = 0. The description nearest a fixed
    reference must follow the shape without a jump in s1, s2. (Far from the circle,
    near lam = -0.087 for the reference (0.3, 1.05, 0.95), the quarter-turned
    description becomes nearer: that cut is a tie between two regions, not s1 = s2.)
    """
    rng = np.random.default_rng(7)
    reference = np.array([0.0, 0.0, 0.3, 1.0 + reference_gap, 1.0 - reference_gap])
    previous = None
    for lam in np.linspace(-0.04, 0.04, 161):
        truth = np.array([0.0, 0.0, 0.3, 1.0 + lam, 1.0 - lam])
        if abs(lam) < 1e-12:
            truth[3] += 1e-9  # a robot ensemble needs some orientation to be built
        q = ensemble_with_state(truth, 12, rng)
        measured = abstract_state(q)
        got = nearest_description(measured, reference)
        if previous is not None:
            assert np.all(np.abs(got[3:] - previous[3:]) <= 2e-3 + 1e-9)
            if reference_gap > 0 and abs(lam) > 1e-3:
                # with a reference orientation the description keeps theta near 0.3
                assert abs(got[2] - 0.3) < 1e-6
        previous = got


def test_tracking_control_never_commands_a_jump_of_pi():
    """(43) against an unwrapped reference theta^d(t) = 1.3 t over three turns.

    The measured theta lives in (-pi/2, pi/2] and wraps six times; the commanded
    theta' must stay k_theta (theta^d - theta) + theta^d' with the true (small) error.
    """
    gains = Gains()
    rng = np.random.default_rng(3)
    offset = 0.01  # the group lags the reference by 0.01 rad
    for t in np.linspace(0.0, 3 * 2 * math.pi / 1.3, 997):
        ref = np.array([1.0, 2.0, 1.3 * t, 4.0, 1.0])
        ref_dot = np.array([0.0, 0.0, 1.3, 0.0, 0.0])
        truth = ref.copy()
        truth[2] -= offset
        q = ensemble_with_state(truth, 8, rng)
        described, a_dot = tracking_control(abstract_state(q), ref, ref_dot, gains)
        assert a_dot[2] == pytest.approx(1.3 + gains.k_theta * offset, abs=1e-7)
        np.testing.assert_allclose(a_dot[3:], 0.0, atol=1e-7)
        assert abs(described[2] - truth[2]) < 1e-7


def test_tracking_control_reference_with_swapped_shape():
    """A planned reference with s1 < s2 (theta off by pi/2) is the same region: no command."""
    a = np.array([0.0, 0.0, 0.2, 5.0, 1.0])
    reference = np.array([0.0, 0.0, 0.2 + math.pi / 2 + 2 * math.pi, 1.0, 5.0])
    described, a_dot = tracking_control(a, reference, np.zeros(5), Gains())
    np.testing.assert_allclose(a_dot, 0.0, atol=1e-12)
    np.testing.assert_allclose(described, reference, atol=1e-12)


@given(st.integers(3, 30), st.integers(0, 2**32 - 1), abstract_rates(scale=1e3))
def test_law41_at_s1_equal_s2_is_finite_and_ignores_theta_rate(n, seed, a_dot):
    """Remark 5: at s1 = s2 the theta term of (41) has the factor (s1 - s2)/(s1 + s2) = 0."""
    a = np.array([1.0, -2.0, 0.7, 3.0, 3.0])
    q = ensemble_with_state(a + np.array([0, 0, 0, 1e-9, 0]), n, np.random.default_rng(seed))
    u = robot_velocities(q, a, a_dot)
    assert np.all(np.isfinite(u))
    no_turn = a_dot.copy()
    no_turn[2] = 0.0
    np.testing.assert_array_equal(u, robot_velocities(q, a, no_turn))


def test_circle_of_robots_has_finite_state():
    """A regular polygon (s1 = s2 to rounding) gives a finite state, no NaN anywhere in (41)."""
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    q = np.column_stack([np.cos(angles), np.sin(angles)]) * 2.0 + [5.0, 5.0]
    a = abstract_state(q)
    assert np.all(np.isfinite(a))
    assert a[3] == pytest.approx(a[4], rel=1e-12)
    u = robot_velocities(q, a, np.array([1.0, 0.0, 5.0, 1.0, -1.0]))
    assert np.all(np.isfinite(u))


def test_differential_at_circle_raises_clearly():
    """(33), (39): d(theta) has 1/(s1 - s2); at s1 = s2 differential raises, naming Remark 5."""
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    q = np.column_stack([np.cos(angles), np.sin(angles)])
    with pytest.raises(DegenerateShapeError, match=r"s1 = s2.*Remark 5"):
        differential(q)


@pytest.mark.parametrize("width", [0.0, 1e-14])
def test_collinear_group_raises_remark_4(width):
    """Robots on a line (or within 1e-14 of one) raise DegenerateShapeError naming Remark 4."""
    x = np.linspace(-3.0, 3.0, 9)
    q = np.column_stack([x, 0.5 * x + width * np.cos(7 * x)])
    with pytest.raises(DegenerateShapeError, match=r"all 9 robots lie on one line.*Remark 4"):
        abstract_state(q)


@pytest.mark.parametrize("field", ["s1", "s2"])
def test_abstract_state_rejects_zero_variance(field):
    """AbstractState validates s1, s2 > 0 (Remark 4) with the field named."""
    values = {"mu_x": 0.0, "mu_y": 0.0, "theta": 0.0, "s1": 1.0, "s2": 1.0, field: 0.0}
    with pytest.raises(DegenerateShapeError, match=rf"AbstractState.{field}: expected a variance"):
        AbstractState(**values)


@pytest.mark.parametrize("offset", [np.pi / 2, np.pi / 4, -np.pi / 2, 3 * np.pi / 4])
@pytest.mark.parametrize("ratio", [0.25, 0.9, 1.0])
def test_description_never_flips_along_a_run(offset, ratio):
    """(42) from a group rotated off its goal: the description handed to law (41)
    changes continuously from step to step (no jump of pi/2 or pi in theta, no swap
    of s1 and s2 while they differ), and the group still converges."""
    from conftest import ensemble_with_state

    from controller import Gains, simulate, stabilizing_policy

    goal = np.array([0.0, 0.0, 0.0, 4.0, 4.0 * ratio])
    a0 = goal + np.array([1.0, -1.0, offset, 0.0, 0.0])
    q0 = ensemble_with_state(a0, 50, np.random.default_rng(1))
    sim = simulate(q0, stabilizing_policy(goal, Gains()), 6.0, dt=0.01)
    steps = np.abs(np.diff(sim.described, axis=0))
    if ratio < 1.0:  # at s1 = s2 theta carries no information (Remark 5)
        assert steps[:, 2].max() < 0.1  # theta moves by at most k_theta * |error| * dt
    assert steps[:, 3:].max() < 0.1 * 4.0
    assert np.all(np.isfinite(sim.commanded))
    final = sim.exact[-1]

    # Same region as the goal (compare covariances; theta is free when s1 = s2).
    def sigma(x):
        c, s = np.cos(x[2]), np.sin(x[2])
        R = np.array([[c, -s], [s, c]])
        return R @ np.diag(x[3:]) @ R.T

    np.testing.assert_allclose(sigma(final), sigma(goal), atol=1e-3)
    np.testing.assert_allclose(final[:2], goal[:2], atol=1e-4)


def test_nearest_description_keeps_the_previous_one_at_a_tie():
    """A round group (s1 = s2) a quarter of pi/2 off an elongated reference: theta + 0 and
    theta - pi/2 are equally near the reference, so the choice must follow ``previous``
    (hysteresis) rather than rounding; a clearly better description still wins."""
    from controller import HYSTERESIS, nearest_description

    reference = np.array([0.0, 0.0, 0.0, 4.0, 1.0])
    a = np.array([0.0, 0.0, np.pi / 4, 2.5, 2.5])
    plus, minus = a.copy(), a.copy()
    minus[2] -= np.pi / 2
    for previous in (plus, minus):
        np.testing.assert_allclose(nearest_description(a, reference, previous), previous)
    # Far from a tie the reference decides, whatever the previous description was.
    b = np.array([0.0, 0.0, 0.05, 4.0, 1.0])
    swapped = np.array([0.0, 0.0, 0.05 + np.pi / 2, 1.0, 4.0])
    np.testing.assert_allclose(nearest_description(b, reference, swapped), b)
    assert HYSTERESIS > 0.0
