"""Every robot of a run at any time from O(T + N) numbers: q_i(t) = d(t) + A(t) q_i(0).

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

Under law (41) (and (53)) every robot's velocity is u_i = mu' + M (q_i - mu) with one
matrix M for the whole group, so the group moves by one affine map ([BK04] Remark 6):

    q_i(t) = d(t) + A(t) q_i(0),    A' = M A,    d' = mu' + M (d - mu),    A(0) = I, d(0) = 0.

The simulator's exact step applies the map [E_k | b_k] of each step to every working
robot (:attr:`controller.Simulation.step_maps`); composing them,

    A(t_{k+1}) = E_k A(t_k),    d(t_{k+1}) = E_k d(t_k) + b_k,

gives every robot at every step from the start positions: the whole ensemble is the
T maps plus the N starts, O(T + N) numbers for any N. Inside step k, at t = t_k + tau,
the robots follow the same flow the simulator integrated over the whole step (the
broadcast state flowing along the command, a(tau) = a_k + a_k' tau):

    q_i(t) = mu_k + mu_k' tau + E_k(tau) (q_i(t_k) - mu_k),
    u_i(t) = mu_k' + M(a_k + a_k' tau, a_k') (q_i(t) - mu_k - mu_k' tau),

with E_k(tau) from :func:`controller.group_step` (or its closed form for (53)) and M the
rate of :func:`controller.affine_rate`. A robot that failed ([BK04] Remark 8) at t_f
stands at q_i(t_f) from then on, with zero velocity.

Exactness is checked, not assumed: :meth:`Ensemble.from_simulation` refuses a run
with a per-robot Euler step (actuation noise, speed saturation, a law without an
affine rate: the robots no longer share one map) and compares the reconstruction
with the simulated robots (every robot at t_final, the recorded ones at every record
time), keeping the largest difference in :attr:`Ensemble.reconstruction_error`.

The file ``ensemble.npz`` (:meth:`Ensemble.save`, :meth:`Ensemble.load`) holds the
arrays of :class:`Ensemble` under the same names; docs/outputs.md documents it.
Unicycles are not one affine map; their exact record is the file's second kind,
:class:`controller.UnicycleEnsemble`; :mod:`controller.exact_record` builds the record
a run has and reads either kind.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.laws import affine_rate_components
from controller.simulator import _FLOW_SUBSTEP, Simulation, group_step
from controller.state import MU, S1, S2, S_3D, STATE_DIM, THETA

__all__ = [
    "ENSEMBLE_FORMAT",
    "Ensemble",
    "Instants",
    "NoExactRecordError",
    "NotAffineError",
]

#: Version of the ``ensemble.npz`` layout: 2 has a ``kind`` ("affine" for
#: :class:`Ensemble`, "unicycle" for :class:`controller.UnicycleEnsemble`); 1 (affine
#: only, no ``kind``) is still read.
ENSEMBLE_FORMAT = 2

#: The laws an ensemble can follow, by the dimension of the abstract state they command.
_LAWS = {STATE_DIM: "41", 3: "53"}

#: Reconstruction error accepted by :meth:`Ensemble.from_simulation`, relative to the
#: extent of the group (round-off of composing T maps is ~1e-15 T).
_RELATIVE_TOLERANCE = 1e-9


class NoExactRecordError(ValueError):
    """No exact record of every robot of the run exists (or it would be too large)."""


class NotAffineError(NoExactRecordError):
    """The run's robots do not follow one affine map, so no exact ensemble exists."""


class _Timeline:
    """What both exact records share: observation times, failures, checks of robots and times.

    A subclass (:class:`Ensemble`, :class:`controller.UnicycleEnsemble`) has ``times``
    (T,), ``failed_robots`` and ``failed_times`` (F,), and an ``n_robots`` property; its
    ``__post_init__`` calls :meth:`_set_stops`.
    """

    times: NDArray[np.float64]
    failed_robots: NDArray[np.int64]
    failed_times: NDArray[np.float64]
    n_robots: int

    def _set_stops(self, owner: str) -> None:
        """Check the times and failures; keep each robot's stop time (inf: never)."""
        T, N = self.times.shape[0], self.n_robots
        if self.failed_times.shape != self.failed_robots.shape:
            raise ValueError(
                f"{owner}.failed_times: expected shape {self.failed_robots.shape}, got "
                f"{self.failed_times.shape}"
            )
        if T < 2 or not np.all(np.diff(self.times) > 0.0):
            raise ValueError(f"{owner}.times: expected at least two increasing times")
        if self.failed_robots.size and not (
            0 <= int(self.failed_robots.min()) and int(self.failed_robots.max()) < N
        ):
            raise ValueError(f"{owner}.failed_robots: expected robots in 0 .. {N - 1}")
        stop = np.full(N, np.inf)
        stop[self.failed_robots] = self.failed_times
        stop.flags.writeable = False
        object.__setattr__(self, "_stop", stop)

    @property
    def duration(self) -> float:
        """t_final, seconds."""
        return float(self.times[-1])

    @property
    def stop_times(self) -> NDArray[np.float64]:
        """When each robot stopped, seconds, shape (N,); inf for those that never did."""
        return self._stop

    def _robots(self, robots: ArrayLike) -> NDArray[np.int64]:
        r = np.asarray(robots)
        if r.dtype == bool or not np.issubdtype(r.dtype, np.integer):
            raise ValueError(f"robots: expected robot indices (integers), got dtype {r.dtype}")
        if r.size and not (int(r.min()) >= 0 and int(r.max()) < self.n_robots):
            raise ValueError(
                f"robots: expected indices in 0 .. {self.n_robots - 1}, got "
                f"{int(r.min())} .. {int(r.max())}"
            )
        return r.astype(np.int64)

    def _times(self, t: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(t, dtype=float)
        if t.size and not (np.all(np.isfinite(t)) and t.min() >= 0.0 and t.max() <= self.duration):
            raise ValueError(
                f"t: expected times in [0, {self.duration:.6g}] s, got "
                f"{float(np.nanmin(t)):.6g} .. {float(np.nanmax(t)):.6g}"
            )
        return t

    def _step_of(self, t: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(step k, tau = t - t_k) of each time; t_final belongs to the last step (tau = h)."""
        k = np.searchsorted(self.times, t, side="right") - 1
        k = np.clip(k, 0, self.times.size - 2)
        return k, t - self.times[k]

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write ``ensemble.npz`` (uncompressed; no pickled objects) to ``path``: the
        subclass's ``arrays()``."""
        with open(path, "wb") as fh:
            np.savez(fh, **self.arrays())

    def _checked_against(self, simulation: Simulation, extent: float, refusal: Any) -> Any:
        """``self`` with its ``reconstruction_error`` against ``simulation`` (``_check``),
        or ``refusal(error, limit)`` raised when it exceeds the round-off of the group's
        ``extent``."""
        error = self._check(simulation)
        limit = _RELATIVE_TOLERANCE * max(1.0, extent)
        if not error <= limit:
            raise refusal(error, limit)
        object.__setattr__(self, "reconstruction_error", error)
        return self

    def _simulated_error(self, simulation: Simulation) -> float:
        """Largest distance to the simulated robots: all at t_final, the recorded ones always.

        ``position(robots, t)`` is the subclass's reconstruction.
        """
        final = self.position(np.arange(self.n_robots), self.duration)
        error = float(np.max(np.abs(final - simulation.final_positions), initial=0.0))
        robots = np.asarray(simulation.recorded_robots)
        if robots.size:
            recorded = self.position(robots, np.asarray(simulation.record_times))
            error = max(error, float(np.max(np.abs(recorded - simulation.positions))))
        return error

    def alive(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.bool_]:
        """Whether each robot is still working at each time, shape t.shape + robots.shape."""
        r = self._robots(robots)
        t = self._times(t)
        return t.reshape(t.shape + (1,) * r.ndim) < self.stop_times[r]


def _read_npz(path: str | os.PathLike[str]) -> dict[str, NDArray]:
    """The arrays of an npz file, or a one-line ValueError naming it."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(
            f"{path}: expected an ensemble.npz, got an unreadable file ({err})"
        ) from None


def _kind_of(arrays: dict[str, Any], source: str) -> str:
    """The kind of an ensemble.npz's arrays ("affine" or "unicycle"), its version checked."""
    if "format" not in arrays:
        raise ValueError(f"{source}: expected an ensemble.npz, missing format")
    version = int(arrays["format"])
    if version == 1:
        return "affine"
    if version != ENSEMBLE_FORMAT:
        raise ValueError(
            f"{source}: expected ensemble format {ENSEMBLE_FORMAT}, got {version} "
            "(written by another swarmplan version)"
        )
    kind = str(arrays.get("kind", ""))
    if kind not in ("affine", "unicycle"):
        raise ValueError(f"{source}: expected kind 'affine' or 'unicycle', got {kind!r}")
    return kind


def _rate(law: str, a: NDArray, a_dot: NDArray) -> NDArray[np.float64]:
    """M of each row of (a, a_dot), shape (k, 2, 2): (41) as in Remark 6, or (53)."""
    if law == "41":
        m00, m01, m11 = affine_rate_components(a.T, a_dot.T, xp=np)
    else:
        # [BK04] (53): u_i = mu' + (q_i - mu) s' / (2 s)
        m00 = a_dot[:, S_3D] / (2.0 * a[:, S_3D])
        m01, m11 = np.zeros_like(m00), m00
    return np.stack((np.stack((m00, m01), -1), np.stack((m01, m11), -1)), -2)


@dataclass(frozen=True, eq=False)
class Ensemble(_Timeline):
    """Every robot of a run as the affine map of its start: q_i(t) = d(t) + A(t) q_i(0).

    Attributes
    ----------
    times : ndarray, shape (T,)
        Observation times t_k of the run, seconds, increasing; t_0 = 0.
    offset : ndarray, shape (T, 2)
        d(t_k), length units.
    linear : ndarray, shape (T, 2, 2)
        A(t_k), dimensionless; A(0) = I.
    start : ndarray, shape (N, 2)
        q_i(0), length units.
    failed_robots : ndarray of int, shape (F,)
        Robots that stopped ([BK04] Remark 8), in the order they stopped.
    failed_times : ndarray, shape (F,)
        The observation time at which each stopped (and was dropped), seconds.
    states : ndarray, shape (T, d)
        The abstract state law (41) (d = 5) or (53) (d = 3) used at each t_k (the
        described measurement of :attr:`controller.Simulation.described`).
    rates : ndarray, shape (T, d)
        The command a_dot applied from t_k to t_{k+1} (the last row was computed at
        t_final but not applied).
    law : {"41", "53"}
        The robot law of [BK04] the run used.
    reconstruction_error : float
        Largest distance between the reconstruction and the simulated robots that
        :meth:`from_simulation` checked, length units (NaN when not checked).
    """

    times: NDArray[np.float64]
    offset: NDArray[np.float64]
    linear: NDArray[np.float64]
    start: NDArray[np.float64]
    failed_robots: NDArray[np.int64]
    failed_times: NDArray[np.float64]
    states: NDArray[np.float64]
    rates: NDArray[np.float64]
    law: str
    reconstruction_error: float = math.nan

    #: Robots' model, as :attr:`controller.Simulation.dynamics`.
    dynamics = "single_integrator"

    def __post_init__(self) -> None:
        T, N = self.times.shape[0], self.start.shape[0]
        checks = {
            "times": (self.times, (T,)),
            "offset": (self.offset, (T, 2)),
            "linear": (self.linear, (T, 2, 2)),
            "start": (self.start, (N, 2)),
        }
        for name, (value, shape) in checks.items():
            if value.shape != shape:
                raise ValueError(f"Ensemble.{name}: expected shape {shape}, got {value.shape}")
        if self.law not in _LAWS.values():
            raise ValueError(f"Ensemble.law: expected '41' or '53', got {self.law!r}")
        d = next(k for k, v in _LAWS.items() if v == self.law)
        for name in ("states", "rates"):
            if getattr(self, name).shape != (T, d):
                raise ValueError(
                    f"Ensemble.{name}: expected shape {(T, d)} for law ({self.law}), "
                    f"got {getattr(self, name).shape}"
                )
        self._set_stops("Ensemble")

    # -- construction ---------------------------------------------------------------

    @classmethod
    def from_simulation(cls, simulation: Simulation, start: ArrayLike) -> Ensemble:
        """The ensemble of a finished run, checked against the simulated robots.

        Parameters
        ----------
        simulation : Simulation
            A run of :func:`controller.simulate` (or a ``Rollout`` of
            :func:`controller.track`) with law (41) or (53).
        start : array_like, shape (N, 2)
            The initial positions the run started from.

        Returns
        -------
        Ensemble

        Raises
        ------
        NotAffineError
            If a step was not the exact affine group step (per-robot Euler for
            actuation noise, saturation, or a law without an affine rate; any other
            per-robot dynamics), or if the reconstruction differs from the simulated
            robots by more than 1e-9 of the group's extent.
        """
        start = np.array(start, dtype=float)
        maps = np.asarray(simulation.step_maps, dtype=float)[:-1]  # the last: no step
        euler = int(np.count_nonzero(np.isnan(maps).any(axis=(1, 2))))
        if euler:
            raise NotAffineError(
                f"{euler} of {maps.shape[0]} steps moved each robot by its own step, not by "
                f"one affine map of the group (integrator {simulation.integrator!r}; "
                "per-robot steps come from actuation noise, speed saturation, a law without "
                "an affine rate, or per-robot dynamics such as unicycles)"
            )
        law = _LAWS.get(simulation.described.shape[1])
        if law is None:
            raise NotAffineError(
                f"the run's abstract state has {simulation.described.shape[1]} entries; "
                "an ensemble follows law (41) (5) or (53) (3)"
            )
        offset, linear = _compose(maps)
        failed = simulation.failures_applied
        ensemble = cls(
            times=np.array(simulation.times, dtype=float),
            offset=offset,
            linear=linear,
            start=start,
            failed_robots=np.array([r for r, _ in failed], dtype=np.int64),
            failed_times=np.array([t for _, t in failed], dtype=float),
            states=np.array(simulation.described, dtype=float),
            rates=np.array(simulation.commanded, dtype=float),
            law=law,
        )
        extent = float(np.ptp(start, axis=0).max()) if start.size else 0.0
        return ensemble._checked_against(
            simulation,
            extent,
            lambda error, limit: NotAffineError(
                f"the reconstruction q = d + A q0 differs from the simulated robots by "
                f"{error:.3g} (more than {limit:.3g})"
            ),
        )

    def _check(self, simulation: Simulation) -> float:
        """Largest distance to the simulated robots: all at t_final, the recorded ones always."""
        return self._simulated_error(simulation)

    # -- queries ----------------------------------------------------------------------

    @property
    def n_robots(self) -> int:
        """N, the number of robots at the start."""
        return int(self.start.shape[0])

    def _flows(self, k: NDArray[np.int64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """E_k(tau) of each (step k, tau): the flow the simulator integrated, shape (S, 2, 2).

        The same flow as :func:`controller.group_step`, A' = M(a_k + a_k' t, a_k') A: where
        group_step takes one RK4 step (rate x tau <= its substep bound, the usual case)
        that step is taken here for all instants at once, otherwise group_step itself
        runs. (53) is in closed form, sqrt(s(tau) / s) I.
        """
        a, a_dot = self.states[k], self.rates[k]
        if self.law == "53":
            ratio = np.sqrt((a[:, S_3D] + a_dot[:, S_3D] * tau) / a[:, S_3D])
            return ratio[:, None, None] * np.eye(2)
        s1, s2 = a[:, S1], a[:, S2]
        end1, end2 = s1 + a_dot[:, S1] * tau, s2 + a_dot[:, S2] * tau
        # group_step's bound on the rate over the step: |rot| + sum |s_k'| / (2 s_k).
        rho = np.abs(a_dot[:, THETA]) + (
            np.abs(a_dot[:, S1]) / (2.0 * np.minimum(s1, end1))
            + np.abs(a_dot[:, S2]) / (2.0 * np.minimum(s2, end2))
        )
        single = rho * tau <= _FLOW_SUBSTEP
        E = np.empty((tau.size, 2, 2))
        if np.any(single):
            E[single] = _rk4_step(a[single], a_dot[single], tau[single])
        for j in np.flatnonzero(~single):
            E[j] = group_step(a[j], a_dot[j], float(tau[j]))
        return E

    def maps(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(d(t), A(t)) at any times in [0, t_final].

        Parameters
        ----------
        t : float or array_like, shape (S,)
            Times, seconds.

        Returns
        -------
        d : ndarray, shape t.shape + (2,)
        A : ndarray, shape t.shape + (2, 2)
        """
        t = self._times(t)
        flat = t.reshape(-1)
        k, tau = self._step_of(flat)
        on_grid = self.times[k] == flat
        last = flat == self.duration
        d = np.where(on_grid[:, None], self.offset[k], 0.0)
        A = np.where(on_grid[:, None, None], self.linear[k], 0.0)
        d[last], A[last] = self.offset[-1], self.linear[-1]
        inside = np.flatnonzero(~(on_grid | last))
        if inside.size:
            # q(t) = mu_k + mu_k' tau + E_k(tau) (q(t_k) - mu_k), with q(t_k) = d_k + A_k q0.
            ki, h = k[inside], tau[inside]
            E = self._flows(ki, h)
            mu, mu_dot = self.states[ki][:, MU], self.rates[ki][:, MU]
            A[inside] = E @ self.linear[ki]
            d[inside] = mu + mu_dot * h[:, None] + np.einsum("sij,sj->si", E, self.offset[ki] - mu)
        return d.reshape((*t.shape, 2)), A.reshape((*t.shape, 2, 2))

    def at(self, t: ArrayLike) -> Instants:
        """The ensemble at times t, ready for any robots (the maps are computed once).

        Parameters
        ----------
        t : float or array_like, shape (S,)
            Times in [0, t_final], seconds.

        Returns
        -------
        Instants
        """
        t = np.atleast_1d(self._times(t)).reshape(-1)
        d, A = self.maps(t)
        return Instants(self, t, d, A)

    def _velocity_maps(
        self,
        t: NDArray[np.float64],
        d: NDArray[np.float64],
        A: NDArray[np.float64],
        before: bool = False,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(v, W) with u_i(t) = v + W q_i(0) at times t where the position maps are (d, A).

        ``before``: the left limit at a step time (the end of the previous step).
        """
        # u_i = mu_k' + M (q_i - mu_k(tau)): v = mu' + M (d - mu(tau)), W = M A (Remark 6).
        if before:
            k = np.clip(np.searchsorted(self.times, t, side="left") - 1, 0, self.times.size - 2)
            tau = t - self.times[k]
        else:
            k, tau = self._step_of(t)
        a, a_dot = self.states[k], self.rates[k]
        M = _rate(self.law, a + a_dot * tau[:, None], a_dot)
        mu = a[:, MU] + a_dot[:, MU] * tau[:, None]
        return a_dot[:, MU] + np.einsum("sij,sj->si", M, d - mu), M @ A

    def position(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Where robots are at times t: q_i(t) = d(t) + A(t) q_i(0), stopped ones held.

        Parameters
        ----------
        robots : int or array_like of int, shape (K,)
            Robot indices into the start positions.
        t : float or array_like, shape (S,)
            Times in [0, t_final], seconds.

        Returns
        -------
        ndarray, shape t.shape + robots.shape + (2,)
            Positions, length units.
        """
        shape = np.shape(t) + np.shape(robots) + (2,)
        return self.at(t).position(robots).reshape(shape)

    def velocity(self, robots: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Velocities as the simulator applied them: u_i = mu_k' + M (q_i - mu_k(tau)).

        At t in [t_k, t_{k+1}) the robots move under step k's command (at t = t_k, the
        one issued at t_k); at t_final, the end of the last step. A stopped robot has
        zero velocity from its failure time on.

        Parameters
        ----------
        robots : int or array_like of int, shape (K,)
        t : float or array_like, shape (S,)
            Times in [0, t_final], seconds.

        Returns
        -------
        ndarray, shape t.shape + robots.shape + (2,)
            Velocities, length units per second.
        """
        shape = np.shape(t) + np.shape(robots) + (2,)
        return self.at(t).velocity(robots).reshape(shape)

    def velocity_jumps(self, robots: ArrayLike) -> NDArray[np.float64]:
        """How much each robot's velocity jumps at each observation t_1 .. t_{T-2}.

        The command is held over a step and renewed at the next observation, so the
        velocity is continuous inside a step and may jump at its end:
        ||u_i(t_k+) - u_i(t_k-)||, length units per second, shape (T - 2, K) for robots
        of shape (K,) (a failing robot's jump is its speed when it stopped).
        """
        r = self._robots(robots).reshape(-1)
        t = self.times[1:-1]
        after = self.at(t).velocity(r)
        v, W = self._velocity_maps(t, self.offset[1:-1], self.linear[1:-1], before=True)
        before = _affine(v, W, self.start[r])
        before[t[:, None] > self._stop[r][None, :]] = 0.0
        return np.linalg.norm(after - before, axis=-1)

    def _position_at(self, r: NDArray[np.int64]) -> NDArray[np.float64]:
        """Where each stopped robot r_i stands: q at its stop time (a step time), (K, 2)."""
        k = np.searchsorted(self.times, self._stop[r])
        return self.offset[k] + np.einsum("kij,kj->ki", self.linear[k], self.start[r])

    # -- file -------------------------------------------------------------------------

    def arrays(self) -> dict[str, NDArray]:
        """The arrays of ``ensemble.npz`` by name (see docs/outputs.md)."""
        return {
            "format": np.array(ENSEMBLE_FORMAT),
            "kind": np.array("affine"),
            "law": np.array(self.law),
            "times": self.times,
            "offset": self.offset,
            "linear": self.linear,
            "start": self.start,
            "failed_robots": self.failed_robots,
            "failed_times": self.failed_times,
            "states": self.states,
            "rates": self.rates,
            "reconstruction_error": np.array(self.reconstruction_error),
        }

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Ensemble:
        """Read an ``ensemble.npz`` written by :meth:`save`.

        Raises
        ------
        ValueError
            One line naming the file and what is wrong (not an npz, a missing array,
            a newer format, inconsistent shapes).
        """
        return cls.from_arrays(_read_npz(path), source=str(path))

    @classmethod
    def from_arrays(cls, arrays: dict[str, Any], source: str = "ensemble") -> Ensemble:
        """An ensemble from the arrays of :meth:`arrays` (e.g. a loaded npz)."""
        missing = [n for n in cls._FILE_ARRAYS if n not in arrays]
        if missing:
            raise ValueError(f"{source}: expected an ensemble.npz, missing {', '.join(missing)}")
        kind = _kind_of(arrays, source)
        if kind != "affine":
            raise ValueError(
                f"{source}: expected an affine ensemble, got kind {kind!r} "
                "(read it with controller.load_ensemble)"
            )
        try:
            return cls(
                times=np.asarray(arrays["times"], dtype=float),
                offset=np.asarray(arrays["offset"], dtype=float),
                linear=np.asarray(arrays["linear"], dtype=float),
                start=np.asarray(arrays["start"], dtype=float),
                failed_robots=np.asarray(arrays["failed_robots"], dtype=np.int64),
                failed_times=np.asarray(arrays["failed_times"], dtype=float),
                states=np.asarray(arrays["states"], dtype=float),
                rates=np.asarray(arrays["rates"], dtype=float),
                law=str(arrays["law"]),
                reconstruction_error=float(arrays["reconstruction_error"]),
            )
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None

    _FILE_ARRAYS = (
        "format",
        "law",
        "times",
        "offset",
        "linear",
        "start",
        "failed_robots",
        "failed_times",
        "states",
        "rates",
        "reconstruction_error",
    )


@dataclass(frozen=True, eq=False)
class Instants:
    """An :class:`Ensemble` at fixed times, for any robots: positions and velocities.

    Both are affine in the start, q_i(t) = d(t) + A(t) q_i(0) and u_i(t) = v(t) + W(t)
    q_i(0), so the maps are computed once (:meth:`Ensemble.at`) and each robot costs
    a 2 x 2 product per time. A robot that stopped is held where it stopped.

    Attributes
    ----------
    ensemble : Ensemble
    times : ndarray, shape (S,)
        Seconds.
    offset, linear : ndarray, shapes (S, 2) and (S, 2, 2)
        d(t), A(t).
    velocity_maps : tuple of ndarray, shapes (S, 2) and (S, 2, 2)
        v(t) = mu' + M (d - mu(t)) and W(t) = M A(t), with the step's command
        (computed on first use).
    """

    ensemble: Ensemble
    times: NDArray[np.float64]
    offset: NDArray[np.float64]
    linear: NDArray[np.float64]

    @functools.cached_property
    def velocity_maps(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(v(t), W(t)): u_i(t) = v(t) + W(t) q_i(0)."""
        return self.ensemble._velocity_maps(self.times, self.offset, self.linear)

    def position(self, robots: ArrayLike) -> NDArray[np.float64]:
        """Positions, shape (S,) + robots.shape + (2,), length units."""
        r = self.ensemble._robots(robots)
        flat = r.reshape(-1)
        q = _affine(self.offset, self.linear, self.ensemble.start[flat])
        self._hold(q, flat, lambda cols: self.ensemble._position_at(flat[cols]))
        return q.reshape((self.times.size, *r.shape, 2))

    def velocity(self, robots: ArrayLike) -> NDArray[np.float64]:
        """Velocities, shape (S,) + robots.shape + (2,), length units per second."""
        r = self.ensemble._robots(robots)
        flat = r.reshape(-1)
        v, W = self.velocity_maps
        u = _affine(v, W, self.ensemble.start[flat])
        self._hold(u, flat, lambda cols: np.zeros((cols.size, 2)))
        return u.reshape((self.times.size, *r.shape, 2))

    def _hold(self, values: NDArray, robots: NDArray[np.int64], held) -> None:
        """Replace, from each stopped robot's stop on, its values by ``held(columns)``."""
        stop = self.ensemble.stop_times[robots]
        cols = np.flatnonzero(np.isfinite(stop))
        if cols.size:
            after = self.times[:, None] >= stop[None, cols]
            values[:, cols] = np.where(after[..., None], held(cols)[None], values[:, cols])


def _rk4_step(a: NDArray, a_dot: NDArray, tau: NDArray) -> NDArray[np.float64]:
    """One RK4 step of A' = M(a + a_dot t) A from A(0) = I to t = tau, for each row: (S, 2, 2)."""
    M0 = _rate("41", a, a_dot)
    Mh = _rate("41", a + 0.5 * tau[:, None] * a_dot, a_dot)
    M1 = _rate("41", a + tau[:, None] * a_dot, a_dot)
    I = np.eye(2)
    h = tau[:, None, None]
    k1 = M0
    k2 = Mh @ (I + 0.5 * h * k1)
    k3 = Mh @ (I + 0.5 * h * k2)
    k4 = M1 @ (I + h * k3)
    return I + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _affine(d: NDArray, A: NDArray, q0: NDArray) -> NDArray[np.float64]:
    """d(t) + A(t) q0 for every time (S,) and start (K, 2): shape (S, K, 2)."""
    x0, y0 = q0[None, :, 0, None], q0[None, :, 1, None]
    return d[:, None, :] + A[:, None, :, 0] * x0 + A[:, None, :, 1] * y0


def _compose(maps: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cumulative (d(t_k), A(t_k)) of the step maps [E_k | b_k].

    A_{k+1} = E_k A_k and d_{k+1} = E_k d_k + b_k, from A_0 = I, d_0 = 0, in scalar
    arithmetic (a 2 x 2 numpy product per step costs more than the arithmetic).
    """
    n = maps.shape[0]
    offset = np.zeros((n + 1, 2))
    linear = np.empty((n + 1, 2, 2))
    a00, a01, a10, a11 = 1.0, 0.0, 0.0, 1.0
    d0 = d1 = 0.0
    linear[0] = np.eye(2)
    for k, ((e00, e01, b0), (e10, e11, b1)) in enumerate(maps.tolist()):
        a00, a01, a10, a11 = (
            e00 * a00 + e01 * a10,
            e00 * a01 + e01 * a11,
            e10 * a00 + e11 * a10,
            e10 * a01 + e11 * a11,
        )
        d0, d1 = e00 * d0 + e01 * d1 + b0, e10 * d0 + e11 * d1 + b1
        linear[k + 1] = ((a00, a01), (a10, a11))
        offset[k + 1] = (d0, d1)
    return offset, linear
