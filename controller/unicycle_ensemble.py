"""Every unicycle of a run at any time, exactly: its pose at each step and the (v, omega) held.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

Unicycles driven through their control points by law (41) (:mod:`controller.unicycle`)
do not move as one affine map of the group ([BK04] Remark 6 is about the points'
velocities, and each body turns on its own arc), so :class:`controller.Ensemble` does
not hold them. But the simulator holds each unicycle's command (v, omega) over a step
and moves it along the exact arc (:func:`controller.advance_poses`). So every robot's
pose (x_i, y_i, phi_i) at each observation t_k and the (v_ik, omega_ik) it held until
t_(k+1) give it at any t = t_k + tau, tau in [0, t_(k+1) - t_k], by that same arc:

    (x_i, y_i, phi_i)(t) = advance_poses((x_i, y_i, phi_i)(t_k), v_ik, omega_ik, tau),
    (x_i, y_i)'(t) = v_ik (cos phi_i(t), sin phi_i(t)),    phi_i'(t) = omega_ik.

(x_i, y_i) is the body centre; the point law (41) controls is ``lookahead`` l ahead,
p_i = x_i + l (cos phi_i, sin phi_i). Unlike the affine ensemble's O(T + N) numbers
this record is O(N T): 3 numbers of pose per robot and observation and 2 of command per
robot and step, 40 bytes per robot and step; :data:`MAX_RECORD_NUMBERS` caps it
(:func:`record_size_refusal`). A robot that failed ([BK04] Remark 8) at t_f holds
(v, omega) = (0, 0) from then on, so it stands where it stopped.

:meth:`UnicycleEnsemble.from_simulation` checks the record: each step's arc must end
where the simulator's next pose is (every robot, every step), within 1e-9 of the
group's extent; the largest difference is :attr:`UnicycleEnsemble.reconstruction_error`.
It is the kind ``"unicycle"`` of ``ensemble.npz`` (docs/outputs.md);
:func:`controller.load_ensemble` reads either kind.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.ensemble import (
    ENSEMBLE_FORMAT,
    NoExactRecordError,
    _kind_of,
    _read_npz,
    _Timeline,
)
from controller.simulator import Simulation
from controller.unicycle import advance_poses

__all__ = [
    "MAX_RECORD_NUMBERS",
    "UnicycleEnsemble",
    "UnicycleInstants",
    "record_numbers",
    "record_size_refusal",
]

#: Most numbers of a unicycle record (5 per robot and observation, 8 bytes each: 400 MB
#: in memory and on disk); above it the run keeps none and writes no ``ensemble.npz``.
MAX_RECORD_NUMBERS = 50_000_000


def record_numbers(n_robots: int, n_observations: int) -> int:
    """Numbers of the exact record of N unicycles over T observations: 5 N T (about)."""
    return 3 * n_robots * n_observations + 2 * n_robots * max(0, n_observations - 1)


def record_size_refusal(n_robots: int, n_observations: int) -> str | None:
    """Why a run of N unicycles over T observations keeps no exact record, or None if it fits."""
    numbers = record_numbers(n_robots, n_observations)
    if numbers <= MAX_RECORD_NUMBERS:
        return None
    return (
        f"the exact record of {n_robots} unicycles over {n_observations} observations (every "
        f"pose and held (v, omega)) would hold {numbers:.3g} numbers ({8e-6 * numbers:.0f} MB), "
        f"above the cap of {MAX_RECORD_NUMBERS:.3g} ({8e-6 * MAX_RECORD_NUMBERS:.0f} MB); "
        "use fewer robots or a longer simulation.dt"
    )


@dataclass(frozen=True, eq=False)
class UnicycleEnsemble(_Timeline):
    """Every unicycle of a run: poses at the observations and the (v, omega) held between.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Observation times t_k, seconds, increasing; t_0 = 0.
    positions : ndarray, shape (T, N, 2)
        Each robot's body centre (x, y) at t_k, length units (not the control point).
    headings : ndarray, shape (T, N)
        phi at t_k, radians, unwrapped (phi(0) + the integral of omega).
    forward_speeds : ndarray, shape (T - 1, N)
        v held from t_k to t_(k+1), length units per second (after the clip to the limit).
    turn_rates : ndarray, shape (T - 1, N)
        omega held from t_k to t_(k+1), radians per second.
    lookahead : float
        l: the control point is (x, y) + l (cos phi, sin phi).
    failed_robots : ndarray of int, shape (F,)
        Robots that stopped ([BK04] Remark 8), in the order they stopped.
    failed_times : ndarray, shape (F,)
        The observation time at which each stopped, seconds.
    reconstruction_error : float
        Largest distance between a step's arc end and the simulator's next position, over
        every robot and step, length units (NaN when not checked).
    """

    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    headings: NDArray[np.float64]
    forward_speeds: NDArray[np.float64]
    turn_rates: NDArray[np.float64]
    lookahead: float
    failed_robots: NDArray[np.int64]
    failed_times: NDArray[np.float64]
    reconstruction_error: float = math.nan

    #: Robots' model, as :attr:`controller.Simulation.dynamics`.
    dynamics = "unicycle"

    def __post_init__(self) -> None:
        T, N = self.times.shape[0], self.positions.shape[1] if self.positions.ndim == 3 else -1
        checks = {
            "times": (self.times, (T,)),
            "positions": (self.positions, (T, N, 2)),
            "headings": (self.headings, (T, N)),
            "forward_speeds": (self.forward_speeds, (T - 1, N)),
            "turn_rates": (self.turn_rates, (T - 1, N)),
        }
        for name, (value, shape) in checks.items():
            if value.shape != shape:
                raise ValueError(
                    f"UnicycleEnsemble.{name}: expected shape {shape}, got {value.shape}"
                )
        if not (math.isfinite(self.lookahead) and self.lookahead > 0.0):
            raise ValueError(
                f"UnicycleEnsemble.lookahead: expected a distance > 0, got {self.lookahead!r}"
            )
        self._set_stops("UnicycleEnsemble")

    # -- construction ---------------------------------------------------------------

    @classmethod
    def from_simulation(cls, simulation: Simulation) -> UnicycleEnsemble:
        """The record of a unicycle run of ``simulate(..., record_steps=True)``, checked.

        Raises
        ------
        NoExactRecordError
            If the run is not of unicycles or kept no per-step record, or if a step's
            arc ends more than 1e-9 of the group's extent from the simulator's next pose.
        """
        if simulation.dynamics != "unicycle":
            raise NoExactRecordError(
                f"expected a run of unicycles, got {simulation.dynamics} robots "
                "(their exact record is controller.Ensemble)"
            )
        if simulation.step_poses is None:
            raise NoExactRecordError(
                "the run kept no per-step record of its unicycles "
                "(simulate(..., record_steps=True) keeps one)"
            )
        poses, commands = simulation.step_poses, simulation.step_commands
        failed = simulation.failures_applied
        ensemble = cls(
            times=np.array(simulation.times, dtype=float),
            positions=np.array(poses[..., :2]),
            headings=np.array(poses[..., 2]),
            forward_speeds=np.array(commands[:-1, :, 0]),
            turn_rates=np.array(commands[:-1, :, 1]),
            lookahead=float(simulation.lookahead),
            failed_robots=np.array([r for r, _ in failed], dtype=np.int64),
            failed_times=np.array([t for _, t in failed], dtype=float),
        )
        return ensemble._checked_against(
            simulation,
            float(np.ptp(ensemble.positions[0], axis=0).max()),
            lambda error, limit: NoExactRecordError(
                f"the unicycles' arcs end {error:.3g} from the simulated robots "
                f"(more than {limit:.3g})"
            ),
        )

    def _check(self, simulation: Simulation) -> float:
        """Largest distance of each step's arc end to the next pose, and to the run's robots."""
        error = 0.0
        h = np.diff(self.times)
        for k in range(h.size):  # one step of all robots at a time: N numbers in memory
            pose = np.column_stack((self.positions[k], self.headings[k]))
            end = advance_poses(pose, self.forward_speeds[k], self.turn_rates[k], float(h[k]))
            error = max(error, float(np.max(np.abs(end[:, :2] - self.positions[k + 1]))))
        return max(error, self._simulated_error(simulation))

    # -- queries ----------------------------------------------------------------------

    @property
    def n_robots(self) -> int:
        """N, the number of robots at the start."""
        return int(self.positions.shape[1])

    def at(self, t: ArrayLike) -> UnicycleInstants:
        """The record at times t (each time's step found once), ready for any robots."""
        t = np.atleast_1d(self._times(t)).reshape(-1)
        k, tau = self._step_of(t)
        last = t == self.duration
        return UnicycleInstants(self, t, k, np.where(last, 0.0, tau), last)

    def position(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Body centres of robots at times t, shape t.shape + robots.shape + (2,)."""
        shape = np.shape(t) + np.shape(robots) + (2,)
        return self.at(t).position(robots).reshape(shape)

    def velocity(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Body velocities v (cos phi, sin phi), shape t.shape + robots.shape + (2,).

        At t in [t_k, t_(k+1)) under step k's command; at t_final, the end of the last
        step; zero for a stopped robot from its failure time on.
        """
        shape = np.shape(t) + np.shape(robots) + (2,)
        return self.at(t).velocity(robots).reshape(shape)

    def heading(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """phi of robots at times t, radians (unwrapped), shape t.shape + robots.shape."""
        shape = np.shape(t) + np.shape(robots)
        return self.at(t).heading(robots).reshape(shape)

    def velocity_jumps(self, robots: ArrayLike) -> NDArray[np.float64]:
        """How much each robot's velocity jumps at each observation t_1 .. t_(T-2).

        The heading is continuous, so the jump of v (cos phi, sin phi) at t_k is
        |v_k - v_(k-1)|, shape (T - 2, K) for robots of shape (K,).
        """
        r = self._robots(robots).reshape(-1)
        return np.abs(np.diff(self.forward_speeds[:, r], axis=0))

    # -- file -------------------------------------------------------------------------

    def arrays(self) -> dict[str, NDArray]:
        """The arrays of ``ensemble.npz`` of kind "unicycle" by name (see docs/outputs.md)."""
        return {
            "format": np.array(ENSEMBLE_FORMAT),
            "kind": np.array("unicycle"),
            "times": self.times,
            "positions": self.positions,
            "headings": self.headings,
            "forward_speeds": self.forward_speeds,
            "turn_rates": self.turn_rates,
            "lookahead": np.array(self.lookahead),
            "failed_robots": self.failed_robots,
            "failed_times": self.failed_times,
            "reconstruction_error": np.array(self.reconstruction_error),
        }

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> UnicycleEnsemble:
        """Read an ``ensemble.npz`` of kind "unicycle" (one-line ValueError otherwise)."""
        return cls.from_arrays(_read_npz(path), source=str(path))

    @classmethod
    def from_arrays(cls, arrays: dict[str, Any], source: str = "ensemble") -> UnicycleEnsemble:
        """A record from the arrays of :meth:`arrays` (e.g. a loaded npz)."""
        kind = _kind_of(arrays, source)
        if kind != "unicycle":
            raise ValueError(f"{source}: expected a unicycle ensemble, got kind {kind!r}")
        missing = [n for n in _FILE_ARRAYS if n not in arrays]
        if missing:
            raise ValueError(f"{source}: expected an ensemble.npz, missing {', '.join(missing)}")
        try:
            return cls(
                times=np.asarray(arrays["times"], dtype=float),
                positions=np.asarray(arrays["positions"], dtype=float),
                headings=np.asarray(arrays["headings"], dtype=float),
                forward_speeds=np.asarray(arrays["forward_speeds"], dtype=float),
                turn_rates=np.asarray(arrays["turn_rates"], dtype=float),
                lookahead=float(arrays["lookahead"]),
                failed_robots=np.asarray(arrays["failed_robots"], dtype=np.int64),
                failed_times=np.asarray(arrays["failed_times"], dtype=float),
                reconstruction_error=float(arrays["reconstruction_error"]),
            )
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None


_FILE_ARRAYS = (
    "times",
    "positions",
    "headings",
    "forward_speeds",
    "turn_rates",
    "lookahead",
    "failed_robots",
    "failed_times",
    "reconstruction_error",
)


@dataclass(frozen=True, eq=False)
class UnicycleInstants:
    """A :class:`UnicycleEnsemble` at fixed times, for any robots.

    Attributes
    ----------
    ensemble : UnicycleEnsemble
    times : ndarray, shape (S,)
        Seconds.
    steps : ndarray of int, shape (S,)
        The step k each time falls in (t_final: the last).
    since : ndarray, shape (S,)
        tau = t - t_k of each time (0 at t_final, taken from the stored final pose).
    final : ndarray of bool, shape (S,)
        Which times are t_final.
    """

    ensemble: UnicycleEnsemble
    times: NDArray[np.float64]
    steps: NDArray[np.int64]
    since: NDArray[np.float64]
    final: NDArray[np.bool_]

    def commands(self, robots: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(v, omega) the robots hold at each time, each of shape (S,) + robots.shape.

        At t in [t_k, t_(k+1)) step k's; at t_final the last step's; (0, 0) once stopped.
        """
        e = self.ensemble
        r = e._robots(robots)
        k = self.steps.reshape((-1,) + (1,) * r.ndim)
        return e.forward_speeds[k, r], e.turn_rates[k, r]

    def poses(self, robots: ArrayLike) -> NDArray[np.float64]:
        """(x, y, phi) of the robots at each time, shape (S,) + robots.shape + (3,).

        The pose at the step's start moved along its arc (:func:`controller.advance_poses`)
        for tau = t - t_k; x, y the body centre, phi unwrapped.
        """
        e = self.ensemble
        r = e._robots(robots)
        base_step = np.where(self.final, e.times.size - 1, self.steps)
        k = base_step.reshape((-1,) + (1,) * r.ndim)
        x, y = e.positions[k, r, 0], e.positions[k, r, 1]
        v, omega = self.commands(r)
        tau = np.broadcast_to(self.since.reshape(k.shape), v.shape)
        flat = np.column_stack((x.ravel(), y.ravel(), e.headings[k, r].ravel()))
        moved = advance_poses(flat, v.ravel(), omega.ravel(), tau.ravel())
        return moved.reshape((*v.shape, 3))

    def position(self, robots: ArrayLike) -> NDArray[np.float64]:
        """Body centres, shape (S,) + robots.shape + (2,), length units."""
        return self.poses(robots)[..., :2]

    def heading(self, robots: ArrayLike) -> NDArray[np.float64]:
        """phi, shape (S,) + robots.shape, radians (unwrapped)."""
        return self.poses(robots)[..., 2]

    def velocity(self, robots: ArrayLike) -> NDArray[np.float64]:
        """Body velocities v (cos phi, sin phi), shape (S,) + robots.shape + (2,)."""
        phi = self.heading(robots)
        v, _ = self.commands(robots)
        return np.stack((v * np.cos(phi), v * np.sin(phi)), axis=-1)
