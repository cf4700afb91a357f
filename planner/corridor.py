"""Automatic corridors: from a polygon obstacle map to a route of overlapping convex cells.

The collocation planner keeps the group region inside one convex cell per phase and
switches cells where two consecutive cells overlap (the region must then lie in both).
[BK04] Section VII-A drives the group through a tunnel whose geometry is given by hand;
this module finds such cells and the order to visit them from a map alone.

How the cells are made
----------------------
1. **Free space and its walls.** Free space is the bounds box minus the union of the
   obstacles (so obstacles that touch each other or the bounds merge into one wall),
   with obstacle vertices snapped to a grid 1e-12 of the world size (gaps thinner than
   that would be slivers no cell can use, and degenerate input for GEOS).
   Its boundary is cut into straight wall segments, kept in numpy arrays and an
   STRtree.
2. **Seeds on the medial skeleton.** The constrained Delaunay triangulation of free
   space (``shapely.constrained_delaunay_triangles``) gives candidate seeds: the
   incentre of every triangle and the midpoint of every internal edge. Internal edges
   of a constrained triangulation join wall vertices across the free space, so the
   midpoint of the shortest edge across a gap *is* the centre of the gap: every narrow
   passage gets a seed. Each seed gets its clearance d (distance to the nearest wall,
   STRtree nearest query).
3. **Inflation (IRIS-like, closest wall first).** Seeds are taken widest first. A seed
   c whose clearance disc (scaled by ``_COVERED_FRACTION``) already lies in a cell is
   skipped; otherwise it is inflated into the convex cell
   ``{x : n_k . x <= n_k . p_k}``, where p_k is the point of the closest remaining wall
   segment to c and n_k = (p_k - c) / |p_k - c|. A segment is dropped as soon as it
   misses the interior of the current cell (separating-axis test against the cell's
   edges and the segment's own line, vectorised over all segments). Because p_k is the
   closest point of a convex segment, the whole segment lies outside half-plane k; so no
   wall point is inside the final cell, which therefore lies in the free space of c.
   The cell contains the disc of radius d about c, and in a corridor its half-planes are
   the corridor walls, so it runs the length of the corridor: neighbouring cells
   overlap by whole discs, not by shared edges.
4. **Corners.** Pieces of free space that no cell covers yet (corners where each cell
   holds only part of the seeds' discs) seed further cells at their poles of
   inaccessibility (``shapely.maximum_inscribed_circle``), for up to
   ``_COVER_ROUNDS`` rounds; what is left is a few hundredths of a percent of free
   space, in slivers at sharp corners that no group could use.
5. **Dedupe.** A cell covered by another (up to a tolerance) is dropped.

Why this way: a plain convex decomposition (triangles merged Hertel-Mehlhorn style)
gives pieces that only *share edges*, and the group region can never lie in two of
them at once. Inflating seeds placed on the skeleton gives maximal-looking cells whose
overlaps are as wide as the passage they sit in, so the usable overlap width below
measures the real bottleneck of a route. Inflation is a handful of numpy passes over the
wall segments near each cell (STRtree queries), so a map of 50 obstacles and 500 vertices
takes about a third of a second (``benchmarks/bench_corridor.py``). Obstacles of more
than 64 vertices are first replaced by polygons that contain them (:func:`_outward`): closed
by a disc of diameter ``min_width`` (notches narrower than that, which no group region can
cross, are filled; every disc of that diameter that was free stays free; not where the
closing would reach into the start or goal region), then simplified within a tolerance
and pushed back out by the distance measured. A spiky star of 10^4 vertices takes about
5 s (single run, load average 0.5); 2000 small obstacles (2 10^4 vertices, about 9500
cells) still take about 16 s, most of it in the cell inflations.

Work is bounded by ``time_budget`` (60 s by default): past it, the search stops and
says the map is too complex for the automatic corridor.

The route
---------
Two cells are joined when the usable width of their overlap, twice the radius of the
largest circle inscribed in the intersection, is at least ``min_width``, the width of
the thinnest allowed group region grown by the robot radius: 2 (sqrt(kappa s_min) + r),
with kappa = N - 1 for the spanning rectangle [BK04] (21) and c = -2 ln(1 - p) for
the concentration ellipse [BK04] (22). Narrower gaps have no edge, so routes through
them are discarded before any solve. The intersections are convex, so their inscribed
circles are computed exactly (the Chebyshev centre: the best feasible point equidistant
from three edge lines, batched over all overlaps in numpy) rather than by
``shapely.maximum_inscribed_circle``'s iterative search, which is 10-100 times slower at
the precision a width of "0.80" needs.

On dense cell graphs (more than ``_EXACT_MOVES`` pairs of moves through a cell) the
routes are searched on a coarse estimate through a point per cell, then ranked by the
estimate below (see :class:`_Graph`).

Routes run from a cell holding the start region to a cell holding the goal region (or,
when the goal leaves the shape free, a disc of diameter ``min_width`` about the goal
centre); when no decomposition cell holds the start or goal region, a cell is inflated
around that region itself. Yen's k-shortest simple paths (with Lawler's refinement; each
shortest path by A* on states (previous cell, cell), since the cost of crossing a cell
depends on where the group entered it) rank them by an estimate of the plan's cost: the
distance travelled from the start centre through the centres of the successive overlaps
to the goal centre, plus ``_SQUEEZE_WEIGHT`` times the width the group must lose at each
overlap narrower than the start or goal region, plus ``_SWITCH_COST`` times the group
width per cell switch (each phase enlarges the NLP).

When no route is wide enough, the diagnosis follows the geometric shortest route through
cells with any overlap and names its narrowest overlap, the two cells, the point where the
obstacles pinch it and the width the group needs; a start or goal in a component of free
space of its own is reported as a pocket.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import INDEX, Region, region_of
from planner.free_space_fit import describe_outside_free_space, fit_of
from planner.options import PlannerOptions
from planner.problem import Cell, PlanningProblem

__all__ = [
    "CorridorSearch",
    "Route",
    "corridor_arguments",
    "decompose",
    "describe_route_choice",
    "find_corridor",
    "route_choice",
    "search_corridor",
    "thinnest_width",
]

#: A seed is skipped when this fraction of its clearance disc already lies in a cell.
_COVERED_FRACTION = 0.5
#: Seeds with a clearance below this fraction of the world size are slivers: skipped.
_MIN_CLEARANCE = 1e-4
#: Uncovered pieces of free space larger than this fraction of it seed more cells ...
_UNCOVERED_PIECE = 1e-4
#: ... in at most this many rounds.
_COVER_ROUNDS = 3
#: Geometric tolerance, as a fraction of the world size: walls closer than this to a
#: cell's boundary count as touching it (float error is ~1e-16; planner.diagnostics
#: flags a cell crossing an obstacle by more than 1e-9 of the cell's area).
_TOL = 1e-11
#: Obstacle vertices are snapped to a grid of the power of two at or below this
#: fraction of the world size, a twentieth of ``_TOL`` or less (see :func:`_world`).
_GRID = 1e-12
#: Squeezing penalty per unit of width the group must lose to pass an overlap
#: (length units per length unit).
_SQUEEZE_WEIGHT = 2.0
#: Cost of one cell switch, as a fraction of the width of the start/goal region: each
#: phase enlarges the NLP, so a detour shorter than this is not worth a switch.
_SWITCH_COST = 0.5
#: Relative tolerance of the inscribed-circle search (fraction of the world size).
_MIC_TOL = 1e-5
#: Orientations tried (evenly over [0, pi)) when the goal region may turn; see _best_turn.
_TURNS = 180
#: Obstacles with more vertices than this are simplified outward by find_corridor (see
#: _outward) ...
_SIMPLIFY_ABOVE = 64
#: ... within this fraction of the world size, or of ``min_width`` if that is less ...
_SIMPLIFY_WORLD, _SIMPLIFY_WIDTH = 1e-4, 2.5e-3
#: ... after a closing by this fraction of ``min_width`` / 2 (see _outward) ...
_CLOSING = 0.999
#: ... or, where that closing would reach into the start or goal region, by this
#: fraction of the robot radius.
_CLOSING_NEAR_REGIONS = 0.9


@dataclass(frozen=True)
class Route:
    """One candidate route: the cells to visit in order, with its estimated cost.

    Attributes
    ----------
    indices : tuple of int
        Indices into :attr:`CorridorSearch.cells`, from the start cell to the goal cell.
    cells : tuple of Cell
        The same cells, ready for :class:`planner.problem.PlanningProblem`.
    estimated_cost : float
        Distance travelled through the overlap centres plus squeezing and switching
        penalties, length units. Only used to rank routes.
    narrowest_gap : float
        Smallest usable overlap width along the route, length units (the cell's own
        width for a one-cell route).
    waypoints : tuple of (float, float)
        The polyline of the cost estimate: the start centre, the centre of each overlap
        of consecutive cells, the goal centre; len(indices) + 1 points.
    goal_theta : float or None
        When the goal fixes the shape but leaves the orientation free: an orientation in
        [0, pi) at which the goal region fits the last cell, with the most room, radians.
        None otherwise.
    """

    indices: tuple[int, ...]
    cells: tuple[Cell, ...]
    estimated_cost: float
    narrowest_gap: float
    waypoints: tuple[tuple[float, float], ...] = ()
    goal_theta: float | None = None

    def __post_init__(self) -> None:
        if not self.indices:
            raise ValueError("route.indices: expected at least one cell, got none")
        if len(self.indices) != len(self.cells):
            raise ValueError(
                f"route.cells: expected {len(self.indices)} cells (one per index), "
                f"got {len(self.cells)}"
            )
        if len(set(self.indices)) != len(self.indices):
            raise ValueError(f"route.indices: expected a simple path, got {self.indices}")
        if not (math.isfinite(self.estimated_cost) and self.estimated_cost >= 0.0):
            raise ValueError(
                f"route.estimated_cost: expected a finite cost >= 0, got {self.estimated_cost!r}"
            )
        if not (math.isfinite(self.narrowest_gap) and self.narrowest_gap >= 0.0):
            raise ValueError(
                f"route.narrowest_gap: expected a finite width >= 0, got {self.narrowest_gap!r}"
            )
        if self.waypoints and len(self.waypoints) != len(self.indices) + 1:
            raise ValueError(
                f"route.waypoints: expected {len(self.indices) + 1} points (start, overlaps, "
                f"goal), got {len(self.waypoints)}"
            )

    @property
    def length(self) -> float:
        """Length of the polyline :attr:`waypoints` (start, overlap centres, goal), length
        units; 0 without waypoints."""
        return float(sum(math.dist(p, q) for p, q in itertools.pairwise(self.waypoints)))

    def to_json_dict(self) -> dict[str, Any]:
        """The route as plain JSON types."""
        return {
            "indices": list(self.indices),
            "labels": [cell.label for cell in self.cells],
            "estimated_cost": self.estimated_cost,
            "narrowest_gap": self.narrowest_gap,
            "waypoints": [list(p) for p in self.waypoints],
            "goal_theta": self.goal_theta,
        }


@dataclass(frozen=True)
class CorridorSearch:
    """The result of :func:`find_corridor`: all cells, their graph and the routes found.

    Attributes
    ----------
    cells : tuple of Cell
        All convex cells of free space, labelled ``"auto cell k"``.
    edges : tuple of (int, int, float)
        Graph edges (i, j, w) with i < j: cells i and j overlap with usable width
        w >= ``min_width`` (twice the radius of the largest inscribed circle of the
        intersection), length units.
    routes : tuple of Route
        Routes best first (at most ``max_routes``); empty when none is wide enough.
    diagnosis : str or None
        Why there is no route (names the narrowest gap on the best route and the width
        the group needs, or the pocket); None when a route was found.
    seconds : float
        Wall time of the search, seconds.
    min_width : float
        The width the thinnest allowed group region needs, length units.
    simplification : dict
        How obstacles with more than ``_SIMPLIFY_ABOVE`` vertices were replaced by simpler
        polygons that contain them (the cells avoid those): ``tolerance`` (Douglas-Peucker,
        then grown out by it: min(1e-4 of the world size, 2.5e-3 of ``min_width``)),
        ``closing_radius`` (0.999 of ``min_width`` / 2), ``closed_less`` (how many obstacles
        were closed only by 0.9 of the robot radius because the wider closing would have
        reached into the start or goal region), the number of ``obstacles`` and their
        ``vertices_before`` and ``vertices_after``.
    group_width : float
        The width of the group at rest: the larger of the start and goal regions' widths
        (twice their inscribed radius, grown by r), length units. An overlap narrower
        than this makes the group squeeze (change its shape) to pass; the route cost
        charges for it (see :func:`route_choice`).
    """

    cells: tuple[Cell, ...]
    edges: tuple[tuple[int, int, float], ...]
    routes: tuple[Route, ...]
    diagnosis: str | None
    seconds: float
    min_width: float = 0.0
    simplification: dict[str, float] = field(default_factory=dict)
    group_width: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.cells)
        for k, (i, j, w) in enumerate(self.edges):
            if not (0 <= i < j < n) or not (w >= 0.0):
                raise ValueError(
                    f"edges[{k}]: expected (i, j, width) with 0 <= i < j < {n} and width >= 0, "
                    f"got {(i, j, w)}"
                )
        for k, route in enumerate(self.routes):
            if any(not (0 <= i < n) for i in route.indices):
                raise ValueError(
                    f"routes[{k}]: expected cell indices below {n}, got {route.indices}"
                )
        if not self.routes and not self.diagnosis:
            raise ValueError("diagnosis: expected a reason when no route was found, got none")
        if self.routes and self.diagnosis is not None:
            raise ValueError(f"diagnosis: expected None when routes exist, got {self.diagnosis!r}")
        if not (self.seconds >= 0.0):
            raise ValueError(f"seconds: expected a duration >= 0, got {self.seconds!r}")

    @property
    def success(self) -> bool:
        """True when at least one route is wide enough for the group."""
        return bool(self.routes)

    def to_json_dict(self) -> dict[str, Any]:
        """Cells as vertex lists, the graph size and edges, the routes, as plain JSON types."""
        return {
            "cells": [
                {
                    "label": cell.label,
                    "vertices": np.asarray(cell.polygon.exterior.coords)[:-1].tolist(),
                }
                for cell in self.cells
            ],
            "graph": {"cells": len(self.cells), "edges": len(self.edges)},
            "edges": [[i, j, w] for i, j, w in self.edges],
            "min_width": self.min_width,
            "routes": [route.to_json_dict() for route in self.routes],
            "diagnosis": self.diagnosis,
            "seconds": self.seconds,
            "simplification": dict(self.simplification),
            "group_width": self.group_width,
            "route_choice": route_choice(self) if self.routes else None,
        }


# --------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class _World:
    """Free space of a map and its walls, shared by the decomposition and the search."""

    bounds: tuple[float, float, float, float]
    free: shapely.Geometry
    obstacles: shapely.Geometry  # union of the obstacles, clipped to the bounds
    parts: tuple[shapely.Polygon, ...]
    walls: NDArray[np.float64]  # one row per wall segment, columns _A, _B, _D, _DD, _N, _OFF
    scale: float
    tree: shapely.STRtree = field(repr=False)
    simplification: dict[str, float] = field(default_factory=dict)

    @property
    def tol(self) -> float:
        return _TOL * self.scale

    @cached_property
    def free_grown(self) -> shapely.Geometry:
        """Free space grown by the tolerance (prepared): what counts as inside it."""
        grown = self.free.buffer(self.tol, join_style="mitre")
        shapely.prepare(grown)
        return grown


def _check_bounds(bounds: Sequence[float]) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds: expected (xmin, ymin, xmax, ymax), got {bounds!r}") from None
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ValueError(
            f"bounds: expected 4 finite numbers (xmin, ymin, xmax, ymax), got {bounds!r}"
        )
    xmin, ymin, xmax, ymax = values
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"bounds: expected xmin < xmax and ymin < ymax, got {values}")
    return values  # type: ignore[return-value]


def _check_obstacles(obstacles: Sequence[shapely.Polygon]) -> list[shapely.Polygon]:
    checked = []
    for k, obstacle in enumerate(obstacles):
        if not isinstance(obstacle, shapely.Polygon):
            raise ValueError(
                f"obstacles[{k}]: expected a shapely Polygon, got a {type(obstacle).__name__}"
            )
        if obstacle.is_empty or not obstacle.is_valid:
            raise ValueError(
                f"obstacles[{k}]: expected a valid simple polygon, got "
                f"{shapely.is_valid_reason(obstacle)}"
            )
        checked.append(obstacle)
    return checked


def _quiet_geos():
    """Silence the floating-point flags GEOS raises on degenerate input (denormal
    coordinates, slivers), which numpy would report as RuntimeWarnings; the results are
    still checked geometrically."""
    return np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore")


def _outward(polygon: shapely.Polygon, closing: float, tolerance: float) -> shapely.Polygon:
    """A polygon with fewer vertices that contains ``polygon`` (or ``polygon`` itself).

    1. Closing by a disc of radius ``closing`` (grow, then shrink): fills the notches
       narrower than about 2 ``closing``. Why this loses no route (see
       :func:`find_corridor`, which passes 0.999 ``min_width`` / 2): the free space left
       by the closing of an obstacle O by a disc B is the free space minus the closing,
       that is the opening of free space, the union of all translates of B that lie in
       free space. So every disc of radius ``closing`` that was free stays free: every
       overlap that holds a disc of diameter ``min_width`` (a graph edge), every passage
       such a disc can travel, every convex cell's opening (a convex cell of the new
       free space holding the same discs). What is filled are notches narrower than
       2 ``closing``, which no group region can cross: its width in every direction is
       at least ``min_width`` (half-axes >= sqrt(kappa s_min), [BK04] (21)/(22), grown by
       r); an elongated region could only have put its tip into one. The start and goal
       regions themselves are checked by :func:`_world` (a smaller closing is used near
       them). The shrink is by 1 % less than the growth (for GEOS's polygonal discs), so
       the closing reaches about 1 % of ``closing`` further than the round one.
    2. Douglas-Peucker within ``tolerance`` (topology kept), grown back out (mitred) by
       the distance measured between the simplified and the original boundary (about
       the tolerance).
    The result is checked with shapely to cover the original polygon; if it does not,
    or (without a closing) has no fewer vertices, the original is returned. With a
    closing the vertex count may grow (the arcs of radius ``closing`` in filled notches
    can outnumber the spikes of a spiky polygon); it is the filled notches that make the
    cells fewer: 1251 instead of 1681 for a spiky star of 2000 vertices.
    """
    limit = math.inf if closing > 0.0 else 1
    shape: shapely.Geometry = polygon
    if closing > 0.0:
        with _quiet_geos():
            # Shrunk by 1 % less than grown: GEOS's discs are 32-gons inscribed in the circle
            # (0.5 % short of it), so a closing by exactly the radius cuts sharp tips off the
            # original; this way it holds them (and the walls move out by 1 % of the
            # closing more).
            shape = _dilate(polygon, closing).buffer(-0.99 * closing, quad_segs=8)
            # The shrink leaves slivers (1e-10 of the area) where the grown triangles
            # meet; dropping them only gives back free space (the original is added next).
            parts = shapely.get_parts(shape)
            shape = shapely.union_all(parts[shapely.area(parts) > 1e-6 * closing**2])
        if not (isinstance(shape, shapely.Polygon) and shape.covers(polygon)):
            shape = shapely.union(shape, polygon)  # GEOS round-off at the spike tips
    if tolerance > 0.0 and isinstance(shape, shapely.Polygon):
        # A mitred buffer by d contains the round one (its corners reach past the arcs, and
        # a corner cut at the mitre limit of 5 lies 5 d out), with no vertices added.
        # GEOS keeps topology by moving some vertices, so the simplified boundary can lie
        # a little more than the tolerance away: grow by the distance measured between the
        # simplified and the closed boundary (which contains the original), 0.1 % more.
        with _quiet_geos():
            simple = shape.simplify(tolerance, preserve_topology=True)
            if isinstance(simple, shapely.Polygon) and not simple.is_empty:
                apart = shapely.hausdorff_distance(simple.exterior, shape.exterior)
                shape = simple.buffer(
                    1.001 * max(tolerance, apart), join_style="mitre", mitre_limit=5.0
                )
    if (
        isinstance(shape, shapely.Polygon)
        and shape.is_valid
        and shapely.get_num_coordinates(shape) < limit * shapely.get_num_coordinates(polygon)
        and shape.covers(polygon)
    ):
        return shape
    return polygon


def _dilate(polygon: shapely.Polygon, radius: float) -> shapely.Geometry:
    """``polygon`` grown by a disc of ``radius`` (GEOS's 32-gon), triangle by triangle.

    The Minkowski sum distributes over a union, so growing the triangles of a constrained
    Delaunay triangulation and uniting them gives the buffer of the polygon; for a spiky
    polygon of 10^4 vertices this is several times faster than GEOS buffering it whole
    (whose offset curve crosses itself at every spike).
    """
    triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    if len(triangles) == 0:
        return polygon.buffer(radius, quad_segs=8)
    return shapely.union_all(shapely.buffer(triangles, radius, quad_segs=8))


def _world(
    bounds: Sequence[float],
    obstacles: Sequence[shapely.Polygon],
    *,
    closing: float = 0.0,
    tolerance: float = 0.0,
    protect: shapely.Geometry | None = None,
    closing_near: float = 0.0,
) -> _World:
    box_bounds = _check_bounds(bounds)
    polys = _check_obstacles(obstacles)
    box = shapely.box(*box_bounds)
    scale = max(box_bounds[2] - box_bounds[0], box_bounds[3] - box_bounds[1])
    # Obstacles with many vertices are replaced by simpler ones that contain them.
    big = [k for k, p in enumerate(polys) if len(p.exterior.coords) - 1 > _SIMPLIFY_ABOVE]
    before = sum(shapely.get_num_coordinates(polys[k]) for k in big)
    closed_less = 0
    for k in big:
        simple = _outward(polys[k], closing, tolerance)
        # The closing must not reach into the start or goal region (``protect``): there
        # the obstacle is closed by ``closing_near`` only, below the robot radius (every
        # region grown by it is a union of discs of that radius, which such a closing
        # leaves free).
        if (
            protect is not None
            and simple is not polys[k]
            and shapely.intersection(simple, protect).area
            > shapely.intersection(polys[k], protect).area
        ):
            simple = _outward(polys[k], closing_near, tolerance)
            closed_less += 1
        polys[k] = simple
    simplification = {
        "tolerance": float(tolerance),
        "closing_radius": float(closing),
        "closed_less": closed_less,
        "obstacles": len(big),
        "vertices_before": int(before),
        "vertices_after": int(sum(shapely.get_num_coordinates(polys[k]) for k in big)),
    }
    if polys:
        # Obstacles whose edges lie below the tolerance from the bounds or from each other
        # leave free space with slivers thinner than any wall distance the cells can tell
        # apart (a drawn star with vertices at y = 1e-248 above the bound y = 0 left a
        # slit 1e-248 wide), and an obstacle can have such an edge itself: GEOS squares
        # their lengths, which underflow to 0 (a mitred buffer of free space and GEOS's
        # own set_precision divided by zero). Rounding the vertices in numpy to a
        # power-of-two grid far below the tolerance closes such gaps and edges, keeps
        # coordinates that are multiples of it exact, and moves a wall by at most half a
        # grid step (5e-13 of the world size, well inside the 1e-9 area tolerance of the
        # planner's crossing check). A sliver of an obstacle that collapses is dropped.
        grid = 2.0 ** math.floor(math.log2(_GRID * scale))
        snapped = shapely.transform(
            np.array(polys, dtype=object), lambda xy: np.round(xy / grid) * grid
        )
        snapped = shapely.remove_repeated_points(snapped, 0.0)
        invalid = ~shapely.is_valid(snapped)
        snapped[invalid] = shapely.make_valid(
            snapped[invalid], method="structure", keep_collapsed=False
        )
        blocked = shapely.union_all(snapped).intersection(box)
        free = box.difference(blocked)
    else:
        blocked, free = shapely.Polygon(), box
    parts = tuple(
        p for p in shapely.get_parts(free) if isinstance(p, shapely.Polygon) and p.area > 0.0
    )
    rings = []
    for part in parts:
        rings.append(np.asarray(part.exterior.coords))
        rings.extend(np.asarray(r.coords) for r in part.interiors)
    if rings:
        a = np.concatenate([r[:-1] for r in rings])
        b = np.concatenate([r[1:] for r in rings])
        keep = np.linalg.norm(b - a, axis=1) > _TOL * scale
        a, b = a[keep], b[keep]
    else:
        a = b = np.zeros((0, 2))
    segments = shapely.linestrings(np.stack([a, b], axis=1)) if len(a) else np.array([])
    return _World(
        bounds=box_bounds,
        free=free,
        obstacles=blocked,
        parts=parts,
        walls=_wall_table(a, b) if len(a) else np.zeros((0, 10)),
        scale=scale,
        tree=shapely.STRtree(segments),
        simplification=simplification,
    )


def _next(x: NDArray) -> NDArray:
    """x shifted by one along the first axis (x[1], ..., x[-1], x[0]): np.roll, but cheap."""
    return np.concatenate((x[1:], x[:1]))


def _clip(vertices: NDArray[np.float64], n: NDArray[np.float64], b: float, tol: float):
    """Clip a convex counter-clockwise polygon, shape (k, 2), by the half-plane n . x <= b."""
    s = vertices @ n - b
    inside = s <= tol
    if inside.all():
        return vertices
    nxt, s_next = _next(vertices), _next(s)
    cross = inside != _next(inside)
    with np.errstate(divide="ignore", invalid="ignore"):
        # A vertex within tol outside counts as inside: clamp so that the crossing stays
        # on its edge instead of being extrapolated past that vertex.
        t = np.clip(np.where(cross, s / (s - s_next), 0.0), 0.0, 1.0)
    points = vertices + t[:, None] * (nxt - vertices)
    stacked = np.stack([vertices, points], axis=1)  # per edge: its start, then the crossing
    out = stacked[np.column_stack([inside, cross])]
    if len(out) > 1:  # drop consecutive duplicates (a clip through an existing vertex)
        gap = np.linalg.norm(out - _next(out), axis=1)
        out = out[gap > tol]
    return out


def _edge_halfplanes(vertices: NDArray[np.float64]):
    """Unit outward normals (k, 2) and offsets (k,) of a counter-clockwise convex polygon."""
    edges = _next(vertices) - vertices
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / lengths[:, None]
    return normals, np.einsum("ij,ij->i", normals, vertices)


# Columns of the wall table of _World.walls: start a, end b, direction d = b - a, d . d,
# unit normal of the wall's line and its offset.
_A, _B, _D, _DD, _N, _OFF = slice(0, 2), slice(2, 4), slice(4, 6), 6, slice(7, 9), 9


def _wall_table(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.sqrt(dd)[:, None]
    offset = np.einsum("ij,ij->i", normal, a)
    return np.column_stack([a, b, d, dd, normal, offset])


def _misses(vertices, walls, tol):
    """Which walls (rows of the wall table) miss the interior of a convex polygon.

    Separating-axis test in the plane: a segment misses the polygon's interior when both
    its ends lie beyond one edge line of the polygon, or all polygon vertices lie on one
    side of the segment's own line.
    """
    normals, offsets = _edge_halfplanes(vertices)
    limit = offsets - tol
    beyond = ((walls[:, _A] @ normals.T) >= limit) & ((walls[:, _B] @ normals.T) >= limit)
    missing = beyond.any(axis=1)
    side = vertices @ walls[:, _N].T - walls[:, _OFF]  # (k, m)
    missing |= (side >= -tol).all(axis=0) | (side <= tol).all(axis=0)
    return missing


def _closest_to_point(c, walls):
    """Closest points of walls to the point c: (seed points, wall points, distances)."""
    a, d = walls[:, _A], walls[:, _D]
    t = np.clip(((c - a) * d).sum(axis=1) / walls[:, _DD], 0.0, 1.0)
    p = a + t[:, None] * d
    offset = p - c
    return np.broadcast_to(c, p.shape), p, np.hypot(offset[:, 0], offset[:, 1])


def _closest_to_polygon(seed: shapely.Polygon, walls):
    """Closest points between a convex polygon and walls, via shapely."""
    segments = shapely.linestrings(np.stack([walls[:, _A], walls[:, _B]], axis=1))
    coords = shapely.get_coordinates(shapely.shortest_line(seed, segments)).reshape(-1, 2, 2)
    return coords[:, 0], coords[:, 1], np.linalg.norm(coords[:, 1] - coords[:, 0], axis=1)


def _inflate(world: _World, seed: NDArray[np.float64] | shapely.Polygon) -> NDArray[np.float64]:
    """The convex cell of free space grown around a seed point or convex polygon.

    Closest wall first: add the half-plane through the closest point of the closest
    remaining wall segment, facing away from the seed; drop the segments that then
    miss the cell's interior; repeat until no segment is left (see the module notes).

    Only the walls near the seed are looked at (STRtree box queries): walls within a
    reach R of the seed (and some more) are fetched in index order, and when none of them is
    closer than R, the reach doubles, up to the cell's extent (its farthest vertex from
    the seed's centre). A wall farther than the cell's extent cannot touch the cell, and a
    wall farther than R cannot be the closest one while a fetched wall is within R, so
    the cell is the one the closest-first rule gives over all walls (ties are broken by
    wall index, as over all walls).

    Returns
    -------
    ndarray, shape (k, 2)
        Counter-clockwise vertices of the cell.
    """
    xmin, ymin, xmax, ymax = world.bounds
    vertices = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], dtype=float)
    tol = world.tol
    point_seed = not isinstance(seed, shapely.Polygon)
    if point_seed:
        centre = np.asarray(seed, dtype=float)
        shape: shapely.Geometry = shapely.Point(centre)
    else:
        centre = np.asarray(seed.centroid.coords[0])
        shape = seed
    if len(world.walls) == 0:
        return vertices
    _, nearest = world.tree.query_nearest(shape, return_distance=True, all_matches=False)
    reach = 2.0 * float(nearest[0]) + tol
    box = np.asarray(shape.bounds)

    def near(reach: float) -> NDArray[np.intp]:
        # The walls whose boxes meet the seed's box grown by the reach: all those within it.
        return world.tree.query(shapely.box(*(box + reach * _GROW_BOX)))

    index = np.sort(near(reach))
    seen = np.zeros(len(world.walls), dtype=bool)
    seen[index] = True
    walls = world.walls[index]
    while True:
        while len(walls):
            if point_seed:
                p_seed, p_wall, dist = _closest_to_point(centre, walls)
            else:
                p_seed, p_wall, dist = _closest_to_polygon(seed, walls)
            j = int(np.argmin(dist))
            if dist[j] > reach:  # an unfetched wall may be closer: fetch first
                break
            if dist[j] > tol:
                n = (p_wall[j] - p_seed[j]) / dist[j]
            else:  # the seed touches this wall: use the wall's own line, facing away from it
                n = walls[j, _N]
                if n @ centre > walls[j, _OFF]:
                    n = -n
            vertices = _clip(vertices, n, float(n @ p_wall[j]), tol)
            if len(vertices) < 3:
                return vertices
            keep = ~_misses(vertices, walls, tol)
            keep[j] = False
            walls, index = walls[keep], index[keep]
        extent = float(np.max(np.hypot(*(vertices - centre).T))) + tol
        if extent <= reach:
            return vertices
        # Double the reach (or reach the closest fetched wall), never past the cell's extent:
        # the walls looked at stay those near the final cell, not all walls of the map.
        wanted = max(2.0 * reach, float(dist[j])) if len(walls) else 2.0 * reach
        reach = min(extent, wanted)
        found = near(reach)
        fresh = np.sort(found[~seen[found]])
        seen[fresh] = True
        if len(fresh):
            fresh = fresh[~_misses(vertices, world.walls[fresh], tol)]
            index = np.concatenate([index, fresh])
            order = np.argsort(index, kind="stable")
            index = index[order]
            walls = world.walls[index]


def _seeds(world: _World):
    """Seed points on the skeleton of free space, widest first, and their clearances."""
    points = []
    for part in world.parts:
        with _quiet_geos():
            triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(part))
        if len(triangles) == 0:
            continue
        v = shapely.get_coordinates(shapely.get_exterior_ring(triangles)).reshape(-1, 4, 2)[:, :3]
        # Incentre: vertices weighted by the lengths of the opposite sides.
        side = np.linalg.norm(np.roll(v, -1, axis=1) - np.roll(v, 1, axis=1), axis=2)
        points.append(np.einsum("tk,tkd->td", side, v) / side.sum(axis=1)[:, None])
        points.append(((v + np.roll(v, -1, axis=1)) / 2.0).reshape(-1, 2))  # edge midpoints
    if not points:
        return np.zeros((0, 2)), np.zeros(0)
    p = np.unique(np.round(np.concatenate(points), 12), axis=0)
    _, distance = world.tree.query_nearest(
        shapely.points(p), return_distance=True, all_matches=False
    )
    clearance = np.asarray(distance)
    keep = clearance > _MIN_CLEARANCE * world.scale  # boundary edge midpoints have clearance 0
    p, clearance = p[keep], clearance[keep]
    order = np.argsort(-clearance, kind="stable")
    return p[order], clearance[order]


def _decompose(world: _World, deadline: float = math.inf) -> list[NDArray[np.float64]]:
    """Vertex arrays of the inflated, deduplicated cells of a world.

    Raises ``_OutOfTime`` when ``time.perf_counter()`` passes ``deadline``.
    """
    seeds, clearance = _seeds(world)
    covered = np.zeros(len(seeds), dtype=bool)
    seed_tree = shapely.STRtree(shapely.points(seeds))
    cells: list[NDArray[np.float64]] = []
    tol = world.tol
    for k in range(len(seeds)):
        if covered[k]:
            continue
        if time.perf_counter() > deadline:
            raise _OutOfTime
        vertices = _inflate(world, seeds[k])
        covered[k] = True
        if len(vertices) < 3:
            continue
        cells.append(vertices)
        normals, offsets = _edge_halfplanes(vertices)
        # The disc of radius f d about a seed lies in the cell when n . c + f d <= b for all
        # edges; only seeds inside the cell's box can (STRtree query).
        near = seed_tree.query(shapely.box(*vertices.min(axis=0), *vertices.max(axis=0)))
        near = near[~covered[near]]
        slack = seeds[near] @ normals.T + (_COVERED_FRACTION * clearance[near])[:, None] - offsets
        covered[near[(slack <= tol).all(axis=1)]] = True
    # Second pass: pieces of free space that no cell covers (corners between cells that
    # each hold half of the seeds' discs) seed cells at their poles of inaccessibility.
    smallest = _UNCOVERED_PIECE * float(world.free.area)
    for _ in range(_COVER_ROUNDS):
        if not cells:
            break
        rest = world.free.difference(shapely.union_all(_polygons(cells)))
        pieces = [g for g in shapely.get_parts(rest) if g.area > smallest]
        if not pieces:
            break
        with _quiet_geos():
            circles = shapely.maximum_inscribed_circle(np.array(pieces, dtype=object))
        centres = shapely.get_coordinates(circles).reshape(-1, 2, 2)[:, 0]
        radii = shapely.length(circles)
        for centre in centres[radii > _MIN_CLEARANCE * world.scale]:
            vertices = _inflate(world, centre)
            if len(vertices) >= 3:
                cells.append(vertices)
    return _dedupe(cells, tol)


def _dedupe(cells: list[NDArray[np.float64]], tol: float) -> list[NDArray[np.float64]]:
    """Drop cells covered by another cell (the first of two equal cells is kept)."""
    if len(cells) < 2:
        return cells
    polys = _polygons(cells)
    grown = shapely.buffer(polys, 10.0 * tol, join_style="mitre")
    tree = shapely.STRtree(polys)
    small, big = tree.query(polys, predicate="intersects")
    pairs = small != big
    small, big = small[pairs], big[pairs]
    inside = shapely.covers(grown[big], polys[small])
    areas = shapely.area(polys)
    drop = set()
    for i, j in zip(small[inside], big[inside], strict=True):
        if i in drop or j in drop:
            continue
        # Equal cells cover each other: keep the lower index.
        if areas[i] < areas[j] - tol or i > j:
            drop.add(int(i))
    return [c for k, c in enumerate(cells) if k not in drop]


def _polygons(vertex_arrays: list[NDArray[np.float64]]) -> NDArray[np.object_]:
    """Shapely polygons of vertex arrays of different lengths, as an object array."""
    out = np.empty(len(vertex_arrays), dtype=object)
    out[:] = [shapely.Polygon(v) for v in vertex_arrays]
    return out


def _make_cells(vertex_arrays: list[NDArray[np.float64]], start: int = 0) -> list[Cell]:
    return [Cell(shapely.Polygon(v), f"auto cell {start + k}") for k, v in enumerate(vertex_arrays)]


def decompose(bounds: Sequence[float], obstacles: Sequence[shapely.Polygon]) -> tuple[Cell, ...]:
    """Convex cells of free space that overlap their neighbours, without a route.

    Parameters
    ----------
    bounds : sequence of float, shape (4,)
        (xmin, ymin, xmax, ymax) of the world.
    obstacles : sequence of shapely.Polygon
        Simple polygons, not necessarily convex, possibly touching each other or the bounds.

    Returns
    -------
    tuple of Cell
        Labelled ``"auto cell k"``, widest seed first (see the module notes).
    """
    return tuple(_make_cells(_decompose(_world(bounds, obstacles))))


# --------------------------------------------------------------------------- graph


def _chebyshev(polys: NDArray[np.object_], tol: float):
    """Exact largest inscribed circles of convex polygons: radii (m,) and centres (m, 2).

    The Chebyshev centre maximises r subject to n_k . x + r <= b_k for every edge k; an
    optimum touches three edge lines (two, if parallel, plus any third), so the best
    feasible solution over all triples of edges is exact. Polygons are grouped by edge
    count and each group is solved as one batch of 3 x 3 linear systems.
    """
    polys = shapely.orient_polygons(polys)
    radii = np.zeros(len(polys))
    centres = np.zeros((len(polys), 2))
    counts = shapely.get_num_coordinates(polys) - 1
    for k in np.unique(counts):
        if k < 3:
            continue
        members = np.flatnonzero(counts == k)
        v = shapely.get_coordinates(shapely.get_exterior_ring(polys[members]))
        v = v.reshape(len(members), k + 1, 2)[:, :k]
        e = np.roll(v, -1, axis=1) - v
        length = np.linalg.norm(e, axis=2)
        collapsed = length <= tol  # a collapsed edge constrains nothing
        normals = (
            np.stack([e[..., 1], -e[..., 0]], axis=2) / np.where(collapsed, 1.0, length)[..., None]
        )
        normals[collapsed] = 0.0
        offsets = np.einsum("pkd,pkd->pk", normals, v)
        triples = np.array(list(itertools.combinations(range(k), 3)))
        lhs = np.concatenate(
            [normals[:, triples], np.ones((len(members), len(triples), 3, 1))], axis=3
        )
        rhs = offsets[:, triples]
        det = np.linalg.det(lhs)
        regular = (np.abs(det) > 1e-12) & ~collapsed[:, triples].any(axis=2)
        lhs[~regular] = np.eye(3)
        solution = np.linalg.solve(lhs, rhs[..., None])[..., 0]
        x, r = solution[..., :2], solution[..., 2]
        offsets[collapsed] = np.inf
        slack = np.einsum("pkd,ptd->ptk", normals, x) + r[..., None] - offsets[:, None, :]
        feasible = regular & (slack <= tol).all(axis=2) & (r >= 0.0)
        r = np.where(feasible, r, -np.inf)
        best = r.max(axis=1)
        # The optimal centres form a convex set (a segment in a strip): report the mean of
        # the optimal triple solutions, a point in its middle, not an arbitrary end.
        optimal = r >= best[:, None] - tol
        centres[members] = (x * optimal[..., None]).sum(axis=1) / optimal.sum(axis=1)[:, None]
        radii[members] = np.maximum(best, 0.0)
    return radii, centres


def _overlaps(polys: NDArray[np.object_], tol: float):
    """All pairs i < j of cells that overlap, their usable widths and overlap centres."""
    empty = np.zeros(0, dtype=int)
    if len(polys) < 2:
        return empty, empty, np.zeros(0), np.zeros((0, 2))
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys, predicate="intersects")
    upper = i < j
    i, j = i[upper], j[upper]
    inter = shapely.intersection(polys[i], polys[j])
    has_area = shapely.get_type_id(inter) == shapely.GeometryType.POLYGON
    has_area &= shapely.area(inter) > tol * tol
    i, j, inter = i[has_area], j[has_area], inter[has_area]
    radii, centres = _chebyshev(inter, tol)
    return i, j, 2.0 * radii, centres


def _width(poly: shapely.Geometry, scale: float) -> float:
    """Twice the radius of the largest circle inscribed in a polygon (0 for a degenerate one)."""
    if poly.is_empty or poly.area <= 0.0:
        return 0.0
    with _quiet_geos():
        circle = shapely.maximum_inscribed_circle(poly, tolerance=_MIC_TOL * scale)
    return 2.0 * float(circle.length)


_SOURCE, _TARGET = -1, -2
#: Pairs of moves into and out of the cells (sum of squared degrees) above which the
#: route search is coarse (see _Graph): the exact search costs about 1 s per 10^6
#: (the 50-obstacle map of benchmarks/bench_corridor.py has 5 10^4).
_EXACT_MOVES = 100_000


class _OutOfTime(Exception):
    """The corridor search ran past its time budget (caught by find_corridor)."""


#: Grows a box (xmin, ymin, xmax, ymax) by a distance times this.
_GROW_BOX = np.array([-1.0, -1.0, 1.0, 1.0])


class _Graph:
    """The cell graph of one search, with the route cost estimate.

    A route visits cells c_1 ... c_m; the group enters c_1 at the start centre, passes
    from c_k to c_{k+1} through the centre of their overlap and ends at the goal centre.
    Its cost is the length of that polyline, plus ``_SQUEEZE_WEIGHT`` times the width
    the group must lose at each overlap narrower than ``squeeze_from``, plus
    ``switch_cost`` per cell switch. The cost of a step depends on where the group
    entered the cell, so the search runs on states (previous cell, cell).

    On a dense graph (more than ``_EXACT_MOVES`` pairs of moves into and out of a cell,
    the work of the exact search) the search is *coarse*: each cell gets a point (the
    mean of its overlap centres, inside the convex cell), and the polyline runs from the
    start through the cell points and the overlap centres between them to the goal, so a
    step no longer depends on the previous cell and the cost to go is a Dijkstra search
    on cells. :func:`find_corridor` then ranks the routes found by the polyline above.
    """

    def __init__(
        self,
        i,
        j,
        widths,
        centres,
        starts,
        goals,
        start,
        goal,
        squeeze_from,
        switch_cost,
        deadline: float = math.inf,
    ) -> None:
        self.links: dict[int, dict[int, tuple[float, float, float, float]]] = {}
        for a, b, w, (cx, cy) in zip(
            i.tolist(), j.tolist(), widths.tolist(), centres.tolist(), strict=True
        ):
            extra = _SQUEEZE_WEIGHT * max(0.0, squeeze_from - w) + switch_cost
            self.links.setdefault(a, {})[b] = (cx, cy, extra, w)
            self.links.setdefault(b, {})[a] = (cx, cy, extra, w)
        self.starts = sorted(starts)
        self.goals = frozenset(goals)
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        self.deadline = deadline
        self.coarse = sum(len(out) ** 2 for out in self.links.values()) > _EXACT_MOVES
        if self.coarse:
            point = {
                a: (
                    sum(cx for cx, _, _, _ in out.values()) / len(out),
                    sum(cy for _, cy, _, _ in out.values()) / len(out),
                )
                for a, out in self.links.items()
            }
            for c in itertools.chain(self.starts, self.goals):  # cells without overlaps
                point.setdefault(c, self.start if c in self.starts else self.goal)
        self._points: dict[int, tuple[float, float]] = point if self.coarse else {}
        # Per cell, the moves out of it: (next cell, point reached, extra cost); a goal
        # cell can also end the route at the goal centre. Exact: the point reached is the
        # overlap centre; coarse: the next cell's point, the detour through the overlap
        # centre added to the extra cost.
        self.moves: dict[int, list[tuple[int, float, float, float]]] = {
            _SOURCE: [(c, *(point[c] if self.coarse else self.start), 0.0) for c in self.starts]
        }
        for a, out in self.links.items():
            if self.coarse:
                (ax, ay), moves = point[a], []
                for b, (cx, cy, extra, _) in out.items():
                    bx, by = point[b]
                    detour = (
                        math.hypot(cx - ax, cy - ay)
                        + math.hypot(bx - cx, by - cy)
                        - math.hypot(bx - ax, by - ay)
                    )
                    moves.append((b, bx, by, extra + max(0.0, detour)))
                self.moves[a] = moves
            else:
                self.moves[a] = [(b, cx, cy, extra) for b, (cx, cy, extra, _) in out.items()]
        for a in self.goals:
            self.moves.setdefault(a, []).append((_TARGET, *self.goal, 0.0))
        self.step = {
            (a, b): (px, py, extra) for a, out in self.moves.items() for b, px, py, extra in out
        }
        self._to_go: dict[tuple[int, int], float] | dict[int, float] | None = None

    def width(self, a: int, b: int) -> float:
        return self.links[a][b][3]

    def centre(self, a: int, b: int) -> tuple[float, float]:
        cx, cy, _, _ = self.links[a][b]
        return cx, cy

    def _entry(self, prev: int, node: int) -> tuple[float, float]:
        px, py, _ = self.step[(prev, node)]
        return px, py

    def prefix_cost(self, root: list[int]) -> float:
        """Cost of a partial path [_SOURCE, c_1, ..., c_k] up to entering c_k."""
        cost, (ex, ey) = 0.0, self.start
        for a, b in itertools.pairwise(root):
            px, py, extra = self.step[(a, b)]
            cost += math.hypot(px - ex, py - ey) + extra
            ex, ey = px, py
        return cost

    def path_cost(self, path: list[int]) -> float:
        """Cost of a full path [_SOURCE, c_1, ..., c_m, _TARGET]."""
        return self.prefix_cost(path)

    def polyline_cost(self, path: list[int]) -> float:
        """The exact cost of a full path (the polyline through the overlap centres)."""
        cells = path[1:-1]
        points = [self.start, *(self.centre(a, b) for a, b in itertools.pairwise(cells))]
        points.append(self.goal)
        extra = sum(self.links[a][b][2] for a, b in itertools.pairwise(cells))
        return extra + sum(math.dist(p, q) for p, q in itertools.pairwise(points))

    def _check_time(self) -> None:
        if time.perf_counter() > self.deadline:
            raise _OutOfTime

    def cost_to_go(self) -> dict[tuple[int, int], float] | dict[int, float]:
        """Exact cost from each state (previous cell, cell) to the target, over all moves.

        A reverse Dijkstra search from the target (cached). Bans only remove moves, so in
        a spur search of :func:`_yen` this is a lower bound that is also consistent: the
        A* of :meth:`shortest` then pops the target first along an optimal path and expands
        little beyond it. Coarse: the cost from each cell (keys are cells).
        """
        if self._to_go is not None:
            return self._to_go
        if self.coarse:
            self._to_go = self._cell_cost_to_go()
            return self._to_go
        into: dict[int, list[tuple[int, float, float]]] = {}  # node: (prev, entry point)
        for a, out in self.moves.items():
            for b, cx, cy, _ in out:
                into.setdefault(b, []).append((a, cx, cy))
        move_of = self.step
        to_go: dict[tuple[int, int], float] = {(g, _TARGET): 0.0 for g in self.goals}
        heap = [(0.0, g, _TARGET) for g in sorted(self.goals)]
        pops = 0
        while heap:
            value, node, nxt = heapq.heappop(heap)
            pops += 1
            if pops % 4096 == 0:
                self._check_time()
            if value > to_go[(node, nxt)]:
                continue
            cx, cy, extra = move_of[(node, nxt)]
            for prev, ex, ey in into.get(node, ()):
                if prev == nxt:
                    continue
                candidate = value + math.hypot(cx - ex, cy - ey) + extra
                if candidate < to_go.get((prev, node), math.inf):
                    to_go[(prev, node)] = candidate
                    heapq.heappush(heap, (candidate, prev, node))
        to_go[(_SOURCE, _SOURCE)] = min(
            (to_go.get((_SOURCE, c), math.inf) for c in self.starts), default=math.inf
        )
        self._to_go = to_go
        return to_go

    def _cell_cost_to_go(self) -> dict[int, float]:
        """Coarse cost to go from each cell (and the source): reverse Dijkstra on cells."""
        into: dict[int, list[tuple[int, float]]] = {}  # node: (prev, cost of prev -> node)
        for a, out in self.moves.items():
            ex, ey = self.start if a == _SOURCE else self._points[a]
            for b, px, py, extra in out:
                into.setdefault(b, []).append((a, math.hypot(px - ex, py - ey) + extra))
        to_go = {_TARGET: 0.0}
        heap = [(0.0, _TARGET)]
        while heap:
            value, node = heapq.heappop(heap)
            if value > to_go[node]:
                continue
            for prev, step in into.get(node, ()):
                candidate = value + step
                if candidate < to_go.get(prev, math.inf):
                    to_go[prev] = candidate
                    heapq.heappush(heap, (candidate, prev))
        return to_go

    def shortest(
        self, root: list[int], banned_nodes: set[int], banned_edges: set[tuple[int, int]]
    ) -> tuple[float, list[int]] | None:
        """A* on states (previous cell, cell) from the end of ``root`` to the target.

        The heuristic is the exact cost to go without bans (:meth:`cost_to_go`), a
        consistent lower bound, so the first target popped is optimal.
        """
        self._check_time()
        to_go = self.cost_to_go()
        coarse = self.coarse

        def h_of(state: tuple[int, int]) -> float:
            return to_go.get(state[1] if coarse else state, math.inf)  # type: ignore[call-overload]

        moves = self.moves
        prefix = self.prefix_cost(root)
        if len(root) == 1:
            state = (_SOURCE, _SOURCE)
            entry = self.start
        else:
            state = (root[-2], root[-1])
            entry = self._entry(root[-2], root[-1])
        first = h_of(state)
        if first == math.inf:
            return None
        best = {state: prefix}
        parent: dict[tuple[int, int], tuple[int, int] | None] = {state: None}
        heap = [(prefix + first, prefix, state, entry)]
        pops = 0
        while heap:
            _, cost, state, (ex, ey) = heapq.heappop(heap)
            pops += 1
            if pops % 4096 == 0:
                self._check_time()
            if cost > best[state]:
                continue
            prev, node = state
            if node == _TARGET:
                chain = []
                s: tuple[int, int] | None = state
                while s is not None:
                    chain.append(s[1])
                    s = parent[s]
                return cost, root[:-1] + chain[::-1]
            for nxt, cx, cy, extra in moves.get(node, ()):
                if nxt == prev or nxt in banned_nodes or (node, nxt) in banned_edges:
                    continue
                new_state = (node, nxt)
                h = h_of(new_state)
                if h == math.inf:
                    continue
                new_cost = cost + math.hypot(cx - ex, cy - ey) + extra
                if new_cost < best.get(new_state, math.inf):
                    best[new_state] = new_cost
                    parent[new_state] = state
                    heapq.heappush(heap, (new_cost + h, new_cost, new_state, (cx, cy)))
        return None


def _yen(graph: _Graph, k_max: int) -> list[tuple[float, list[int]]]:
    """Yen's k shortest simple paths from the source to the target, best first.

    With Lawler's refinement: a path that left its parent at position i is only spurred
    from position i on (spurs before i repeat searches already made for the parent).
    """
    first = graph.shortest([_SOURCE], set(), set())
    if first is None:
        return []
    found = [(first[0], first[1], 0)]
    candidates: list[tuple[float, list[int], int]] = []
    seen = {tuple(first[1])}
    while len(found) < k_max:
        _, last, deviation = found[-1]
        for i in range(deviation, len(last) - 1):  # spur from the source and every cell
            root = last[: i + 1]
            banned_edges = {(p[i], p[i + 1]) for _, p, _ in found if p[: i + 1] == root}
            spur = graph.shortest(root, set(root[:-1]), banned_edges)
            if spur is None:
                continue
            path = spur[1]
            if len(set(path)) != len(path) or tuple(path) in seen:
                continue
            seen.add(tuple(path))
            heapq.heappush(candidates, (spur[0], path, i))
        if not candidates:
            break
        found.append(heapq.heappop(candidates))
    return [(cost, path) for cost, path, _ in found]


# --------------------------------------------------------------------------- search


def _holding(polys, region: shapely.Geometry, tol: float) -> list[int]:
    """Indices of the cells that cover ``region`` (up to ``tol``)."""
    if len(polys) == 0:
        return []
    grown = shapely.buffer(polys, tol, join_style="mitre")
    return [int(k) for k in np.flatnonzero(shapely.covers(grown, region))]


def _in_free_space(world: _World, region: shapely.Geometry) -> bool:
    return bool(world.free_grown.covers(region))


def _best_turn(region: Region, vertices: NDArray[np.float64], tol: float) -> tuple[float, float]:
    """The orientation at which ``region`` (turned about its centre) fits a cell with most room.

    The room at orientation theta is min_k (b_k - h_theta(n_k)) over the cell's edges
    {x : n_k . x <= b_k}, with h_theta the support function of the region turned to
    theta (:meth:`controller.Region.support`): the region fits exactly when it is >= 0.
    The regions are centrally symmetric, so theta in [0, pi) covers every orientation.
    Tried: ``_TURNS`` orientations evenly spaced, the directions of the cell's edges and
    their normals (where a rectangle lies flat against an edge), then the best of these is
    refined by golden-section search within one sweep step on either side.

    Returns
    -------
    (float, float)
        theta in [0, pi), radians, and the room there, length units (< 0: it crosses).
    """
    normals, offsets = _edge_halfplanes(vertices)

    def room(theta: float) -> float:
        return float(np.min(offsets - replace(region, theta=theta).support(normals)))

    along = np.arctan2(normals[:, 0], -normals[:, 1])  # edge directions
    angles = np.concatenate(
        [np.linspace(0.0, math.pi, _TURNS, endpoint=False), along, along + 0.5 * math.pi]
    )
    angles = np.mod(angles, math.pi)
    rooms = np.array([room(t) for t in angles])
    best = int(np.argmax(rooms))
    theta, most = float(angles[best]), float(rooms[best])
    # Golden-section search for the maximum of the room near the best orientation tried.
    step = math.pi / _TURNS
    lo, hi = theta - step, theta + step
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    room_a, room_b = room(a), room(b)
    while hi - lo > 1e-9:
        if room_a >= room_b:
            hi, b, room_b = b, a, room_a
            a = hi - golden * (hi - lo)
            room_a = room(a)
        else:
            lo, a, room_a = a, b, room_b
            b = lo + golden * (hi - lo)
            room_b = room(b)
    for t, r in ((a, room_a), (b, room_b)):
        if r > most:
            theta, most = t, r
    return float(np.mod(theta, math.pi)), most


def _turned_holding(
    world: _World, vertex_arrays: list[NDArray[np.float64]], region: Region
) -> tuple[dict[int, float], str | None]:
    """Cells that hold ``region`` at some orientation, each with an orientation that fits.

    When no cell holds it, a cell is inflated around the region at an orientation at
    which it lies in free space (appended to ``vertex_arrays``). Returns the cells (index:
    theta) and, when the region lies in free space at none of the orientations tried, why.
    """
    tol = world.tol
    centre = shapely.Point(region.center)

    def holding(indices) -> dict[int, float]:
        out = {}
        for k in indices:
            if (
                not shapely.Polygon(vertex_arrays[k])
                .buffer(10.0 * tol, join_style="mitre")
                .covers(centre)
            ):
                continue
            theta, room = _best_turn(region, vertex_arrays[k], tol)
            if room >= -10.0 * tol:
                out[k] = theta
        return out

    held = holding(range(len(vertex_arrays)))
    if held:
        return held, None
    angles = np.linspace(0.0, math.pi, _TURNS, endpoint=False)
    turned = np.empty(len(angles), dtype=object)
    turned[:] = [replace(region, theta=float(t)).polygon() for t in angles]
    free = np.flatnonzero(shapely.covers(world.free_grown, turned))
    if len(free) == 0:
        return {}, (
            "the goal region is not inside free space at any orientation (it crosses an "
            f"obstacle or the bounds at each of {_TURNS} orientations, every "
            f"{180.0 / _TURNS:g} degrees)"
        )
    extra = _inflate(world, shapely.convex_hull(turned[free[0]]))
    if len(extra) >= 3:
        vertex_arrays.append(extra)
        held = holding([len(vertex_arrays) - 1])
    return held, None


def _part_of(world: _World, point: NDArray[np.float64]) -> int | None:
    p = shapely.Point(point)
    for k, part in enumerate(world.parts):
        if part.covers(p):
            return k
    return None


def _gap_location(world: _World, p: shapely.Polygon, q: shapely.Polygon, width: float):
    """Where the overlap of two cells is pinched by the walls: (x, y, distance to walls).

    The centres of the largest inscribed circles of the overlap form its core (a point,
    or a segment along a strip); the gap is the point of the core nearest the obstacles.
    """
    overlap = p.intersection(q)
    core = overlap.buffer(-0.5 * width * (1.0 - 1e-6), join_style="mitre")
    if core.is_empty:
        core = overlap.centroid
    # The obstacles pinch a gap; the bounds only end a strip (unless nothing else is there).
    walls = world.obstacles if not world.obstacles.is_empty else world.free.boundary
    line = shapely.shortest_line(core, walls)
    x, y = shapely.get_coordinates(line)[0]
    return float(x), float(y), float(line.length)


def _fmt(x: float) -> str:
    return f"{x:.2f}"


def _check_search_arguments(
    start_region, goal_center, goal_region, min_width, max_routes, time_budget
) -> NDArray[np.float64]:
    """Check the arguments of :func:`find_corridor`; return ``goal_center`` as an array.

    Raises
    ------
    ValueError
        One line naming the argument, what was expected and what came.
    """
    if not isinstance(start_region, Region):
        raise ValueError(
            f"start_region: expected a controller.Region, got a {type(start_region).__name__}"
        )
    if goal_region is not None and not isinstance(goal_region, Region):
        raise ValueError(
            f"goal_region: expected a controller.Region or None, got a {type(goal_region).__name__}"
        )
    try:
        goal = np.asarray(goal_center, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"goal_center: expected (x, y), got {goal_center!r}") from None
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal_center: expected 2 finite numbers (x, y), got {goal_center!r}")
    if isinstance(min_width, bool) or not (
        isinstance(min_width, int | float) and math.isfinite(min_width) and min_width > 0
    ):
        raise ValueError(f"min_width: expected a finite width > 0, got {min_width!r}")
    if isinstance(max_routes, bool) or not isinstance(max_routes, int) or max_routes < 1:
        raise ValueError(f"max_routes: expected an integer >= 1, got {max_routes!r}")
    if isinstance(time_budget, bool) or not (
        isinstance(time_budget, int | float) and time_budget > 0 and not math.isnan(time_budget)
    ):
        raise ValueError(f"time_budget: expected a number of seconds > 0, got {time_budget!r}")
    return goal


def _end_regions(
    start_region: Region,
    goal: NDArray[np.float64],
    goal_region: Region | None,
    goal_turns: bool,
    min_width: float,
):
    """The start and goal polygons of :func:`find_corridor` and what the goal may sweep.

    Returns
    -------
    tuple
        ``(start_poly, start, goal_poly, goal, goal_name, goal_turns, goal_space)``: the
        start region's polygon and centre, the goal polygon (the goal region, or a disc
        of diameter ``min_width`` about the goal centre) and centre, how messages name
        the goal, whether the goal region may turn, and the space it may occupy (the
        disc through its farthest point when it turns, else its polygon).
    """
    start_poly = start_region.polygon()
    start = np.asarray(start_region.center, dtype=float)
    if goal_region is not None:
        goal_poly = goal_region.polygon()
        goal = np.asarray(goal_region.center, dtype=float)
    else:
        # A disc of diameter min_width, circumscribed by its polygon (64 segments).
        grow = 1.0 / math.cos(math.pi / 64)
        goal_poly = shapely.Point(goal).buffer(0.5 * min_width * grow, quad_segs=16)
    goal_name = "the goal region" if goal_region is not None else "the goal"
    goal_turns = bool(goal_turns) and goal_region is not None
    goal_space = goal_poly
    if goal_turns:  # every orientation: the disc through the region's farthest point
        reach = float(np.max(np.hypot(*(shapely.get_coordinates(goal_poly) - goal).T)))
        goal_space = shapely.Point(goal).buffer(reach, quad_segs=16)
    return start_poly, start, goal_poly, goal, goal_name, goal_turns, goal_space


def find_corridor(
    bounds: Sequence[float],
    obstacles: Sequence[shapely.Polygon],
    *,
    start_region: Region,
    goal_center: Sequence[float],
    goal_region: Region | None = None,
    goal_turns: bool = False,
    min_width: float,
    max_routes: int = 5,
    time_budget: float = 60.0,
    probability: float | None = None,
) -> CorridorSearch:
    """Convex cells of free space and the best routes of overlapping cells from start to goal.

    Parameters
    ----------
    bounds : sequence of float, shape (4,)
        (xmin, ymin, xmax, ymax) of the world.
    obstacles : sequence of shapely.Polygon
        Simple polygons, possibly non-convex and touching each other or the bounds.
    start_region : controller.Region
        The group region at the start, grown by the robot radius.
    goal_center : sequence of float, shape (2,)
        Goal centroid mu^d.
    goal_region : controller.Region, optional
        The goal region when the goal fixes the shape; else a disc of diameter
        ``min_width`` about ``goal_center`` must fit in the goal cell.
    goal_turns : bool
        True when the goal fixes the shape but leaves the orientation free: the goal
        region may then be turned about its centre, and a cell holds it when it fits at
        some orientation (the orientation found is :attr:`Route.goal_theta`).
    min_width : float
        Width the thinnest allowed group region needs, 2 (sqrt(kappa s_min) + r), with
        kappa from [BK04] (21) or (22); length units, > 0.
    max_routes : int
        At most this many routes are returned, best first.
    time_budget : float
        Seconds the search may take (> 0). The cells and the routes are given up when the
        budget is spent (checked between cell inflations and during the route search;
        the obstacle simplification before them is bounded by the caps of
        ``planner.limits`` and not checked), with a diagnosis saying so: a map too complex
        for the automatic corridor gets an answer, not minutes of work.
    probability : float, optional
        p of the concentration ellipse, for the largest p that fits when the start or
        goal region is not in free space.

    Returns
    -------
    CorridorSearch
        With ``routes`` empty and ``diagnosis`` set when no route is wide enough.
    """
    t0 = time.perf_counter()
    goal = _check_search_arguments(
        start_region, goal_center, goal_region, min_width, max_routes, time_budget
    )
    deadline = t0 + float(time_budget)

    box = _check_bounds(bounds)
    scale = max(box[2] - box[0], box[3] - box[1])
    start_poly, start, goal_poly, goal, goal_name, goal_turns, goal_space = _end_regions(
        start_region, goal, goal_region, goal_turns, min_width
    )
    world = _world(
        bounds,
        obstacles,
        closing=_CLOSING * 0.5 * min_width,
        tolerance=min(_SIMPLIFY_WORLD * scale, _SIMPLIFY_WIDTH * min_width),
        protect=shapely.union(start_poly, goal_space),
        closing_near=_CLOSING_NEAR_REGIONS * start_region.radius,
    )

    # [BK04] (21)/(22): the narrower of the start and goal regions sets the width below
    # which the group must squeeze (change its shape) to pass an overlap.
    squeeze_from = max(_width(start_poly, world.scale), _width(goal_poly, world.scale))

    def result(cells, edges, routes, diagnosis) -> CorridorSearch:
        return CorridorSearch(
            cells=tuple(cells),
            edges=tuple(edges),
            routes=tuple(routes),
            diagnosis=diagnosis,
            seconds=time.perf_counter() - t0,
            min_width=float(min_width),
            simplification=dict(world.simplification),
            group_width=float(squeeze_from),
        )

    def outside(what: str) -> str:
        """The finding for the start or fixed goal region, measured on the user's map
        (``what`` "turned": the goal region at the orientation of 12 where the most of it
        fits)."""
        if what == "turned" and goal_region is not None:
            turns = [replace(goal_region, theta=t) for t in np.linspace(0, math.pi, 12, False)]
            fits = [fit_of(turn, box, obstacles) for turn in turns]
            k = max(range(len(turns)), key=lambda m: fits[m].largest_scale)
            return describe_outside_free_space(
                f"at its best orientation (theta = {turns[k].theta:.3g} rad) the goal region",
                turns[k], bounds=box, obstacles=obstacles, probability=probability, fit=fits[k],
            ) or ""  # fmt: skip
        if what == "the start region" or goal_region is not None:
            region = start_region if what == "the start region" else goal_region
            words = None
        else:  # the thinnest region allowed, a disc of diameter min_width
            region = Region(
                "ellipse", (float(goal[0]), float(goal[1])), 0.0, (0.5 * min_width,) * 2
            )
            words = f"a disc of diameter {min_width:.3g}, the thinnest region allowed"
        found = describe_outside_free_space(
            what, region, bounds=box, obstacles=obstacles, probability=probability, words=words
        )
        # Within the tolerance of free_grown the exact measurement may find it inside.
        return found or f"{what} is not inside free space (it touches an obstacle or the bounds)"

    try:
        return _search(
            world, deadline, result, start_poly, start, goal_poly, goal, goal_name, goal_turns,
            goal_region, min_width, max_routes, outside, squeeze_from,
        )  # fmt: skip
    except _OutOfTime:
        return result(
            (),
            (),
            (),
            f"the map is too complex for the automatic corridor within {time_budget:g} s "
            f"(time_budget); give world.corridor by hand or simplify the map",
        )


def _search(
    world, deadline, result, start_poly, start, goal_poly, goal, goal_name, goal_turns,
    goal_region, min_width, max_routes, outside, squeeze_from,
) -> CorridorSearch:  # fmt: skip
    """The cells and routes of :func:`find_corridor` (its arguments checked)."""
    tol = world.tol
    vertex_arrays = _decompose(world, deadline)

    # Regions that no cell holds get a cell inflated around them (if they are free).
    problems = []
    fixed = [("the start region", start_poly)] + ([] if goal_turns else [(goal_name, goal_poly)])
    for what, poly in fixed:
        if not _in_free_space(world, poly):
            problems.append(outside(what))
            continue
        polys = _polygons(vertex_arrays)
        if not _holding(polys, poly, 10.0 * tol):
            extra = _inflate(world, shapely.convex_hull(poly))
            if len(extra) >= 3:
                vertex_arrays.append(extra)
    goal_thetas: dict[int, float] = {}
    if goal_turns and goal_region is not None and not problems:
        goal_thetas, problem = _turned_holding(world, vertex_arrays, goal_region)
        if problem is not None:
            problems.append(f"{problem}; {outside('turned')}")
    cells = _make_cells(vertex_arrays)
    if problems:
        return result(cells, (), (), "; ".join(problems))
    if time.perf_counter() > deadline:
        raise _OutOfTime

    polys = np.array([c.polygon for c in cells], dtype=object)
    i, j, widths, centres = _overlaps(polys, tol)
    wide = widths >= min_width
    edges = [
        (int(a), int(b), float(w)) for a, b, w in zip(i[wide], j[wide], widths[wide], strict=True)
    ]
    start_cells = _holding(polys, start_poly, 10.0 * tol)
    goal_cells = sorted(goal_thetas) if goal_turns else _holding(polys, goal_poly, 10.0 * tol)
    graph = _Graph(
        i[wide],
        j[wide],
        widths[wide],
        centres[wide],
        start_cells,
        goal_cells,
        start,
        goal,
        squeeze_from,
        _SWITCH_COST * max(squeeze_from, min_width),
        deadline,
    )
    paths = _yen(graph, max_routes) if start_cells and goal_cells else []
    if graph.coarse:  # found on the coarse estimate: rank them by the polyline cost
        paths = sorted(((graph.polyline_cost(path), path) for _, path in paths), key=lambda p: p[0])
    routes = []
    for cost, path in paths:
        indices = tuple(path[1:-1])
        gaps = [graph.width(a, b) for a, b in itertools.pairwise(indices)]
        if gaps:
            narrowest = min(gaps)
        else:  # one cell: its own exact inscribed width
            narrowest = 2.0 * float(_chebyshev(polys[list(indices)], tol)[0][0])
        routes.append(
            Route(
                indices=indices,
                cells=tuple(cells[k] for k in indices),
                estimated_cost=float(cost),
                narrowest_gap=float(narrowest),
                waypoints=(
                    graph.start,
                    *(graph.centre(a, b) for a, b in itertools.pairwise(indices)),
                    graph.goal,
                ),
                goal_theta=goal_thetas.get(indices[-1]) if goal_turns else None,
            )
        )
    if routes:
        return result(cells, edges, routes, None)
    loose = _Graph(
        i,
        j,
        widths,
        centres,
        start_cells or _holding(polys, shapely.Point(start), 10.0 * tol),
        goal_cells or _holding(polys, shapely.Point(goal), 10.0 * tol),
        start,
        goal,
        0.0,
        0.0,
        deadline,
    )
    return result(
        cells, edges, (), _diagnose(world, cells, loose, start, goal, goal_name, min_width)
    )


def _diagnose(world, cells, loose, start, goal, goal_name, min_width) -> str:
    """Why no route is wide enough: a pocket, or the narrowest gap on the best route.

    ``loose`` is the graph of all overlaps whatever their width, from the cells holding
    the start centre to those holding the goal centre.
    """
    start_part, goal_part = _part_of(world, start), _part_of(world, goal)
    if start_part != goal_part:
        start_area = world.parts[start_part].area if start_part is not None else 0.0
        goal_area = world.parts[goal_part].area if goal_part is not None else 0.0
        if start_area <= goal_area:
            return "the start region is in a pocket of free space not connected to the goal"
        return f"{goal_name} is in a pocket of free space not connected to the start region"
    # The geometric shortest route through cells with any overlap, ignoring widths.
    best = loose.shortest([_SOURCE], set(), set())
    if best is None:
        return (
            "no route: the automatic cells do not connect the start region to "
            f"{goal_name} (the decomposition left a gap in free space)"
        )
    indices = best[1][1:-1]
    if len(indices) < 2:
        return (
            f"no route wide enough: {cells[indices[0]].label} holds the start and goal centres "
            f"but no cell holds the start region and {goal_name} together with room for the "
            f"group; the group needs {_fmt(min_width)}"
        )
    narrowest = min(loose.width(a, b) for a, b in itertools.pairwise(indices))
    # Among the overlaps as narrow as the narrowest, the one that pinches against a wall.
    ties = [
        (a, b, _gap_location(world, cells[a].polygon, cells[b].polygon, narrowest))
        for a, b in itertools.pairwise(indices)
        if loose.width(a, b) <= narrowest + 1e3 * world.tol
    ]
    a, b, (cx, cy, _) = min(ties, key=lambda t: t[2][2])
    width = narrowest
    if width >= min_width:
        return (
            f"no route wide enough: the gaps on the best route are wide enough ({_fmt(width)} >= "
            f"{_fmt(min_width)}) but no cell holds the start region or {goal_name} with room"
        )
    return (
        f"no route wide enough: the narrowest gap on the best route is {_fmt(width)} wide "
        f"(between {cells[min(a, b)].label} and {cells[max(a, b)].label} near "
        f"({cx:.1f}, {cy:.1f})); the group needs {_fmt(min_width)}"
    )


# ------------------------------------------------------------------ why this route


def route_choice(
    search: CorridorSearch, chosen: int = 0, statuses: Sequence[str] = ()
) -> dict[str, Any]:
    """Why a route was taken: its length and squeeze against the next candidate's.

    Parameters
    ----------
    search : CorridorSearch
        A search with at least one route.
    chosen : int
        Rank of the route taken (0 unless an earlier route failed to plan).
    statuses : sequence of str
        The plan status of each route tried, in rank order (from the planner).

    Returns
    -------
    dict
        ``chosen`` (rank), ``group_width`` (the group's width at rest, see
        :attr:`CorridorSearch.group_width`), ``min_width`` (the thinnest region allowed),
        ``candidates``: per route ``rank``, ``indices``, ``length`` (of its polyline),
        ``narrowest_gap``, ``squeeze`` (how much narrower than ``group_width`` its
        narrowest gap is, >= 0), ``estimated_cost`` (length + 2 x each overlap's squeeze
        + 0.5 x the group width per switch), and ``status`` when it was planned.
    """
    if not search.routes:
        raise ValueError("route_choice: expected a search with routes, got none")
    if not 0 <= chosen < len(search.routes):
        raise ValueError(f"chosen: expected a rank below {len(search.routes)}, got {chosen}")
    candidates = []
    for rank, route in enumerate(search.routes):
        candidate = {
            "rank": rank,
            "indices": [int(k) for k in route.indices],
            "length": route.length,
            "narrowest_gap": route.narrowest_gap,
            "squeeze": max(0.0, search.group_width - route.narrowest_gap),
            "estimated_cost": route.estimated_cost,
        }
        if rank < len(statuses):
            candidate["status"] = statuses[rank]
        candidates.append(candidate)
    return {
        "chosen": int(chosen),
        "group_width": search.group_width,
        "min_width": search.min_width,
        "candidates": candidates,
    }


def _candidate_words(c: dict[str, Any]) -> str:
    squeeze = f"squeezing by {c['squeeze']:.3g}" if c["squeeze"] > 0.0 else "no squeeze"
    switches = len(c["indices"]) - 1
    return (
        f"route {c['rank']} (cells {', '.join(str(k) for k in c['indices'])}): "
        f"{c['length']:.4g} long, {switches} cell switch{'es' if switches != 1 else ''}, "
        f"narrowest gap {c['narrowest_gap']:.3g} ({squeeze}), "
        f"estimated cost {c['estimated_cost']:.4g}"
    )


def describe_route_choice(choice: dict[str, Any]) -> str:
    """One line saying why the route of a :func:`route_choice` record was taken.

    E.g. "took route 0 (cells 0, 3, 1): 61.2 long, 2 cell switches, narrowest gap 5
    (squeezing by 7.8), estimated cost 80.4; next: route 1 (cells 0, 2, 1): 95.3 long, 2
    cell switches, narrowest gap 14 (no squeeze), estimated cost 96.8; the group is 12.8
    wide at rest and at least 0.74 (cost = length + 2 x squeeze per gap + switches)".
    """
    candidates = choice["candidates"]
    chosen = candidates[choice["chosen"]]
    others = [c for c in candidates if c["rank"] != chosen["rank"]]
    line = f"took {_candidate_words(chosen)}"
    failed = [c for c in candidates[: chosen["rank"]] if "status" in c]
    if failed:
        line += " after " + ", ".join(f"route {c['rank']} ended {c['status']}" for c in failed)
    after = [c for c in others if c["rank"] > chosen["rank"]]
    if after:
        line += f"; next: {_candidate_words(after[0])}"
    elif not others:
        line += "; the only route wide enough"
    return (
        f"{line}; the group is {choice['group_width']:.3g} wide at rest and at least "
        f"{choice['min_width']:.3g} (cost = length + {_SQUEEZE_WEIGHT:g} x squeeze per gap "
        "+ switches)"
    )


# --------------------------------------------------------------------------- requests


def thinnest_width(problem: PlanningProblem, options: PlannerOptions) -> float:
    """The width of the thinnest group region the planner allows, grown by the robot radius.

    2 (sqrt(kappa s_min) + r): half-axes h = sqrt(kappa s) with kappa =
    :attr:`PlanningProblem.scale` (N - 1 for the spanning rectangle [BK04] (21), c = -2
    ln(1 - p) for the concentration ellipse [BK04] (22)), s_min from
    :meth:`PlannerOptions.resolve_s_min`; length units.
    """
    start_s = (float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]]))
    s_min = options.resolve_s_min(start_s, problem.goal.s)
    return 2.0 * (math.sqrt(problem.scale * s_min) + problem.radius)


def corridor_arguments(problem: PlanningProblem, options: PlannerOptions) -> dict[str, Any]:
    """The arguments of :func:`find_corridor` for a problem whose cells are to be found.

    The problem's own cells are ignored (a stand-in such as the bounds box will do);
    its start, goal, region kind, robots, bounds and obstacles are used. The start region
    is the region of ``problem.start`` grown by the robot radius; the goal region is set
    when the goal fixes the shape, free to turn when the goal leaves theta free.

    Raises
    ------
    ValueError
        When the goal has no centroid to route to (``goal.mu``).
    """
    goal = problem.goal
    if goal.mu is None:
        raise ValueError(
            "goal.mu: an automatic corridor needs a goal centroid to route to, got none; "
            "give goal.mu or a hand-made world.corridor"
        )

    def region(a: NDArray[np.float64]) -> Region:
        return region_of(
            a, problem.region, n=problem.n_robots, p=problem.probability, radius=problem.radius
        )

    goal_region = None
    if goal.s is not None:
        theta = 0.0 if goal.theta is None else goal.theta
        goal_region = region(np.array([goal.mu[0], goal.mu[1], theta, goal.s[0], goal.s[1]]))
    return {
        "bounds": tuple(problem.bounds),
        "obstacles": tuple(problem.obstacles),
        "start_region": region(problem.start),
        "goal_center": tuple(goal.mu),
        "goal_region": goal_region,
        "goal_turns": goal_region is not None and goal.theta is None,
        "min_width": thinnest_width(problem, options),
        "max_routes": options.max_routes,
        "probability": problem.probability if problem.region == "ellipse" else None,
    }


def search_corridor(problem: PlanningProblem, options: PlannerOptions) -> CorridorSearch:
    """:func:`find_corridor` for a problem: its cells and routes (see :func:`corridor_arguments`).

    Raises
    ------
    ValueError
        When the goal has no centroid to route to (``goal.mu``).
    """
    return find_corridor(**corridor_arguments(problem, options))
