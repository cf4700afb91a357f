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

from controller import INDEX, Region, region_of, variances
from planner.plan_result import Plan
from planner.problem import Cell, PlanningProblem
from planner.separation import goal_stretch, imposed_variance_floor, required_stretch
from planner.verify import _check_samples, containment_margins

__all__ = [
    "check_limits",
    "describe_violation",
    "horizon_hint",
    "limits_summary",
    "plan_notes",
    "precheck",
    "shortest_centroid_path",
    "shortest_rest_to_rest_time",
    "speed_limit_hint",
]

_REGION_NOUN = {"ellipse": "concentration ellipse", "rectangle": "spanning rectangle"}
#: Orientations tried when the goal shape is fixed but its orientation is free.
_GOAL_ANGLES = 180
#: Relative tolerance of the geometric tests (a region touching an edge still fits).
_TOL = 1e-9


def _fmt(x: float) -> str:
    """A length for a sentence: 3 significant digits, no exponent for usual sizes."""
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0.0 else f"{x:.2e}"


def _fmt_up(x: float) -> str:
    """:func:`_fmt` of x, rounded up in its last digit (a bound that must be reached)."""
    text = _fmt(x)
    if float(text) >= x:
        return text
    step = 10.0 ** (math.floor(math.log10(abs(x))) - 2)  # one unit of the 3rd digit
    return _fmt(float(text) + step)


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
    """The finding for a region (grown by r) that crosses an obstacle or leaves the bounds:
    which obstacles and sides, by how much, and what would fit (one line)."""
    from planner.free_space_fit import describe_outside_free_space

    found = describe_outside_free_space(
        f"the {what} region",
        region,
        bounds=problem.bounds,
        obstacles=problem.obstacles,
        probability=problem.probability if problem.region == "ellipse" else None,
    )
    return [] if found is None else [f"{what}: {found}"]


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
        f"{_cell_remedy(cell, region)}"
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


def _cell_remedy(cell: Cell, region: Region) -> str:
    """'; it fits the cell with its centre moved by (dx, dy) to (x, y)', or that it fits
    nowhere in the cell at this size: the nearest centre that keeps every half-plane."""
    normals = cell.halfplanes[0]
    centre = np.asarray(region.center, dtype=float)
    centres = _feasible_centres(cell, region.support(normals) - normals @ centre)
    if centres.is_empty:
        return f"; at this size it fits nowhere in the cell ({_fmt(_width(cell.polygon))} wide)"
    near = shapely.get_coordinates(shapely.shortest_line(centres, shapely.Point(*centre)))[0]
    return (
        f"; it fits the cell with its centre moved by ({_fmt(near[0] - centre[0])}, "
        f"{_fmt(near[1] - centre[1])}) to {_point(near)}"
    )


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
                f"by {_fmt(-best)}{_cell_remedy(last, region)}"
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


def _thinnest_width(problem: PlanningProblem, s_floor: float) -> float:
    """Width of the thinnest region with s1, s2 >= s_floor, grown by r ([BK04] (21), (22))."""
    return 2.0 * (math.sqrt(problem.scale * s_floor) + problem.radius)


def _too_narrow_to_separate(problem: PlanningProblem, name: str, what: str, width: float) -> str:
    """The finding for a place of ``width`` too narrow for the separation's variance floor.

    The place fits half-axes b = width / 2 - r (> 0 here), so at most
    min(s1, s2) = b^2 / kappa there, i.e. sigma_min(A) = sqrt(b^2 / (kappa max s(0)))
    under the variance bound; the spacing needs sigma_min(A) >= (2 r + clearance) / d0.
    What would fit: d0 >= (2 r + clearance) / sigma_min, or (d0 fixed) 2 r + clearance <=
    alpha (width / 2 - r) with alpha = d0 / sqrt(kappa max s(0)), a radius of at most
    (alpha width / 2 - clearance) / (2 + alpha).
    """
    r, clearance, d0 = problem.radius, problem.separation_clearance, problem.min_pair_distance
    kappa = problem.scale
    s_max0 = max(float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]]))
    gap = 2.0 * r + clearance
    b = width / 2.0 - r
    s_fit = b * b / kappa
    sigma_fit = math.sqrt(s_fit / s_max0)
    stretch = gap / d0
    alpha = d0 / math.sqrt(kappa * s_max0)
    r_max = (alpha * width / 2.0 - clearance) / (2.0 + alpha)
    radius = (
        f"or a radius of at most {_fmt(r_max)}"
        if r_max > 0.0
        else f"and no radius fits with the clearance {_fmt(clearance)}"
    )
    # Whatever the path, Sigma(t) = A Sigma(0) A^T gives min s(t) >= min s(0) sigma_min^2.
    s_min0 = min(float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]]))
    cap = math.sqrt(s_fit / s_min0)
    bound = f"sigma_min(A) <= sqrt({_fmt(s_fit)} / min(s1, s2)(0) = {_fmt(s_min0)}) = {_fmt(cap)}"
    exact = (
        f"nor can any plan: there {bound}"
        if cap < stretch
        else f"a plan beyond that bound is not excluded ({bound} there)"
    )
    return (
        f"{name}: too narrow to keep the bodies apart: the {what} is {_fmt(width)} wide, so "
        f"the group must be compressed there to min(s1, s2) <= {_fmt(s_fit)}, where the "
        f"planner's variance bound guarantees only sigma_min(A) >= sqrt({_fmt(s_fit)} / "
        f"max(s1, s2)(0) = {_fmt(s_max0)}) = {_fmt(sigma_fit)}, but the separation needs "
        f"sigma_min(A) >= (2 r + clearance) / d0 "
        f"= {_fmt(gap)} / {_fmt(d0)} = {_fmt(stretch)} (r = {_fmt(r)}, "
        f"clearance = {_fmt(clearance)}, start spacing d0 = {_fmt(d0)}); {exact}; it would "
        f"fit with a start spacing d0 >= {_fmt(gap / sigma_fit)}, {radius}"
    )


def _check_start_and_goal(
    problem: PlanningProblem, s_min: float, area_floor: float | None
) -> list[str]:
    """Findings of :func:`precheck` on the start region and the goal."""
    found: list[str] = []
    cells = problem.cells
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

    return found


def _check_cells_in_world(problem: PlanningProblem) -> list[str]:
    """Findings of :func:`precheck` on cells crossing an obstacle or leaving the bounds."""
    found: list[str] = []
    cells = problem.cells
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

    return found


def _check_cell_widths(
    problem: PlanningProblem,
    s_min: float,
    s_thin: float,
    need: float,
    area_floor: float | None,
) -> tuple[list[str], list[bool]]:
    """Findings of :func:`precheck` on each cell's width; and which cells were too narrow."""
    found: list[str] = []
    cells = problem.cells
    noun = _REGION_NOUN[problem.region]
    narrow = [False] * len(cells)
    for k, cell in enumerate(cells):
        width = _width(cell.polygon)
        if width < need:
            narrow[k] = True
            found.append(
                f"{cell.label}: too narrow for the group: the thinnest allowed {noun} needs a "
                f"width of {_fmt(need)}, the cell is {_fmt(width)} wide"
            )
        elif s_thin > s_min and width < _thinnest_width(problem, s_thin):
            narrow[k] = True
            found.append(_too_narrow_to_separate(problem, cell.label, "cell", width))
        elif area_floor is not None:
            density = _check_density(problem, cell.polygon, cell.label, s_thin, area_floor)
            narrow[k] = bool(density)
            found += density
    return found, narrow


def _check_overlaps(
    problem: PlanningProblem,
    narrow: list[bool],
    s_min: float,
    s_thin: float,
    need: float,
    area_floor: float | None,
) -> list[str]:
    """Findings of :func:`precheck` on consecutive cells' overlaps, skipping narrow cells."""
    found: list[str] = []
    cells = problem.cells
    noun = _REGION_NOUN[problem.region]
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
        elif s_thin > s_min and width < _thinnest_width(problem, s_thin):
            found.append(_too_narrow_to_separate(problem, name, "overlap", width))
        elif area_floor is not None:
            found += _check_density(problem, overlap, name, s_thin, area_floor)
    return found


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
    found += _check_start_and_goal(problem, s_min, area_floor)
    found += _check_cells_in_world(problem)
    # [BK04] (21)/(22): half-axes sqrt(kappa s_k) >= sqrt(kappa s_min); grown by r. The
    # separation's variance bound raises the floor of s1, s2 to variance_floor.
    floor = imposed_variance_floor(problem)
    s_thin = s_min if floor is None else max(s_min, floor)
    need = 2.0 * (math.sqrt(problem.scale * s_min) + problem.radius)
    cell_findings, narrow = _check_cell_widths(problem, s_min, s_thin, need, area_floor)
    found += cell_findings
    found += _check_overlaps(problem, narrow, s_min, s_thin, need, area_floor)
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


def _reflex_vertices(geometry: shapely.Geometry) -> list[tuple[float, float]]:
    """The vertices where a polygon (or each part of a multipolygon) turns inwards.

    A shortest path inside a polygon bends only at such vertices (of the outer ring
    turning clockwise, of a hole turning counter-clockwise, once oriented).
    """
    out: list[tuple[float, float]] = []
    for part in getattr(geometry, "geoms", [geometry]):
        if part.is_empty or part.geom_type != "Polygon":
            continue
        part = shapely.geometry.polygon.orient(part, 1.0)  # outer ring counter-clockwise
        for ring in [part.exterior, *part.interiors]:
            v = np.asarray(ring.coords)[:-1]
            if len(v) < 3:
                continue
            before, after = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
            turn = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
            out += [tuple(p) for p in v[turn < 0.0]]  # clockwise turn of a CCW outer ring;
            # the holes of an oriented polygon run clockwise, so theirs count the same way
    return out


def shortest_centroid_path(problem: PlanningProblem, s_min: float = 0.0) -> float | None:
    """A lower bound of the length the centroid travels from mu(0) to goal.mu, or None.

    The region (grown by r) holds the disc of radius h = sqrt(kappa s_floor) + r about
    mu ([BK04] (21), (22)) with s_floor the larger of ``s_min`` and the separation's
    :func:`planner.separation.variance_floor`, and it stays in its cell, so mu stays in
    the union of the cells eroded by h. The length returned is the shortest path in
    that union (a visibility graph on the union's reflex vertices, [BK04]-free
    geometry), never more than the path the centroid takes; the straight distance when
    no such path is found (an eroded cell vanishing: the prechecks report it). None
    without a goal centre.
    """
    if problem.goal.mu is None:
        return None
    start = (float(problem.start[0]), float(problem.start[1]))
    goal = (float(problem.goal.mu[0]), float(problem.goal.mu[1]))
    straight = math.dist(start, goal)
    floor = imposed_variance_floor(problem)
    s_floor = max(s_min, 0.0 if floor is None else floor)
    h = math.sqrt(problem.scale * s_floor) + problem.radius
    eroded = [_feasible_centres(cell, np.full(len(cell.offsets), h)) for cell in problem.cells]
    union = shapely.union_all([e for e in eroded if not e.is_empty])
    if union.is_empty:
        return straight
    xmin, ymin, xmax, ymax = problem.bounds
    # Grown by a hair so that segments along the union's edges count as inside: the path
    # found is then at most the true shortest one (still a lower bound).
    inside = union.buffer(1e-9 * max(xmax - xmin, ymax - ymin, 1.0))
    shapely.prepare(inside)
    if inside.covers(shapely.LineString([start, goal])):
        return straight
    points = np.array([start, goal, *_reflex_vertices(union)], dtype=float)
    m = len(points)
    i, j = np.triu_indices(m, k=1)
    segments = shapely.linestrings(np.stack([points[i], points[j]], axis=1))
    visible = shapely.covers(inside, segments)
    cost = np.full((m, m), math.inf)
    length = np.linalg.norm(points[i] - points[j], axis=1)
    cost[i[visible], j[visible]] = length[visible]
    cost[j[visible], i[visible]] = length[visible]
    # Dijkstra from the start (node 0) to the goal (node 1) on the dense graph.
    dist = np.full(m, math.inf)
    dist[0] = 0.0
    done = np.zeros(m, dtype=bool)
    for _ in range(m):
        k = int(np.argmin(np.where(done, math.inf, dist)))
        if not math.isfinite(dist[k]) or k == 1:
            break
        done[k] = True
        dist = np.minimum(dist, dist[k] + cost[k])
    return float(dist[1]) if math.isfinite(dist[1]) else straight


def horizon_hint(problem: PlanningProblem, s_min: float = 0.0) -> str | None:
    """For a failed plan: how much of the fixed horizon the speed limit alone needs.

    None unless the problem has ``max_speed``, a fixed horizon and a goal centre. The
    sentence gives the shortest centroid path through the corridor
    (:func:`shortest_centroid_path`), the shortest horizon it allows (path / max_speed)
    and the average speed the horizon needs (path / horizon).
    """
    v_max, horizon = problem.max_speed, problem.horizon
    path = shortest_centroid_path(problem, s_min)
    if v_max is None or horizon is None or path is None:
        return None
    return (
        f"with max_speed = {_fmt(v_max)} the centroid's shortest path through the corridor "
        f"({_fmt(path)}) takes at least {_fmt(path / v_max)} s of the {_fmt(horizon)} s "
        f"horizon: an average speed of {_fmt(path / horizon)}, "
        f"{100.0 * path / (horizon * v_max):.0f} % of max_speed"
    )


def fastest_plan_hint(horizon: float, max_speed: float, fastest: float) -> str:
    """For a failed fixed-horizon plan: the verified minimum-time plan is ``fastest`` s.

    Time-scaling a plan keeps its path, so its containment and its separation, and
    scales every speed by its duration over the new one: that plan fits any horizon
    >= ``fastest`` under ``max_speed``, and the horizon at max_speed x fastest / horizon.
    """
    return (
        f"horizon: {_fmt(horizon)} s is shorter than the fastest plan found with "
        f"max_speed = {_fmt(max_speed)}, a verified minimum-time plan of {_fmt(fastest)} s: "
        f"time.horizon >= {_fmt_up(fastest)} s allows that plan slowed down, and "
        f"max_speed >= {_fmt_up(max_speed * fastest / horizon)} allows it sped up to "
        f"{_fmt(horizon)} s (time-scaled: the same path, every speed scaled)."
    )


def speed_limit_hint(
    problem: PlanningProblem, states: ArrayLike, rates: ArrayLike, s_min: float = 0.0
) -> str:
    """For a failed solve: a clause on the speed limit when the last iterate presses on it.

    Empty unless the problem has ``max_speed`` and the fastest robot of the region under
    law (41) (:func:`controller.speed_bound.speed_bound`, at the sampled last iterate
    ``states``, ``rates``) reaches 99.9 % of it. With a fixed horizon and a goal centre
    the clause adds :func:`horizon_hint`: the shortest horizon the centroid's path
    allows (a lower bound: the region's corners move faster than its centroid) and the
    speed the horizon needs.
    """
    v_max = problem.max_speed
    if v_max is None:
        return ""
    from controller.speed_bound import speed_bound

    a = np.asarray(states, dtype=float)
    a_dot = np.asarray(rates, dtype=float)
    ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(a_dot), axis=1)
    ok &= np.all(a[:, [INDEX["s1"], INDEX["s2"]]] > 0.0, axis=1)
    if not np.any(ok):
        return ""
    peak = float(np.max(speed_bound(a[ok], a_dot[ok], kind=problem.region, kappa=problem.scale)))
    if peak < v_max * (1.0 - 1e-3):
        return ""
    clause = (
        f"the speed limit binds: the last iterate moves a robot at {_fmt(peak)} against "
        f"max_speed = {_fmt(v_max)}"
    )
    hint = horizon_hint(problem, s_min)
    if hint is None:
        return f"{clause}; a higher max_speed may make it feasible"
    return f"{clause}; {hint}; a longer horizon or a higher max_speed may make it feasible"


def shortest_rest_to_rest_time(
    path: float, max_acceleration: float, max_speed: float | None
) -> float:
    """The least time to travel ``path`` from rest to rest with |acceleration| <=
    ``max_acceleration`` (and speed <= ``max_speed``): accelerate, cruise, brake.

    2 sqrt(path / a) when the top speed is not reached (path <= v^2 / a), else
    path / v + v / a.
    """
    a, v = max_acceleration, max_speed
    if v is None or path <= v * v / a:
        return 2.0 * math.sqrt(path / a)
    return path / v + v / a


def _acceleration_findings(
    problem: PlanningProblem, path: float | None, speed_found: bool
) -> list[str]:
    """The horizon an acceleration limit rules out before any solve: the centroid is a
    point of the region, so it accelerates by at most max_acceleration (and moves no
    faster than max_speed); from rest to rest along its shortest path ``path`` it needs
    :func:`shortest_rest_to_rest_time`. Nothing when the speed finding said it already,
    or when the plan starts in motion (a replan)."""
    a_max = problem.max_acceleration
    if a_max is None or problem.horizon is None or path is None or speed_found:
        return []
    if problem.start_rate is not None and np.any(problem.start_rate != 0.0):
        return []
    least = shortest_rest_to_rest_time(path, a_max, problem.max_speed)
    if least <= problem.horizon * (1.0 + _TOL):
        return []
    with_speed = "" if problem.max_speed is None else f" and max_speed = {_fmt(problem.max_speed)}"
    return [
        f"horizon: {_fmt(problem.horizon)} s is too short for max_acceleration = "
        f"{_fmt(a_max)}{with_speed}: from rest to rest, the centroid's shortest path "
        f"through the corridor ({_fmt(path)}) takes at least {_fmt(least)} s"
    ]


def check_limits(problem: PlanningProblem, s_min: float = 0.0) -> list[str]:
    """Findings that make the robots' limits unreachable before any solve (certain ones).

    - Speed: the centroid lies in the region and the region's speed bound is convex, so
      it moves no faster than max_speed; reaching goal.mu in the horizon needs
      path / max_speed <= horizon, with path the shortest centroid path through the
      corridor (:func:`shortest_centroid_path`, at least the straight distance).
    - Acceleration: likewise the centroid accelerates by at most max_acceleration, so
      from rest to rest it needs :func:`shortest_rest_to_rest_time` of that path.
    - Separation: a start whose closest pair is already closer than 2 r + clearance.

    A start more elongated than the variance bound allows is no finding: the NLP then
    leaves the separation to the verification (:func:`planner.separation.variance_bound_applies`).

    Parameters
    ----------
    problem : PlanningProblem
    s_min : float, optional
        The planner's lower bound on s1, s2 (a tighter path bound); 0 by default.
    """
    findings: list[str] = []
    v_max = problem.max_speed
    limited = v_max is not None or problem.max_acceleration is not None
    path = None
    if limited and problem.horizon is not None and problem.goal.mu is not None:
        path = shortest_centroid_path(problem, s_min)  # once, for both limits
    if v_max is not None and path is not None and path > v_max * problem.horizon * (1.0 + _TOL):
        findings.append(
            f"horizon: {_fmt(problem.horizon)} s is too short for max_speed = "
            f"{_fmt(v_max)}: the centroid must travel {_fmt(path)} (its shortest path "
            f"through the corridor), which needs at least {_fmt(path / v_max)} s, or a "
            f"speed of {_fmt(path / problem.horizon)}"
        )
    findings += _acceleration_findings(problem, path, speed_found=bool(findings))
    need = required_stretch(problem)
    if need is not None and need > 1.0 + _TOL:
        # At t = 0 the affine map is A = I: the start's closest pair is d0 apart already.
        findings.append(
            f"separation: the start's closest robots are d0 = "
            f"{_fmt(problem.min_pair_distance)} apart, closer than 2 r + clearance = "
            f"{_fmt(2 * problem.radius + problem.separation_clearance)}: their bodies "
            "overlap before the plan starts"
        )
    end = goal_stretch(problem)
    if need is not None and need <= 1.0 + _TOL and end is not None and end < need * (1 - _TOL):
        # Sigma_g = A Sigma_0 A^T bounds sigma_min(A(T)) whatever the path (Remark 6).
        s0 = sorted(variances(problem.start))
        g = sorted(float(x) for x in problem.goal.s)
        findings.append(
            f"goal.s: too small for the separation of the bodies: the goal shape s = "
            f"({_fmt(g[1])}, {_fmt(g[0])}) compresses the group too far: from the start's "
            f"s = ({_fmt(s0[1])}, {_fmt(s0[0])}) every plan ends with sigma_min(A) <= "
            f"sqrt(min({_fmt(g[0])} / {_fmt(s0[0])}, {_fmt(g[1])} / {_fmt(s0[1])})) = "
            f"{_fmt(end)}, but the separation "
            f"needs sigma_min(A) >= (2 r + clearance) / d0 = "
            f"{_fmt(2 * problem.radius + problem.separation_clearance)} / "
            f"{_fmt(problem.min_pair_distance)} = {_fmt(need)}: no plan can guarantee that "
            f"every pair of bodies stays apart; a goal with both variances at least "
            f"{_fmt(need**2)} times the start's (s >= ({_fmt_up(need**2 * s0[1])}, "
            f"{_fmt_up(need**2 * s0[0])})) would do"
        )
    return findings


def _percent(ratio: float) -> str:
    """12 % or 0.34 %: two significant digits below 10 %, whole percent above."""
    value = 100.0 * ratio
    return f"{value:.0f} %" if value >= 10.0 else f"{value:.2g} %"


def limits_summary(plan: Plan) -> str:
    """One line on how far the plan compressed the group and how fast it moves.

    From ``plan.limits`` (:class:`planner.verify.LimitsCheck`): the smallest area ratio
    and sigma_min(A) reached ([BK04] Remark 6: every pair keeps at least that fraction
    of its start distance); with a start spacing d0 the guaranteed pair distance
    sigma_min d0 against 2 r + clearance; with a speed limit the peak speed bound
    against it. For example ``compressed to 12 % of the start area (pairs >= 0.35 x
    their start distance: >= 0.12, bodies need 0.1); peak speed 4.9 <= 5``.

    Returns
    -------
    str
        "" when the plan has no checked trajectory (``plan.limits`` is None).
    """
    limits = plan.limits
    if limits is None:
        return ""
    ratio = limits.min_area_ratio
    area = (
        f"compressed to {_percent(ratio)} of the start area"
        if ratio < 1.0
        else "never compressed below the start area"
    )
    pairs = f"pairs >= {_fmt(limits.min_stretch)} x their start distance"
    if limits.pair_distance_bound is not None:
        pairs += f": >= {_fmt(limits.pair_distance_bound)}"
        if limits.required_pair_distance is not None:
            pairs += f", bodies need {_fmt(limits.required_pair_distance)}"
    line = f"{area} ({pairs})"
    if limits.max_speed is not None:
        sign = "<=" if limits.peak_speed <= limits.max_speed else ">"
        line += f"; peak speed {_fmt(limits.peak_speed)} {sign} {_fmt(limits.max_speed)}"
    else:
        line += f"; peak speed {_fmt(limits.peak_speed)}"
    if limits.max_acceleration is not None and limits.peak_acceleration is not None:
        peak, cap = limits.peak_acceleration, limits.max_acceleration
        line += f"; peak acceleration {_fmt(peak)} {'<=' if peak <= cap else '>'} {_fmt(cap)}"
    return line


def plan_notes(plan: Plan) -> list[str]:
    """The lines the command line prints under a plan's summary: limits, then warnings.

    ``limits: `` and :func:`limits_summary` (how far the group was compressed, the
    guaranteed pair distance, the peak speed) when the plan has a checked trajectory,
    then ``warning: `` and each of ``plan.warnings`` (for example a group compressed
    below 1 % of its start area).
    """
    summary = limits_summary(plan)
    notes = [f"limits: {summary}"] if summary else []
    return notes + [f"warning: {w}" for w in plan.warnings]
