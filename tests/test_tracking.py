"""Tests of controller.track: the tracking controller (43) of [BK04] in the closed loop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import ensemble_with_state
from hypothesis import given
from hypothesis import strategies as st

from controller import (
    STATE_NAMES,
    Failure,
    Gains,
    TrackingOptions,
    abstract_state,
    equivalent_descriptions,
    nearest_description,
    track,
)


@dataclass(frozen=True)
class Curve:
    """An analytic reference a^d(t) with its exact derivative; theta unwrapped."""

    duration: float = 4.0
    theta_rate: float = 0.8
    s1_base: float = 2.0

    def sample(self, t):
        w = self.theta_rate
        a = np.array(
            [np.cos(t), 0.5 * t, 0.3 + w * t, self.s1_base + np.sin(t), 1.0 + 0.5 * np.cos(t)]
        )
        a_dot = np.array([-np.sin(t), 0.5, w, np.cos(t), -0.5 * np.sin(t)])
        return a, a_dot


@dataclass(frozen=True)
class Linear:
    """a^d(t) = a0 + v t."""

    a0: tuple[float, ...]
    v: tuple[float, ...]
    duration: float = 4.0

    def sample(self, t):
        return np.asarray(self.a0) + np.asarray(self.v) * t, np.asarray(self.v, dtype=float)


def _robots(a, n=60, seed=0):
    return ensemble_with_state(np.asarray(a, dtype=float), n, np.random.default_rng(seed))


def test_analytic_reference_tracked_within_integration_error():
    # With exact observation the only error left is the integrator's (~1e-9): the step
    # moves the abstract state exactly as commanded and the feed-forward is the mean
    # reference velocity over the step, so e_{k+1} = (I - h K) e_k from e_0 = 0.
    ref = Curve()
    q0 = _robots(ref.sample(0.0)[0])
    for dt in (0.02, 0.01, 0.005):
        r = track(ref, q0, TrackingOptions(dt=dt))
        assert r.integrator == "exact-affine"
        e = np.max(np.abs(r.errors), axis=0)
        assert np.all(e <= 1e-7 * np.array([1.0, 1.0, 1.0, 10.0, 10.0])), e
    assert set(r.max_error()) == set(STATE_NAMES)
    assert r.times[-1] == pytest.approx(ref.duration)


def test_initial_error_decays_at_the_sampled_rate_of_43():
    # Start off the reference: (43) sampled every dt gives e_k = (1 - k_gain dt)^k e_0.
    ref = Curve()
    a0 = ref.sample(0.0)[0] + np.array([0.5, -0.3, 0.0, 0.4, 0.0])
    r = track(ref, _robots(a0), TrackingOptions(dt=0.01))
    k = np.arange(r.times.size)
    expected = np.outer((1.0 - 2.0 * 0.01) ** k, r.errors[0])
    np.testing.assert_allclose(r.errors[:, [0, 1, 3]], expected[:, [0, 1, 3]], atol=1e-7)


def test_observer_noise_is_reported_not_hidden():
    ref = Curve()
    q0 = _robots(ref.sample(0.0)[0], n=200)
    clean = track(ref, q0, TrackingOptions(dt=0.01))
    noisy = track(ref, q0, TrackingOptions(dt=0.01, observer_noise=0.05, seed=3))
    assert max(clean.measurement_error().values()) == 0.0
    assert noisy.measurement_error()["mu_x"] > 1e-3
    assert noisy.max_error()["mu_x"] > clean.max_error()["mu_x"]
    # The errors are of the true positions, not of the noisy measurement.
    true_final = nearest_description(abstract_state(noisy.final_positions), noisy.reference[-1])
    np.testing.assert_allclose(noisy.states[-1], true_final, atol=1e-9)


def test_failure_mid_run_is_dropped_and_the_rest_reach_the_goal():
    goal = np.array([6.0, 2.0, 0.4, 3.0, 1.0])
    start = np.array([0.0, 0.0, 0.4, 3.0, 1.0])
    ref = Linear(tuple(start), tuple((goal - start) / 3.0), duration=3.0)
    q0 = _robots(start, n=40, seed=1)
    options = TrackingOptions(dt=0.01, failures=(Failure(robot=7, time=1.5),), settle_time=4.0)
    r = track(ref, q0, options)
    assert r.failures_applied == ((7, 1.5),)
    assert r.alive_count[0] == 40 and r.alive_count[-1] == 39
    assert r.final_positions.shape == (40, 2)
    rest = np.delete(r.final_positions, 7, axis=0)
    np.testing.assert_allclose(abstract_state(rest), goal, atol=2e-3)
    j = int(np.searchsorted(r.recorded_robots, 7))
    assert not r.alive[-1, j]
    # The jump in the observed state when N drops is corrected, not hidden.
    k = int(np.searchsorted(r.times, 1.5))
    assert np.max(np.abs(r.errors[k])) > np.max(np.abs(r.errors[k - 1]))


@pytest.mark.parametrize("k", [1, 2, 3, -1, 4])
def test_reference_in_an_equivalent_description_is_already_met(k):
    # theta + k pi/2 with s swapped for odd k describes the same group: nothing to do.
    a = np.array([1.0, -2.0, 0.35, 4.0, 1.0])
    q0 = _robots(a)
    ref_state = equivalent_descriptions(a, [k])[0]
    r = track(Linear(tuple(ref_state), (0.0,) * 5, duration=1.0), q0, TrackingOptions(dt=0.01))
    assert np.max(np.abs(r.errors)) < 1e-9
    assert r.max_speed < 1e-8
    np.testing.assert_allclose(r.final_positions, q0, atol=1e-9)


def test_unwrapped_theta_past_pi_is_tracked_smoothly():
    # theta^d goes from 0.3 to 7.8 rad; s1^d - s2^d >= 0.9 keeps the orientation defined.
    ref = Curve(duration=5.0, theta_rate=1.5, s1_base=3.0)
    q0 = _robots(ref.sample(0.0)[0])
    r = track(ref, q0, TrackingOptions(dt=0.01))
    assert np.all(np.isfinite(r.states)) and np.all(np.isfinite(r.positions))
    assert r.reference[-1, 2] > 2 * math.pi
    assert np.max(np.abs(r.errors[:, 2])) < 0.05
    # The state, in its description nearest the reference, never jumps.
    assert np.max(np.abs(np.diff(r.states[:, 2]))) < 3 * 1.5 * 0.01
    assert np.max(np.abs(np.diff(r.states[:, 3:], axis=0))) < 0.05
    step = np.linalg.norm(np.diff(r.positions, axis=0), axis=2)
    assert step.max() < r.max_speed * 0.01 * 1.01


@given(s_hi=st.floats(2.0, 6.0), s_lo=st.floats(0.3, 1.5), theta=st.floats(-3.0, 3.0))
def test_passing_through_s1_equal_s2_is_smooth(s_hi, s_lo, theta):
    # s1^d - s2^d changes sign at t = 1: the orientation is undefined there (Remark 5).
    start = np.array([0.0, 0.0, theta, s_hi, s_lo])
    v = np.array([1.0, 0.0, 0.0, s_lo - s_hi, s_hi - s_lo]) / 2.0
    ref = Linear(tuple(start), tuple(v), duration=2.0)
    q0 = _robots(start, n=30, seed=2)
    r = track(ref, q0, TrackingOptions(dt=0.01))
    assert np.all(np.isfinite(r.states)) and np.all(np.isfinite(r.commanded))
    assert np.max(np.abs(r.errors[:, [0, 1, 3, 4]])) < 0.02 * (1.0 + s_hi)
    step = np.linalg.norm(np.diff(r.positions, axis=0), axis=2)
    assert step.max() <= r.max_speed * 0.01 * 1.05  # speed sampled at step starts
    np.testing.assert_allclose(r.states[-1][3:], r.reference[-1][3:], atol=0.02 * s_hi)


def test_settle_time_holds_the_final_reference():
    ref = Linear((0.0, 0.0, 0.0, 2.0, 1.0), (1.0, 0.0, 0.0, 0.0, 0.0), duration=1.0)
    q0 = _robots(ref.sample(0.0)[0])
    r = track(ref, q0, TrackingOptions(dt=0.01, settle_time=0.5))
    assert r.times[-1] == pytest.approx(1.5)
    held = r.times > 1.0
    np.testing.assert_allclose(r.reference[held, 0], 1.0)
    assert np.all(r.reference_rate[held] == 0.0)
    assert r.final_error()["mu_x"] < 1e-12


def test_gains_are_used():
    a = np.array([0.0, 0.0, 0.2, 2.0, 1.0])
    q0 = _robots(a)
    ref = Linear((1.0, 0.0, 0.2, 2.0, 1.0), (0.0,) * 5, duration=0.5)
    slow = track(ref, q0, TrackingOptions(dt=0.01, gains=Gains(K_mu=((1.0, 0.0), (0.0, 1.0)))))
    fast = track(ref, q0, TrackingOptions(dt=0.01, gains=Gains(K_mu=((4.0, 0.0), (0.0, 4.0)))))
    # (43) with a constant reference, its command held over each step of the exact
    # affine map: mu moves by exactly mu' dt, so e_{k+1} = (1 - k dt) e_k (-> e^{-k t}).
    assert slow.final_error()["mu_x"] == pytest.approx((1 - 0.01) ** 50, rel=1e-9)
    assert fast.final_error()["mu_x"] == pytest.approx((1 - 0.04) ** 50, rel=1e-9)
    assert fast.final_error()["mu_x"] == pytest.approx(math.exp(-2.0), rel=0.05)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": -0.1}, r"simulation.dt: expected a time step > 0 s, got -0.1"),
        ({"observer_noise": -1.0}, r"simulation.observer_noise: expected a finite number >= 0"),
        ({"max_speed": 0.0}, r"simulation.max_speed: expected a speed > 0 or null, got 0.0"),
        ({"record_every": 0}, r"simulation.record_every: expected an integer >= 1, got 0"),
        ({"record_robots": 0}, r"simulation.record_robots: expected an integer >= 1, got 0"),
        ({"seed": -3}, r"simulation.seed: expected an integer >= 0, got -3"),
        ({"gains": 2.0}, r"simulation.gains: expected controller.Gains, got a float"),
        ({"failures": ((1, 2.0),)}, r"simulation.failures\[0\]: expected a Failure"),
        (
            {"failures": (Failure(1, 2.0), Failure(1, 3.0))},
            r"simulation.failures: expected each robot to fail at most once",
        ),
    ],
)
def test_bad_options_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TrackingOptions(**kwargs)


def test_bad_failure_names_the_field():
    with pytest.raises(ValueError, match=r"failures\[\].time: expected a finite number >= 0"):
        Failure(robot=1, time=-1.0)
    with pytest.raises(ValueError, match=r"failures\[\].robot: expected an integer >= 0"):
        Failure(robot=-1, time=1.0)


def test_bad_reference_is_reported():
    @dataclass(frozen=True)
    class Bad:
        duration: float = 1.0

        def sample(self, t):
            return np.zeros(3), np.zeros(3)

    q0 = _robots(np.array([0.0, 0.0, 0.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match=r"reference.sample\(0\): expected two arrays of shape"):
        track(Bad(), q0, TrackingOptions(dt=0.1))
    with pytest.raises(ValueError, match=r"reference.duration: expected a duration > 0 s"):
        track(Bad(duration=0.0), q0)
