"""Initial guesses for the collocation NLP: from the geometry of the cells, or from a plan.

The geometric guess follows a centroid path through the cell overlaps (start mu -> a
switch point in the overlap of cells k and k+1 -> goal mu), traversed from rest to rest
along a smooth time warp. The switch points are a pulled string: the shortest such path
with each overlap eroded so that the guessed region (21)/(22) of [BK04] fits it, so they
depend on where the path needs the cells and not on how far the cells extend beyond it
(a path through the overlaps' centroids moved with the cells' far ends and led IPOPT to
worse local optima). The shape keeps its major axis along the path and
shrinks (uniformly, not below s_min) until the region fits the phase's cell; under a
density limit (s1 s2 >= floor) a shape that would shrink below the floor is instead
elongated along the path (minor variance down, major variance up at the floor's
product) until it fits; the phase durations are proportional to the path lengths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import INDEX, STATE_DIM, nearest_description
from controller.speed_bound import speed_bound
from planner.containment import halfplane_margins
from planner.plan_result import Plan
from planner.problem import PlanningProblem

__all__ = ["Guess", "geometric_guess", "goal_description", "guess_from_plan"]

_THETA, _S1, _S2 = INDEX["theta"], INDEX["s1"], INDEX["s2"]
#: (theta, s1, s2) of a state, and (s1, s2) as a slice (they are adjacent in STATE_NAMES).
_SHAPE_INDEX = [_THETA, _S1, _S2]
_S = slice(_S1, _S2 + 1)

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


def _clip(vertices: NDArray, normals: NDArray, offsets: NDArray) -> NDArray[np.float64]:
    """The convex polygon ``vertices`` (v, 2) clipped to n_j . x <= b_j; shape (v', 2), maybe empty.

    Sutherland-Hodgman against one half-plane at a time (exact for convex polygons).
    """
    poly = np.asarray(vertices, dtype=float)
    for n, b in zip(normals, offsets, strict=True):
        if poly.shape[0] == 0:
            break
        d = poly @ n - b  # > 0 outside
        if np.all(d <= 0.0):
            continue
        nxt = np.concatenate([poly[1:], poly[:1]])
        d_nxt = np.concatenate([d[1:], d[:1]])
        inside = d <= 0.0
        cross = inside != (d_nxt <= 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            hit = poly + (nxt - poly) * (d / (d - d_nxt))[:, None]
        # Vertex i (if inside) then the crossing on edge i -> i + 1 (if any), in order.
        both = np.stack([poly, hit], axis=1).reshape(-1, 2)
        keep = np.column_stack([inside, cross]).ravel()
        poly = both[keep]
    return poly


def _min_width(cell_vertices: NDArray) -> float:
    """Minimum width of a convex polygon (v, 2): some side is flush with a caliper."""
    v = np.asarray(cell_vertices, dtype=float)
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 0.0
    normals = np.column_stack([edges[keep, 1], -edges[keep, 0]]) / lengths[keep, None]
    heights = (v @ normals.T).max(axis=0) - (v @ normals.T).min(axis=0)
    return float(heights.min()) if heights.size else 0.0


def _best_pass(
    vertices: NDArray, normals: NDArray, offsets: NDArray, a: NDArray, b: NDArray,
    prefer: float, tol: float,
) -> NDArray[np.float64]:  # fmt: skip
    """The point p of the convex polygon minimising |p - a| + |p - b|.

    Where the segment [a, b] crosses the polygon every point of the chord is optimal;
    ``prefer`` picks one: 0 its entry (nearest a), 1 its exit (nearest b), 0.5 its
    middle. Otherwise the minimiser lies on an edge: on the edge's line the minimum of
    |p - a| + |p - b| is where the line meets the segment from a to b reflected onto one
    side (both cases give the same formula), clamped to the edge since the function is
    convex along it.
    """
    d = b - a
    na, nd = normals @ a, normals @ d
    lo, hi = 0.0, 1.0
    slack = offsets + tol - na  # n.(a + t d) <= b  <=>  t nd <= slack
    pos, neg = nd > 1e-300, nd < -1e-300
    if np.any(slack[~(pos | neg)] < 0.0):
        lo, hi = 1.0, 0.0
    else:
        if pos.any():
            hi = min(hi, float(np.min(slack[pos] / nd[pos])))
        if neg.any():
            lo = max(lo, float(np.max(slack[neg] / nd[neg])))
    if lo <= hi:
        return a + ((1.0 - prefer) * lo + prefer * hi) * d
    v0 = vertices
    e = np.concatenate([v0[1:], v0[:1]]) - v0
    length = np.linalg.norm(e, axis=1)
    u = e / np.maximum(length, 1e-300)[:, None]
    w = np.column_stack([-u[:, 1], u[:, 0]])
    ua, ub = np.einsum("ij,ij->i", a - v0, u), np.einsum("ij,ij->i", b - v0, u)
    ha, hb = np.abs(np.einsum("ij,ij->i", a - v0, w)), np.abs(np.einsum("ij,ij->i", b - v0, w))
    frac = np.where(ha + hb > 0.0, ha / np.maximum(ha + hb, 1e-300), 0.0)
    s = np.clip(ua + (ub - ua) * frac, 0.0, length)
    cand = v0 + s[:, None] * u
    f = np.linalg.norm(cand - a, axis=1) + np.linalg.norm(cand - b, axis=1)
    return cand[int(np.argmin(f))]


#: Gauss-Seidel sweeps of the pulled string at most, and its relative tolerance.
_SWEEPS = 200
_STRING_TOL = 1e-9


def _pull_string(
    first: NDArray, last: NDArray, sets: list, prefer: NDArray, scale: float
) -> NDArray[np.float64]:
    """Shortest path first -> p_1 -> ... -> p_{P-1} -> last with p_k in convex set k.

    ``sets`` holds (vertices, normals, offsets) per switch. Block coordinate descent:
    each p_k in turn moves to its best point between its neighbours (:func:`_best_pass`),
    sweeping forward and back until no point moves by more than the tolerance.
    """
    pts = [np.mean(v, axis=0) for v, _, _ in sets]
    m = len(pts)
    tol = _STRING_TOL * scale
    order = list(range(m)) + list(range(m - 2, 0, -1))
    for _ in range(_SWEEPS):
        moved = 0.0
        for k in order:
            prev = first if k == 0 else pts[k - 1]
            nxt = last if k == m - 1 else pts[k + 1]
            v, n, b = sets[k]
            new = _best_pass(v, n, b, prev, nxt, float(prefer[k]), tol)
            moved = max(moved, float(np.linalg.norm(new - pts[k])))
            pts[k] = new
        if moved <= tol:
            break
    return np.asarray(pts, dtype=float).reshape(m, 2)


def _end_point(problem: PlanningProblem) -> NDArray[np.float64]:
    """Where the guessed path ends: goal mu, else the last cell's centroid, shape (2,)."""
    cells = problem.cells
    if problem.goal.mu is not None:
        return np.asarray(problem.goal.mu, dtype=float)
    if len(cells) > 1:
        return np.asarray(cells[-1].polygon.centroid.coords[0], dtype=float)
    return np.asarray(problem.start[:2], dtype=float)


def _overlap_sets(
    problem: PlanningProblem, erosion: list[NDArray | float]
) -> list[tuple[NDArray, NDArray, NDArray] | None]:
    """Each overlap of cells k, k + 1 as (vertices, normals, offsets), each half-plane's
    offset lowered by ``erosion[k]`` (a number, or one per half-plane); None if empty."""
    cells = problem.cells
    out: list[tuple[NDArray, NDArray, NDArray] | None] = []
    for k in range(len(cells) - 1):
        n = np.vstack([cells[k].normals, cells[k + 1].normals])
        b = np.concatenate([cells[k].offsets, cells[k + 1].offsets]) - erosion[k]
        v = _clip(np.asarray(cells[k].polygon.exterior.coords)[:-1], n, b)
        out.append((v, n, b) if v.shape[0] else None)
    return out


def _waypoints(
    problem: PlanningProblem, s_min: float, grow: float, area_floor: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Waypoints (P + 1, 2), their shapes (P + 1, 5) and the path fractions (P + 1,).

    The switch points are a pulled string: the shortest path from the start centroid to
    the goal centroid through the overlaps of consecutive cells, each overlap eroded so
    that the guessed region fits it there. Pass 1 erodes by the half-width of the
    thinnest region (s = s_min); pass 2 by the support of the shape the guess takes at
    each switch of pass 1 (major axis along the path, fitted to both cells under the
    density floor), which is exact for a convex overlap. Where the string runs straight
    through an overlap, the switch is taken at the end that keeps the path in the wider
    cell (the narrower one constrains the whole phase), and mid-chord when both are
    equally wide. So the switches, and with them the phase times, depend on where the
    path needs the cells, not on how far the cells extend beyond it.
    """
    cells = problem.cells
    P = len(cells)
    first, last = np.asarray(problem.start[:2], dtype=float), _end_point(problem)
    if P == 1:
        points = np.vstack([first, last])
        shapes, fractions = _way_shapes(problem, points)
        return points, shapes, fractions
    xmin, ymin, xmax, ymax = problem.bounds
    scale = max(xmax - xmin, ymax - ymin, 1e-12)
    widths = [_min_width(np.asarray(c.polygon.exterior.coords)[:-1]) for c in cells]
    prefer = np.array(
        [
            0.5 if abs(widths[k] - widths[k + 1]) <= 1e-9 * scale
            else (0.0 if widths[k + 1] > widths[k] else 1.0)
            for k in range(P - 1)
        ]
    )  # fmt: skip
    raw = _overlap_sets(problem, [0.0] * (P - 1))
    thin = grow * (math.sqrt(problem.scale * s_min) + problem.radius)
    disk = _overlap_sets(problem, [thin] * (P - 1))
    sets = [d if d is not None else r for d, r in zip(disk, raw, strict=True)]
    if any(s is None for s in sets):
        # Disjoint cells (the precheck reports them): fall back to the next cell's centroid.
        inner = [
            np.asarray(cells[k + 1].polygon.centroid.coords[0]) if s is None
            else np.mean(s[0], axis=0)
            for k, s in enumerate(sets)
        ]  # fmt: skip
        points = np.vstack([first, *inner, last])
        shapes, fractions = _way_shapes(problem, points)
        return points, shapes, fractions
    points = np.vstack([first, _pull_string(first, last, sets, prefer, scale), last])
    shapes, fractions = _way_shapes(problem, points, widths)
    # Pass 2: erode each overlap by the support of the shape the guess takes at its
    # switch, fitted (to both cells) at the overlap's centroid.
    switch = shapes[1:P].copy()
    for k, (v, _, _) in enumerate(raw):
        overlap = shapely.Polygon(v)
        deep = overlap.centroid if overlap.area > 0.0 else None
        switch[k, :2] = np.mean(v, axis=0) if deep is None else np.asarray(deep.coords[0])
    member = np.zeros((P - 1, P), dtype=bool)
    member[np.arange(P - 1), np.arange(P - 1)] = True
    member[np.arange(P - 1), np.arange(1, P)] = True
    _fit(problem, switch, member, s_min, grow, area_floor)
    erosion: list[NDArray | float] = []
    for k in range(P - 1):
        n = np.vstack([cells[k].normals, cells[k + 1].normals])
        centred = switch[k].copy()
        centred[:2] = 0.0
        margins = halfplane_margins(
            centred, n, np.zeros(len(n)), kind=problem.region, kappa=problem.scale,
            radius=problem.radius, inflation=grow - 1.0,
        )  # fmt: skip
        erosion.append(-(margins.min(axis=1) if margins.ndim == 2 else margins))
    exact = _overlap_sets(problem, erosion)
    sets = [e if e is not None else s for e, s in zip(exact, sets, strict=True)]
    points = np.vstack([first, _pull_string(first, last, sets, prefer, scale), last])
    shapes, fractions = _way_shapes(problem, points, widths)
    return points, shapes, fractions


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
    big, small = max(ref[_S1], ref[_S2]), min(ref[_S1], ref[_S2])
    if goal.s is not None:
        s1, s2 = goal.s
        if abs(s1 - s2) <= 1e-6 * (s1 + s2):
            return np.array([ref[_THETA], s1, s2])
        theta = goal.theta if goal.theta is not None else ref[_THETA]
        a = nearest_description(np.array([0.0, 0.0, theta, s1, s2]), ref)
        if goal.theta is None:
            # s without theta: any orientation; keep the reference's, order s like it.
            major_first = ref[_S1] >= ref[_S2]
            order = (max(s1, s2), min(s1, s2)) if major_first else (min(s1, s2), max(s1, s2))
            return np.array([ref[_THETA], *order])
        return a[_SHAPE_INDEX]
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
    shrunk = np.maximum(a[:, _S] * alpha[:, None], s_min)
    if floor is None:
        a[:, _S] = shrunk
        return
    thin = shrunk[:, 0] * shrunk[:, 1] < floor
    a[~thin, _S] = shrunk[~thin]
    rows = np.flatnonzero(thin)
    if rows.size == 0:
        return
    top = math.sqrt(floor)
    small = np.geomspace(top, min(s_min, top), _ELONGATIONS)
    cand = np.repeat(a[rows, None, :], small.size, axis=1)  # (r, c, 5)
    major_first = a[rows, _S1] >= a[rows, _S2]
    minor = np.where(major_first, _S2, _S1)
    major = _S1 + _S2 - minor
    idx = np.arange(rows.size)
    cand[idx, :, minor] = small[None, :]
    cand[idx, :, major] = np.maximum(floor / small, small)[None, :]
    worst = _worst_margin(problem, cand, member[rows], grow)
    fits = worst >= 0.0
    choice = np.where(fits.any(axis=1), np.argmax(fits, axis=1), np.argmax(worst, axis=1))
    a[rows] = cand[idx, choice]


def _way_shapes(
    problem: PlanningProblem, points: NDArray, widths: list[float] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """States at the waypoints (P + 1, 5) and their path fractions sigma (P + 1,).

    The major axis lies along the path: at a switch, along the leg in the narrower of
    the two cells (``widths``, one per cell; the region must fit that cell there), or
    the mean of the headings in and out when the cells are equally wide. The variances
    are interpolated from the start's to the goal's by path fraction; every phase gets
    at least ``_MIN_SEGMENT`` of the path.
    """
    P = len(problem.cells)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = float(seg.sum())
    eff = seg + _MIN_SEGMENT * max(total, 1e-12) / P + 1e-12
    sigma_break = np.concatenate([[0.0], np.cumsum(eff) / eff.sum()])
    start = problem.start.copy()
    goal_shape = goal_description(problem, start)
    big0, small0 = max(start[_S1], start[_S2]), min(start[_S1], start[_S2])
    big1, small1 = max(goal_shape[1], goal_shape[2]), min(goal_shape[1], goal_shape[2])
    way = [start]
    for k in range(1, P):
        d_in = points[k] - points[k - 1]
        d_out = points[k + 1] - points[k]
        u_in = d_in / max(np.linalg.norm(d_in), 1e-12)
        u_out = d_out / max(np.linalg.norm(d_out), 1e-12)
        heading = u_in + u_out
        if widths is not None and abs(widths[k - 1] - widths[k]) > 1e-9 * max(widths):
            narrow_out = widths[k] < widths[k - 1]
            heading = u_out if narrow_out else u_in
            if np.linalg.norm(heading) < 1e-9:  # a leg of zero length: the other one
                heading = u_in if narrow_out else u_out
        if np.linalg.norm(heading) < 1e-9:
            heading = d_out
        psi = math.atan2(heading[1], heading[0])
        frac = sigma_break[k]
        big = (1 - frac) * big0 + frac * big1
        small = (1 - frac) * small0 + frac * small1
        way.append(np.concatenate([points[k], _aligned(psi, big, small, way[-1])[2:]]))
    way.append(np.concatenate([points[-1], goal_description(problem, way[-1])]))
    return np.asarray(way, dtype=float), sigma_break


#: Head room of a free-horizon guess under a speed limit: its fastest robot moves at
#: max_speed / _SPEED_MARGIN.
_SPEED_MARGIN = 1.2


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
    grow = 1.0 + inflation
    points, way, sigma_break = _waypoints(problem, s_min, grow, area_floor)
    total = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    if duration is None:
        if problem.horizon is not None:
            duration = problem.horizon
        else:
            xmin, ymin, xmax, ymax = problem.bounds
            dist = max(total, 0.05 * max(xmax - xmin, ymax - ymin))
            duration = math.sqrt(
                1.2 * problem.energy_weight * problem.n_robots * dist**2 / problem.time_weight
            )
            if problem.max_speed is not None:
                # At least the centroid path at the top speed (the whole duration when
                # energy_weight = 0, a minimum-time problem); the speed profile of the
                # warp is fixed below.
                duration = max(duration, _SPEED_MARGIN * dist / problem.max_speed)

    tau = np.linspace(0.0, 1.0, _SAMPLES)
    sigma = _smoothstep(tau)
    a = np.column_stack([np.interp(sigma, sigma_break, way[:, k]) for k in range(STATE_DIM)])
    phase = np.clip(np.searchsorted(sigma_break, sigma, side="right") - 1, 0, P - 1)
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
    if problem.max_speed is not None:
        sigma, a, duration = _paced(problem, sigma, a, duration)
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


def _paced(
    problem: PlanningProblem, sigma: NDArray, a: NDArray, duration: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The guessed path a(sigma) retimed so that its fastest robot is under the top speed.

    Under law (41) a robot's velocity mu' + M (q - mu) is linear in a_dot, so along the
    path the speed bound g = speed_bound(a, da/dsigma) (:mod:`controller.speed_bound`)
    gives the fastest robot at sigma' g. The path is reparametrised by lambda, the
    fraction of int g dsigma covered (each stretch of the path, a centroid leg or a
    shape change, gets time in proportion to the motion it needs), and traversed from
    rest to rest as lambda = smoothstep(tau), whose peak rate is 1.5 / T: the peak
    speed is then 1.5 int g dsigma / T everywhere the path moves. With a free horizon
    T is at least _SPEED_MARGIN times the duration that makes this v_max; a fixed
    horizon keeps its duration (too short a horizon leaves the guess too fast, and
    the solve may be infeasible).

    Returns
    -------
    sigma, a, duration
        The path fractions and states at the samples tau = linspace(0, 1) of the new
        warp, and the duration. Unchanged when the guess is already slow enough.
    """
    v_max = float(problem.max_speed)
    tau = np.linspace(0.0, 1.0, sigma.size)
    kind, kappa = problem.region, problem.scale
    a_dot = np.gradient(a, tau * duration, axis=0)
    if float(np.max(speed_bound(a, a_dot, kind=kind, kappa=kappa))) * _SPEED_MARGIN <= v_max:
        return sigma, a, duration
    # Unique path fractions (the smoothstep repeats none, but guard the gradient).
    keep = np.concatenate([[True], np.diff(sigma) > 0.0])
    sig, path = sigma[keep], a[keep]
    # Per segment of the piecewise-linear path: its exact rate da/dsigma, at the faster
    # of its two ends (s'/(2 s) grows as s shrinks within a segment).
    d_sig = np.diff(sig)
    rate = np.diff(path, axis=0) / d_sig[:, None]
    g = np.maximum(
        speed_bound(path[1:], rate, kind=kind, kappa=kappa),
        speed_bound(path[:-1], rate, kind=kind, kappa=kappa),
    )
    g = np.maximum(g, 1e-6 * max(float(np.max(g)), 1e-300))
    need = np.concatenate([[0.0], np.cumsum(g * d_sig)])
    if not need[-1] > 0.0:
        return sigma, a, duration
    new_sigma = np.interp(_smoothstep(tau), need / need[-1], sig)
    new_a = np.column_stack([np.interp(new_sigma, sig, path[:, k]) for k in range(a.shape[1])])
    if problem.horizon is None:
        duration = max(duration, _SPEED_MARGIN * 1.5 * float(need[-1]) / v_max)
    return new_sigma, new_a, duration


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
