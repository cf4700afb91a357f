"""Automatic corridors (planner.corridor, swarmplan corridor): cells, graph, routes, diagnoses.

Every geometric promise is checked with shapely, independently of the numpy code in
planner.corridor: cells are convex and lie in free space, they cover free space up to a
small area fraction, consecutive route cells overlap by at least ``min_width`` (checked
with ``shapely.maximum_inscribed_circle``), and plans planned through an automatic
corridor keep every sampled region of plan.csv in free space.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import example, given
from hypothesis import strategies as st

from controller import Region, concentration_constant, region_of
from planner.cli import main
from planner.corridor import CorridorSearch, Route, _chebyshev, _world, decompose, find_corridor
from planner.problem import Cell

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
AUTO = ("auto-paper-tunnel", "auto-two-gaps", "auto-maze", "auto-notch-room")


def _disc(x: float, y: float, radius: float) -> Region:
    return Region("ellipse", (x, y), 0.0, (radius, radius), 0.0)


def _free(bounds, obstacles) -> shapely.Geometry:
    box = shapely.box(*bounds)
    return box.difference(shapely.union_all(obstacles)) if obstacles else box


def _check_cells(bounds, obstacles, cells, *, max_uncovered: float = 0.01) -> None:
    """Convex, inside free space, covering free space up to ``max_uncovered`` of its area."""
    free = _free(bounds, obstacles)
    # planner.corridor drops walls within 1e-9 of the world size of a cell's boundary.
    depth = 1e-8 * max(bounds[2] - bounds[0], bounds[3] - bounds[1])
    assert cells, "no cells"
    for cell in cells:
        poly = cell.polygon
        assert poly.is_valid and poly.area > 0.0, cell.label
        assert poly.area == pytest.approx(poly.convex_hull.area, rel=1e-9), f"{cell.label} convex"
        outside = poly.difference(free).area
        assert outside <= depth * poly.length, f"{cell.label} leaves free space by {outside}"
        assert re.fullmatch(r"auto cell \d+", cell.label)
    covered = shapely.union_all([c.polygon for c in cells])
    assert free.difference(covered).area <= max_uncovered * free.area


def _usable_width(p: shapely.Polygon, q: shapely.Polygon) -> float:
    overlap = p.intersection(q)
    if overlap.is_empty or overlap.area == 0.0:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):  # GEOS on slivers
        return 2.0 * shapely.maximum_inscribed_circle(overlap, tolerance=1e-6).length


def _search(bounds, obstacles, start: Region, goal: Region, *, min_width: float, **kw):
    """find_corridor from a start region to a goal region (the usual call of these tests)."""
    return find_corridor(
        bounds,
        obstacles,
        start_region=start,
        goal_center=goal.center,
        goal_region=goal,
        min_width=min_width,
        **kw,
    )


def _check_route(search: CorridorSearch, start: Region, goal_poly: shapely.Geometry) -> None:
    """Consecutive cells overlap by >= min_width; start and goal regions in the end cells."""
    eps = 1e-7
    for route in search.routes:
        assert route.cells == tuple(search.cells[k] for k in route.indices)
        assert route.cells[0].polygon.buffer(eps).covers(start.polygon())
        assert route.cells[-1].polygon.buffer(eps).covers(goal_poly)
        pairs = list(itertools.pairwise(route.cells))
        widths = [_usable_width(a.polygon, b.polygon) for a, b in pairs]
        assert all(w >= search.min_width * (1 - 1e-4) for w in widths), widths
        if widths:
            # shapely's inscribed circle is iterative and errs low, by up to ~2e-5 relatively.
            assert min(widths) <= route.narrowest_gap + 1e-9
            assert route.narrowest_gap == pytest.approx(min(widths), rel=1e-4, abs=1e-6)
    costs = [r.estimated_cost for r in search.routes]
    assert costs == sorted(costs)
    assert len({r.indices for r in search.routes}) == len(search.routes)


def _turns(points, threshold_deg: float = 45.0) -> int:
    """Heading changes above ``threshold_deg`` along a polyline (zero-length legs skipped)."""
    xy = np.asarray(points, dtype=float)
    legs = np.diff(xy, axis=0)
    legs = legs[np.linalg.norm(legs, axis=1) > 1e-6]
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    change = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    return int(np.sum(change > math.radians(threshold_deg)))


# ------------------------------------------------------------------ decomposition


def test_tunnel_cells_are_the_rooms_and_the_strip() -> None:
    # The paper tunnel (scenarios/paper-tunnel-ellipse.yaml): the hand-made corridor is
    # left room, strip through the tunnel, right room; the automatic one finds the same.
    bounds = (-25, -5, 70, 45)
    obstacles = [shapely.box(14, -5, 34, 20.5), shapely.box(14, 25.5, 34, 45)]
    cells = decompose(bounds, obstacles)
    _check_cells(bounds, obstacles, cells, max_uncovered=1e-9)
    boxes = sorted(tuple(np.round(c.polygon.bounds, 9)) for c in cells)
    assert boxes == [(-25, -5, 14, 45), (-25, 20.5, 70, 25.5), (34, -5, 70, 45)]


def test_empty_world_is_one_cell() -> None:
    cells = decompose((0, 0, 10, 5), [])
    assert len(cells) == 1
    assert cells[0].polygon.equals(shapely.box(0, 0, 10, 5))


def test_touching_obstacles_and_obstacles_touching_the_bounds() -> None:
    bounds = (0, 0, 40, 30)
    obstacles = [
        shapely.box(10, 0, 14, 12),  # touches the bottom bound
        shapely.box(14, 8, 24, 12),  # shares an edge with the first: an L-shaped wall
        shapely.Polygon([(24, 12), (30, 12), (27, 18)]),  # touches the L at a corner
        shapely.box(34, 20, 40, 30),  # touches the right and top bounds
    ]
    cells = decompose(bounds, obstacles)
    _check_cells(bounds, obstacles, cells)
    start, goal = _disc(4, 4, 1.5), _disc(20, 4, 1.5)  # goal inside the L's bend
    search = _search(bounds, obstacles, start, goal, min_width=1.0)
    assert search.routes, search.diagnosis
    _check_route(search, start, goal.polygon())


def test_notch_room_free_space_is_not_convex_but_the_cells_are() -> None:
    bounds = (0, 0, 65, 50)
    u_shape = shapely.Polygon(
        [(20, 10), (45, 10), (45, 40), (20, 40), (20, 32), (38, 32), (38, 18), (20, 18)]
    )
    free = _free(bounds, [u_shape])
    assert free.area < free.convex_hull.area
    cells = decompose(bounds, [u_shape])
    _check_cells(bounds, [u_shape], cells)
    start, goal = _disc(29, 25, 3.0), _disc(55, 25, 3.0)
    search = find_corridor(
        bounds,
        [u_shape],
        start_region=start,
        goal_center=goal.center,
        goal_region=goal,
        min_width=1.0,
    )
    _check_route(search, start, goal.polygon())
    best = search.routes[0]
    assert len(best.indices) >= 3  # out of the notch, round the obstacle, to the goal
    assert _turns(best.waypoints) >= 2


@st.composite
def _maps(draw):
    """Worlds of up to 7 obstacles: boxes and star-shaped polygons, overlapping or touching."""
    size = draw(st.floats(10.0, 200.0))
    obstacles = []
    for _ in range(draw(st.integers(0, 7))):
        cx = draw(st.floats(-0.1, 1.1)) * size
        cy = draw(st.floats(-0.1, 1.1)) * size
        if draw(st.booleans()):
            w, h = draw(st.floats(0.02, 0.4)) * size, draw(st.floats(0.02, 0.4)) * size
            obstacles.append(shapely.box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        else:
            k = draw(st.integers(3, 12))
            angles = np.sort(draw(st.lists(st.floats(0, 2 * np.pi), min_size=k, max_size=k)))
            radii = np.array(draw(st.lists(st.floats(0.02, 0.2), min_size=k, max_size=k))) * size
            poly = shapely.Polygon(
                np.column_stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)])
            )
            if poly.is_valid and poly.area > 1e-6 * size * size:
                obstacles.append(poly)
    return (0.0, 0.0, size, 0.7 * size), obstacles


@given(_maps())
def test_cells_are_convex_free_and_cover_free_space(world) -> None:
    bounds, obstacles = world
    free = _free(bounds, obstacles)
    if free.area < 1e-3 * shapely.box(*bounds).area:
        return  # the obstacles fill the world
    _check_cells(bounds, obstacles, decompose(bounds, obstacles), max_uncovered=0.02)


# Falsified under the ci profile: a star obstacle with vertices at y = 1e-248 above the
# bound y = 0 left a slit of free space 1e-248 wide, on which GEOS's mitred buffer of
# free space divided by zero (planner.corridor now snaps obstacles to a fine grid).
_SLIT = 1.1284870572352182e-248
_SLIT_WORLD = (
    (0.0, 0.0, 10.0, 7.0),
    [
        shapely.box(-1.25, -1.25, 1.25, 1.25),
        shapely.Polygon(
            [
                (5.625, _SLIT),
                (6.25, _SLIT),
                (5.675377882335175, 1.0518387310098707),
                (4.182945473920485, -0.9460031191349103),
            ]
        ),
    ],
)


@given(
    _maps(),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.005, 0.1),
)
@example(_SLIT_WORLD, 0.0, 0.0, 0.0, 0.0, 0.0625)
@example(_SLIT_WORLD, 0.5, 0.5, 0.9, 0.2, 0.0625)
# An obstacle edge 1.75e-188 long: GEOS's set_precision divided by zero on it.
@example(
    (
        (0.0, 0.0, 10.0, 7.0),
        [shapely.Polygon([(1.25, 0), (1.25, 1.753e-188), (0.675, 1.052), (-0.52, 1.137)])],
    ),
    0.0,
    0.0,
    0.0,
    0.0,
    0.0625,
)
def test_routes_keep_their_promises_or_say_why(world, sx, sy, gx, gy, width) -> None:
    bounds, obstacles = world
    size = bounds[2]
    with np.errstate(divide="ignore", invalid="ignore"):  # the reference: GEOS on slivers
        free = _free(bounds, obstacles).buffer(1e-9 * size)
    radius = 0.02 * size
    start = _disc(sx * bounds[2], sy * bounds[3], radius)
    goal = _disc(gx * bounds[2], gy * bounds[3], radius)
    search = _search(bounds, obstacles, start, goal, min_width=width * size, max_routes=3)
    if search.routes:
        _check_route(search, start, goal.polygon())
        assert free.covers(start.polygon())
    else:
        assert search.diagnosis
        if free.covers(start.polygon()) and free.covers(goal.polygon()):
            assert search.diagnosis.startswith(
                ("no route", "the start region is in a pocket", "the goal region is in a pocket")
            )
        else:
            assert "is not inside free space" in search.diagnosis


def _is_convex(poly: shapely.Polygon) -> bool:
    """Every turn of the exterior ring has the sign of its area (numpy, not GEOS)."""
    v = np.asarray(poly.exterior.coords)[:-1]
    e = np.roll(v, -1, axis=0) - v
    turn = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(turn * np.sign(turn.sum()) >= -1e-12 * np.abs(turn).max()))


# Coordinates on a 1e-6 grid: with values like 1e-300 next to 1.0, GEOS's convex hull
# itself is wrong (invalid, or valid with a reflex vertex: the examples below), its
# inscribed circle warns on denormals, and no cell of planner.corridor has such vertices.
_coordinate = st.floats(-50, 50).map(lambda x: round(x, 6))


@given(st.lists(st.tuples(_coordinate, _coordinate), min_size=3, max_size=14, unique=True))
@example([(0.0, 0.0), (0.0, 1.0), (0.0, 1e-300), (1.0, 0.0), (-2.1481440815870218e-290, -1.0)])
@example([(0.0, 0.0), (0.0, 1.0), (0.0, 4.6e-203), (1.0, -1.0), (-1.0, 0.0), (-1.6e-124, 0.0)])
def test_overlap_width_is_the_exact_inscribed_circle(points) -> None:
    poly = shapely.convex_hull(shapely.multipoints(points))
    if not isinstance(poly, shapely.Polygon) or poly.area < 1e-2:
        return
    if not (poly.is_valid and _is_convex(poly)):  # GEOS's hull of the examples above
        assert min(abs(c) for xy in points for c in xy if c != 0.0) < 1e-100
        return
    poly = shapely.Polygon(poly.exterior.coords)
    radii, centres = _chebyshev(np.array([poly], dtype=object), 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):  # GEOS on near-degenerate hulls
        reference = shapely.maximum_inscribed_circle(poly, tolerance=1e-7).length
    # shapely's search is iterative and errs low (by up to ~5e-5 relatively): the exact
    # radius is at least as large and close to it.
    assert radii[0] >= reference - 1e-9
    assert radii[0] == pytest.approx(reference, rel=1e-4, abs=1e-6)
    # Feasible: the centre is inside, with clearance equal to the radius.
    assert poly.covers(shapely.Point(centres[0]))
    assert poly.exterior.distance(shapely.Point(centres[0])) == pytest.approx(radii[0], abs=1e-6)


def test_a_slit_below_the_tolerance_is_closed_and_walls_stay_put() -> None:
    # The ci falsifying example above, at the source: the free space of the map.
    bounds, obstacles = _SLIT_WORLD
    size = bounds[2]
    world = _world(bounds, obstacles)
    y = shapely.get_coordinates(world.free)[:, 1]
    assert not np.any((y > 0.0) & (y < 1e-12 * size))  # the slit's vertices are gone
    # Divided by zero on the slit (pytest turns the RuntimeWarning into an error).
    grown = world.free.buffer(world.tol, join_style="mitre")
    assert grown.covers(world.free)
    with np.errstate(divide="ignore", invalid="ignore"):  # GEOS on the raw slit
        raw = shapely.union_all(obstacles).intersection(shapely.box(*bounds))
        moved = shapely.hausdorff_distance(world.obstacles, raw)
    assert moved <= 1e-12 * size  # snapping moves a wall by at most half a grid step
    assert world.free.area == pytest.approx(_free(bounds, obstacles).area, rel=1e-12)
    _check_cells(bounds, obstacles, decompose(bounds, obstacles))


def test_snapping_keeps_coordinates_on_the_grid_exact() -> None:
    # Bounds and obstacles with binary fractions and integers come out unchanged.
    bounds = (-25.0, -5.0, 70.0, 45.0)
    obstacles = [shapely.box(14, -5, 34, 20.5), shapely.Polygon([(40, 30), (50.125, 30), (45, 40)])]
    world = _world(bounds, obstacles)
    expected = shapely.union_all(obstacles).intersection(shapely.box(*bounds))
    got = np.unique(shapely.get_coordinates(world.obstacles), axis=0)
    assert np.array_equal(got, np.unique(shapely.get_coordinates(expected), axis=0))


def test_decompose_is_deterministic() -> None:
    bounds = (0, 0, 60, 60)
    obstacles = [shapely.box(0, 18, 44, 22), shapely.box(16, 38, 60, 42)]
    first = decompose(bounds, obstacles)
    second = decompose(bounds, obstacles)
    assert [c.label for c in first] == [c.label for c in second]
    assert all(a.polygon.equals_exact(b.polygon, 0.0) for a, b in zip(first, second, strict=True))


# ------------------------------------------------------------------ routes


def _two_gaps():
    bounds = (0, 0, 60, 40)
    obstacles = [
        shapely.box(28, 0, 32, 19.25),  # below the narrow gap (1.5 wide, y 19.25..20.75)
        shapely.box(28, 20.75, 32, 30),  # between the gaps
        shapely.box(28, 38, 32, 40),  # above the wide gap (8 wide, y 30..38)
    ]
    return bounds, obstacles


def test_two_gaps_route_avoids_the_gap_too_narrow_for_the_radius() -> None:
    bounds, obstacles = _two_gaps()
    narrow_gap = shapely.box(28, 19.25, 32, 20.75)
    # Thinnest region: s_min = 0.02 for the ellipse (22), p = 0.99, robots of radius 0.5.
    c = concentration_constant(0.99)
    radius = 0.5
    min_width = 2 * (math.sqrt(c * 0.02) + radius)
    assert 1.5 < min_width
    start = region_of([10, 20, 0, 2, 2], "ellipse", p=0.99, radius=radius)
    goal = region_of([50, 20, 0, 2, 2], "ellipse", p=0.99, radius=radius)
    search = _search(bounds, obstacles, start, goal, min_width=min_width)
    _check_route(search, start, goal.polygon())
    for route in search.routes:
        assert not any(cell.polygon.intersection(narrow_gap).area > 1e-9 for cell in route.cells)
        path = shapely.LineString(route.waypoints)
        assert path.distance(shapely.Point(30, 20)) > 5.0  # the long way, over y = 30..38
    # Without the radius the short way is wide enough, and it is the best route.
    point_robots = find_corridor(
        bounds, obstacles, start_region=start, goal_center=goal.center, min_width=0.9
    )
    best = point_robots.routes[0]
    assert any(cell.polygon.intersection(narrow_gap).area > 1e-9 for cell in best.cells)
    assert best.estimated_cost < search.routes[0].estimated_cost


def test_maze_route_has_at_least_three_turns() -> None:
    bounds = (0, 0, 60, 60)
    obstacles = [shapely.box(0, 18, 44, 22), shapely.box(16, 38, 60, 42)]
    start, goal = _disc(10, 9, 4.0), _disc(45, 51, 4.0)
    search = _search(bounds, obstacles, start, goal, min_width=1.2)
    _check_route(search, start, goal.polygon())
    best = search.routes[0]
    assert _turns(best.waypoints) >= 3
    # The route really threads the two gaps: it passes x > 44 below y = 38 and x < 16 above.
    path = shapely.LineString(best.waypoints)
    assert path.intersects(shapely.box(44, 18, 60, 22))
    assert path.intersects(shapely.box(0, 38, 16, 42))


def test_routes_are_distinct_simple_paths_best_first() -> None:
    # A ring: two ways round a central block, both wide; k-shortest gives both.
    bounds = (0, 0, 50, 50)
    obstacles = [shapely.box(15, 15, 35, 35)]
    start, goal = _disc(5, 25, 2.0), _disc(45, 25, 2.0)
    search = _search(bounds, obstacles, start, goal, min_width=1.0, max_routes=3)
    assert 2 <= len(search.routes) <= 3
    _check_route(search, start, goal.polygon())
    for route in search.routes:
        assert len(set(route.indices)) == len(route.indices)
        assert len(route.waypoints) == len(route.indices) + 1
        legs = np.diff(np.asarray(route.waypoints), axis=0)
        assert route.estimated_cost >= np.linalg.norm(legs, axis=1).sum() - 1e-9
    top = [r for r in search.routes if shapely.LineString(r.waypoints).centroid.y > 25]
    bottom = [r for r in search.routes if shapely.LineString(r.waypoints).centroid.y < 25]
    assert top and bottom  # one route round each side


def test_one_cell_route_when_start_and_goal_share_a_cell() -> None:
    start, goal = _disc(2, 2, 1.0), _disc(8, 3, 1.0)
    search = find_corridor(
        (0, 0, 10, 5),
        [],
        start_region=start,
        goal_center=goal.center,
        goal_region=goal,
        min_width=0.5,
    )
    (route,) = search.routes
    assert route.indices == (0,)
    assert route.estimated_cost == pytest.approx(math.dist((2, 2), (8, 3)))
    assert route.narrowest_gap == pytest.approx(5.0, abs=1e-4)


def test_a_cell_is_grown_around_a_start_region_no_cell_holds() -> None:
    # A big start circle in a notch-free cross-shaped room: no skeleton cell holds it
    # whole, so one is inflated around the region itself.
    bounds = (0, 0, 30, 30)
    obstacles = [
        shapely.box(0, 0, 10, 10),
        shapely.box(20, 0, 30, 10),
        shapely.box(0, 20, 10, 30),
        shapely.box(20, 20, 30, 30),
    ]
    start = Region("rectangle", (15, 15), 0.0, (4.5, 4.5), 0.0)
    goal = _disc(15, 27, 1.0)
    search = _search(bounds, obstacles, start, goal, min_width=1.0)
    _check_cells(bounds, obstacles, search.cells)
    _check_route(search, start, goal.polygon())


# ------------------------------------------------------------------ no route


def test_no_route_names_the_narrowest_gap_and_the_width_needed() -> None:
    bounds = (0, 0, 40, 30)
    obstacles = [shapely.box(18, 0, 22, 14.5), shapely.box(18, 15.5, 22, 30)]
    start, goal = _disc(8, 15, 2.0), _disc(32, 15, 2.0)
    search = _search(bounds, obstacles, start, goal, min_width=1.4)
    assert not search.routes and not search.success
    match = re.fullmatch(
        r"no route wide enough: the narrowest gap on the best route is (\d+\.\d\d) wide "
        r"\(between (auto cell \d+) and (auto cell \d+) near \((-?\d+\.\d), (-?\d+\.\d)\)\); "
        r"the group needs (\d+\.\d\d)",
        search.diagnosis,
    )
    assert match, search.diagnosis
    assert match[1] == "1.00" and match[6] == "1.40"
    labels = {c.label: c for c in search.cells}
    assert _usable_width(labels[match[2]].polygon, labels[match[3]].polygon) == pytest.approx(1.0)
    near = shapely.Point(float(match[4]), float(match[5]))
    assert near.distance(shapely.box(18, 14.5, 22, 15.5)) <= 1.0  # next to the gap
    # Wide enough at 0.9: the same map has a route.
    ok = find_corridor(
        bounds, obstacles, start_region=start, goal_center=goal.center, min_width=0.9
    )
    assert ok.routes and ok.diagnosis is None
    assert ok.routes[0].narrowest_gap == pytest.approx(1.0)


def test_start_in_an_enclosed_pocket() -> None:
    bounds = (0, 0, 40, 30)
    ring = shapely.box(2, 2, 16, 16).difference(shapely.box(4, 4, 14, 14))
    wall = shapely.Polygon(ring.exterior.coords)  # outer wall of the pocket
    pocket_walls = [
        shapely.box(2, 2, 16, 4),
        shapely.box(2, 14, 16, 16),
        shapely.box(2, 4, 4, 14),
        shapely.box(14, 4, 16, 14),
    ]
    assert wall.area > 0
    start, goal = _disc(9, 9, 2.0), _disc(30, 20, 2.0)
    search = find_corridor(
        bounds, pocket_walls, start_region=start, goal_center=goal.center, min_width=1.0
    )
    assert search.diagnosis == (
        "the start region is in a pocket of free space not connected to the goal"
    )
    reverse = find_corridor(
        bounds, pocket_walls, start_region=goal, goal_center=start.center, min_width=1.0
    )
    assert reverse.diagnosis == (
        "the goal is in a pocket of free space not connected to the start region"
    )


def test_start_region_crossing_an_obstacle() -> None:
    search = find_corridor(
        (0, 0, 40, 30),
        [shapely.box(18, 0, 22, 30)],
        start_region=_disc(19, 10, 3.0),
        goal_center=(30, 10),
        min_width=1.0,
    )
    assert search.diagnosis == (
        "the start region is not inside free space (it crosses an obstacle or the bounds)"
    )


# ------------------------------------------------------------------ contracts and input


def test_json_dict_is_plain_and_complete() -> None:
    bounds, obstacles = _two_gaps()
    start, goal = _disc(10, 20, 2.0), _disc(50, 20, 2.0)
    search = find_corridor(
        bounds, obstacles, start_region=start, goal_center=goal.center, min_width=1.0
    )
    data = json.loads(json.dumps(search.to_json_dict(), allow_nan=False))
    assert data["graph"] == {"cells": len(search.cells), "edges": len(search.edges)}
    assert [c["label"] for c in data["cells"]] == [c.label for c in search.cells]
    for cell, entry in zip(search.cells, data["cells"], strict=True):
        assert shapely.Polygon(entry["vertices"]).equals(cell.polygon)
    assert [r["indices"] for r in data["routes"]] == [list(r.indices) for r in search.routes]
    assert data["diagnosis"] is None
    for i, j, w in search.edges:
        assert w >= search.min_width
        assert _usable_width(search.cells[i].polygon, search.cells[j].polygon) == pytest.approx(
            w, rel=1e-4, abs=1e-6
        )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"bounds": (0, 0, 10)}, r"bounds: expected 4 finite numbers"),
        ({"bounds": (5, 0, 1, 10)}, r"bounds: expected xmin < xmax and ymin < ymax, got"),
        ({"bounds": "abcd"}, r"bounds: expected \(xmin, ymin, xmax, ymax\), got 'abcd'"),
        (
            {"obstacles": [[(0, 0), (1, 0), (1, 1)]]},
            r"obstacles\[0\]: expected a shapely Polygon, got a list",
        ),
        (
            {"obstacles": [shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])]},
            r"obstacles\[0\]: expected a valid simple polygon, got Self-intersection",
        ),
        ({"min_width": 0.0}, r"min_width: expected a finite width > 0, got 0.0"),
        ({"min_width": math.inf}, r"min_width: expected a finite width > 0, got inf"),
        ({"max_routes": 0}, r"max_routes: expected an integer >= 1, got 0"),
        ({"goal_center": (1.0, math.nan)}, r"goal_center: expected 2 finite numbers"),
        ({"start_region": (1, 1)}, r"start_region: expected a controller.Region, got a tuple"),
        ({"goal_region": "disc"}, r"goal_region: expected a controller.Region or None, got a str"),
    ],
)
def test_malformed_input_is_named(kwargs, message) -> None:
    args = {
        "bounds": (0, 0, 10, 10),
        "obstacles": [],
        "start_region": _disc(2, 2, 1),
        "goal_center": (8, 8),
        "min_width": 1.0,
    }
    args.update(kwargs)
    bounds, obstacles = args.pop("bounds"), args.pop("obstacles")
    with pytest.raises(ValueError, match=message):
        find_corridor(bounds, obstacles, **args)


def test_route_and_search_validate_themselves() -> None:
    cell = Cell(shapely.box(0, 0, 1, 1), "auto cell 0")
    with pytest.raises(ValueError, match=r"route.indices: expected a simple path, got \(0, 0\)"):
        Route((0, 0), (cell, cell), 1.0, 1.0)
    with pytest.raises(ValueError, match=r"route.cells: expected 1 cells \(one per index\), got 2"):
        Route((0,), (cell, cell), 1.0, 1.0)
    with pytest.raises(ValueError, match=r"diagnosis: expected a reason when no route was found"):
        CorridorSearch((cell,), (), (), None, 0.0)
    with pytest.raises(
        ValueError, match=r"edges\[0\]: expected \(i, j, width\) with 0 <= i < j < 1"
    ):
        CorridorSearch((cell,), ((0, 1, 1.0),), (), "none", 0.0)


# ------------------------------------------------------------------ scenarios and CLI


def test_cli_corridor_route_found(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    code = main(["corridor", str(SCENARIOS / "auto-two-gaps.yaml"), "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert re.search(
        r"auto-two-gaps: \d+ convex cells, \d+ overlaps? at least .* best of \d+ routes?: cells \[",
        printed,
    )
    data = json.loads((out / "corridor.json").read_text())
    assert data["routes"] and data["diagnosis"] is None and not data["hand_made_corridor"]
    assert (out / "corridor.png").stat().st_size > 1000


def test_cli_corridor_no_route_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    assert main(["corridor", str(SCENARIOS / "auto-no-route.yaml"), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert re.search(
        r"no route wide enough: the narrowest gap on the best route is 1\.00 wide "
        r"\(between auto cell \d+ and auto cell \d+ near \(.*\)\); the group needs 2\.06",
        err,
    ), err
    data = json.loads((out / "corridor.json").read_text())
    assert data["routes"] == [] and data["diagnosis"].startswith("no route wide enough")


def test_cli_corridor_bad_input_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    text = (SCENARIOS / "auto-two-gaps.yaml").read_text()
    without_mu = text.replace("  mu: [50, 20]\n", "")
    assert without_mu != text
    path = tmp_path / "no-mu.yaml"
    path.write_text(without_mu)
    out = tmp_path / "out"
    assert main(["corridor", str(path), "--out", str(out)]) == 2
    assert "goal.mu: expected a goal centroid" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("name", [*AUTO, "auto-no-route"])
def test_bundled_auto_scenarios_leave_the_corridor_out(name: str) -> None:
    from planner.scenario import load_scenario

    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    assert scenario.automatic_corridor and scenario.corridor_cells() is None


@pytest.mark.parametrize("name", ["auto-two-gaps", "auto-maze", "auto-notch-room", "auto-no-route"])
def test_auto_scenarios_with_a_radius_are_shaped_by_the_separation(name: str) -> None:
    # Robots with a body cannot collapse: the plan keeps sigma_min(A) d0 >= 2 r ([BK04]
    # Remark 6), the physical limit that replaces the density ratio these scenarios
    # used to set; the start's bodies are apart and leave room to compress.
    from planner.scenario import load_scenario

    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    assert scenario.robots.radius > 0.0 and scenario.planner.min_area_ratio is None
    problem = scenario.to_problem(cells=(Cell(shapely.box(*scenario.world.bounds), "box"),))
    d0 = problem.min_pair_distance
    assert d0 == pytest.approx(_closest_pair(scenario.initial_positions()), rel=1e-12)
    assert 2.0 * scenario.robots.radius < d0


def _closest_pair(q: np.ndarray) -> float:
    d = np.sqrt(((q[:, None, :] - q[None, :, :]) ** 2).sum(-1))
    d[np.diag_indices(len(q))] = np.inf
    return float(d.min())


def test_auto_paper_tunnel_is_the_paper_tunnel_without_its_corridor() -> None:
    import yaml

    hand = yaml.safe_load((SCENARIOS / "paper-tunnel-ellipse.yaml").read_text())
    auto = yaml.safe_load((SCENARIOS / "auto-paper-tunnel.yaml").read_text())
    assert hand["world"].pop("corridor")
    assert "corridor" not in auto["world"]
    hand.pop("name"), auto.pop("name")
    assert auto == hand


def _check_plan_csv(path: Path, scenario) -> int:
    """Every row of plan.csv: the region (grown by the radius) lies in free space (shapely)."""
    free = scenario.free_space().buffer(1e-6)
    kind, n = scenario.abstraction.region, scenario.robots.count
    p, r = scenario.abstraction.probability, scenario.robots.radius
    rows = list(csv.DictReader(path.open()))
    assert len(rows) >= 10
    for row in rows:
        a = [float(row[k]) for k in ("mu_x", "mu_y", "theta", "s1", "s2")]
        region = region_of(a, kind, n=n, p=p, radius=r).polygon()
        assert free.covers(region), f"t = {row['t']}: region leaves free space"
    return len(rows)


@pytest.mark.slow
@pytest.mark.parametrize("name", AUTO)
def test_auto_scenarios_plan_from_the_map_alone(name: str, tmp_path: Path) -> None:
    out = tmp_path / name
    assert main(["plan", str(SCENARIOS / f"{name}.yaml"), "--out", str(out), "-q"]) == 0
    from planner.scenario import load_scenario

    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    _check_plan_csv(out / "plan.csv", scenario)
    data = json.loads((out / "plan.json").read_text())
    assert data["corridor"]["route"], data["corridor"]


@pytest.mark.slow
def test_auto_no_route_plan_exits_1_with_the_diagnosis(tmp_path: Path, capsys) -> None:
    out = tmp_path / "auto-no-route"
    assert main(["plan", str(SCENARIOS / "auto-no-route.yaml"), "--out", str(out), "-q"]) == 1
    assert "the narrowest gap on the best route is 1.00 wide" in capsys.readouterr().err
    assert not (out / "plan.csv").exists()


def test_auto_tunnel_route_cells_contain_the_hand_made_cells() -> None:
    # The automatic route is at least as permissive as the hand-made corridor: each
    # hand-made cell lies in the automatic cell of the same phase.
    from planner.commands.corridor import corridor_inputs
    from planner.scenario import load_scenario

    hand = load_scenario(SCENARIOS / "paper-tunnel-ellipse.yaml")
    search = find_corridor(**corridor_inputs(load_scenario(SCENARIOS / "auto-paper-tunnel.yaml")))
    route = search.routes[0]
    assert len(route.cells) == len(hand.corridor_cells())
    for auto_cell, hand_cell in zip(route.cells, hand.corridor_cells(), strict=True):
        assert auto_cell.polygon.buffer(1e-9).covers(hand_cell.polygon)


@pytest.mark.slow
def test_auto_paper_tunnel_cost_within_5_percent_of_the_hand_made_corridor() -> None:
    import planner
    from planner.scenario import load_scenario

    hand = planner.plan(load_scenario(SCENARIOS / "paper-tunnel-ellipse.yaml"))
    auto = planner.plan(load_scenario(SCENARIOS / "auto-paper-tunnel.yaml"))
    assert hand.success and auto.success, (hand.diagnosis, auto.diagnosis)
    assert auto.corridor is not None and hand.corridor is None
    ratio = auto.cost["total"] / hand.cost["total"]
    assert abs(ratio - 1.0) <= 0.05, ratio


@pytest.mark.slow
def test_the_tunnel_cost_does_not_depend_on_the_strip_extent() -> None:
    # The hand-made corridor with its strip widened to the automatic strip's extent
    # (x -25..70 instead of -10..62) plans to the hand-made cost, and so does the
    # automatic corridor: the guess's switch points depend on where the path needs the
    # cells, not on how far they extend (a guess switching at overlap centroids gave
    # 40700 for both, 5.2 % above the hand-made 38689).
    import planner
    from planner.scenario import load_scenario

    scenario = load_scenario(SCENARIOS / "paper-tunnel-ellipse.yaml")
    hand = planner.plan(scenario)
    auto = planner.plan(load_scenario(SCENARIOS / "auto-paper-tunnel.yaml"))
    left, _, right = scenario.corridor_cells()
    wide = Cell(shapely.box(-25, 20.5, 70, 25.5), "wide strip")
    widened = planner.plan(scenario.to_problem(cells=(left, wide, right)), scenario.planner)
    assert hand.success and auto.success and widened.success
    assert widened.cost["total"] == pytest.approx(hand.cost["total"], rel=1e-6)
    assert auto.cost["total"] == pytest.approx(hand.cost["total"], rel=1e-6)


# ------------------------------------------------------------ goal orientation free

# A vertical slot 2 wide (x 15..17, y 0..6) below a strip: the goal ellipse, 3.8 x 1.0
# with its radius, fits the slot only upright (theta = pi/2), never at theta = 0. The
# bodies start 0.2 apart (spacing), so the plan may shrink them to 2 r / 0.2 = 0.2 of
# that, below the goal's sqrt(0.04 / 0.5) = 0.28.
_SLOT_YAML = """\
name: goal-turns-in-a-slot
robots:
  count: 20
  seed: 1
  radius: 0.02
  spacing: 0.2
  initial:
    normal: {mean: [4, 5], cov: [[0.5, 0], [0, 0.5]]}
abstraction:
  region: ellipse
  probability: 0.95
world:
  bounds: [0, 0, 20, 10]
  obstacles:
    - [[12, 0], [15, 0], [15, 6], [12, 6]]
    - [[17, 0], [20, 0], [20, 6], [17, 6]]
goal:
  mu: [16, 3]
  s: [0.6, 0.04]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
"""


def _slot_scenario(tmp_path: Path):
    from planner.scenario import load_scenario

    path = tmp_path / "goal-turns-in-a-slot.yaml"
    path.write_text(_SLOT_YAML)
    return path, load_scenario(path)


def test_a_free_goal_orientation_is_turned_to_fit_a_narrow_cell(tmp_path: Path) -> None:
    # Issue 8 item 3: with goal.theta free the corridor tested the goal only at theta = 0
    # and called this map infeasible.
    from dataclasses import replace

    from planner.commands.corridor import corridor_inputs

    _, scenario = _slot_scenario(tmp_path)
    inputs = corridor_inputs(scenario)
    assert inputs["goal_turns"] is True
    search = find_corridor(**inputs)
    assert search.success, search.diagnosis
    goal = inputs["goal_region"]
    for route in search.routes:
        assert route.goal_theta is not None
        # The most room: upright (the slot's walls are vertical), to the search's 1e-9.
        assert route.goal_theta == pytest.approx(math.pi / 2, abs=1e-8)
        turned = replace(goal, theta=route.goal_theta).polygon()
        assert route.cells[-1].polygon.buffer(1e-9).covers(turned)  # shapely, independently
    # At theta = 0 the same region crosses the slot's walls: without turning, no route.
    assert not _free((0, 0, 20, 10), scenario.obstacle_polygons()).covers(goal.polygon())
    fixed = find_corridor(**{**inputs, "goal_turns": False})
    assert not fixed.success
    assert "the goal region is not inside free space" in fixed.diagnosis


def test_a_goal_region_that_fits_at_no_orientation_is_named() -> None:
    bounds = (0.0, 0.0, 20.0, 10.0)
    slot = [shapely.box(12, 0, 15, 6), shapely.box(17, 0, 20, 6)]
    goal = Region("ellipse", (16.0, 3.0), 0.0, (1.5, 1.5), 0.1)  # a disc 3.2 wide in a slot 2
    search = find_corridor(
        bounds,
        slot,
        start_region=_disc(4.0, 5.0, 1.0),
        goal_center=goal.center,
        goal_region=goal,
        goal_turns=True,
        min_width=1.0,
    )
    assert not search.success
    assert "the goal region is not inside free space at any orientation" in search.diagnosis


@pytest.mark.slow
def test_a_free_goal_orientation_plans_and_verifies(tmp_path: Path) -> None:
    path, scenario = _slot_scenario(tmp_path)
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "-q"]) == 0
    assert _check_plan_csv(out / "plan.csv", scenario) >= 10
    data = json.loads((out / "plan.json").read_text())
    assert data["status"] == "verified"
    # The last sampled region is the goal shape at the goal centre, inside the slot.
    last = list(csv.DictReader((out / "plan.csv").open()))[-1]
    a = [float(last[k]) for k in ("mu_x", "mu_y", "theta", "s1", "s2")]
    assert a[0:2] == pytest.approx([16.0, 3.0], abs=1e-6)
    assert sorted(a[3:5]) == pytest.approx([0.04, 0.6], rel=1e-6)
    region = region_of(a, "ellipse", p=0.95, radius=0.02).polygon()
    assert shapely.box(15, 0, 17, 6).buffer(1e-6).covers(region)


# ------------------------------------------------------------------ big obstacles


def test_a_big_obstacle_is_simplified_outward_and_recorded() -> None:
    # Issue 8 item 8: a densely sampled obstacle (5000 vertices) is replaced by a simpler
    # polygon that contains it; the cells avoid the original, and the search says so.
    angles = np.linspace(0.0, 2.0 * math.pi, 5000, endpoint=False)
    radius = 25.0 * (1.0 + 0.3 * np.sin(7.0 * angles))
    star = shapely.Polygon(
        np.column_stack([50 + radius * np.cos(angles), 50 + radius * np.sin(angles)])
    )
    bounds = (0.0, 0.0, 100.0, 100.0)
    search = find_corridor(
        bounds,
        [star],
        start_region=_disc(4.0, 50.0, 1.0),
        goal_center=(96.0, 50.0),
        min_width=0.5,
    )
    record = search.simplification
    assert record["obstacles"] == 1 and record["vertices_before"] == 5001
    assert record["vertices_after"] < 0.5 * record["vertices_before"]
    assert record["tolerance"] == pytest.approx(min(1e-4 * 100.0, 2.5e-3 * 0.5))
    assert search.success
    free = _free(bounds, [star])
    depth = 1e-8 * 100.0
    for cell in search.cells:
        assert cell.polygon.difference(free).area <= depth * cell.polygon.length, cell.label
    assert search.to_json_dict()["simplification"] == record


def test_outward_simplification_contains_the_original_and_stays_close() -> None:
    from planner.corridor import _outward

    rng = np.random.default_rng(4)
    angles = np.linspace(0.0, 2.0 * math.pi, 3000, endpoint=False)
    radius = 20.0 + rng.uniform(0.0, 0.05, len(angles))  # a rough circle
    rough = shapely.Polygon(np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]))
    simple = _outward(rough, closing=0.2, tolerance=0.01)
    assert simple.covers(rough)
    assert shapely.get_num_coordinates(simple) < shapely.get_num_coordinates(rough) / 2
    # The walls move out by the valleys the closing fills (<= 0.05 deep here) and the
    # mitred growth by the simplification distance (0.013): 0.096 measured.
    assert shapely.hausdorff_distance(simple.exterior, rough.exterior) <= 0.1


def _comb(widths: Sequence[float]) -> shapely.Polygon:
    """A block (20..80 x 0..25) with slots 5 deep cut down from its top, one per width."""
    block = shapely.box(20.0, 0.0, 80.0, 25.0)
    slots = [
        shapely.box(x - 0.5 * w, 20.0, x + 0.5 * w, 26.0)
        for x, w in zip(np.linspace(22.0, 78.0, len(widths)), widths, strict=True)
    ]
    comb = block.difference(shapely.union_all(slots))
    assert isinstance(comb, shapely.Polygon) and len(comb.exterior.coords) - 1 > 64
    return comb


def test_closing_fills_the_notches_narrower_than_min_width_and_keeps_the_wider() -> None:
    # A group region is at least min_width wide in every direction ([BK04] (21)/(22)
    # half-axes >= sqrt(kappa s_min), grown by r): it cannot cross a slot narrower than
    # that, and the closing by min_width / 2 leaves every disc of diameter min_width free.
    from planner.corridor import _outward

    min_width = 1.0
    widths = [0.6, 1.02] * 14
    comb = _comb(widths)
    closed = _outward(comb, closing=0.999 * 0.5 * min_width, tolerance=2.5e-3 * min_width)
    assert closed.covers(comb)
    xs = np.linspace(22.0, 78.0, len(widths))
    for x, w in zip(xs, widths, strict=True):
        centre = shapely.Point(x, 22.5)
        if w < min_width:
            assert closed.covers(centre), f"slot {w} wide at x = {x} left open"
        else:
            # Walls moved out by the simplification (2.5e-3 grown by 1.001): the disc of
            # diameter min_width still fits (0.5025 measured, 0.51 before).
            assert closed.distance(centre) >= 0.5 * min_width, f"slot at x = {x} narrowed"


def test_closing_stays_out_of_the_start_region() -> None:
    # An elongated start region pokes its tip into a slot narrower than min_width: there the
    # obstacle is closed only by 0.9 of the robot radius, and the start stays in free space.
    comb = _comb([0.6] * 28)
    x = float(np.linspace(22.0, 78.0, 28)[14])
    start = Region("ellipse", (x, 27.5), 0.5 * math.pi, (3.0, 0.5), 0.0)
    assert start.polygon().intersection(comb).area == 0.0
    assert start.polygon().intersects(shapely.box(x - 0.3, 20.0, x + 0.3, 25.0))  # the tip
    bounds = (0.0, 0.0, 100.0, 100.0)
    search = find_corridor(
        bounds, [comb], start_region=start, goal_center=(90.0, 90.0), min_width=1.0
    )
    assert search.simplification["closed_less"] == 1
    assert search.success, search.diagnosis
    _check_cells(bounds, [comb], search.cells, max_uncovered=1.0)


@pytest.mark.slow
def test_a_spiky_obstacle_is_closed_by_half_the_width_and_the_cells_stay_free() -> None:
    # Issue 8 item 8: random radii make spikes that a closing by the robot radius leaves;
    # the closing by min_width / 2 fills the notches between them. The cells lie in the
    # ORIGINAL free space.
    rng = np.random.default_rng(3)
    angles = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
    radius = rng.uniform(15.0, 30.0, len(angles))
    star = shapely.Polygon(
        np.column_stack([50 + radius * np.cos(angles), 50 + radius * np.sin(angles)])
    )
    bounds = (0.0, 0.0, 100.0, 100.0)
    search = find_corridor(
        bounds, [star], start_region=_disc(4.0, 50.0, 1.7), goal_center=(96.0, 50.0), min_width=1.0
    )
    record = search.simplification
    assert record["closing_radius"] == pytest.approx(0.999 * 0.5) and record["closed_less"] == 0
    assert record["vertices_after"] != record["vertices_before"]  # replaced
    assert search.success, search.diagnosis
    _check_cells(bounds, [star], search.cells, max_uncovered=1.0)
    _check_route(search, _disc(4.0, 50.0, 1.7), shapely.Point(96.0, 50.0).buffer(0.5))


def test_the_time_budget_ends_the_search_with_a_diagnosis() -> None:
    bounds = (0, 0, 60, 60)
    obstacles = [shapely.box(0, 18, 44, 22), shapely.box(16, 38, 60, 42)]
    start, goal = _disc(10, 9, 4.0), _disc(45, 51, 4.0)
    search = _search(bounds, obstacles, start, goal, min_width=1.2, time_budget=1e-9)
    assert not search.success
    assert search.diagnosis == (
        "the map is too complex for the automatic corridor within 1e-09 s (time_budget); "
        "give world.corridor by hand or simplify the map"
    )
    for bad in (0.0, -1.0, math.nan, True, "5"):
        with pytest.raises(ValueError, match=r"^time_budget: expected a number of seconds > 0"):
            _search(bounds, obstacles, start, goal, min_width=1.2, time_budget=bad)


@pytest.mark.parametrize("case", ["maze", "two-gaps"])
def test_the_coarse_route_search_of_dense_graphs_finds_the_same_best_route(
    case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import planner.corridor as corridor

    if case == "maze":
        bounds = (0, 0, 60, 60)
        obstacles = [shapely.box(0, 18, 44, 22), shapely.box(16, 38, 60, 42)]
        start, goal, width = _disc(10, 9, 4.0), _disc(45, 51, 4.0), 1.2
    else:
        bounds, obstacles = _two_gaps()
        start = region_of([10, 20, 0, 2, 2], "ellipse", p=0.99, radius=0.5)
        goal = region_of([50, 20, 0, 2, 2], "ellipse", p=0.99, radius=0.5)
        width = 2 * (math.sqrt(concentration_constant(0.99) * 0.02) + 0.5)
    exact = _search(bounds, obstacles, start, goal, min_width=width)
    monkeypatch.setattr(corridor, "_EXACT_MOVES", 0)
    coarse = _search(bounds, obstacles, start, goal, min_width=width)
    _check_route(coarse, start, goal.polygon())
    assert coarse.routes[0].indices == exact.routes[0].indices
    assert coarse.routes[0].estimated_cost == pytest.approx(exact.routes[0].estimated_cost)


@pytest.mark.slow
def test_a_map_of_300_obstacles_has_free_cells_and_a_route() -> None:
    rng = np.random.default_rng(0)
    obstacles = []
    while len(obstacles) < 300:
        centre = rng.uniform([12.0, 0.0], [88.0, 100.0])
        angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, 10))
        radii = rng.uniform(0.8, 2.4, 10)
        poly = shapely.Polygon(
            centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        )
        if poly.is_valid and poly.area > 0.0:
            obstacles.append(poly)
    bounds = (0.0, 0.0, 100.0, 100.0)
    start = _disc(4.0, 50.0, 1.7)
    search = find_corridor(
        bounds, obstacles, start_region=start, goal_center=(96.0, 50.0), min_width=1.0
    )
    assert search.success, search.diagnosis
    _check_cells(bounds, obstacles, search.cells, max_uncovered=0.01)
    _check_route(search, start, shapely.Point(96.0, 50.0).buffer(0.5))
