"""Closed-loop tracking of a planned abstract trajectory a^d(t) by law (41) and controller (43).

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

:func:`track` runs the observer loop of [BK04] Fig. 1 (:func:`controller.simulate`) with
the tracking controller (43) against any reference that has ``sample(t) -> (a, a_dot)``
and ``duration`` (the planner's ``Plan`` or an analytic test curve), and returns a
:class:`Rollout`: what was measured, what was asked, the error modulo the symmetry of
(29), and a bounded record of the robots. This module never imports :mod:`planner`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.laws import Gains

__all__ = [
    "Failure",
    "TrackingOptions",
]


def _finite_nonnegative(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    if value < 0.0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")


def _positive_int(name: str, value: object, minimum: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")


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
        if (
            isinstance(self.dt, bool)
            or not isinstance(self.dt, int | float)
            or not (math.isfinite(self.dt) and self.dt > 0.0)
        ):
            raise ValueError(f"simulation.dt: expected a time step > 0 s, got {self.dt!r}")
        if not isinstance(self.gains, Gains):
            raise ValueError(
                f"simulation.gains: expected controller.Gains, got a {type(self.gains).__name__}"
            )
        _finite_nonnegative("simulation.observer_noise", self.observer_noise)
        _finite_nonnegative("simulation.actuation_noise", self.actuation_noise)
        if self.max_speed is not None:
            _finite_nonnegative("simulation.max_speed", self.max_speed)
            if self.max_speed <= 0.0:
                raise ValueError(
                    f"simulation.max_speed: expected a speed > 0 or null, got {self.max_speed!r}"
                )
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
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"simulation.seed: expected an integer >= 0, got {self.seed!r}")
