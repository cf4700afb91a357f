"""Checks before the solver runs, and the human-readable diagnosis after a failed solve.

:func:`precheck` finds what makes a planning problem infeasible on its face, from the
geometry alone: a start region that already crosses an obstacle or leaves its first
cell, a goal that cannot fit the last cell, consecutive cells that do not overlap, a
cell or an overlap too narrow for the thinnest region the planner allows. Each
finding is one sentence naming the place, what was needed and what was found.

:func:`describe_violation` evaluates the containment constraints of the NLP on a
(failed) trajectory with the exact support functions of the regions (21), (22) of
[BK04] and names the phase, cell, edge and time of the worst violation.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller import INDEX, Region, region_of
from planner.problem import Cell, PlanningProblem
from planner.separation import required_stretch
from planner.verify import _check_samples, containment_margins

__all__ = ["check_limits", "describe_violation", "precheck"]

_REGION_NOUN = {"ellipse": "concentration ellipse", "rectangle": "spanning rectangle"}
#: Orientations tried when the goal shape is fixed but its orientation is free.
_GOAL_ANGLES = 180
#: Relative tolerance of the geometric tests (a region touching an edge still fits).
_TOL = 1e-9


def _fmt(x: float) -> str:
    """A length for a sentence: 3 significant digits, no exponent for usual sizes."""
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0.0 else f"{x:.2e}"


def _point(p: NDArray[np.float64] | tuple[float, float]) -> str:
    return f"({_fmt(float(p[0]))}, {_fmt(float(p[1]))})"


def _edge(cell: Cell, j: int) -> str:
    """'the edge from (x0, y0) to (x1, y1)' of half-plane j of the cell."""
    coords = np.asarray(cell.polygon.exterior.coords)[:-1]
    edges = np.roll(coords, -1, axis=0) - coords
    coords = coords[np.linalg.norm(edges, axis=1) > 1e-12]  # as Cell.__post_init__
    start, end = coords[j], coords[(j + 1) % len(coords)]
    return f"the edge from {_point(start)} to {_point(end)}"


def _region(problem: PlanningProblem, a: ArrayLike) -> Region:
    return region_of(
        a, problem.region, n=problem.n_robots, p=problem.probability, radius=problem.radius
    )


def _describe_region(problem: PlanningProblem, region: Region) -> str:
    """'the concentration ellipse (semi-axes 12.9 x 8.0)' or the rectangle with its sides."""
    h1, h2 = region.half_axes
    if problem.region == "ellipse":
        return f"the concentration ellipse (semi-axes {_fmt(h1)} x {_fmt(h2)})"
    return f"the spanning rectangle (sides {_fmt(2 * h1)} x {_fmt(2 * h2)})"


def _support_margins(region: Region, cell: Cell) -> NDArray[np.float64]:
    """b_j - h(n_j) for each half-plane of the cell, with the exact support function h."""
    normals, offsets = cell.halfplanes
    return offsets - region.support(normals)


def _width(geometry: shapely.Geometry) -> float:
    """Diameter of the largest disc inside a polygon (0 for an empty or thin one)."""
    if geometry.is_empty or geometry.area <= 0.0:
        return 0.0
    xmin, ymin, xmax, ymax = geometry.bounds
    tolerance = 1e-6 * max(xmax - xmin, ymax - ymin)
    radius_line = shapely.maximum_inscribed_circle(geometry, tolerance)
    # The line runs from the centre to the nearest boundary point; the algorithm is
    # accurate to ``tolerance``, so add it back: the width is never under-reported.
    return 2.0 * (radius_line.length + tolerance)


def _check_region_in_world(problem: PlanningProblem, region: Region, what: str) -> list[str]:
    """Findings for a region (grown by r) that crosses an obstacle or leaves the bounds."""
    found = []
    polygon = region.polygon()
    described = _describe_region(problem, region)
    bounds = shapely.box(*problem.bounds)
    if not bounds.contains(polygon):
        out = polygon.difference(bounds)
        found.append(
            f"{what}: {described} leaves the world bounds {tuple(problem.bounds)} "
            f"(area {_fmt(out.area)} outside)"
        )
    for k, obstacle in enumerate(problem.obstacles):
        if polygon.intersects(obstacle) and not polygon.touches(obstacle):
            overlap = polygon.intersection(obstacle).area
            found.append(
                f"{what}: {described} crosses obstacle {k} (area {_fmt(overlap)} inside it)"
            )
    return found


def _check_region_in_cell(
    problem: PlanningProblem, region: Region, cell: Cell, what: str, which: str
) -> list[str]:
    margins = _support_margins(region, cell)
    j = int(np.argmin(margins))
    if margins[j] >= -_TOL * max(1.0, abs(float(cell.offsets[j]))):
        return []
    return [
        f"{what}: {_describe_region(problem, region)} is not inside the {which} cell "
        f"{cell.label}: it crosses {_edge(cell, j)} by {_fmt(-float(margins[j]))}"
    ]


def _feasible_centres(cell: Cell, spread: NDArray[np.float64]) -> shapely.Geometry:
    """Centres mu with n_j . mu <= b_j - spread_j for all j: a convex polygon, maybe empty."""
    normals, offsets = cell.halfplanes
    xmin, ymin, xmax, ymax = cell.polygon.bounds
    size = 4.0 * max(xmax - xmin, ymax - ymin, 1.0)
    centre = np.array([(xmin + xmax) / 2.0, (ymin + ymax) / 2.0])
    region = shapely.box(*(centre - size), *(centre + size))
    for n, c in zip(normals, offsets - spread, strict=True):
        tangent = np.array([-n[1], n[0]])
        foot = centre + (c - n @ centre) * n  # on the line n . x = c
        half = shapely.Polygon(
            [
                foot + 2 * size * tangent,
                foot - 2 * size * tangent,
                foot - 2 * size * tangent - 4 * size * n,
                foot + 2 * size * tangent - 4 * size * n,
            ]
        )
        region = region.intersection(half)
        if region.is_empty:
            break
    return region


def _spread(problem: PlanningProblem, cell: Cell, theta: float, s: tuple[float, float]) -> NDArray:
    """h(n_j) - n_j . mu of the region of shape s at angle theta, for each cell normal."""
    region = _region(problem, np.array([0.0, 0.0, theta, s[0], s[1]]))
    return region.support(cell.halfplanes[0])


def _check_goal(problem: PlanningProblem) -> list[str]:
    goal, last = problem.goal, problem.cells[-1]
    found: list[str] = []
    if goal.mu is not None and not last.polygon.covers(shapely.Point(goal.mu)):
        found.append(
            f"goal.mu: the goal centre {_point(goal.mu)} is not inside the last cell {last.label}"
        )
    if goal.s is None:
        return found
    s = (float(goal.s[0]), float(goal.s[1]))
    circle = math.isclose(s[0], s[1], rel_tol=1e-12)
    angles = (
        [0.0 if goal.theta is None else float(goal.theta)]
        if goal.theta is not None or circle
        else list(np.linspace(0.0, math.pi, _GOAL_ANGLES, endpoint=False))
    )
    theta_for_sentence = 0.0 if goal.theta is None else float(goal.theta)
    if goal.mu is not None:
        best, best_theta, best_j = -math.inf, angles[0], 0
        for theta in angles:
            margins = _support_margins(_region(problem, np.array([*goal.mu, theta, *s])), last)
            j = int(np.argmin(margins))
            if margins[j] > best:
                best, best_theta, best_j = float(margins[j]), theta, j
        if best < -_TOL * max(1.0, abs(float(last.offsets[best_j]))):
            region = _region(problem, np.array([*goal.mu, best_theta, *s]))
            orient = (
                f"at theta = {best_theta:.3g} rad"
                if goal.theta is not None
                else f"even at its best orientation (theta = {best_theta:.3g} rad)"
            )
            if circle:
                orient = "(a circle: orientation does not matter)"
            found.append(
                f"goal: {_describe_region(problem, region)} at {_point(goal.mu)} {orient} is not "
                f"inside the last cell {last.label}: it crosses {_edge(last, best_j)} "
                f"by {_fmt(-best)}"
            )
        return found
    # Centre free: the shape fits when some centre keeps every half-plane.
    if not any(
        not _feasible_centres(last, _spread(problem, last, th, s)).is_empty for th in angles
    ):
        region = _region(problem, np.array([0.0, 0.0, theta_for_sentence, *s]))
        orient = "at the goal orientation" if goal.theta is not None else "at any orientation"
        found.append(
            f"goal.s: {_describe_region(problem, region)} does not fit in the last cell "
            f"{last.label} {orient} (the cell is {_fmt(_width(last.polygon))} wide)"
        )
    return found


def _min_width_and_diameter(geometry: shapely.Geometry) -> tuple[float, float]:
    """Minimal width and diameter of a convex polygon (0, 0 for an empty one).

    The minimal width of a convex polygon is attained with one side flush with an edge:
    min over edges of the largest distance of a vertex from the edge's line.
    """
    if geometry.is_empty or geometry.area <= 0.0:
        return 0.0, 0.0
    hull = geometry.convex_hull
    v = np.asarray(hull.exterior.coords)[:-1]
    e = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(e, axis=1)
    keep = length > 1e-12
    n = np.column_stack([e[keep, 1], -e[keep, 0]]) / length[keep, None]
    heights = np.abs(np.einsum("evk,ek->ev", v[None, :, :] - v[keep][:, None, :], n))
    width = float(np.min(np.max(heights, axis=1)))
    diameter = float(np.max(np.linalg.norm(v[:, None, :] - v[None, :, :], axis=2)))
    return width, diameter


def _check_density(
    problem: PlanningProblem, geometry: shapely.Geometry, name: str, s_min: float,
    area_floor: float,
) -> list[str]:  # fmt: skip
    """Whether any region with s1 s2 >= area_floor and s1, s2 >= s_min can fit ``geometry``.

    Necessary conditions only (so a finding is certain): with semi-axes a >= b,
    a b = kappa sqrt(s1 s2) >= kappa sqrt(floor) ([BK04] (21), (22)); the region grown
    by r has width >= 2 (b + r) in every direction, so b <= w / 2 - r with w the minimal
    width; and it holds a segment of length 2 (a + r), so a + r <= D / 2 with D the
    diameter; and its area (pi a b for the ellipse, 4 a b for the rectangle) is at most
    the polygon's.
    """
    kappa = problem.scale
    product = kappa * math.sqrt(area_floor)  # smallest a b allowed
    r = problem.radius
    width, diameter = _min_width_and_diameter(geometry)
    b_max = width / 2.0 - r
    b_min = math.sqrt(kappa * s_min)
    if b_max < b_min:
        return []  # too narrow even for s_min: reported by the width check
    a_need = max(product / b_max, math.sqrt(product))
    length = 2.0 * (a_need + r)
    noun = _REGION_NOUN[problem.region]
    area = (math.pi if problem.region == "ellipse" else 4.0) * product
    if length > diameter * (1.0 + _TOL):
        return [
            f"{name}: too short for the group under the density limit "
            f"(planner.min_area_ratio): a {noun} no wider than the {_fmt(width)} the cell "
            f"allows needs a length of at least {_fmt(length)}, the longest chord is "
            f"{_fmt(diameter)}"
        ]
    if area > geometry.area * (1.0 + _TOL):
        return [
            f"{name}: too small for the group under the density limit "
            f"(planner.min_area_ratio): the {noun} needs an area of at least {_fmt(area)}, "
            f"the cell has {_fmt(geometry.area)}"
        ]
    return []


def precheck(
    problem: PlanningProblem, s_min: float, *, area_floor: float | None = None
) -> list[str]:
    """What can be found infeasible before the solver runs, one sentence per finding.

    Checks the start region (the region of ``problem.start``, grown by r) against the
    obstacles, the bounds and the first cell; the goal centre and, when the goal fixes
    the shape, the goal region against the last cell (at its best orientation when
    theta is free); the overlap of consecutive cells; each cell crossing an obstacle;
    and the width of each cell and each overlap against the thinnest region allowed,
    whose half-axes are at least sqrt(kappa s_min) + r, kappa = N - 1 for the rectangle
    (21) and c for the ellipse (22): a disc of that radius must fit.

    Parameters
    ----------
    problem : PlanningProblem
    s_min : float
        The planner's lower bound on s1 and s2, length units squared, > 0.
    area_floor : float, optional
        The density limit s1 s2 >= area_floor (length units to the fourth) of
        ``PlannerOptions.min_area_ratio``: a fixed goal shape below it, and a cell or
        overlap too short or too small for every region it allows, are findings.

    Returns
    -------
    list of str
        Empty when nothing is wrong on its face.
    """
    if not (isinstance(s_min, int | float) and math.isfinite(s_min) and s_min > 0.0):
        raise ValueError(f"s_min: expected a finite number > 0, got {s_min!r}")
    found: list[str] = []
    cells = problem.cells
    noun = _REGION_NOUN[problem.region]

    s_start = problem.start[[INDEX["s1"], INDEX["s2"]]]
    if np.any(s_start <= 0.0):
        found.append(
            f"start: the shape is degenerate (s1 = {_fmt(s_start[0])}, s2 = {_fmt(s_start[1])}; "
            "expected both > 0, [BK04] Remark 4)"
        )
    else:
        start = _region(problem, problem.start)
        found += _check_region_in_world(problem, start, "start")
        found += _check_region_in_cell(problem, start, cells[0], "start", "first")
        if s_start.min() < s_min * (1.0 - 1e-9):
            found.append(
                f"start: min(s1, s2) = {_fmt(float(s_start.min()))} is below the planner's "
                f"minimum variance s_min = {_fmt(s_min)}"
            )
    if problem.goal.s is not None and min(problem.goal.s) < s_min * (1.0 - 1e-9):
        found.append(
            f"goal.s: min(s1, s2) = {_fmt(float(min(problem.goal.s)))} is below the planner's "
            f"minimum variance s_min = {_fmt(s_min)}"
        )
    if area_floor is not None and problem.goal.s is not None:
        root = math.sqrt(float(problem.goal.s[0]) * float(problem.goal.s[1]))
        if root < math.sqrt(area_floor) * (1.0 - 1e-9):
            found.append(
                f"goal.s: sqrt(s1 s2) = {_fmt(root)} is below the density limit "
                f"sqrt(s1 s2) >= {_fmt(math.sqrt(area_floor))} (planner.min_area_ratio times "
                "the start's): the goal region is smaller than the group may be compressed"
            )
    found += _check_goal(problem)

    for cell in cells:
        for i, obstacle in enumerate(problem.obstacles):
            overlap = cell.polygon.intersection(obstacle).area
            if overlap > _TOL * cell.polygon.area:
                found.append(
                    f"{cell.label}: the cell crosses obstacle {i} (area {_fmt(overlap)}): "
                    "keeping the group in the cell would not keep it clear of the obstacle"
                )
        if not shapely.box(*problem.bounds).buffer(1e-9).covers(cell.polygon):
            found.append(f"{cell.label}: the cell leaves the world bounds {tuple(problem.bounds)}")

    # [BK04] (21)/(22): half-axes sqrt(kappa s_k) >= sqrt(kappa s_min); grown by r.
    need = 2.0 * (math.sqrt(problem.scale * s_min) + problem.radius)
    narrow = [False] * len(cells)
    for k, cell in enumerate(cells):
        width = _width(cell.polygon)
        if width < need:
            narrow[k] = True
            found.append(
                f"{cell.label}: too narrow for the group: the thinnest allowed {noun} needs a "
                f"width of {_fmt(need)}, the cell is {_fmt(width)} wide"
            )
        elif area_floor is not None:
            density = _check_density(problem, cell.polygon, cell.label, s_min, area_floor)
            narrow[k] = bool(density)
            found += density
    for k in range(len(cells) - 1):
        cell, following = cells[k], cells[k + 1]
        overlap = cell.polygon.intersection(following.polygon)
        if overlap.is_empty or overlap.area <= _TOL * min(
            cell.polygon.area, following.polygon.area
        ):
            found.append(
                f"{cell.label} and {following.label}: consecutive cells do not overlap, so the "
                "group cannot pass from one to the next"
            )
            continue
        if narrow[k] or narrow[k + 1]:
            continue  # an overlap is no wider than its cells: already reported
        width = _width(overlap)
        name = f"the overlap of {cell.label} and {following.label}"
        if width < need:
            found.append(
                f"{name}: too narrow for the group: "
                f"the thinnest allowed {noun} needs a width of {_fmt(need)}, the overlap is "
                f"{_fmt(width)} wide"
            )
        elif area_floor is not None:
            found += _check_density(problem, overlap, name, s_min, area_floor)
    return found


def describe_violation(
    problem: PlanningProblem,
    times: ArrayLike,
    states: ArrayLike,
    phase_index: ArrayLike,
    *,
    s_min: float | None = None,
) -> str:
    """Name in words the largest violation of the cell containment constraints.

    Each sample's region must satisfy h(n_j) <= b_j for every half-plane n_j . x <= b_j
    of its phase's cell, with h the exact support function of the region grown by r
    (rectangle (21) or ellipse (22) of [BK04]). This evaluates b_j - h(n_j) on all
    samples and describes the most negative one.

    Parameters
    ----------
    problem : PlanningProblem
    times : array_like, shape (m,)
        Sample times, seconds.
    states : array_like, shape (m, 5)
        Abstract states, e.g. the last iterate of a failed solve.
    phase_index : array_like of int, shape (m,)
        Phase (cell index) of each sample.
    s_min : float, optional
        The planner's lower bound on s1, s2; when given and a variance sits on it at
        the worst sample, the sentence says the group cannot be squeezed further.

    Returns
    -------
    str
        One or two sentences.
    """
    times, states, phases = _check_samples(problem, times, states, phase_index)
    if times.size == 0:
        return "no samples were given, so no containment constraint could be evaluated"
    bad = ~(
        np.all(np.isfinite(states), axis=1)
        & np.all(states[:, [INDEX["s1"], INDEX["s2"]]] > 0.0, axis=1)
    )
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        return (
            f"at t = {times[i]:.3f} s (phase {phases[i]}, {problem.cells[phases[i]].label}) the "
            f"shape is degenerate or not finite: s1 = {states[i, 3]:.4g}, s2 = {states[i, 4]:.4g}"
        )
    margins = containment_margins(problem, states, phases)
    flat = int(np.argmin(margins))
    i, j = divmod(flat, margins.shape[1])
    worst = float(margins[i, j])
    cell = problem.cells[phases[i]]
    noun = _REGION_NOUN[problem.region]
    where = f"phase {phases[i]} ({cell.label}) at t = {times[i]:.3f} s"
    if worst >= 0.0:
        sentence = (
            f"no containment constraint is violated on the {times.size} samples; the tightest "
            f"is in {where}, {_fmt(worst)} from {_edge(cell, j)}"
        )
    else:
        sentence = (
            f"the largest containment violation is in {where}: the {noun} crosses "
            f"{_edge(cell, j)} by {_fmt(-worst)}"
        )
    if s_min is not None:
        squeezed = [
            name for name in ("s1", "s2") if states[i, INDEX[name]] <= s_min * (1.0 + 1e-3) + 1e-12
        ]
        if squeezed:
            values = ", ".join(
                f"{name} = {_fmt(float(states[i, INDEX[name]]))}" for name in squeezed
            )
            verb = "sits" if len(squeezed) == 1 else "sit"
            sentence += (
                f"; there {values} {verb} on its lower bound s_min = {_fmt(s_min)}, so the group "
                "cannot be squeezed further"
            )
    return sentence


def check_limits(problem: PlanningProblem) -> list[str]:
    """Findings that make the robots' limits unreachable before any solve (certain ones).

    - Speed: the centroid lies in the region and the region's speed bound is convex, so
      it moves no faster than max_speed; reaching goal.mu in the horizon needs
      ||goal.mu - mu(0)|| / max_speed <= horizon.

    A start more elongated than the variance bound allows is no finding: the NLP then
    leaves the separation to the verification (:func:`planner.separation.variance_bound_applies`).
    """
    findings: list[str] = []
    v_max, goal = problem.max_speed, problem.goal.mu
    if v_max is not None and problem.horizon is not None and goal is not None:
        dist = math.dist(goal, (float(problem.start[0]), float(problem.start[1])))
        if dist > v_max * problem.horizon * (1.0 + _TOL):
            findings.append(
                f"horizon: {_fmt(problem.horizon)} s is too short for max_speed = "
                f"{_fmt(v_max)}: the centroid must travel {_fmt(dist)}, which needs at least "
                f"{_fmt(dist / v_max)} s, or a speed of {_fmt(dist / problem.horizon)}"
            )
    need = required_stretch(problem)
    if need is not None and need > 1.0 + _TOL:
        # At t = 0 the affine map is A = I: the start's closest pair is d0 apart already.
        findings.append(
            f"separation: the start's closest robots are d0 = "
            f"{_fmt(problem.min_pair_distance)} apart, closer than 2 r + clearance = "
            f"{_fmt(2 * problem.radius + problem.separation_clearance)}: their bodies "
            "overlap before the plan starts"
        )
    return findings
