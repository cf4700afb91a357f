"""A step-by-step tracker for the user's own control loop: observe, (43), (41), per call.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

:class:`Tracker` is the controller of the observer loop of [BK04] Fig. 1 as an object
the caller steps: ``u = tracker.step(t, q)`` measures a = phi(q) of the working robots
((15), (28), (29)), applies the tracking controller (43) against the reference (through
:func:`controller.tracking_control`, modulo the symmetry of (29)), and returns every
robot's command of law (41): velocities for single integrators, (v, omega) for unicycles
(:mod:`controller.unicycle`). It holds what the loop must remember between calls: the
description of the measured state used last (so it never flips by pi/2), the robots
that failed (dropped for good, [BK04] Remark 8), the reference and its clock.

:func:`controller.track` runs the same object inside :func:`controller.simulate`
(its :meth:`Tracker.command` is the simulator's policy, and the simulator applies (41)
through the same affine rate, vectorised in blocks), so a user loop calling
:meth:`Tracker.step` and the batch simulation are one implementation of the loop.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.abstraction import abstract_state
from controller.laws import Gains, robot_velocities, tracking_control
from controller.simulator import _SpeedLog
from controller.state import (
    S1,
    S2,
    STATE_DIM,
    THETA,
    equivalent_descriptions,
    nearest_description,
)
from controller.unicycle import SingleIntegrator, Unicycle, unicycle_commands

__all__ = ["Tracker"]

#: Minimum number of working robots the observer needs (phi of two points is a line).
_MIN_ALIVE = 3

Layout = Literal["auto", "rows", "robotarium"]

#: Times closer than this (relative, 1 s at least) are one instant for the sample cache.
_SAME_INSTANT = 1e-12


class _Segment:
    """One reference on the tracker's clock: a^d(t - start), held at its end.

    From the reference's end on, a^d(duration) is held with a^d' = 0. With a settle
    time of 0 the instant t = start + duration still samples the reference itself (its
    rate included), as :func:`controller.track` always did.
    """

    def __init__(self, reference, start: float, settle_time: float) -> None:
        duration = float(reference.duration)
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"reference.duration: expected a duration > 0 s, got {duration!r}")
        self.reference, self.start, self.duration = reference, float(start), duration
        self.settle_time = float(settle_time)
        self.end = self.start + duration + self.settle_time
        #: Quarter turns by which every sample is redescribed (the symmetry of (29)).
        self.turns = 0
        self._final: NDArray[np.float64] | None = None

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(a^d, a^d') at time t of the tracker's clock."""
        tau = t - self.start
        if tau < self.duration or (tau <= self.duration and self.settle_time == 0.0):
            return self._reference_at(max(tau, 0.0))
        if self._final is None:
            self._final = self._reference_at(self.duration)[0]
        # From the reference's end on (the settle time): hold a^d(duration), a^d' = 0;
        # the command issued at t = duration already applies over the held part.
        return self._final, np.zeros(STATE_DIM)

    def _reference_at(self, tau: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        a_ref, a_ref_dot = self.reference.sample(tau)
        a_ref = np.asarray(a_ref, dtype=float)
        a_ref_dot = np.asarray(a_ref_dot, dtype=float)
        if a_ref.shape != (STATE_DIM,) or a_ref_dot.shape != (STATE_DIM,):
            raise ValueError(
                f"reference.sample({tau:.6g}): expected two arrays of shape (5,), "
                f"got {a_ref.shape} and {a_ref_dot.shape}"
            )
        if self.turns:
            return _redescribed(a_ref, a_ref_dot, self.turns)
        return a_ref, a_ref_dot


def _redescribed(
    a: NDArray[np.float64], a_dot: NDArray[np.float64], turns: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(a, a_dot) in the description ``turns`` quarter turns away (s swapped when odd)."""
    a = equivalent_descriptions(a, [turns])[0]
    if turns % 2:
        a_dot = a_dot.copy()
        a_dot[[S1, S2]] = a_dot[[S2, S1]]
    return a, a_dot


class Tracker:
    """The tracking loop of [BK04] (43) and (41), one control step per call.

    Parameters
    ----------
    reference : object with ``sample(t) -> (a^d, a^d')`` and ``duration``
        The planner's ``Plan`` or any analytic curve; arrays of shape (5,), t in seconds
        from the start of the reference.
    gains : Gains, optional
        K_mu, k_theta, k_s1, k_s2 of (43); default :class:`controller.Gains`.
    dynamics : SingleIntegrator or Unicycle, optional
        The robots: single integrators (default, no speed limit) return velocities u_i,
        saturated at ``max_speed``; unicycles return (v, omega) of the point ``lookahead``
        ahead of each, saturated at their limits (:mod:`controller.unicycle`).
    dt : float or None
        The control period the caller holds each command over, seconds. With it, the
        feed-forward of (43) is the mean reference velocity over the coming period,
        (a^d(t + dt) - a^d(t)) / dt (see :meth:`command`); None uses a^d'(t) itself.
    settle_time : float
        How long after the reference's end the loop runs, seconds (inf by default: the
        final reference is held for as long as the caller steps). It only caps the
        feed-forward's look-ahead at the end of the run.
    layout : {"auto", "rows", "robotarium"}
        How ``q`` of :meth:`step` is laid out: "rows" is (N, 2) positions or (N, 3)
        poses (x, y, phi); "robotarium" is the Robotarium's 3 x N poses (one column
        per robot); "auto" tells them apart by shape and refuses the ambiguous 3 x 3.
    keep_history : bool
        Keep (a^d, a^d') of every call of :meth:`command` in :attr:`history` (what
        :func:`controller.track` reports); off by default, so a long loop keeps nothing.

    Notes
    -----
    A robot whose row of ``q`` holds a NaN (or whose entry of ``working`` is False) has
    failed: from that call on it is dropped for good ([BK04] Remark 8: N <- N - 1), the
    observer measures phi of the others and its command is zero.

    Switching the reference (replanning, :meth:`set_reference`) restarts the reference's
    clock at the switch and can blend the two over a time so that the commands stay
    continuous.
    """

    def __init__(
        self,
        reference,
        gains: Gains | None = None,
        *,
        dynamics: SingleIntegrator | Unicycle | None = None,
        dt: float | None = None,
        settle_time: float = math.inf,
        layout: Layout = "auto",
        keep_history: bool = False,
    ) -> None:
        self.gains = Gains() if gains is None else gains
        if not isinstance(self.gains, Gains):
            raise ValueError(f"gains: expected controller.Gains, got a {type(gains).__name__}")
        dynamics = SingleIntegrator() if dynamics is None else dynamics
        if not isinstance(dynamics, SingleIntegrator | Unicycle):
            raise ValueError(
                "dynamics: expected controller.unicycle.SingleIntegrator or Unicycle, "
                f"got a {type(dynamics).__name__}"
            )
        self.dynamics = dynamics
        if dt is not None and not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: expected a control period > 0 s or None, got {dt!r}")
        self.dt = None if dt is None else float(dt)
        if not (settle_time >= 0.0):
            raise ValueError(f"settle_time: expected a time >= 0 s, got {settle_time!r}")
        if layout not in ("auto", "rows", "robotarium"):
            raise ValueError(f"layout: expected 'auto', 'rows' or 'robotarium', got {layout!r}")
        self.layout = layout
        self._settle_time = float(settle_time)
        self._segment = _Segment(reference, 0.0, self._settle_time)
        self._blend: tuple[_Segment, float, float] | None = None
        self._previous: NDArray[np.float64] | None = None
        self._n: int | None = None
        self._working: NDArray[np.bool_] | None = None
        #: (robot, time) of every robot dropped, in order.
        self.failures: list[tuple[int, float]] = []
        self._cache: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        #: (a^d, a^d') at every call of :meth:`command`, when ``keep_history`` is set.
        self.history: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
        self._keep_history = bool(keep_history)

    # -- the reference ------------------------------------------------------------------

    @property
    def reference(self):
        """The reference being tracked (the last one given)."""
        return self._segment.reference

    @property
    def end_time(self) -> float:
        """When the run ends on the tracker's clock: the reference's end plus the settle time."""
        return self._segment.end

    def set_reference(self, reference, at: float, *, blend: float = 0.0) -> None:
        """Track ``reference`` from time ``at`` on (its own t = 0 there): a replan.

        The new reference's clock starts at ``at``. With ``blend`` > 0 the reference
        followed over [at, at + blend] is the smooth blend (1 - w) a_old + w a_new with
        w = 3 s^2 - 2 s^3, s = (t - at) / blend (w' = 0 at both ends): a^d and
        a^d' are then continuous at ``at`` and at ``at + blend``, and so are the
        commands of (43) and law (41) (which do not depend on the description). With
        ``blend`` = 0 the commands are continuous when the new reference starts at the
        old one's state and velocity (a replan from the observed state does). The new
        reference is redescribed, modulo the symmetry of (29) (theta + k pi/2, s1 and s2
        swapped for odd k), in the description nearest the old one at ``at``: the same
        regions, without a quarter-turn jump in what the tracker compares.

        Parameters
        ----------
        reference : object with ``sample(t)`` and ``duration``
        at : float
            Switch time on the tracker's clock, seconds (usually the current ``t``).
        blend : float
            Blending time, seconds, >= 0.
        """
        if not (math.isfinite(at) and math.isfinite(blend) and blend >= 0.0):
            raise ValueError(
                f"set_reference: expected a finite switch time and a blend >= 0 s, "
                f"got at = {at!r}, blend = {blend!r}"
            )
        old = self._segment
        new = _Segment(reference, at, self._settle_time)
        # The new reference in the old one's description (the same regions, (29)), so
        # that neither the blend nor the feed-forward's difference sees a quarter turn.
        a_old, a_new = old.sample(at)[0], new.sample(at)[0]
        aligned = nearest_description(a_new, a_old)
        new.turns = int(np.round((aligned[THETA] - a_new[THETA]) / (np.pi / 2.0)))
        self._segment = new
        self._blend = (old, float(at), float(blend)) if blend > 0.0 else None
        self._cache.clear()

    switch_to = set_reference

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(a^d(t), a^d'(t)) on the tracker's clock, blended while a switch blends.

        The last two samples are kept: each control step samples t and t + dt, and the
        next step samples t + dt again (a time within 1e-12 s of a kept one reuses it).
        """
        # A loop's clock k dt and the look-ahead t + dt of the step before differ by
        # round-off; within 1e-12 s they are the same instant and share the sample.
        for when, cached in self._cache.items():
            if abs(when - t) <= _SAME_INSTANT * max(1.0, abs(t)):
                return cached
        a_ref, a_ref_dot = self._segment.sample(t)
        if self._blend is not None:
            old, at, blend = self._blend
            if t <= at:
                a_ref, a_ref_dot = old.sample(t)
            elif t < at + blend:
                a_old, a_old_dot = old.sample(t)
                s = (t - at) / blend
                w, w_dot = s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / blend
                a_ref, a_ref_dot = (
                    (1.0 - w) * a_old + w * a_ref,
                    (1.0 - w) * a_old_dot + w * a_ref_dot + w_dot * (a_ref - a_old),
                )
        if len(self._cache) >= 2:
            self._cache.pop(next(iter(self._cache)))
        self._cache[t] = (a_ref, a_ref_dot)
        return a_ref, a_ref_dot

    # -- the controller -----------------------------------------------------------------

    def command(self, t: float, a: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(43) at time t for the measured abstract state a: (a_described, a_dot).

        The policy of :func:`controller.simulate` (``Tracker`` is callable as one): the
        description of ``a`` that law (41) must use with the command, and the command.

        Departs from [BK04] (43) when ``dt`` is set: the feed-forward a^d'(t) is replaced
        by the mean reference velocity over the coming period, (a^d(t + h) - a^d(t)) / h
        with h = min(dt, end_time - t), which tends to a^d'(t) as h -> 0. A loop that
        moves the abstract state exactly as commanded over a period (the simulator's
        exact step does) then gives e_{k+1} = (I - h K) e_k: the tracking error decays
        to round-off instead of settling at O(h) behind a curving reference.
        """
        a_ref, a_ref_dot = self.sample(t)
        if self._keep_history:
            self.history.append((a_ref, a_ref_dot))
        feed_forward = a_ref_dot
        if self.dt is not None:
            t_next = min(t + self.dt, self.end_time)
            if t_next > t:
                feed_forward = (self.sample(t_next)[0] - a_ref) / (t_next - t)
        # [BK04] (43), compared modulo the symmetry of (29), in a description of the
        # measured state that stays continuous along the run.
        described, a_dot = tracking_control(
            a, a_ref, feed_forward, self.gains, previous=self._previous
        )
        self._previous = described
        return described, a_dot

    __call__ = command

    # -- one step of the user's loop ----------------------------------------------------

    def step(self, t: float, q: ArrayLike, *, working: ArrayLike | None = None) -> NDArray:
        """Every robot's command at time t from its position (or pose) q.

        Parameters
        ----------
        t : float
            Time on the tracker's clock, seconds (0 at the reference's start).
        q : array_like, shape (N, 2), (N, 3) or (3, N)
            Positions (single integrators), poses (x, y, phi) one per row, or the
            Robotarium's poses one per column (see ``layout``). Unicycles need poses.
            A row (column) with a NaN marks a failed robot.
        working : array_like of bool, shape (N,), optional
            False for robots that failed; dropped for good like a NaN row.

        Returns
        -------
        ndarray, shape (N, 2), or (2, N) for the Robotarium layout
            Single integrators: the velocity u_i of law (41), clipped to ``max_speed``.
            Unicycles: (v_i, omega_i) of (*) in :mod:`controller.unicycle` for the point
            ``lookahead`` ahead, clipped to the limits. Failed robots: zeros.
        """
        rows, columns = self._rows(q)
        n = rows.shape[0]
        alive = self._alive(t, rows, working)
        unicycle = isinstance(self.dynamics, Unicycle)
        if unicycle:
            if rows.shape[1] != 3:
                raise ValueError(
                    f"q: unicycles need poses (x, y, phi), got positions of shape {rows.shape}"
                )
            points = self.dynamics.control_points(rows[alive])
        else:
            points = rows[alive, :2]
        described, a_dot = self.command(t, abstract_state(points))
        # [BK04] (41), for each working robot from its own position and the broadcast state.
        u = robot_velocities(points, described, a_dot)
        out = np.zeros((n, 2))
        if unicycle:
            robot = self.dynamics
            v, omega = unicycle_commands(rows[alive, 2], u[:, 0], u[:, 1], robot.lookahead)
            # Each clipped to its limit as the simulator clips them (the wheels saturate).
            out[alive, 0] = _clip_speeds(np.column_stack([v, np.zeros_like(v)]), robot.max_speed)[
                :, 0
            ]
            out[alive, 1] = _clip_speeds(
                np.column_stack([omega, np.zeros_like(omega)]), robot.max_turn_rate
            )[:, 0]
        else:
            out[alive] = _clip_speeds(u, self.dynamics.max_speed)
        return out.T.copy() if columns else out

    def _rows(self, q: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        """q as one row per robot, and whether it came one column per robot."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or not ({q.shape[0], q.shape[1]} & {2, 3}):
            raise ValueError(
                f"q: expected positions (N, 2), poses (N, 3) or Robotarium poses (3, N), "
                f"got shape {q.shape}"
            )
        layout = self.layout
        if layout == "auto":
            if q.shape == (3, 3):
                raise ValueError(
                    "q: a 3 x 3 array is either 3 poses by rows or the Robotarium's 3 x N; "
                    "give Tracker(layout='rows' or 'robotarium')"
                )
            layout = "rows" if q.shape[1] in (2, 3) else "robotarium"
        if layout == "robotarium":
            if q.shape[0] != 3:
                raise ValueError(f"q: expected Robotarium poses of shape (3, N), got {q.shape}")
            return q.T, True
        if q.shape[1] not in (2, 3):
            raise ValueError(f"q: expected positions (N, 2) or poses (N, 3), got {q.shape}")
        return q, False

    def _alive(self, t: float, rows: NDArray, working: ArrayLike | None) -> NDArray[np.bool_]:
        """The working robots after dropping those missing now (Remark 8), shape (N,)."""
        n = rows.shape[0]
        if self._n is None:
            self._n = n
            self._working = np.ones(n, dtype=bool)
        elif n != self._n:
            raise ValueError(f"q: expected the {self._n} robots of the first step, got {n}")
        missing = ~np.all(np.isfinite(rows), axis=1)
        if working is not None:
            working = np.asarray(working)
            if working.shape != (n,) or working.dtype != bool:
                raise ValueError(
                    f"working: expected a boolean array of shape ({n},), "
                    f"got {working.dtype} of shape {working.shape}"
                )
            missing |= ~working
        # [BK04] Remark 8: a broken robot stops and the observer drops it (N <- N - 1).
        newly = np.flatnonzero(missing & self._working)
        if newly.size:
            self._working[newly] = False
            self.failures.extend((int(i), float(t)) for i in newly)
        left = int(np.count_nonzero(self._working))
        if left < _MIN_ALIVE:
            raise ValueError(
                f"q: {n - left} of {n} robots failed, leaving {left}; "
                f"the observer needs at least {_MIN_ALIVE}"
            )
        return self._working.copy()


def _clip_speeds(u: NDArray[np.float64], limit: float | None) -> NDArray[np.float64]:
    """Velocities (n, 2) with every speed above ``limit`` scaled down to it, direction kept.

    The simulator's own saturation (:class:`controller.simulator._SpeedLog`), on (2, n).
    """
    if limit is None:
        return u
    U = np.ascontiguousarray(u.T)
    n = U.shape[1]
    _SpeedLog(limit).clip(U, np.empty(n), np.empty(n))
    return U.T
