"""Speed of the automatic corridor: cells and route for a random map of 50 obstacles, 500 vertices.

Target (DESIGN of engineer D): <= 0.5 s on the reference machine (2 shared cores);
0.35 s measured (median of 3, load average 0.4).
Run with ``PYTHONPATH=. python benchmarks/bench_corridor.py [--repeat 7] [--seed 0]``;
it prints the map size, the number of cells and edges, whether a route was found, and
the median and minimum wall time of :func:`planner.corridor.find_corridor` and of
:func:`planner.corridor.decompose` alone.

Big maps (issue 8, the worst inputs within the caps of ``planner.limits``), one run each:

- ``--obstacles 2000``: 2000 random star-shaped obstacles of 10 vertices (radii scaled
  so that they cover about as much of the map as the 50 of the default map), target
  <= 5 s, not met: 16.5 s measured (16.8 s before the closing and the coarse search;
  load average 0.5), most of it in about 9500 cell inflations;
- ``--star-vertices 10000 [--spiky]``: one star-shaped obstacle of that many vertices in
  the middle of the map, smooth (radius 25 (1 + 0.3 sin 7 phi)) or spiky (radii drawn
  uniformly in [15, 30]), target <= 10 s: 4.6 s spiky, 1.8 s smooth measured.

``--profile`` prints the 25 functions with the most cumulative time (cProfile).
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import statistics
import time

import numpy as np
import shapely

from controller import Region
from planner.corridor import decompose, find_corridor

__all__ = ["random_map", "star_map"]


def random_map(
    seed: int, *, n_obstacles: int = 50, n_vertices: int = 10, size: float = 100.0
) -> tuple[tuple[float, float, float, float], list[shapely.Polygon]]:
    """A seeded map: ``n_obstacles`` random star-shaped polygons of ``n_vertices`` vertices.

    Centres are drawn uniformly away from the left and right margins (where the start and
    goal sit), radii between 2 and 6 % of the world size for 50 obstacles, scaled by
    sqrt(50 / n_obstacles) for other counts (the same covered fraction of the map);
    obstacles may overlap or touch.
    """
    rng = np.random.default_rng(seed)
    shrink = math.sqrt(50.0 / n_obstacles)
    obstacles = []
    while len(obstacles) < n_obstacles:
        centre = rng.uniform([0.12 * size, 0.0], [0.88 * size, size])
        angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, n_vertices))
        radii = rng.uniform(0.02 * size * shrink, 0.06 * size * shrink, n_vertices)
        pts = centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        poly = shapely.Polygon(pts)
        if poly.is_valid and poly.area > 0.0:
            obstacles.append(poly)
    return (0.0, 0.0, size, size), obstacles


def star_map(
    seed: int, *, n_vertices: int, spiky: bool, size: float = 100.0
) -> tuple[tuple[float, float, float, float], list[shapely.Polygon]]:
    """One star-shaped obstacle of ``n_vertices`` vertices at the centre of the map.

    Vertices at evenly spaced angles; radius 25 % of the size times (1 + 0.3 sin 7 phi)
    (smooth), or drawn uniformly in [15, 30] % of the size (spiky, seeded).
    """
    rng = np.random.default_rng(seed)
    angles = np.linspace(0.0, 2.0 * np.pi, n_vertices, endpoint=False)
    if spiky:
        radii = rng.uniform(0.15 * size, 0.30 * size, n_vertices)
    else:
        radii = 0.25 * size * (1.0 + 0.3 * np.sin(7.0 * angles))
    centre = 0.5 * size
    star = shapely.Polygon(
        np.column_stack([centre + radii * np.cos(angles), centre + radii * np.sin(angles)])
    )
    return (0.0, 0.0, size, size), [star]


def _time(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--obstacles", type=int, default=50, help="random obstacles (10 vertices)")
    parser.add_argument("--star-vertices", type=int, default=0, help="one star obstacle instead")
    parser.add_argument("--spiky", action="store_true", help="random radii for the star")
    parser.add_argument("--profile", action="store_true", help="cProfile one search")
    args = parser.parse_args()
    if args.star_vertices:
        bounds, obstacles = star_map(args.seed, n_vertices=args.star_vertices, spiky=args.spiky)
    else:
        bounds, obstacles = random_map(args.seed, n_obstacles=args.obstacles)
    big = args.star_vertices > 0 or args.obstacles != 50
    n_vertices = sum(len(o.exterior.coords) - 1 for o in obstacles)
    start = Region("ellipse", (4.0, 50.0), 0.0, (1.5, 1.5), 0.2)
    goal = Region("ellipse", (96.0, 50.0), 0.0, (1.5, 1.5), 0.2)

    def search():
        return find_corridor(
            bounds, obstacles, start_region=start, goal_center=goal.center, min_width=1.0
        )

    if big:  # one run, with the load average of the machine
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        t0 = time.perf_counter()
        if args.profile:
            profile = cProfile.Profile()
            result = profile.runcall(search)
        else:
            result = search()
        seconds = time.perf_counter() - t0
        n_vertices = sum(len(o.exterior.coords) - 1 for o in obstacles)
        print(f"map: {len(obstacles)} obstacles, {n_vertices} vertices, seed {args.seed}")
        print(
            f"cells: {len(result.cells)}, graph edges: {len(result.edges)}, routes: "
            f"{len(result.routes)}, simplification: {result.simplification}"
        )
        print(f"diagnosis: {result.diagnosis}" if result.diagnosis else "route found")
        print(f"find_corridor: {seconds:.2f} s (one run)")
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        if args.profile:
            pstats.Stats(profile).sort_stats("cumulative").print_stats(25)
        return
    result = search()
    cells = decompose(bounds, obstacles)
    free = shapely.box(*bounds).difference(shapely.union_all(obstacles))
    covered = shapely.union_all([c.polygon for c in cells])
    print(f"map: {len(obstacles)} obstacles, {n_vertices} vertices, seed {args.seed}")
    print(
        f"cells: {len(result.cells)}, graph edges: {len(result.edges)}, routes: "
        f"{len(result.routes)}, uncovered free area: "
        f"{free.difference(covered).area / free.area:.2%}"
    )
    if result.routes:
        best = result.routes[0]
        print(
            f"best route: {len(best.indices)} cells, estimated cost {best.estimated_cost:.1f}, "
            f"narrowest gap {best.narrowest_gap:.2f}"
        )
    else:
        print(f"diagnosis: {result.diagnosis}")
    for name, fn in (
        ("find_corridor", search),
        ("decompose", lambda: decompose(bounds, obstacles)),
    ):
        times = _time(fn, args.repeat)
        print(
            f"{name}: median {statistics.median(times):.3f} s, min {min(times):.3f} s "
            f"over {args.repeat} runs (target <= 0.5 s for find_corridor)"
        )


if __name__ == "__main__":
    main()
