"""Speed of the automatic corridor: cells and route for a random map of 50 obstacles, 500 vertices.

Target (DESIGN of engineer D): <= 0.5 s on the reference machine (2 shared cores).
Run with ``PYTHONPATH=. python benchmarks/bench_corridor.py [--repeat 7] [--seed 0]``;
it prints the map size, the number of cells and edges, whether a route was found, and
the median and minimum wall time of :func:`planner.corridor.find_corridor` and of
:func:`planner.corridor.decompose` alone.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import shapely

from controller import Region
from planner.corridor import decompose, find_corridor

__all__ = ["random_map"]


def random_map(
    seed: int, *, n_obstacles: int = 50, n_vertices: int = 10, size: float = 100.0
) -> tuple[tuple[float, float, float, float], list[shapely.Polygon]]:
    """A seeded map: ``n_obstacles`` random star-shaped polygons of ``n_vertices`` vertices.

    Centres are drawn uniformly away from the left and right margins (where the start and
    goal sit), radii between 2 and 6 % of the world size; obstacles may overlap or touch.
    """
    rng = np.random.default_rng(seed)
    obstacles = []
    while len(obstacles) < n_obstacles:
        centre = rng.uniform([0.12 * size, 0.0], [0.88 * size, size])
        angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, n_vertices))
        radii = rng.uniform(0.02 * size, 0.06 * size, n_vertices)
        pts = centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        poly = shapely.Polygon(pts)
        if poly.is_valid and poly.area > 0.0:
            obstacles.append(poly)
    return (0.0, 0.0, size, size), obstacles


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
    args = parser.parse_args()
    bounds, obstacles = random_map(args.seed)
    n_vertices = sum(len(o.exterior.coords) - 1 for o in obstacles)
    start = Region("ellipse", (4.0, 50.0), 0.0, (1.5, 1.5), 0.2)
    goal = Region("ellipse", (96.0, 50.0), 0.0, (1.5, 1.5), 0.2)

    def search():
        return find_corridor(
            bounds, obstacles, start_region=start, goal_center=goal.center, min_width=1.0
        )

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
