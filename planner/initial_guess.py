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


def _worst_margin(problem: PlanningProblem, a: NDArray, cells: list[int], grow: float) -> NDArray:
    """Smallest containment margin over the listed cells of each state in ``a`` (m, 5), (m,)."""
    worst = np.full(a.shape[0], np.inf)
    for k in cells:
        n, b = problem.cells[k].halfplanes
        m = halfplane_margins(
            a, n, b, kind=problem.region, kappa=problem.scale, radius=problem.radius,
            inflation=grow - 1.0,
        )  # fmt: skip
        worst = np.minimum(worst, m.reshape(a.shape[0], -1).min(axis=1))
    return worst


def _elongate(
    problem: PlanningProblem, a: NDArray, cells: list[int], s_min: float, grow: float,
    floor: float,
) -> None:  # fmt: skip
    """Keep s1 s2 = floor (in place) and thin the minor axis until the region fits.

    The major axis stays where it is (along the path); candidates run from the round
    shape of the floor's area down to the minor variance s_min, and the first that fits
    every listed cell is taken (else the one with the largest worst margin).
    """
    major = 3 if a[3] >= a[4] else 4
    minor = 7 - major
    top = math.sqrt(floor)
    small = np.geomspace(top, min(s_min, top), _ELONGATIONS)
    cand = np.repeat(a[None, :], small.size, axis=0)
    cand[:, minor] = small
    cand[:, major] = np.maximum(floor / small, small)
    worst = _worst_margin(problem, cand, cells, grow)
    fits = np.flatnonzero(worst >= 0.0)
    a[:] = cand[fits[0] if fits.size else int(np.argmax(worst))]


def _shrink(
    problem: PlanningProblem, a: NDArray, cells: list[int], s_min: float, grow: float,
    floor: float | None = None,
) -> None:  # fmt: skip
    """Scale both variances of ``a`` (in place) so its region fits every listed cell.

    The support in direction n is n . mu + sqrt(alpha) spread(n) + r when both variances
    are scaled by alpha, so alpha = min_j ((b_j - n_j . mu - r) / spread_j)^2, at most
    1, and no variance goes below s_min. When that would take s1 s2 below ``floor``
    (the density limit), the shape is elongated instead (:func:`_elongate`).
    """
    alpha = 1.0
    for k in cells:
        n, b = problem.cells[k].halfplanes
        centre = n @ a[:2]
        margins = halfplane_margins(
            a, n, np.zeros(len(b)), kind=problem.region, kappa=problem.scale
        )
        if margins.ndim == 2:
            margins = margins.min(axis=1)
        spread = -(margins + centre)  # support minus n . mu, > 0
        room = np.maximum(b - centre - grow * problem.radius, 0.0)
        alpha = min(alpha, float(np.min(room / (grow * spread))) ** 2)
    shrunk = np.maximum(a[3:5] * alpha, s_min)
    if floor is not None and shrunk[0] * shrunk[1] < floor:
        _elongate(problem, a, cells, s_min, grow, floor)
        return
    a[3:5] = shrunk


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
    for m in range(1, _SAMPLES - 1):
        cells = {int(phase[m])}
        if m > 0 and phase[m - 1] != phase[m]:
            cells.add(int(phase[m - 1]))
        if m + 1 < _SAMPLES and phase[m + 1] != phase[m]:
            cells.add(int(phase[m + 1]))
        _shrink(problem, a[m], sorted(cells), s_min, grow, area_floor)
    if problem.goal.s is None:
        _shrink(problem, a[-1], [P - 1], s_min, grow, area_floor)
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
