"""Closed-loop tracking of a planned abstract trajectory a^d(t) by law (41) and controller (43).

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

:func:`track` runs the observer loop of [BK04] Fig. 1 (:func:`controller.simulate`) with
the tracking controller (43) against any reference that has ``sample(t) -> (a, a_dot)``
and ``duration`` (the planner's ``Plan`` or an analytic test curve); the controller is a
:class:`controller.Tracker`, the object a user's own loop steps by hand, so the batch
run and the user's loop are one implementation. It returns a
:class:`Rollout`: the :class:`controller.Simulation` of the run (what was measured and
commanded, a bounded record of the robots) plus what was asked and the error modulo
the symmetry of (29). This module never imports :mod:`planner`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import validation
from controller._shapes import require_shape
from controller.laws import Gains
from controller.simulator import Monitor, Simulation, simulate
from controller.state import STATE_DIM, STATE_NAMES, nearest_description
from controller.tracker import Tracker
from controller.unicycle import SingleIntegrator, Unicycle

__all__ = [
    "Failure",
    "Reference",
    "Rollout",
    "TrackingOptions",
    "track",
]


def _finite_nonnegative(name: str, value: object) -> None:
    validation.nonnegative(value, name)


def _positive_int(name: str, value: object, minimum: int = 1) -> None:
    validation.integer(value, name, minimum)


@dataclass(frozen=True)
class Failure:
    """One robot that breaks down and stops, [BK04] Remark 8.

    From the first observation at or after ``time`` the robot stands still where it
    is, and the observer no longer counts it: the abstract state is phi of the robots
    still working, and law (41) runs with N <- N - 1.

    Attributes
    ----------
    robot : int
        Index of the robot in the initial positions, 0 <= robot < N.
    time : float
        When it fails, in seconds from the start of the run, >= 0.
    """

    robot: int
    time: float

    __pydantic_config__ = {"extra": "forbid"}  # noqa: RUF012  (read by pydantic)

    def __post_init__(self) -> None:
        _positive_int("failures[].robot", self.robot, minimum=0)
        _finite_nonnegative("failures[].time", self.time)
        object.__setattr__(self, "time", float(self.time))


@dataclass(frozen=True)
class TrackingOptions:
    """How the closed loop is simulated: the scenario key ``simulation:``.

    Attributes
    ----------
    dt : float
        Observer period and integration step, in seconds, > 0. Default 0.01.
    gains : Gains
        K_mu, k_theta, k_s1, k_s2 of the tracking controller (43), in 1/s.
        Default K_mu = 2 I, k = 2 (the values of [BK04] Section VII).
    observer_noise : float
        Standard deviation of the observer's measurement of each robot position, in
        length units, >= 0; drawn independently per robot, per axis and per
        observation. Default 0 (exact observation).
    actuation_noise : float
        Standard deviation of an error added to each robot's commanded velocity, in
        length units per second, >= 0; drawn per robot, per axis, held over one step.
        Default 0.
    max_speed : float or None
        Saturation of each robot's speed ||u_i||, in length units per second, > 0.
        None (default) means no saturation. The rollout reports whether it bound.
    failures : tuple of Failure
        Robots that stop during the run ([BK04] Remark 8). Default none.
    settle_time : float
        Time after the reference's duration during which the final reference state is
        held (a_dot^d = 0), in seconds, >= 0. Default 0.
    record_every : int
        Store robot positions every this many steps, >= 1. Default 1. The abstract
        state is stored at every step regardless.
    record_robots : int or None
        How many robots to store positions of, >= 1: a fixed random subset (drawn
        from ``seed``) when N is larger, so memory stays bounded at N = 10^6.
        None stores all of them. Default 1000.
    seed : int
        Seed of the random generator for the noises and the recorded subset. Default 0.
    """

    dt: float = 0.01
    gains: Gains = field(default_factory=Gains)
    observer_noise: float = 0.0
    actuation_noise: float = 0.0
    max_speed: float | None = None
    failures: tuple[Failure, ...] = ()
    settle_time: float = 0.0
    record_every: int = 1
    record_robots: int | None = 1000
    seed: int = 0

    __pydantic_config__ = {"extra": "forbid"}  # noqa: RUF012  (read by pydantic)

    def __post_init__(self) -> None:
        validation.positive(self.dt, "simulation.dt", "a time step > 0 s")
        if not isinstance(self.gains, Gains):
            raise ValueError(
                f"simulation.gains: expected controller.Gains, got a {type(self.gains).__name__}"
            )
        _finite_nonnegative("simulation.observer_noise", self.observer_noise)
        _finite_nonnegative("simulation.actuation_noise", self.actuation_noise)
        if self.max_speed is not None:
            _finite_nonnegative("simulation.max_speed", self.max_speed)
            validation.positive(self.max_speed, "simulation.max_speed", "a speed > 0 or null")
        failures = tuple(self.failures)
        for k, failure in enumerate(failures):
            if not isinstance(failure, Failure):
                raise ValueError(
                    f"simulation.failures[{k}]: expected a Failure(robot, time), "
                    f"got a {type(failure).__name__}"
                )
        robots = [f.robot for f in failures]
        if len(set(robots)) != len(robots):
            raise ValueError(
                "simulation.failures: expected each robot to fail at most once, "
                f"got robots {robots}"
            )
        object.__setattr__(self, "failures", failures)
        _finite_nonnegative("simulation.settle_time", self.settle_time)
        _positive_int("simulation.record_every", self.record_every)
        if self.record_robots is not None:
            _positive_int("simulation.record_robots", self.record_robots)
        validation.integer(self.seed, "simulation.seed", 0)


class Reference(Protocol):
    """What :func:`track` follows: the planner's ``Plan`` or any analytic curve."""

    @property
    def duration(self) -> float:
        """Length of the reference in seconds."""
        ...

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(a^d(t), a^d'(t)), arrays of shape (5,), for 0 <= t <= duration."""
        ...


@dataclass(frozen=True)
class Rollout(Simulation):
    """A closed-loop run of law (41) with the tracking controller (43) of [BK04].

    A :class:`controller.Simulation` (every field of it: ``times``, ``observed``,
    ``exact``, ``described``, ``commanded``, ``alive_count``, the recorded robots,
    ``max_speed``, ``integrator``, ...) plus what tracking adds: the reference, the
    state compared with it, and the error. ``described`` is what law (41) used, the
    measured state (with the observer's noise) in the description nearest the
    reference. ``states`` and ``errors`` are in the description nearest the reference
    (modulo the symmetry theta + k pi/2, s1 and s2 swapped for odd k, of (29)), so that
    a reference with an unwrapped theta or s1 < s2 compares without jumps.

    Attributes
    ----------
    states : ndarray, shape (m, 5)
        ``exact`` (phi of the working robots' true positions), nearest description.
    reference : ndarray, shape (m, 5)
        a^d(t) (held at a^d(duration) during the settle time).
    reference_rate : ndarray, shape (m, 5)
        a^d'(t) (zero during the settle time).
    errors : ndarray, shape (m, 5)
        states - reference, per abstract variable, in the units of each
        (length, radians, length^2).
    duration : float
        Duration of the reference, seconds; ``times`` runs from 0 to
        duration + settle_time.
    settle_time : float
        Time the final reference was held after it, seconds.
    """

    states: NDArray[np.float64]
    reference: NDArray[np.float64]
    reference_rate: NDArray[np.float64]
    errors: NDArray[np.float64]
    duration: float
    settle_time: float

    def __post_init__(self) -> None:
        super().__post_init__()
        m = self.times.shape[0]
        for name in ("states", "described", "reference", "reference_rate", "commanded", "errors"):
            require_shape("Rollout", name, getattr(self, name), (m, STATE_DIM))

    @property
    def saturated(self) -> bool:
        """Whether the ``max_speed`` saturation ever clipped a robot."""
        return self.saturated_steps > 0

    def max_error(self) -> dict[str, float]:
        """Largest |error| over the run, per abstract variable (names of STATE_NAMES)."""
        return dict(zip(STATE_NAMES, np.max(np.abs(self.errors), axis=0).tolist(), strict=True))

    def final_error(self) -> dict[str, float]:
        """|error| at the last observation, per abstract variable."""
        return dict(zip(STATE_NAMES, np.abs(self.errors[-1]).tolist(), strict=True))

    def measurement_error(self) -> dict[str, float]:
        """Largest |described - true| per abstract variable: the observer noise's effect."""
        diff = np.abs(self.described - self.states)
        return dict(zip(STATE_NAMES, np.max(diff, axis=0).tolist(), strict=True))


def track(
    reference: Reference,
    robots: ArrayLike,
    options: TrackingOptions | None = None,
    *,
    monitor: Monitor | None = None,
    monitor_every: int | None = None,
    progress: bool | None = None,
    integrator: Literal["auto", "euler"] = "auto",
    dynamics: Unicycle | None = None,
    record_steps: bool = False,
) -> Rollout:
    """Track a^d(t) with robots under law (41) and the tracking controller (43) of [BK04].

    (43): mu' = K_mu (mu^d - mu) + mu^d', theta' = k_theta (theta^d - theta) + theta^d',
    s_k' = k_sk (s_k^d - s_k) + s_k^d', through :func:`controller.tracking_control`,
    which first redescribes the measured state nearest the reference (theta + k pi/2,
    s swapped), so an unwrapped theta, s1 < s2 or s1 - s2 changing sign never makes
    the loop chase a jump. The run covers [0, duration], then holds the final
    reference for ``options.settle_time``. The loop is :func:`controller.simulate`
    (exact affine step unless actuation noise or saturation is on).

    Parameters
    ----------
    reference : Reference
        ``sample(t) -> (a^d, a^d')`` of shape (5,) each, and ``duration`` in seconds.
    robots : array_like, shape (N, 2), or (N, 3) for unicycles
        Initial positions, N >= 3; unicycles: poses (x, y, phi) of the bodies.
    options : TrackingOptions, optional
        Step, gains, noises, saturation, failures, recording; defaults if omitted.
    monitor, monitor_every : optional
        Passed to :func:`controller.simulate`: a callback that sees every working
        robot every ``monitor_every`` steps.
    progress : bool or None
        Progress bar; None decides automatically.
    integrator : {"auto", "euler"}
        Passed to :func:`controller.simulate`: "auto" steps exactly where it can,
        "euler" holds each robot's velocity over the step (what a loop of
        :meth:`controller.Tracker.step` with q <- q + dt u does).
    dynamics : Unicycle or None
        None for single integrators (saturated at ``options.max_speed``); a
        :class:`controller.Unicycle` for unicycles, tracked through their control
        points and limited by its own ``max_speed`` and ``max_turn_rate``
        (``options.max_speed`` is then not used).
    record_steps : bool
        Passed to :func:`controller.simulate`: unicycles keep every robot's pose at
        every observation and the (v, omega) held over each step.

    Returns
    -------
    Rollout
    """
    options = TrackingOptions() if options is None else options
    if not isinstance(options, TrackingOptions):
        raise ValueError(
            f"options: expected controller.TrackingOptions, got a {type(options).__name__}"
        )
    duration = float(reference.duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"reference.duration: expected a duration > 0 s, got {duration!r}")
    # The controller of the loop is the one a user steps by hand (controller.Tracker):
    # simulate calls its (43) once per observation and applies (41) in blocks.
    unicycle = dynamics if isinstance(dynamics, Unicycle) else None
    tracker = Tracker(
        reference,
        options.gains,
        dynamics=unicycle or SingleIntegrator(options.max_speed),
        dt=options.dt,
        settle_time=options.settle_time,
        keep_history=True,
    )
    sim = simulate(
        robots,
        tracker,
        tracker.end_time,
        dt=options.dt,
        integrator=integrator,
        failures=options.failures,
        observer_noise=options.observer_noise,
        actuation_noise=options.actuation_noise,
        max_speed=None if unicycle else options.max_speed,
        record_every=options.record_every,
        record_robots=options.record_robots,
        rng=np.random.default_rng(options.seed),
        monitor=monitor,
        monitor_every=monitor_every,
        progress=progress,
        dynamics=unicycle,
        record_steps=record_steps,
    )
    reference_states = np.array([a_ref for a_ref, _ in tracker.history])
    reference_rates = np.array([a_ref_dot for _, a_ref_dot in tracker.history])
    states = np.array(
        [nearest_description(a, r) for a, r in zip(sim.exact, reference_states, strict=True)]
    )
    return Rollout(
        **{f.name: getattr(sim, f.name) for f in fields(Simulation)},
        states=states,
        reference=reference_states,
        reference_rate=reference_rates,
        errors=states - reference_states,
        duration=duration,
        settle_time=float(options.settle_time),
    )
