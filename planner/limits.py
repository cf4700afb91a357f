"""Caps on the work a scenario may ask for: every limit of the input layer, in one place.

A scenario is read from a file that anybody may have written. Each cap below bounds
what one key (or the file itself) can make the planner or the simulator do, so that
hostile or mistaken input gets a one-line error naming the key and the cap instead of
hours of work, gigabytes of memory or a traceback. The values are far above what real
maps and the bundled scenarios use; they are caps on abuse, not on real problems.
``docs/scenario.md`` lists them.
"""

from __future__ import annotations

__all__ = [
    "MAX_ALIASES",
    "MAX_ALIAS_EXPANSION",
    "MAX_CELL_VERTICES",
    "MAX_COORDINATE",
    "MAX_CORRIDOR_CELLS",
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_HORIZON",
    "MAX_INTERVALS_PER_PHASE",
    "MAX_ITERATIONS",
    "MAX_OBSTACLES",
    "MAX_POLYGON_VERTICES",
    "MAX_ROBOTS",
    "MAX_SIMULATION_STEPS",
    "MAX_THETA",
    "MAX_TOTAL_VERTICES",
    "MAX_VARIANCE_FACTOR",
    "MIN_HORIZON",
    "MIN_VARIANCE_FACTOR",
]

#: Largest scenario file read, bytes (4 MiB). The largest bundled scenario is a few
#: kilobytes; 4 MiB holds explicit positions of about 10^5 robots. The file is stat-ed
#: first and at most this many bytes + 1 are read, so a 1 GiB file is never read whole.
MAX_FILE_BYTES = 4 * 1024 * 1024

#: Most YAML aliases (``*name``) in one file. The bundled scenarios use none; a few
#: anchors for repeated polygons are plenty. A "billion laughs" file needs dozens.
MAX_ALIASES = 100

#: Most nodes that aliases may add when expanded (each alias counts the nodes it
#: stands for). Bounds the work of validating and of printing an error about a value:
#: a 1.2 KB alias bomb of 9 levels expands to 10^9 nodes.
MAX_ALIAS_EXPANSION = 10_000

#: Deepest nesting of YAML collections. The scenario format nests at most 6 levels
#: (world.obstacles[i][j][k]); deeper nesting exhausted Python's recursion limit.
MAX_DEPTH = 32

#: Largest |coordinate| anywhere in the world, length units. Beyond this, shapely's
#: predicates and the NLP's scaling lose all precision (1e9 leaves 1e-7 of resolution
#: in float64); bounds of +-1e300 made shapely fail with a message naming no key.
MAX_COORDINATE = 1e9

#: The largest robot count: N x 2 float64 positions take 16 N bytes, and the tracking
#: simulation keeps a few such arrays; 5e7 robots is already ~0.8 GB each. (The
#: simulator has been run with 10^6 robots.)
MAX_ROBOTS = 50_000_000

#: Most obstacles in ``world.obstacles``. Free space is their union subtracted from the
#: box and the automatic corridor decomposes it; 10,000 obstacles took 272 s. Real maps
#: with a few hundred obstacles are far below.
MAX_OBSTACLES = 2000

#: Most vertices of one obstacle polygon. One polygon of 10^5 vertices took 121 s.
MAX_POLYGON_VERTICES = 10_000

#: Most obstacle vertices in total, over all of ``world.obstacles``.
MAX_TOTAL_VERTICES = 20_000

#: Most cells of a hand-made ``world.corridor``: each cell is one phase of the NLP,
#: whose size grows linearly with the number of phases (the bundled corridors have 3).
MAX_CORRIDOR_CELLS = 200

#: Most vertices of one corridor cell: each edge is a half-plane constraint at every
#: collocation node of its phase.
MAX_CELL_VERTICES = 256

#: Largest ``planner.intervals_per_phase``. The NLP grows linearly with it and IPOPT's
#: factorisation faster; 100000 reached 12.9 GB. Measured on the 3-cell paper tunnel
#: (no refinement, 2 shared cores): 50 intervals plan in 10 s at 0.22 GB peak, 200 in
#: 44 s at 0.51 GB; the bundled scenarios use 8-16. Refinement may double it
#: ``planner.max_refinements`` times.
MAX_INTERVALS_PER_PHASE = 200

#: Largest ``planner.max_iterations`` (IPOPT ``max_iter``, a C int; 1e12 overflowed it
#: into a traceback). The bundled scenarios converge in under 200 iterations.
MAX_ITERATIONS = 100_000

#: Shortest fixed ``time.horizon``, seconds. The cost grows as 1 / T; 1e-300 s overflowed
#: into a NaN cost.
MIN_HORIZON = 1e-6

#: Longest ``time.horizon``, seconds (about 30 years); a free horizon may not plan longer.
MAX_HORIZON = 1e9

#: Largest |goal.theta|, radians. Beyond it theta + k pi/2 cannot be told apart in
#: float64 (1e300 made the planner fail with a traceback).
MAX_THETA = 1e6

#: Smallest variance relative to the world: s >= (MIN_VARIANCE_FACTOR x world size)^2.
#: A covariance of 1e-300 underflowed in the abstraction (s1 s2 = 0, [BK04] Remark 4).
MIN_VARIANCE_FACTOR = 1e-9

#: Largest variance relative to the world: s <= (MAX_VARIANCE_FACTOR x world size)^2.
MAX_VARIANCE_FACTOR = 1e3

#: Most simulation steps, (duration + simulation.settle_time) / simulation.dt. The
#: abstract state is stored at every step (a few arrays of 5 floats per step: 10^7 steps
#: is about 2 GB); ``dt: 1e-9`` asked for 2e10 steps and failed with a traceback.
MAX_SIMULATION_STEPS = 10_000_000
