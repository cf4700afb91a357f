"""Initial guesses for the collocation NLP: from the geometry of the cells, or from a plan.

The geometric guess follows a centroid path through the cell overlaps (start mu ->
the centroid of the overlap of cells k and k+1 -> goal mu), traversed from rest to rest
along a smooth time warp, with a shape that keeps its major axis along the path and
shrinks (uniformly, not below s_min) until the region fits the phase's cell; under a
density limit (s1 s2 >= floor) a shape that would shrink below the floor is instead
elongated along the path (minor variance down, major variance up at the floor's
product) until it fits; the phase durations are proportional to the path lengths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller import STATE_DIM, nearest_description
from planner.containment import halfplane_margins
from planner.plan import Plan
from planner.problem import PlanningProblem

__all__ = ["Guess", "geometric_guess", "goal_description", "guess_from_plan"]

#: Samples of the dense guess trajectory.
_SAMPLES = 401
#: Every phase gets at least this fraction of the path length (no zero-length phase).
_MIN_SEGMENT = 0.05


@dataclass(frozen=True)
class Guess:
    """A guessed trajectory on a dense grid, to be interpolated at the NLP nodes.

    Attributes
    ----------
    durations : ndarray, shape (P,)
        Phase durations, seconds, > 0.
    times : ndarray, shape (m,)
        Increasing sample times from 0 to sum(durations).
    states : ndarray, shape (m, 10)
        (a, a_dot) at the sample times (theta unwrapped).
    """

    durations: NDArray[np.float64]
    times: NDArray[np.float64]
    states: NDArray[np.float64]

    def __post_init__(self) -> None:
        if np.any(np.asarray(self.durations) <= 0.0):
            raise ValueError(f"guess.durations: expected durations > 0, got {self.durations}")
        if self.states.shape != (self.times.size, 2 * STATE_DIM):
            raise ValueError(
                f"guess.states: expected shape ({self.times.size}, 10), got {self.states.shape}"
            )

    @property
    def duration(self) -> float:
        """Total duration, seconds."""
        return float(np.sum(self.durations))

    def at(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Linear interpolation of the states at times t (rescaled to this duration), (m, 10)."""
        t = np.clip(np.asarray(t, dtype=float), self.times[0], self.times[-1])
        return np.column_stack([np.interp(t, self.times, self.states[:, k]) for k in range(10)])


def _smoothstep(tau: NDArray) -> NDArray:
    """sigma = 3 tau^2 - 2 tau^3: from rest at tau = 0 to rest at tau = 1."""
    return tau * tau * (3.0 - 2.0 * tau)


def _waypoints(problem: PlanningProblem) -> NDArray[np.float64]:
    """Start centroid, a point in each consecutive overlap, goal centroid; shape (P + 1, 2)."""
    cells = problem.cells
    points = [problem.start[:2]]
    for k in range(len(cells) - 1):
        overlap = cells[k].polygon.intersection(cells[k + 1].polygon)
        if overlap.is_empty:
            overlap = cells[k + 1].polygon
        points.append(np.asarray(overlap.centroid.coords[0]))
    if problem.goal.mu is not None:
        points.append(np.asarray(problem.goal.mu, dtype=float))
    elif len(cells) > 1:
        points.append(np.asarray(cells[-1].polygon.centroid.coords[0]))
    else:
        points.append(problem.start[:2])
    return np.asarray(points, dtype=float)


def _aligned(theta_path: float, big: float, small: float, previous: NDArray) -> NDArray:
    """The description of a shape with its major axis along theta_path nearest ``previous``."""
    a = np.array([0.0, 0.0, theta_path, big, small])
    return nearest_description(a, previous)


def goal_description(problem: PlanningProblem, reference: NDArray) -> NDArray[np.float64]:
    """(theta, s1, s2) of the goal shape in the description nearest ``reference`` (shape (5,)).

    Without a shape goal the reference shape is kept; a circle takes the reference theta;
    a theta-only goal keeps the reference variances with the major axis along theta_d.
    """
    goal, ref = problem.goal, np.asarray(reference, dtype=float)
    big, small = max(ref[3], ref[4]), min(ref[3], ref[4])
    if goal.s is not None:
        s1, s2 = goal.s
        if abs(s1 - s2) <= 1e-6 * (s1 + s2):
            return np.array([ref[2], s1, s2])
        theta = goal.theta if goal.theta is not None else ref[2]
        a = nearest_description(np.array([0.0, 0.0, theta, s1, s2]), ref)
        if goal.theta is None:
            # s without theta: any orientation; keep the reference's, order s like it.
            order = (max(s1, s2), min(s1, s2)) if ref[3] >= ref[4] else (min(s1, s2), max(s1, s2))
            return np.array([ref[2], *order])
        return a[2:]
    if goal.theta is not None:
        return _aligned(goal.theta, big, small, ref)[2:]
    return ref[2:].copy()


#: Candidate minor variances tried when elongating a shape at the density limit.
_ELONGATIONS = 32


def _worst_margin(
    problem: PlanningProblem, a: NDArray, member: NDArray, grow: float
) -> NDArray[np.float64]:
    """Smallest containment margin of each state over its cells.

    ``a`` has shape (m, c, 5) (c candidate shapes per sample) and ``member`` (m, P)
    says which cells each sample must fit; returns shape (m, c).
    """
    m, c = a.shape[:2]
    worst = np.full((m, c), np.inf)
    for k in range(len(problem.cells)):
        rows = np.flatnonzero(member[:, k])
        if rows.size == 0:
            continue
        n, b = problem.cells[k].halfplanes
        margins = halfplane_margins(
            a[rows].reshape(-1, 5), n, b, kind=problem.region, kappa=problem.scale,
            radius=problem.radius, inflation=grow - 1.0,
        )  # fmt: skip
        worst[rows] = np.minimum(worst[rows], margins.reshape(rows.size, c, -1).min(axis=2))
    return worst


def _fit(
    problem: PlanningProblem, a: NDArray, member: NDArray, s_min: float, grow: float,
    floor: float | None = None,
) -> None:  # fmt: skip
    """Fit the shape of each state in ``a`` (m, 5), in place, into the cells ``member`` (m, P).

    Both variances are scaled by alpha: the support in direction n is
    n . mu + sqrt(alpha) spread(n) + r, so alpha = min_j ((b_j - n_j . mu - r) /
    spread_j)^2 over the cells' half-planes, at most 1, and no variance goes below
    s_min. Where that would take s1 s2 below ``floor`` (the density limit), the shape
    is elongated instead: s1 s2 = floor is kept, the major axis stays where it is
    (along the path), and the minor variance runs from the round shape of the floor's
    area down to s_min; the first candidate that fits is taken (else the one with the
    largest worst margin).
    """
    m = a.shape[0]
    alpha = np.ones(m)
    for k in range(len(problem.cells)):
        rows = np.flatnonzero(member[:, k])
        if rows.size == 0:
            continue
        n, b = problem.cells[k].halfplanes
        centre = a[rows, :2] @ n.T  # (r, j)
        margins = halfplane_margins(
            a[rows], n, np.zeros(len(b)), kind=problem.region, kappa=problem.scale
        )
        if margins.ndim == 3:
            margins = margins.min(axis=2)
        spread = -(margins + centre)  # support minus n . mu, > 0
        room = np.maximum(b[None, :] - centre - grow * problem.radius, 0.0)
        alpha[rows] = np.minimum(alpha[rows], np.min(room / (grow * spread), axis=1) ** 2)
    shrunk = np.maximum(a[:, 3:5] * alpha[:, None], s_min)
    if floor is None:
        a[:, 3:5] = shrunk
        return
    thin = shrunk[:, 0] * shrunk[:, 1] < floor
    a[~thin, 3:5] = shrunk[~thin]
    rows = np.flatnonzero(thin)
    if rows.size == 0:
        return
    top = math.sqrt(floor)
    small = np.geomspace(top, min(s_min, top), _ELONGATIONS)
    cand = np.repeat(a[rows, None, :], small.size, axis=1)  # (r, c, 5)
    major_first = a[rows, 3] >= a[rows, 4]
    minor = np.where(major_first, 4, 3)
    major = 7 - minor
    idx = np.arange(rows.size)
    cand[idx, :, minor] = small[None, :]
    cand[idx, :, major] = np.maximum(floor / small, small)[None, :]
    worst = _worst_margin(problem, cand, member[rows], grow)
    fits = worst >= 0.0
    choice = np.where(fits.any(axis=1), np.argmax(fits, axis=1), np.argmax(worst, axis=1))
    a[rows] = cand[idx, choice]


def geometric_guess(
    problem: PlanningProblem,
    s_min: float,
    *,
    duration: float | None = None,
    inflation: float = 0.0,
    area_floor: float | None = None,
) -> Guess:
    """A guess from the geometry of the cells (see the module docstring).

    Parameters
    ----------
    problem : PlanningProblem
    s_min : float
        Variance floor, length units squared.
    duration : float, optional
        Total duration, seconds; defaults to the horizon, or with a free horizon to the
        duration minimising energy_weight * 1.2 N D^2 / T + time_weight * T along the
        guessed path of length D (the smooth time warp has energy 1.2 N D^2 / T).
    inflation : float
        The planner's region inflation, used when fitting the shapes.
    area_floor : float, optional
        The density limit's floor of s1 s2, length units to the fourth: shapes are
        elongated along the path rather than shrunk below it.
    """
    P = len(problem.cells)
    points = _waypoints(problem)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = float(seg.sum())
    eff = seg + _MIN_SEGMENT * max(total, 1e-12) / P + 1e-12
    sigma_break = np.concatenate([[0.0], np.cumsum(eff) / eff.sum()])
    if duration is None:
        if problem.horizon is not None:
            duration = problem.horizon
        else:
            xmin, ymin, xmax, ymax = problem.bounds
            dist = max(total, 0.05 * max(xmax - xmin, ymax - ymin))
            duration = math.sqrt(
                1.2 * problem.energy_weight * problem.n_robots * dist**2 / problem.time_weight
            )

    # Shapes at the waypoints: major axis along the path, variances interpolated.
    start = problem.start.copy()
    goal_shape = goal_description(problem, start)
    big0, small0 = max(start[3], start[4]), min(start[3], start[4])
    big1, small1 = max(goal_shape[1], goal_shape[2]), min(goal_shape[1], goal_shape[2])
    way = [start]
    for k in range(1, P):
        d_in = points[k] - points[k - 1]
        d_out = points[k + 1] - points[k]
        heading = d_in / max(np.linalg.norm(d_in), 1e-12) + d_out / max(
            np.linalg.norm(d_out), 1e-12
        )
        if np.linalg.norm(heading) < 1e-9:
            heading = d_out
        psi = math.atan2(heading[1], heading[0])
        frac = sigma_break[k]
        big = (1 - frac) * big0 + frac * big1
        small = (1 - frac) * small0 + frac * small1
        way.append(np.concatenate([points[k], _aligned(psi, big, small, way[-1])[2:]]))
    final = np.concatenate([points[-1], goal_description(problem, way[-1])])
    way.append(final)
    way = np.asarray(way)

    tau = np.linspace(0.0, 1.0, _SAMPLES)
    sigma = _smoothstep(tau)
    a = np.column_stack([np.interp(sigma, sigma_break, way[:, k]) for k in range(STATE_DIM)])
    phase = np.clip(np.searchsorted(sigma_break, sigma, side="right") - 1, 0, P - 1)
    grow = 1.0 + inflation
    # Each inner sample fits its phase's cell, and the neighbouring phase's at a switch.
    own = np.zeros((_SAMPLES, P), dtype=bool)
    own[np.arange(_SAMPLES), phase] = True
    switch = (phase[1:] != phase[:-1])[:, None]
    member = own.copy()
    member[1:, :] |= own[:-1, :] & switch
    member[:-1, :] |= own[1:, :] & switch
    member[0] = False
    member[-1] = False
    if problem.goal.s is None:
        member[-1, P - 1] = True
    inner = member.any(axis=1)
    shapes = a[inner]
    _fit(problem, shapes, member[inner], s_min, grow, area_floor)
    a[inner] = shapes
    times = tau * duration
    a_dot = np.gradient(a, times, axis=0)
    a_dot[0] = 0.0
    a_dot[-1] = 0.0
    # Phase k spans sigma_break[k]..sigma_break[k+1]: invert the time warp.
    tau_break = np.interp(sigma_break, sigma, tau)
    durations = np.diff(tau_break) * duration
    durations = np.maximum(durations, 1e-6 * duration)
    durations *= duration / durations.sum()
    return Guess(durations=durations, times=times, states=np.column_stack([a, a_dot]))


def guess_from_plan(plan: Plan, n_phases: int) -> Guess | None:
    """A guess that resamples an earlier plan (for a warm start on a different mesh).

    Returns None when the plan has no trajectory or a different number of phases.
    """
    if not plan.has_trajectory or len(plan.phases) != n_phases:
        return None
    times = plan.sample_times(8)
    a, a_dot = plan.sample(times)
    durations = np.array([ph.end - ph.start for ph in plan.phases])
    if np.any(durations <= 0.0):
        return None
    return Guess(durations=durations, times=times, states=np.column_stack([a, a_dot]))
