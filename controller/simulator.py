"""The observer loop of [BK04] Fig. 1, vectorised over robots: observe, control, integrate.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

At each observation time t_k the observer measures a = phi(q) of the robots still
working ((15), (28), (29), or the centroid and spread (mu, s) of (50)), the abstract
controller (a *policy*: (42), (43), or anything else) answers with the abstract velocity
a_dot, every robot applies law (41) (or (53)) with its own position and the broadcast
(a, a_dot), and the group moves for one step. Every operation is O(N) numpy on buffers
allocated once; there is no Python loop over robots, so N = 10^6 runs.

Integrator of :func:`simulate`. For law (41) (and (53)) the velocity field is affine,
u_i = mu' + M (q_i - mu) with M = ``affine_rate(a, a_dot)`` (Remark 6). Between
observations the broadcast state flows along the command, a(t) = a + a_dot (t - t_k)
([BK04] Section V: the abstract system "flows along its designed control vector
field"), and each robot applies (41) with it. The group then moves by one affine map
per step, computed from a 2 x 2 ODE by :func:`group_step` ((53): in closed form),

    q_i(t_k + h) = mu + mu' h + A(h) (q_i(t_k) - mu),

one O(N) affine map per step: no per-robot integration error, the affine structure
of Remark 6 (q_i(t) = d(t) + A(t) q_i(0)) and non-singularity (Remark 7: no
collisions) are kept to round-off, and because (41) is the exact pre-image of
a_dot, phi of the moved robots is a + a_dot h (to ~1e-9): the step does not
change what is measured, the abstract state moves exactly as commanded. The
observer reads the true positions at t_k.
With actuation noise, speed saturation, or a law without a known affine rate, the
velocities differ per robot and are no longer affine: the explicit per-robot
velocities u_i (law, plus noise, then clipped to ``max_speed``) are held over the
step (forward Euler, ``integrator="euler"``).

Exact unless saturating (:func:`simulate`). With ``max_speed`` and law (41) (or (53)) without
actuation noise, each step first evaluates the commanded speed at the step start
on the robots at the vertices of the group's convex hull: the speed is convex in
q_i, so its maximum is there. If it is within ``max_speed``, no robot saturates,
the clipped Euler velocities would be the law's own, and the step is the exact
affine one. Otherwise the step is per-robot Euler with every velocity clipped, and
the run stays with Euler until an Euler step clips no robot; the hull is then
recomputed (the motion was not one affine map) and the exact steps resume.
``euler_steps`` counts the Euler steps. The limit is checked at each step's start,
as ``max_speed`` reports it: within an exact step the speed follows the flowing
command and may differ from its start value by O(dt).
"""

from __future__ import annotations

import math
import os
import sys
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import validation
from controller._deprecation import deprecated_names
from controller._shapes import require_shape
from controller.abstraction import (
    _centroid_spread_from_moments,
    _MomentSums,
    _second_moments,
    _state_from_moments,
    abstract_state,
    abstract_state_centroid_spread,
    as_positions,
)
from controller.laws import (
    Gains,
    affine_rate,
    affine_rate_centroid_spread,
    affine_rate_components,
    robot_velocities,
    robot_velocities_centroid_spread,
    tracking_control,
)
from controller.state import MU, S1, S2, S_3D, STATE_DIM, STATE_NAMES, THETA, DegenerateShapeError
from controller.unicycle import Unicycle, _commands, _move_points

__all__ = [
    "SPEED_TOLERANCE",
    "Monitor",
    "Policy",
    "Simulation",
    "group_step",
    "group_step_centroid_spread",
    "simulate",
    "stabilizing_policy",
]

# The names of the (mu, s) abstraction before it was renamed (issue 12): deprecated
# aliases for one release, each warning when looked up.
__getattr__ = deprecated_names(__name__, "group_step_3d")

#: A policy maps (t, measured a) to (a in the description the law must use, a_dot).
Policy = Callable[[float, NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]
#: A monitor sees (t, positions of the working robots (n, 2), their indices (n,)); read only.
Monitor = Callable[[float, NDArray[np.float64], NDArray[np.int64]], None]

#: Expected seconds of work per robot-step, used only to decide on a progress bar.
_SECONDS_PER_ROBOT_STEP = 2e-8
#: Minimum number of working robots the observer needs (phi of two points is a line).
_MIN_ALIVE = 3


#: The matrix M of each affine law, for the per-robot velocities (speeds, Euler).
_AFFINE_RATES: dict[Callable, Callable] = {
    robot_velocities: affine_rate,
    robot_velocities_centroid_spread: affine_rate_centroid_spread,
}


#: Robots per block of the in-place affine maps: two scratch rows of this length stay in cache.
_BLOCK = 32768
#: Above this many hull candidates the exact step computes every robot's speed instead.
_MAX_HULL_CANDIDATES = 100_000

#: Largest rate x substep of the 2 x 2 flow integrator (RK4 relative error ~1e-9 per step).
_FLOW_SUBSTEP = 0.02


def group_step(a: ArrayLike, a_dot: ArrayLike, h: float) -> NDArray[np.float64]:
    """The affine map A(h) by which law (41) moves the group over one observer period.

    Between two observations the broadcast abstract state flows along the command,
    a(tau) = a + a_dot tau ([BK04] Section V: the abstract system "flows along its
    designed control vector field"), and every robot applies (41) with it:
    u_i = mu' + M(a(tau), a_dot) (q_i - mu(tau)). The deviations q_i - mu then obey
    one 2 x 2 linear ODE, A' = M(tau) A, A(0) = I (Remark 6), integrated here by RK4
    with substeps short enough that the rate times the substep stays below 0.02
    (relative error ~1e-9 per step; one substep at the usual rates and dt). Because (41) is the
    exact pre-image of a_dot under d(phi), phi of the moved robots is a + a_dot h to
    that accuracy: the step does not change what is measured.

    Parameters
    ----------
    a : array_like, shape (5,)
        Broadcast abstract state (any description of the measured one).
    a_dot : array_like, shape (5,)
        Commanded abstract velocity, in the description of ``a``.
    h : float
        Observer period, seconds, > 0.

    Returns
    -------
    ndarray, shape (2, 2)
        A(h): q_i(t + h) - mu(t + h) = A(h) (q_i(t) - mu(t)).

    Raises
    ------
    DegenerateShapeError
        If the command drives s1 or s2 to zero within the step ([BK04] Remark 4).
    """
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    for k in (S1, S2):
        if a[k] + a_dot[k] * h <= 0.0:
            s = STATE_NAMES[k]
            raise DegenerateShapeError(
                f"simulate: the command {s}' = {a_dot[k]:.3g} drives {s} = {a[k]:.3g} "
                f"to zero within one step of {h:.3g} s ([BK04] Remark 4); reduce dt or the gains"
            )
    A = np.eye(2)
    tau = 0.0
    while tau < h:
        at = a + a_dot * tau
        # Bound on the rate over the next substep: ||M|| <= |rot| + sum |s_k'| / (2 s_k).
        rho = abs(a_dot[THETA]) + sum(
            abs(a_dot[k]) / (2.0 * min(at[k], at[k] + a_dot[k] * (h - tau))) for k in (S1, S2)
        )
        step = h - tau if rho * (h - tau) <= _FLOW_SUBSTEP else _FLOW_SUBSTEP / rho
        A = _rk4_flow(a, a_dot, tau, step, A)
        tau += step
    return A


def _rk4_flow(a, a_dot, tau: float, step: float, A: NDArray[np.float64]) -> NDArray[np.float64]:
    """One RK4 step of A' = M(a + a_dot t) A from t = tau to tau + step."""

    def M(t: float) -> NDArray[np.float64]:
        m00, m01, m11 = affine_rate_components(a + a_dot * t, a_dot)
        return np.array([[m00, m01], [m01, m11]])

    M0, Mh, M1 = M(tau), M(tau + 0.5 * step), M(tau + step)
    k1 = M0 @ A
    k2 = Mh @ (A + 0.5 * step * k1)
    k3 = Mh @ (A + 0.5 * step * k2)
    k4 = M1 @ (A + step * k3)
    return A + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def group_step_centroid_spread(a: ArrayLike, a_dot: ArrayLike, h: float) -> NDArray[np.float64]:
    """The affine map of law (53) over one observer period, in closed form.

    For the centroid-and-spread abstraction (mu, s) of (50); formerly ``group_step_3d``,
    a deprecated alias for one release.

    With s(tau) = s + s' tau broadcast, (53) gives d/dt (q_i - mu) = s'/(2 s(tau)) (q_i - mu),
    so A(h) = sqrt(s(h) / s) I: the figure scales by sqrt(s) and keeps its orientation.
    """
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    s_end = a[S_3D] + a_dot[S_3D] * h
    if s_end <= 0.0:
        raise DegenerateShapeError(
            f"simulate: the command s' = {a_dot[S_3D]:.3g} drives s = {a[S_3D]:.3g} to zero "
            f"within one step of {h:.3g} s ([BK04] (50)); reduce dt or the gain"
        )
    return math.sqrt(s_end / a[S_3D]) * np.eye(2)


#: Observers that read the positions only through their centroid and second moments,
#: with phi computed from those moments: the loop sums them while it moves the robots.
_MOMENT_STATES: dict[Callable, Callable] = {
    abstract_state: _state_from_moments,
    abstract_state_centroid_spread: _centroid_spread_from_moments,
}

#: Laws whose velocity field is u_i = mu' + M(a, a_dot) (q_i - mu), with their exact group step.
_GROUP_STEPS: dict[Callable, Callable] = {
    robot_velocities: group_step,
    robot_velocities_centroid_spread: group_step_centroid_spread,
}


def stabilizing_policy(goal: ArrayLike, gains: Gains) -> Policy:
    """The stabilising controller (42) of [BK04] toward a fixed abstract state, as a policy.

    The measured state is redescribed modulo the symmetry of (29) before (42) is
    applied (see :func:`controller.tracking_control`), and that description is the one
    handed to law (41).

    Parameters
    ----------
    goal : array_like, shape (5,)
        a^d = (mu^d, theta^d, s1^d, s2^d).
    gains : Gains
    """
    goal = np.asarray(goal, dtype=float).copy()
    zero = np.zeros(STATE_DIM)
    previous: list[NDArray[np.float64]] = []

    def policy(t: float, a: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        # [BK04] (42) = (43) with a constant reference; the description of the measured
        # state is kept continuous along the run (see tracking_control's `previous`).
        described, a_dot = tracking_control(
            a, goal, zero, gains, previous=previous[-1] if previous else None
        )
        previous[:] = [described]
        return described, a_dot

    return policy


#: The fields of :class:`Simulation` that record robots rather than the abstract state.
_ROBOT_RECORD = ("record_times", "recorded_robots", "positions", "alive", "final_positions")


@dataclass(frozen=True)
class Simulation:
    """Result of :func:`simulate`: what the observer saw and what the robots did.

    Row k of the per-observation arrays belongs to time ``times[k]``; the last row is
    the final observation, whose command was computed but not applied.

    Attributes
    ----------
    times : ndarray, shape (m,)
        Observation times t_k, seconds; t_0 = 0, t_{m-1} = t_final.
    observed : ndarray, shape (m, d)
        phi of the working robots as the observer measured it (with its noise), d = 5
        for (15)/(28)/(29), 3 for (50).
    exact : ndarray, shape (m, d)
        phi of the working robots' true positions (equal to ``observed`` without noise).
    described : ndarray, shape (m, d)
        The measured state in the description the policy chose (law (41) used it).
    commanded : ndarray, shape (m, d)
        a_dot the policy commanded.
    alive_count : ndarray of int, shape (m,)
        Number of working robots N at each observation (Remark 8: N <- N - 1).
    record_times : ndarray, shape (k,)
        Times at which robot positions were recorded, seconds.
    recorded_robots : ndarray of int, shape (R,)
        Indices (into the initial positions) of the recorded robots, sorted.
    positions : ndarray, shape (k, R, 2)
        Their positions at ``record_times``; a failed robot stays where it stopped.
        Unicycles: the body centres (not the control points).
    alive : ndarray of bool, shape (k, R)
        Whether each recorded robot was still working.
    final_positions : ndarray, shape (N, 2)
        Every robot at t_final (unicycles: body centres).
    failures_applied : tuple of (int, float)
        (robot, time at which the observer dropped it), in order.
    max_speed : float
        Largest robot speed ||u_i|| commanded, over all working robots and steps,
        length units per second (after saturation, before actuation noise; sampled at
        the start of each step).
    saturated_steps : int
        Number of steps in which ``max_speed`` saturation clipped at least one robot.
    saturated_robot_steps : int
        Number of (robot, step) pairs clipped.
    speed_limit : float or None
        The saturation ``max_speed`` of the run, length units per second; None for none.
    max_commanded_speed : float
        Largest robot speed the law commanded, before saturation (equal to
        ``max_speed`` without a limit), length units per second.
    over_limit_robots : ndarray of int, shape (k,)
        Robots whose commanded speed exceeded ``max_speed`` (1 + SPEED_TOLERANCE) at
        some step, sorted; empty without a limit.
    over_limit_times : ndarray, shape (k,)
        The start of the first such step of each, seconds.
    over_limit_positions : ndarray, shape (k, 2)
        Where each was at that time.
    integrator : {"exact-affine", "euler", "exact-affine+euler", "unicycle-arc"}
        How the steps were integrated: all by the exact affine group step, all by
        per-robot forward Euler, or both (with ``max_speed``, Euler on the steps where
        a robot saturates, see :func:`simulate`); unicycles: every robot along its
        exact arc at the (v, omega) held over the step.
    euler_steps : int
        Number of steps integrated by per-robot Euler (the rest were exact).
    dynamics : {"single_integrator", "unicycle"}
        The robots' model.
    headings : ndarray, shape (k, R), or None
        Unicycles: the recorded robots' headings phi at ``record_times``, radians
        (unwrapped); None for single integrators.
    final_headings : ndarray, shape (N,), or None
        Unicycles: every robot's heading at t_final.
    lookahead : float or None
        Unicycles: l, the distance of the controlled point ahead of each body.
    max_forward_speed, max_turn_rate : float or None
        Unicycles: the largest |v| (length units / s) and |omega| (rad / s) commanded,
        before saturation, over all working robots and steps; ``max_speed`` is then the
        largest speed ||u_p|| of the controlled points.
    forward_speed_limit, turn_rate_limit : float or None
        Unicycles: the limits v and omega were clipped to (None for none). Then
        ``saturated_steps`` and ``saturated_robot_steps`` count the clips of v and of
        omega (a robot clipped in both counts twice) and ``over_limit_robots`` the robots
        commanded above either limit (1 + SPEED_TOLERANCE), with their control points.
    dt : float
        Nominal step, seconds.
    n_robots : int
        N at the start.
    wall_time : float
        Seconds spent in :func:`simulate`.
    step_maps : ndarray, shape (m, 2, 3)
        Row k: the affine map [E_k | b_k] the step from ``times[k]`` applied to every
        working robot, q_i(t_{k+1}) = E_k q_i(t_k) + b_k (Remark 6), as the exact step
        computed it; NaN for a per-robot step (Euler: not one affine map) and for the
        last row (no step follows t_final). :class:`controller.Ensemble` composes them
        into q_i(t) = d(t) + A(t) q_i(0).
    step_poses : ndarray, shape (m, N, 3), or None
        Unicycles run with ``record_steps``: every robot's pose (body centre x, y and
        heading phi, unwrapped) at every observation; a failed robot's stays where it
        stopped. None otherwise.
    step_commands : ndarray, shape (m, N, 2), or None
        With ``step_poses``: the (v, omega) each robot held from ``times[k]`` to
        ``times[k+1]`` (after the clip to the limits; zero for a stopped robot; the
        last row NaN, no step follows t_final). :class:`controller.UnicycleEnsemble`
        rebuilds every robot between steps from them by the same arcs.
    """

    times: NDArray[np.float64]
    observed: NDArray[np.float64]
    exact: NDArray[np.float64]
    described: NDArray[np.float64]
    commanded: NDArray[np.float64]
    alive_count: NDArray[np.int64]
    record_times: NDArray[np.float64]
    recorded_robots: NDArray[np.int64]
    positions: NDArray[np.float64]
    alive: NDArray[np.bool_]
    final_positions: NDArray[np.float64]
    failures_applied: tuple[tuple[int, float], ...]
    max_speed: float
    saturated_steps: int
    saturated_robot_steps: int
    speed_limit: float | None
    max_commanded_speed: float
    over_limit_robots: NDArray[np.int64]
    over_limit_times: NDArray[np.float64]
    over_limit_positions: NDArray[np.float64]
    integrator: Literal["exact-affine", "euler", "exact-affine+euler", "unicycle-arc"]
    euler_steps: int
    dynamics: Literal["single_integrator", "unicycle"]
    headings: NDArray[np.float64] | None
    final_headings: NDArray[np.float64] | None
    lookahead: float | None
    max_forward_speed: float | None
    max_turn_rate: float | None
    forward_speed_limit: float | None
    turn_rate_limit: float | None
    dt: float
    n_robots: int
    wall_time: float
    step_maps: NDArray[np.float64]
    step_poses: NDArray[np.float64] | None
    step_commands: NDArray[np.float64] | None

    def __post_init__(self) -> None:
        m = self.times.shape[0]
        for name in ("observed", "exact", "described", "commanded"):
            require_shape("Simulation", name, getattr(self, name), (m, None))
        require_shape("Simulation", "step_maps", self.step_maps, (m, 2, 3))
        k, r = self.record_times.shape[0], self.recorded_robots.shape[0]
        require_shape("Simulation", "positions", self.positions, (k, r, 2))
        require_shape("Simulation", "alive", self.alive, (k, r))
        if self.headings is not None:
            require_shape("Simulation", "headings", self.headings, (k, r))
        if self.step_poses is not None:
            require_shape("Simulation", "step_poses", self.step_poses, (m, None, 3))
            n = self.step_poses.shape[1]
            require_shape("Simulation", "step_commands", self.step_commands, (m, n, 2))

    def robot_record(self) -> dict[str, NDArray]:
        """The recorded robots by field name (``record_times`` ... ``final_positions``).

        Returns
        -------
        dict of str to ndarray
            ``record_times``, ``recorded_robots``, ``positions``, ``alive`` and
            ``final_positions``, in this order (e.g. the arrays of a ``.npz`` file);
            for unicycles also ``headings`` and ``final_headings``.
        """
        record = {name: getattr(self, name) for name in _ROBOT_RECORD}
        if self.headings is not None:
            record.update(headings=self.headings, final_headings=self.final_headings)
        return record


def _failure_items(failures: Sequence, n: int) -> list[tuple[float, int]]:
    items = []
    for k, f in enumerate(failures):
        robot, when = (f.robot, f.time) if hasattr(f, "robot") else f
        if isinstance(robot, bool) or not isinstance(robot, int | np.integer):
            raise ValueError(f"failures[{k}].robot: expected an integer, got {robot!r}")
        if not 0 <= robot < n:
            raise ValueError(f"failures[{k}].robot: expected 0 <= robot < {n}, got {robot}")
        if not (math.isfinite(when) and when >= 0.0):
            raise ValueError(f"failures[{k}].time: expected a time >= 0 s, got {when!r}")
        items.append((float(when), int(robot)))
    if len({r for _, r in items}) != len(items):
        raise ValueError("failures: expected each robot to fail at most once")
    if n - len(items) < _MIN_ALIVE:
        raise ValueError(
            f"failures: {len(items)} of {n} robots fail, leaving {n - len(items)}; "
            f"the observer needs at least {_MIN_ALIVE}"
        )
    return sorted(items)


def _check_count(name: str, value: object) -> None:
    validation.integer(value, name, 1)


def _want_progress(progress: bool | None, work: float) -> bool:
    if progress is not None:
        return bool(progress)
    if "PYTEST_CURRENT_TEST" in os.environ or not sys.stderr.isatty():
        return False
    return work * _SECONDS_PER_ROBOT_STEP > 2.0


def _check_inputs(
    t_final: float,
    dt: float,
    observer_noise: float,
    actuation_noise: float,
    max_speed: float | None,
    record_every: int,
    monitor_every: int,
    record_robots: int | None,
) -> None:
    """Reject malformed arguments of :func:`simulate` with a message naming each."""
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final: expected a duration > 0 s, got {t_final!r}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a time step > 0 s, got {dt!r}")
    for name, value in (("observer_noise", observer_noise), ("actuation_noise", actuation_noise)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name}: expected a standard deviation >= 0, got {value!r}")
    if max_speed is not None and not (math.isfinite(max_speed) and max_speed > 0.0):
        raise ValueError(f"max_speed: expected a speed > 0 or None, got {max_speed!r}")
    _check_count("record_every", record_every)
    _check_count("monitor_every", monitor_every)
    if record_robots is not None:
        _check_count("record_robots", record_robots)


def _exact_step_wanted(
    integrator: str, rate: Callable | None, actuation_noise: float, max_speed: float | None
) -> bool:
    """Whether the run may take the exact affine group step (True) or is per-robot Euler.

    With a speed limit the exact step is taken on the steps where no robot saturates
    (see :meth:`_Loop.move`): ``max_speed`` alone does not force Euler.
    """
    affine = rate is not None and actuation_noise == 0.0
    if integrator == "auto":
        return affine
    if integrator == "exact-affine":
        if not affine or max_speed is not None:
            raise ValueError(
                "integrator: 'exact-affine' needs law (41) or (53) without actuation noise "
                "or saturation ('auto' steps exactly while no robot saturates)"
            )
        return True
    if integrator == "euler":
        return False
    raise ValueError(f"integrator: expected 'auto', 'exact-affine' or 'euler', got {integrator!r}")


def _integrator_name(euler_steps: int, n_steps: int) -> str:
    """How the run was integrated: every step exactly, every step by Euler, or both."""
    if euler_steps == 0:
        return "exact-affine"
    return "euler" if euler_steps == n_steps else "exact-affine+euler"


def _step_times(t_final: float, dt: float) -> NDArray[np.float64]:
    """Observation times: K - 1 steps of length dt and a last one ending exactly at t_final."""
    n_steps = max(1, math.ceil(t_final / dt - 1e-9))
    times = np.minimum(np.arange(n_steps + 1) * dt, t_final)
    times[-1] = t_final
    return times


def _affine_map(
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    Q: NDArray,
    out: NDArray,
    S: NDArray,
    W: NDArray,
    sums: _MomentSums | None = None,
) -> None:
    """out <- A Q + b for positions Q (2, n), row by row, block by block; out may be Q.

    Per-column arithmetic: out_x = a00 x + a01 y + b0 and out_y = a10 x + a11 y + b1,
    with no (2, n) temporary and no matrix product (single-threaded, no BLAS); each
    block of ``_BLOCK`` robots is read and written once, and its scratch products sit
    in the cache-sized prefixes of the scratch rows S and W (length >= min(n, _BLOCK)).
    With ``sums``, each block of ``out`` is added to them while it is still in cache
    (the next observation's moments, without another pass over memory).
    """
    (a00, a01), (a10, a11) = np.asarray(A, dtype=float).tolist()
    b0, b1 = float(b[0]), float(b[1])
    x, y = Q
    ox, oy = out
    n = x.size
    size = min(n, _BLOCK)
    for start in range(0, n, size):
        stop = min(n, start + size)
        bx, by, cx, cy = x[start:stop], y[start:stop], ox[start:stop], oy[start:stop]
        s, w = S[: stop - start], W[: stop - start]
        np.multiply(bx, a10, out=s)  # a10 x before x is overwritten (out may be Q)
        np.multiply(bx, a00, out=cx)
        np.multiply(by, a01, out=w)
        cx += w
        cx += b0
        np.multiply(by, a11, out=cy)
        cy += s
        cy += b1
        if sums is not None:
            sums.add(cx, cy, s, w)


def _euler_map(
    Q: NDArray,
    U: NDArray,
    h: float,
    S: NDArray,
    W: NDArray,
    sums: _MomentSums,
    *,
    rate: tuple[NDArray, NDArray] | None = None,
    Z: NDArray | None = None,
    speeds: _SpeedLog | None = None,
    t: float = math.nan,
    ids: NDArray[np.int64] | None = None,
) -> None:
    """Forward Euler Q <- Q + h U in place, block by block, adding each moved block to ``sums``.

    Each block of ``_BLOCK`` robots is done whole while it is in cache: with ``rate``
    = (M, c), its velocities are first computed as u = M q + c (law (41) as in
    Remark 6) into a cache-sized scratch block, and U is neither read nor written;
    without it, they are read from U; with ``speeds``, they are checked and clipped to the limit
    (:meth:`_SpeedLog.clip_block`, the over-limit robots recorded at their step-start
    positions); the actuation noise ``Z`` is added; then the block moves. The caller
    brackets the pass with ``speeds.begin_step()`` and ``speeds.end_step()``.
    """
    x, y = Q
    n = x.size
    size = min(n, _BLOCK)
    # With the rate, the velocities live only in a cache-sized scratch block (U is not written).
    scratch = np.empty((2, size)) if rate is not None else None
    for start in range(0, n, size):
        stop = min(n, start + size)
        cut = slice(start, stop)
        bx, by = x[cut], y[cut]
        s, w = S[: stop - start], W[: stop - start]
        if scratch is not None:
            V = scratch[:, : stop - start]
            _affine_map(rate[0], rate[1], Q[:, cut], V, s, w)
        else:
            V = U[:, cut]
        vx, vy = V
        if speeds is not None:
            # Without noise the step h is folded into the clipping factor (V <- h clip(u)).
            block_ids = None if ids is None else ids[cut]
            scale = h if Z is None else 1.0
            speeds.clip_block(V, s, w, t=t, ids=block_ids, Q=Q[:, cut], scale=scale)
        if Z is not None:
            vx += Z[0, cut]
            vy += Z[1, cut]
        if speeds is None or Z is not None:
            V *= h
        bx += vx
        by += vy
        sums.add(bx, by, s, w)


def _unicycle_map(
    group: _Group,
    unicycle: Unicycle,
    h: float,
    *,
    rate: tuple[NDArray, NDArray] | None,
    Z: NDArray | None,
    logs: tuple[_SpeedLog, _SpeedLog, _SpeedLog],
    t: float,
    steps: _StepLog | None = None,
) -> None:
    """Unicycles along their arcs for one step, block by block, in place, summing the moments.

    For each block of ``_BLOCK`` robots while it is in cache: the velocity u_p of each
    control point by law (41) (u = M p + c with ``rate`` = (M, c), Remark 6, else read
    from ``group.U``), plus the actuation noise ``Z``; its speed ||u_p|| logged; the
    commands (v, omega) of :func:`controller.unicycle.unicycle_commands`, logged and
    clipped to the limits (``logs`` = (point speed, forward speed, turn rate), each
    bracketed by the caller); then each unicycle moves along its exact arc
    (:func:`controller.unicycle._move_points`) and the points moved are added to
    ``group.sums``. ``steps``: the (v, omega) held are stored there.
    """
    Q, phi, E, S, W, ids = group.Q, group.phi, group.E, group.S, group.W, group.ids
    speeds, forward, turning = logs
    lookahead = unicycle.lookahead
    n = Q.shape[1]
    size = min(n, _BLOCK)
    # Scratch: the block's u_p, then (v, 0) and (omega, 0) for the logs' clip_block.
    V = np.empty((2, size))
    C = np.zeros((2, size))
    for start in range(0, n, size):
        stop = min(n, start + size)
        cut, b = slice(start, stop), stop - start
        bx, by, bphi = Q[0, cut], Q[1, cut], phi[cut]
        s, w = S[:b], W[:b]
        u = V[:, :b]
        if rate is not None:
            _affine_map(rate[0], rate[1], Q[:, cut], u, s, w)
        else:
            u[...] = group.U[:, cut]
        if Z is not None:
            u += Z[:, cut]
        block_ids, block_q = ids[cut], Q[:, cut]
        speeds.clip_block(u, s, w)  # the points' speeds: logged, never clipped
        c, sn = E[0, cut], E[1, cut]  # cos phi, sin phi (views: the arcs update them)
        v, omega = _commands(c, sn, u[0], u[1], lookahead)  # (*) of controller.unicycle
        command = C[:, :b]
        for value, log in ((v, forward), (omega, turning)):
            command[0] = value
            command[1] = 0.0
            log.clip_block(command, s, w, t=t, ids=block_ids, Q=block_q)
            value[...] = command[0]
        if steps is not None:
            steps.hold(block_ids, v, omega)
        _move_points(bx, by, bphi, v, omega, h, lookahead, c, sn)
        group.sums.add(bx, by, s, w)


def _peak_speed2(U: NDArray, S: NDArray, W: NDArray) -> float:
    """The largest squared speed of the velocities U (2, n), block by block (S, W scratch)."""
    n = U.shape[1]
    peak2 = 0.0
    for start in range(0, n, _BLOCK):
        stop = min(n, start + _BLOCK)
        s, w = S[: stop - start], W[: stop - start]
        np.multiply(U[0, start:stop], U[0, start:stop], out=s)
        np.multiply(U[1, start:stop], U[1, start:stop], out=w)
        s += w
        peak2 = max(peak2, float(s.max()))
    return peak2


def _wishart_2(dof: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """A draw of the 2 x 2 Wishart matrix W_2(dof, I): sum of dof outer products g g^T."""
    if dof <= 0:
        return np.zeros((2, 2))
    if dof == 1:
        g = rng.standard_normal(2)
        return np.outer(g, g)
    # Bartlett: W = T T^T, T lower triangular, T_11^2 ~ chi2(dof), T_22^2 ~ chi2(dof - 1).
    t11, t22 = math.sqrt(rng.chisquare(dof)), math.sqrt(rng.chisquare(dof - 1))
    T = np.array([[t11, 0.0], [rng.standard_normal(), t22]])
    return T @ T.T


def _noisy_moments(n: int, moments: tuple, std: float, rng: np.random.Generator) -> tuple:
    """The moments of the positions as measured with N(0, std^2 I) noise per robot, drawn exactly.

    Let D be the (n, 2) centred true positions, C = D^T D = L L^T, and Z the noise
    (iid N(0, std^2)). The noisy centroid is mu + (sum z_i) / n, and the noisy centred
    sums are C + D^T Z + Z^T D + Z^T J Z with J = I - 1 1^T / n. Write V = D L^-T
    (orthonormal, orthogonal to 1) and Y = V^T Z: then D^T Z = L Y, and Z^T J Z =
    Y^T Y + Z^T (J - V V^T) Z, where the last term is std^2 W_2(n - 3, I) (J - V V^T
    projects on n - 3 dimensions), independent of Y and of sum z_i. So the noisy sums
    are (L + Y^T)(L + Y^T)^T + std^2 W with Y, sum z_i / (std sqrt(n)) iid N(0, 1): the
    same law as measuring each robot, from nine random numbers instead of 2 n.
    """
    mu, sxx, sxy, syy = moments
    eigenvalues, R = np.linalg.eigh(np.array([[sxx, sxy], [sxy, syy]]))
    L = R * np.sqrt(np.maximum(eigenvalues, 0.0))  # any L with L L^T = C
    g = rng.standard_normal(6)
    mean = mu + (std / math.sqrt(n)) * g[:2]
    K = L + std * g[2:].reshape(2, 2).T
    C = K @ K.T + std * std * _wishart_2(n - 3, rng)
    return mean, float(C[0, 0]), float(C[0, 1]), float(C[1, 1])


def _cross_left(px: float, py: float, qx: float, qy: float, x: NDArray, y: NDArray) -> NDArray:
    """Whether each point (x, y) lies strictly left of the directed line p -> q."""
    return (qx - px) * (y - py) - (qy - py) * (x - px) > 0.0


def _hull_columns(Q: NDArray[np.float64], S: NDArray, W: NDArray) -> NDArray[np.int64]:
    """Columns of Q (2, n) at the vertices of the convex hull (empty: too many to pay).

    Points strictly inside the octagon of the extreme robots in eight directions are
    dropped first (Akl-Toussaint), then Andrew's monotone chain runs on the rest.
    Collinear points on an edge are left out: a convex function (the speed of an
    affine velocity field) takes its maximum over a segment at an end.
    """
    x, y = Q
    np.add(x, y, out=S)
    np.subtract(x, y, out=W)
    # Extreme robots in directions 0, 45, ..., 315 degrees: counter-clockwise on the hull.
    order = [x.argmax(), S.argmax(), y.argmax(), W.argmin()]
    order += [x.argmin(), S.argmin(), y.argmin(), W.argmax()]
    corners = [int(c) for k, c in enumerate(order) if c != order[k - 1]]
    if len(set(corners)) >= 3:
        inside = np.ones(x.size, dtype=bool)
        for p, q in zip(corners, corners[1:] + corners[:1], strict=True):
            inside &= _cross_left(x[p], y[p], x[q], y[q], x, y)
        candidates = np.flatnonzero(~inside)
    else:
        candidates = np.arange(x.size)
    if candidates.size > _MAX_HULL_CANDIDATES:
        return np.empty(0, dtype=np.int64)
    candidates = candidates[np.lexsort((y[candidates], x[candidates]))]
    px, py = x[candidates].tolist(), y[candidates].tolist()

    def chain(indices) -> list[int]:
        kept: list[int] = []
        for k in indices:
            while len(kept) >= 2:
                i, j = kept[-2], kept[-1]
                if (px[j] - px[i]) * (py[k] - py[i]) - (py[j] - py[i]) * (px[k] - px[i]) > 0.0:
                    break
                kept.pop()
            kept.append(k)
        return kept

    lower = chain(range(len(px)))
    upper = chain(range(len(px) - 1, -1, -1))
    return candidates[np.array(lower[:-1] + upper[:-1], dtype=np.int64)]


class _Group:
    """The working robots in flat buffers of 2 N floats, allocated once.

    Positions are kept in a (2, n) layout, rows contiguous, so that phi and the affine
    map stream each row. ``Q`` (positions), ``U`` (velocities), ``Z`` (noise) are
    (2, n) views of the buffers and ``S``, ``W`` scratch rows of length n; they are
    re-cut only when robots fail (n shrinks).
    """

    def __init__(
        self,
        q0: NDArray[np.float64],
        noisy: bool,
        headings: NDArray[np.float64] | None = None,
        lookahead: float = 0.0,
    ) -> None:
        n = q0.shape[0]
        self._q = np.empty(2 * n)
        self._q[:] = q0.T.ravel()
        # Unicycles: Q holds the control points p_i (what phi and law (41) see), ``phi``
        # their headings; the bodies stand ``lookahead`` behind the points.
        self.lookahead = float(lookahead)
        self._phi = None if headings is None else np.array(headings, dtype=float)
        # (cos phi_i, sin phi_i), kept along with phi by the arcs' addition formulas.
        self._dir = None
        if headings is not None:
            self._dir = np.concatenate([np.cos(self._phi), np.sin(self._phi)])
        self.stopped_headings = None if headings is None else np.full(n, np.nan)
        self._u = np.empty(2 * n)
        self._z = np.empty(2 * n) if noisy else None
        self._s = np.empty(n)
        self._w = np.empty(n)
        self.ids = np.arange(n)
        self.slot = np.arange(n)  # slot[i] = column of robot i in Q, -1 once failed
        self.stopped = np.full((n, 2), np.nan)  # where failed robots stand
        self._hull: NDArray[np.int64] | None = None
        self._cut(n)

    def _cut(self, n: int) -> None:
        self.n = n
        self.Q, self.U = (buf[: 2 * n].reshape(2, n) for buf in (self._q, self._u))
        self.Z = None if self._z is None else self._z[: 2 * n].reshape(2, n)
        self.phi = None if self._phi is None else self._phi[:n]
        self.E = None if self._dir is None else self._dir[: 2 * n].reshape(2, n)
        self.S, self.W = self._s[:n], self._w[:n]
        self._hull = None
        self.sums: _MomentSums | None = None  # moment sums of Q, filled while moving

    def drop(self, failing: list[int]) -> None:
        """[BK04] Remark 8: the robots ``failing`` stop where they are; N <- N - 1 each."""
        cols = self.slot[failing]
        self.stopped[failing] = self.bodies(cols).T
        if self.phi is not None:
            self.stopped_headings[failing] = self.phi[cols]
        # Robots inside the hull leave it unchanged; a failing hull robot forces a new one.
        hull_ids = None if self._hull is None else self.ids[self._hull]
        if hull_ids is not None and np.isin(failing, hull_ids).any():
            hull_ids = None
        keep = np.ones(self.n, dtype=bool)
        keep[cols] = False
        compact = self.Q[:, keep]
        headings = None if self.phi is None else self.phi[keep]
        directions = None if self.E is None else self.E[:, keep]
        self._cut(compact.shape[1])
        self.Q[...] = compact
        if headings is not None:
            self.phi[...] = headings
            self.E[...] = directions
        self.ids = self.ids[keep]
        self.slot[failing] = -1
        self.slot[self.ids] = np.arange(self.n)
        if hull_ids is not None:
            self._hull = self.slot[hull_ids]

    def moments(self) -> tuple[NDArray, float, float, float]:
        """Centroid and centred second-moment sums of the working robots (one pass if not known)."""
        if self.sums is not None:
            return self.sums.moments()
        return _second_moments(self.Q.T)

    def hull(self) -> NDArray[np.int64] | None:
        """Columns of the robots at the vertices of the group's convex hull, or None.

        An affine map with det > 0 maps the hull of the robots onto the hull of their
        images, vertex to vertex, so the columns stay valid over exact steps (the
        flow A(h) of :func:`group_step` has det > 0, Remark 7); they are recomputed
        only after a robot of the hull fails. None when the hull is too large to pay.
        """
        if self._hull is None:
            self._hull = _hull_columns(self.Q, self.S, self.W)
        return None if self._hull.size == 0 else self._hull

    def forget_hull(self) -> None:
        """Drop the hull after a step that was not one affine map (it is found anew)."""
        self._hull = None

    def noise(self, std: float, rng: np.random.Generator) -> NDArray[np.float64]:
        """Gaussian noise of standard deviation ``std``, shape (2, n), in the noise buffer."""
        Z = self.Z
        rng.standard_normal(out=Z)
        Z *= std
        return Z

    def bodies(self, cols: NDArray[np.int64] | slice = slice(None)) -> NDArray[np.float64]:
        """Where the robots of columns ``cols`` are, shape (2, k): Q, or for unicycles the
        body centres x_i = p_i - l (cos phi_i, sin phi_i) behind their points."""
        if self.phi is None:
            return self.Q[:, cols]
        return self.Q[:, cols] - self.lookahead * self.E[:, cols]

    def final_positions(self) -> NDArray[np.float64]:
        """Every robot (body centre), working or stopped, shape (N, 2)."""
        final = self.stopped.copy()
        final[self.ids] = self.bodies().T
        return final

    def final_headings(self) -> NDArray[np.float64] | None:
        """Every unicycle's heading, working or stopped, shape (N,); None for points."""
        if self.phi is None:
            return None
        final = self.stopped_headings.copy()
        final[self.ids] = self.phi
        return final


class _StepLog:
    """Every unicycle's pose at every observation and the (v, omega) it held over each step.

    5 N (m) numbers: rows of :attr:`Simulation.step_poses` and ``step_commands``.
    """

    def __init__(self, n_total: int, n_steps: int) -> None:
        self.poses = np.empty((n_steps + 1, n_total, 3))
        self.commands = np.zeros((n_steps + 1, n_total, 2))  # a stopped robot holds (0, 0)
        self.commands[-1] = np.nan  # no step follows t_final
        self._k = 0

    def record(self, k: int, group: _Group) -> None:
        """Store every robot's pose at step ``k`` (a stopped one where it stopped)."""
        self._k = k
        poses = self.poses[k]
        poses[:, :2] = group.stopped
        poses[:, 2] = group.stopped_headings
        poses[group.ids, :2] = group.bodies().T
        poses[group.ids, 2] = group.phi

    def hold(self, ids: NDArray[np.int64], v: NDArray, omega: NDArray) -> None:
        """The (v, omega) the robots ``ids`` hold over the step from the last recorded one."""
        self.commands[self._k, ids, 0] = v
        self.commands[self._k, ids, 1] = omega


class _Recorder:
    """Positions of a bounded subset of robots every ``record_every`` steps (and the last)."""

    def __init__(
        self, n_total: int, n_steps: int, record_every: int, record_robots, rng, headings: bool
    ) -> None:
        if record_robots is None or record_robots >= n_total:
            self.robots = np.arange(n_total)
        else:
            self.robots = np.sort(rng.choice(n_total, size=record_robots, replace=False))
        self.steps = sorted({*range(0, n_steps + 1, record_every), n_steps})
        self.index = {k: j for j, k in enumerate(self.steps)}
        self.positions = np.empty((len(self.steps), self.robots.size, 2))
        self.alive = np.empty((len(self.steps), self.robots.size), dtype=bool)
        self.headings = np.empty((len(self.steps), self.robots.size)) if headings else None

    def record(self, k: int, group: _Group) -> None:
        """Store the recorded robots at step ``k`` if it is a recording step."""
        j = self.index.get(k)
        if j is None:
            return
        cols = group.slot[self.robots]
        working = cols >= 0
        self.alive[j] = working
        self.positions[j] = group.stopped[self.robots]
        self.positions[j, working] = group.bodies(cols[working]).T
        if self.headings is not None:
            self.headings[j] = group.stopped_headings[self.robots]
            self.headings[j, working] = group.phi[cols[working]]


def _checked_command(policy: Policy, t: float, a_obs: NDArray) -> tuple[NDArray, NDArray]:
    """(a_described, a_dot) of the policy at t, of the shape of a and finite."""
    described, a_dot = policy(t, a_obs.copy())
    described = np.asarray(described, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    if described.shape != a_obs.shape or a_dot.shape != a_obs.shape:
        raise ValueError(
            f"policy: expected (a_described, a_dot) of shape {a_obs.shape}, "
            f"got {described.shape} and {a_dot.shape} at t = {t:.6g} s"
        )
    if not (np.all(np.isfinite(described)) and np.all(np.isfinite(a_dot))):
        raise ValueError(f"policy: returned a non-finite command at t = {t:.6g} s")
    return described, a_dot


#: Relative tolerance on the speed limit for round-off: a robot counts as faster than
#: ``max_speed`` when its commanded speed exceeds max_speed (1 + 1e-9).
SPEED_TOLERANCE = 1e-9

#: A block with fewer than 1 in this many robots over the speed limit clips those alone.
_SPARSE_CLIP = 8


class _SpeedLog:
    """The largest commanded speed, the saturation counts and the robots above the limit.

    A step's velocities are checked and clipped block by block (:meth:`begin_step`,
    :meth:`clip_block` for each block while it is in cache, :meth:`end_step`), or all at
    once with :meth:`clip`; the scratch is preallocated, no N-sized temporary is formed.

    Parameters
    ----------
    max_speed : float or None
        The limit, length units per second; None for none.
    n_robots : int
        N at the start (robot ids are 0 .. N - 1).
    """

    def __init__(self, max_speed: float | None, n_robots: int = 0) -> None:
        self.limit = max_speed
        # The squared limit, and the squared speed above which a robot is recorded as faster.
        self._limit2 = math.inf if max_speed is None else float(max_speed) ** 2
        self._tolerated2 = (
            math.inf if max_speed is None else (max_speed * (1.0 + SPEED_TOLERANCE)) ** 2
        )
        self.top = 0.0
        self.top_commanded = 0.0
        self.saturated_steps = 0
        self.saturated_robot_steps = 0
        # Robots whose commanded speed exceeded the limit: id, time and position of the first time.
        self._over_ids: list[NDArray[np.int64]] = []
        self._over_times: list[NDArray[np.float64]] = []
        self._over_positions: list[NDArray[np.float64]] = []
        self._flagged = np.zeros(n_robots, dtype=bool)
        self._unflagged = n_robots  # robots not yet recorded (0: nothing left to look for)
        self._within = np.empty(_BLOCK, dtype=bool)  # scratch: robots at or under the limit
        self._step_peak2 = 0.0
        self._step_clipped = 0

    def begin_step(self) -> None:
        """Start a step: its blocks follow."""
        self._step_peak2 = 0.0
        self._step_clipped = 0

    def end_step(self) -> bool:
        """Close a step; whether any robot of it was clipped."""
        peak = math.sqrt(self._step_peak2)
        self.top_commanded = max(self.top_commanded, peak)
        clipped = self._step_clipped > 0
        if clipped:
            self.saturated_steps += 1
            self.saturated_robot_steps += self._step_clipped
            peak = float(self.limit)
        self.top = max(self.top, peak)
        return clipped

    def note_top(self, peak2: float) -> None:
        """Record the squared top speed ``peak2`` of a step in which no robot saturates."""
        self.begin_step()
        self._step_peak2 = peak2
        self.end_step()

    def clip_block(
        self,
        U: NDArray,
        S: NDArray,
        W: NDArray,
        *,
        t: float = math.nan,
        ids: NDArray[np.int64] | None = None,
        Q: NDArray | None = None,
        scale: float = 1.0,
    ) -> None:
        """Check one block of velocities U (2, b), b <= ``_BLOCK``, clipping them in place.

        S and W are scratch rows of length b. With ``ids`` (robot of each column) and
        ``Q`` (their positions at the step start, (2, b)), robots whose commanded speed
        first exceeds the limit (1 + SPEED_TOLERANCE) at time t are recorded (see
        :meth:`over_limit`). With ``scale`` the clipped velocities are also multiplied
        by it (an Euler step's h, folded into the clipping factor: one pass fewer).
        """
        np.multiply(U[0], U[0], out=S)
        np.multiply(U[1], U[1], out=W)
        S += W
        peak2 = float(S.max()) if S.size else 0.0
        if peak2 > self._step_peak2:
            self._step_peak2 = peak2
        if not peak2 > self._limit2:
            if scale != 1.0:
                U *= scale
            return
        limit, tolerated = self.limit, self._tolerated2
        within = self._within[: S.size]
        np.less_equal(S, self._limit2, out=within)
        clipped = S.size - int(np.count_nonzero(within))
        self._step_clipped += clipped
        if ids is not None and peak2 > tolerated and self._unflagged:
            self._record_over(t, ids, Q, S > tolerated)
        # Clip ||u_i|| to max_speed, keeping the direction: u_i *= max_speed / ||u_i||
        # (times ``scale``).
        if clipped * _SPARSE_CLIP < S.size:
            # Few robots over the limit: the square roots of those alone, not of the
            # whole block (a square root costs about 5 multiplications here).
            cols = np.flatnonzero(~within)
            if scale != 1.0:
                U *= scale
            U[:, cols] *= limit / np.sqrt(S[cols])
            return
        np.sqrt(S, out=S)
        with np.errstate(divide="ignore"):
            np.divide(limit * scale, S, out=S)
        if clipped < S.size:  # the robots within the limit: scale (0 speed: inf -> scale);
            np.minimum(S, scale, out=S)  # a copy masked by them cost 4 ms per 10^6 robots
        U *= S

    def clip(self, U: NDArray, S: NDArray, W: NDArray, **where: Any) -> bool:
        """One step's velocities U (2, n), checked and clipped block by block in place.

        S and W are scratch rows of length >= min(n, ``_BLOCK``); ``where`` holds the
        keywords of :meth:`clip_block` for the whole step (``t``, ``ids`` of shape (n,),
        ``Q`` of shape (2, n)), cut into blocks here. Returns whether any robot was clipped.
        """
        self.begin_step()
        n = U.shape[1]
        ids, Q = where.pop("ids", None), where.pop("Q", None)
        for start in range(0, n, _BLOCK):
            cut = slice(start, min(n, start + _BLOCK))
            b = cut.stop - start
            block_ids = None if ids is None else ids[cut]
            block_q = None if Q is None else Q[:, cut]
            self.clip_block(U[:, cut], S[:b], W[:b], ids=block_ids, Q=block_q, **where)
        return self.end_step()

    def _record_over(self, t: float, ids: NDArray, Q: NDArray | None, over: NDArray) -> None:
        """Record the robots ``ids[over]`` not recorded yet (``over``: a mask of the block)."""
        first, last = int(ids[0]), int(ids[-1])
        if (
            last - first == ids.size - 1
            and last < self._flagged.size
            and (ids.size == 1 or int(np.min(ids[1:] - ids[:-1])) >= 1)
        ):
            # b ids rising by at least 1 from first to first + b - 1 are first..last in
            # order (a block with no failed robot): their flags are a slice, and only
            # the robots not recorded yet are gathered below.
            over &= ~self._flagged[first : last + 1]
        cols = np.flatnonzero(over)
        robots = ids[cols]
        if robots.size and int(robots.max()) >= self._flagged.size:
            grown = np.zeros(int(robots.max()) + 1, dtype=bool)
            grown[: self._flagged.size] = self._flagged
            self._unflagged += grown.size - self._flagged.size
            self._flagged = grown
        new = ~self._flagged[robots]
        if np.any(new):
            self._flagged[robots[new]] = True
            self._over_ids.append(robots[new].astype(np.int64))
            count = int(np.count_nonzero(new))
            self._unflagged -= count
            self._over_times.append(np.full(count, float(t)))
            pos = np.full((count, 2), np.nan) if Q is None else Q[:, cols[new]].T
            self._over_positions.append(np.array(pos, dtype=float))

    def over_limit(self) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """(robots, first times, positions there) of the robots commanded above the limit."""
        if not self._over_ids:
            return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2))
        ids = np.concatenate(self._over_ids)
        order = np.argsort(ids, kind="stable")
        times = np.concatenate(self._over_times)[order]
        return ids[order], times, np.concatenate(self._over_positions)[order]


class _Loop:
    """One run of the observer loop of [BK04] Fig. 1: observe, command, move, record."""

    def __init__(
        self, group, policy, observe, law, rate, exact, noises, speeds, rng, unicycle=None
    ) -> None:
        self.group, self.policy, self.observe, self.law = group, policy, observe, law
        self.rate, self.exact, self.rng, self.speeds = rate, exact, rng, speeds
        # Unicycles: their dynamics and the logs of the forward speed and the turn rate.
        self.unicycle = unicycle
        if unicycle is not None:
            n = group.slot.size
            self.forward = _SpeedLog(unicycle.max_speed, n)
            self.turning = _SpeedLog(unicycle.max_turn_rate, n)
        self.observer_noise, self.actuation_noise = noises
        self.euler_steps = 0  # steps integrated by per-robot Euler
        self._saturating = False  # the last Euler step clipped a robot: stay with Euler
        self.rows: dict[str, list] = {"observed": [], "exact": [], "described": [], "commanded": []}
        self.step_maps: list[NDArray[np.float64]] = []  # [E | b] per step, NaN for Euler
        self.steps: _StepLog | None = None  # unicycles with record_steps: every pose, (v, omega)

    def observe_and_command(self, t: float) -> tuple[NDArray, NDArray]:
        """Measure a = phi(q) (with the observer's noise), ask the policy, keep the rows."""
        group = self.group
        Q = group.Q
        from_moments = _MOMENT_STATES.get(self.observe)
        # Observer: a = phi(q) of the working robots, (15), (28), (29) (or (50)).
        if from_moments is not None:
            moments = group.moments()
            a_true = from_moments(group.n, *moments)
            a_obs = a_true
            if self.observer_noise > 0.0:
                noisy = _noisy_moments(group.n, moments, self.observer_noise, self.rng)
                a_obs = from_moments(group.n, *noisy)
        else:
            a_obs, a_true = self._observe_robots(Q)
        described, a_dot = _checked_command(self.policy, t, a_obs)
        self.rows["observed"].append(a_obs)
        self.rows["exact"].append(a_true)
        self.rows["described"].append(described)
        self.rows["commanded"].append(a_dot)
        return described, a_dot

    def _observe_robots(self, Q: NDArray) -> tuple[NDArray, NDArray]:
        """(measured, true) phi of a general observer, each robot measured with noise."""
        group = self.group
        a_true = np.asarray(self.observe(Q.T), dtype=float)
        if self.observer_noise > 0.0:
            Z = group.noise(self.observer_noise, self.rng)
            Z += Q
            a_obs = np.asarray(self.observe(Z.T), dtype=float)
        else:
            a_obs = a_true
        return a_obs, a_true

    def move(self, described: NDArray, a_dot: NDArray, h: float, t: float = math.nan) -> None:
        """Apply the robot law with (a_described, a_dot) held over a step of h seconds from t.

        Exact unless saturating: where the exact step is allowed (``self.exact``), it is
        taken whenever no robot's commanded speed exceeds the limit (checked on the
        hull, :meth:`_record_exact_speeds`); otherwise the step is per-robot Euler with
        clipped velocities. After an Euler step with a limit the motion is no longer one
        affine map, so the hull is recomputed before the next exact step; while the
        Euler steps keep saturating the run stays with them (a hull costs more than a
        step at N = 10^6), and the first Euler step that clips no robot ends the episode.
        """
        self.step_maps.append(np.full((2, 3), np.nan))  # NaN unless the exact step below
        if self.exact and not self._saturating:
            if self._record_exact_speeds(described, a_dot, t):
                group = self.group
                mu, mu_dot = described[MU], a_dot[MU]
                # The exact affine group step: q_i <- mu + mu' h + A(h) (q_i - mu) = A q_i + b.
                E = _GROUP_STEPS[self.law](described, a_dot, h)
                b = mu + h * mu_dot - E @ mu
                group.sums = _MomentSums()
                _affine_map(E, b, group.Q, group.Q, group.S, group.W, group.sums)
                self.step_maps[-1] = np.column_stack((E, b))
                return
        if self.unicycle is not None:
            self._unicycle_step(described, a_dot, h, t)
            return
        self._euler_step(described, a_dot, h, t)

    def _euler_step(self, described: NDArray, a_dot: NDArray, h: float, t: float) -> None:
        """Per-robot forward Euler with the law's velocities, noisy, clipped to the limit."""
        group = self.group
        Q, U = group.Q, group.U
        mu, mu_dot = described[MU], a_dot[MU]
        rate = None
        if self.rate is not None:
            # [BK04] (41) as in Remark 6: u_i = mu' + M (q_i - mu) = M q_i + (mu' - M mu).
            M = np.asarray(self.rate(described, a_dot), dtype=float)
            rate = (M, mu_dot - M @ mu)
        else:
            U[...] = np.asarray(self.law(Q.T, described, a_dot), dtype=float).T
        Z = group.noise(self.actuation_noise, self.rng) if self.actuation_noise > 0.0 else None
        self.speeds.begin_step()
        group.sums = _MomentSums()
        _euler_map(
            Q, U, h, group.S, group.W, group.sums, rate=rate, Z=Z, speeds=self.speeds, t=t,
            ids=group.ids,
        )  # fmt: skip
        clipped = self.speeds.end_step()
        self.euler_steps += 1
        if self.exact:
            group.forget_hull()
            self._saturating = clipped

    def _unicycle_step(self, described: NDArray, a_dot: NDArray, h: float, t: float) -> None:
        """Every unicycle along its exact arc with the (v, omega) of its point's law (41)."""
        group = self.group
        mu, mu_dot = described[MU], a_dot[MU]
        rate = None
        if self.rate is not None:
            M = np.asarray(self.rate(described, a_dot), dtype=float)
            rate = (M, mu_dot - M @ mu)
        else:
            group.U[...] = np.asarray(self.law(group.Q.T, described, a_dot), dtype=float).T
        Z = group.noise(self.actuation_noise, self.rng) if self.actuation_noise > 0.0 else None
        logs = (self.speeds, self.forward, self.turning)
        for log in logs:
            log.begin_step()
        group.sums = _MomentSums()
        _unicycle_map(group, self.unicycle, h, rate=rate, Z=Z, logs=logs, t=t, steps=self.steps)
        for log in logs:
            log.end_step()

    def _record_exact_speeds(self, described: NDArray, a_dot: NDArray, t: float) -> bool:
        """Record the top speed of law (41) / (53) at the step start if no robot saturates.

        The speed ||mu' + M (q_i - mu)|| is a convex function of q_i, so its maximum
        over the group is taken at a vertex of the convex hull: only those robots are
        evaluated (all of them when the hull is unavailable). Returns False, recording
        nothing, when the top speed exceeds the limit: the step must then be per-robot
        Euler with clipping (which records every robot's speed).
        """
        group = self.group
        mu, mu_dot = described[MU], a_dot[MU]
        M = np.asarray(self.rate(described, a_dot), dtype=float)
        limit = self.speeds.limit
        hull = group.hull()
        if hull is None:
            _affine_map(M, mu_dot - M @ mu, group.Q, group.U, group.S, group.W)
            peak2 = _peak_speed2(group.U, group.S, group.W)
        else:
            U = M @ (group.Q[:, hull] - mu[:, None]) + mu_dot[:, None]
            peak2 = float(np.max(U[0] * U[0] + U[1] * U[1]))
        if limit is not None and peak2 > limit * limit:
            return False
        self.speeds.note_top(peak2)
        return True

    def run(self, step_times, dt, pending, recorder, monitor, monitor_every, bar):
        """Every step: drop failed robots, record, monitor, observe, command, move.

        Returns
        -------
        alive_count : ndarray of int, shape (m,)
        applied : list of (int, float)
            (robot, time at which the observer dropped it).
        """
        group = self.group
        n_steps = step_times.size - 1
        alive_count = np.empty(n_steps + 1, dtype=np.int64)
        applied: list[tuple[int, float]] = []
        for k in range(n_steps + 1):
            t = float(step_times[k])
            # [BK04] Remark 8: a broken robot stops and the observer drops it (N <- N - 1).
            if pending and pending[0][0] <= t + 1e-9 * dt:
                failing = []
                while pending and pending[0][0] <= t + 1e-9 * dt:
                    failing.append(pending.pop(0)[1])
                group.drop(failing)
                applied.extend((int(r), t) for r in failing)
            alive_count[k] = group.n
            recorder.record(k, group)
            if self.steps is not None:
                self.steps.record(k, group)
            if monitor is not None and (k % monitor_every == 0 or k == n_steps):
                ro = group.Q.T.view()
                ro.flags.writeable = False
                if group.phi is None:
                    monitor(t, ro, group.ids)
                else:  # unicycles: the bodies, and the points that phi and (41) see
                    bodies = group.bodies().T
                    bodies.flags.writeable = False
                    monitor(t, bodies, group.ids, points=ro)
            described, a_dot = self.observe_and_command(t)
            if k == n_steps:
                break
            self.move(described, a_dot, float(step_times[k + 1] - step_times[k]), t)
            if bar is not None:
                bar.update(1)
        return alive_count, applied


def simulate(
    q0: ArrayLike,
    policy: Policy,
    t_final: float,
    *,
    dt: float,
    observe: Callable[[NDArray], NDArray] = abstract_state,
    law: Callable[[NDArray, NDArray, NDArray], NDArray] = robot_velocities,
    integrator: Literal["auto", "exact-affine", "euler"] = "auto",
    failures: Sequence = (),
    observer_noise: float = 0.0,
    actuation_noise: float = 0.0,
    max_speed: float | None = None,
    record_every: int = 1,
    record_robots: int | None = None,
    rng: np.random.Generator | int | None = None,
    monitor: Monitor | None = None,
    monitor_every: int | None = None,
    progress: bool | None = None,
    dynamics: Unicycle | None = None,
    record_steps: bool = False,
) -> Simulation:
    """Run the observer loop of [BK04] Fig. 1 from positions q0 for t_final seconds.

    Each step k, at t_k: (1) robots listed in ``failures`` whose time has come stop
    and are dropped by the observer (Remark 8, N <- N - 1); (2) the observer measures
    a = observe(q) of the working robots, each position with Gaussian noise of std
    ``observer_noise`` if set; (3) ``policy(t_k, a)`` returns the description
    ``a_described`` of a that the law must use and the command a_dot; (4) every working
    robot moves under ``law`` with (a_described, a_dot) held over the step.

    The integrator (exact affine steps for law (41) and (53), per-robot Euler with
    actuation noise, saturation or another law) is described in the module docstring.

    Unicycles (``dynamics`` a :class:`controller.Unicycle`): the observer measures phi
    of the control points p_i = x_i + l (cos phi_i, sin phi_i), law (41) commands their
    velocities, (*) of :mod:`controller.unicycle` turns them into (v, omega), clipped
    to the unicycle's limits and held over the step, and every unicycle moves along its
    exact arc (``integrator`` "unicycle-arc"). The monitor then sees the body centres
    and, as ``points=``, the control points.

    Parameters
    ----------
    q0 : array_like, shape (N, 2), or (N, 3) for unicycles
        Initial robot positions, N >= 3; unicycles: poses (x, y, phi) of the bodies.
    policy : callable
        ``policy(t, a) -> (a_described, a_dot)``, arrays of shape (d,), e.g.
        :func:`stabilizing_policy` for (42) or the tracking policy of (43).
    t_final : float
        Duration, seconds, > 0. Steps have length ``dt`` except a shorter last one.
    dt : float
        Observer period and step, seconds, > 0.
    observe : callable
        phi: (N, 2) -> (d,); :func:`controller.abstract_state` (default) or
        :func:`controller.abstract_state_centroid_spread`.
    law : callable
        Robot law ``law(q, a, a_dot) -> (N, 2)``; :func:`controller.robot_velocities`
        (41) (default) or :func:`controller.robot_velocities_centroid_spread` (53).
    integrator : {"auto", "exact-affine", "euler"}
        "auto" takes the exact affine step when the law has a known affine rate and
        there is no actuation noise, on every step where no robot saturates (see
        above); "exact-affine" refuses a ``max_speed``.
    failures : sequence of Failure or (robot, time)
        Robots that stop ([BK04] Remark 8).
    observer_noise : float
        Std of the observer's position measurement noise, length units. For
        :func:`controller.abstract_state` and
        :func:`controller.abstract_state_centroid_spread`, which read the positions only
        through their centroid and second moments, the noisy moments are drawn from their
        exact joint law (nine random numbers a step, see ``_noisy_moments``) rather than
        from 2 N per-robot draws; other observers see each noisy position.
    actuation_noise : float
        Std of the velocity error added to each robot per step, length units / s.
    max_speed : float or None
        Saturation of each robot's speed, length units / s; None for none.
    record_every : int
        Record robot positions every this many steps (and at t_final).
    record_robots : int or None
        Record at most this many robots (a random subset, sorted), None for all.
    rng : numpy Generator, int or None
        Source of the noises and of the recorded subset.
    monitor : callable, optional
        ``monitor(t, q, ids)`` called with the true positions of all working robots,
        shape (n, 2) read-only, at t_0, every ``monitor_every`` steps and at t_final:
        lets a caller check every robot without storing them all.
    monitor_every : int, optional
        Stride for ``monitor``; defaults to ``record_every``.
    progress : bool or None
        Show a tqdm bar; None shows it when stderr is a terminal, not under pytest,
        and the run is expected to take over ~2 s.
    dynamics : Unicycle or None
        None for single integrators q_i' = u_i (saturated at ``max_speed``); a
        :class:`controller.Unicycle` for unicycles (its own limits, ``max_speed`` None).
    record_steps : bool
        Unicycles only: keep every robot's pose at every observation and the (v, omega)
        it held over each step (:attr:`Simulation.step_poses`, ``step_commands``: 5 N m
        numbers, 40 bytes per robot and step), the exact record of
        :class:`controller.UnicycleEnsemble`.

    Returns
    -------
    Simulation

    Raises
    ------
    ValueError
        On malformed arguments, or when the policy returns a non-finite command.
    DegenerateShapeError
        If the robots become collinear (s2 = 0, [BK04] Remark 4).
    """
    start_wall = _time.perf_counter()
    q0, headings = _start(q0, dynamics, integrator, max_speed)
    n_total = q0.shape[0]
    monitor_every = record_every if monitor_every is None else monitor_every
    _check_inputs(
        t_final, dt, observer_noise, actuation_noise, max_speed, record_every, monitor_every,
        record_robots,
    )  # fmt: skip
    rate = _AFFINE_RATES.get(law)
    exact = dynamics is None and _exact_step_wanted(integrator, rate, actuation_noise, max_speed)
    pending = _failure_items(failures, n_total)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    step_times = _step_times(t_final, dt)
    n_steps = step_times.size - 1
    recorder = _Recorder(
        n_total, n_steps, record_every, record_robots, rng, headings=dynamics is not None
    )
    per_robot_observer_noise = observer_noise > 0.0 and observe not in _MOMENT_STATES
    group = _Group(
        q0,
        noisy=per_robot_observer_noise or actuation_noise > 0.0,
        headings=headings,
        lookahead=0.0 if dynamics is None else dynamics.lookahead,
    )
    speeds = _SpeedLog(max_speed, n_total)
    noises = (observer_noise, actuation_noise)
    loop = _Loop(group, policy, observe, law, rate, exact, noises, speeds, rng, dynamics)
    if record_steps:
        if dynamics is None:
            raise ValueError(
                "record_steps: expected only for unicycles (single integrators' exact "
                "record is Simulation.step_maps), got True without dynamics"
            )
        loop.steps = _StepLog(n_total, n_steps)
    outcome = _run_loop(loop, step_times, pending, recorder, monitor, monitor_every, progress, dt)
    return _simulation(
        loop, step_times, recorder, group, speeds, outcome, max_speed, dt, start_wall
    )


def _start(
    q0: ArrayLike, dynamics: Unicycle | None, integrator: str, max_speed: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The positions phi and law (41) start from, and the unicycles' headings (or None).

    Unicycles: q0 are poses of the bodies; the loop works on their control points.
    """
    if dynamics is None:
        return as_positions(q0, name="q0", minimum=_MIN_ALIVE), None
    if not isinstance(dynamics, Unicycle):
        raise ValueError(
            f"dynamics: expected None or controller.Unicycle, got a {type(dynamics).__name__}"
        )
    if integrator != "auto":
        raise ValueError(
            "integrator: unicycles move along their exact arcs, expected 'auto', "
            f"got {integrator!r}"
        )
    if max_speed is not None:
        raise ValueError(
            "max_speed: unicycles are limited by dynamics.max_speed and max_turn_rate, "
            f"expected None, got {max_speed!r}"
        )
    poses = np.asarray(q0, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] < _MIN_ALIVE:
        raise ValueError(
            f"q0: expected unicycle poses (x, y, phi) of shape (N, 3), N >= {_MIN_ALIVE}, "
            f"got {poses.shape}"
        )
    if not np.all(np.isfinite(poses)):
        raise ValueError("q0: poses must be finite, got NaN or inf")
    return dynamics.control_points(poses), poses[:, 2].copy()


def _run_loop(
    loop: _Loop,
    step_times: NDArray[np.float64],
    pending: list[tuple[float, int]],
    recorder: _Recorder,
    monitor: Monitor | None,
    monitor_every: int,
    progress: bool | None,
    dt: float,
) -> tuple[NDArray, list]:
    """Run the loop over all steps, behind a tqdm bar when :func:`_want_progress` says so."""
    n_steps = step_times.size - 1
    n_total = loop.group.slot.size
    bar = None
    if _want_progress(progress, float(n_total) * n_steps):
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", desc=f"simulate N={n_total}", mininterval=0.5)
    try:
        alive_count, applied = loop.run(
            step_times, dt, pending, recorder, monitor, monitor_every, bar
        )
    finally:
        if bar is not None:
            bar.close()
    return alive_count, applied


def _merge_over_limit(*found: tuple[NDArray, NDArray, NDArray]) -> tuple[NDArray, NDArray, NDArray]:
    """(robots, first times, positions) over several logs: each robot once, at its earliest."""
    ids = np.concatenate([f[0] for f in found])
    times = np.concatenate([f[1] for f in found])
    positions = np.concatenate([f[2] for f in found])
    order = np.lexsort((times, ids))
    ids, times, positions = ids[order], times[order], positions[order]
    first = np.ones(ids.size, dtype=bool)
    first[1:] = ids[1:] != ids[:-1]
    return ids[first], times[first], positions[first]


def _simulation(
    loop: _Loop,
    step_times: NDArray[np.float64],
    recorder: _Recorder,
    group: _Group,
    speeds: _SpeedLog,
    outcome: tuple[NDArray, list],
    max_speed: float | None,
    dt: float,
    start_wall: float,
) -> Simulation:
    """The :class:`Simulation` of a finished loop: its rows, records and speed log.

    ``outcome`` is (alive_count, applied) as :meth:`_Loop.run` returns them.
    """
    n_steps = step_times.size - 1
    n_total = group.slot.size
    alive_count, applied = outcome
    stack = {name: np.array(value) for name, value in loop.rows.items()}
    over_ids, over_times, over_positions = speeds.over_limit()
    unicycle = loop.unicycle
    saturated = (speeds.saturated_steps, speeds.saturated_robot_steps)
    if unicycle is not None:
        over_ids, over_times, over_positions = _merge_over_limit(
            loop.forward.over_limit(), loop.turning.over_limit()
        )
        saturated = tuple(
            getattr(loop.forward, name) + getattr(loop.turning, name)
            for name in ("saturated_steps", "saturated_robot_steps")
        )
    return Simulation(
        times=step_times,
        observed=stack["observed"],
        exact=stack["exact"],
        described=stack["described"],
        commanded=stack["commanded"],
        alive_count=alive_count,
        record_times=step_times[recorder.steps],
        recorded_robots=recorder.robots.astype(np.int64),
        positions=recorder.positions,
        alive=recorder.alive,
        final_positions=group.final_positions(),
        failures_applied=tuple(applied),
        max_speed=speeds.top,
        saturated_steps=saturated[0],
        saturated_robot_steps=saturated[1],
        speed_limit=None if max_speed is None else float(max_speed),
        max_commanded_speed=speeds.top_commanded,
        over_limit_robots=over_ids,
        over_limit_times=over_times,
        over_limit_positions=over_positions,
        integrator="unicycle-arc" if unicycle else _integrator_name(loop.euler_steps, n_steps),
        euler_steps=loop.euler_steps,
        dynamics="unicycle" if unicycle else "single_integrator",
        headings=recorder.headings,
        final_headings=group.final_headings(),
        lookahead=None if unicycle is None else float(unicycle.lookahead),
        max_forward_speed=None if unicycle is None else loop.forward.top_commanded,
        max_turn_rate=None if unicycle is None else loop.turning.top_commanded,
        forward_speed_limit=None if unicycle is None else unicycle.max_speed,
        turn_rate_limit=None if unicycle is None else unicycle.max_turn_rate,
        dt=float(dt),
        n_robots=n_total,
        wall_time=_time.perf_counter() - start_wall,
        step_maps=np.array([*loop.step_maps, np.full((2, 3), np.nan)]).reshape(n_steps + 1, 2, 3),
        step_poses=None if loop.steps is None else loop.steps.poses,
        step_commands=None if loop.steps is None else loop.steps.commands,
    )
