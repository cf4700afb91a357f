"""Build a scenario from numpy arrays and shapely polygons, and plan it.

Forty robots start at explicit positions drawn with numpy; two walls leave a gap, given
as one shapely MultiPolygon (one obstacle per part); the corridor is three shapely
boxes; the goal centroid is a shapely Point. :func:`planner.scenario_from` turns them
into plain data and validates them exactly like a YAML file.

Run from the repository root: ``python examples/numpy_and_shapely.py``.
"""

import numpy as np
import shapely

import planner

rng = np.random.default_rng(7)
positions = rng.normal([-8.0, 0.0], [1.5, 1.0], size=(40, 2))  # (N, 2)

walls = shapely.MultiPolygon([shapely.box(-1, -10, 1, -2), shapely.box(-1, 2, 1, 10)])
cells = [shapely.box(-15, -10, -1, 10), shapely.box(-6, -2, 6, 2), shapely.box(1, -10, 15, 10)]

scenario = planner.scenario_from(
    name="numpy-and-shapely",
    robots={"count": np.int64(len(positions)), "initial": {"positions": positions}},
    world={"bounds": np.array([-15.0, -10.0, 15.0, 10.0]), "obstacles": [walls], "corridor": cells},
    goal={"mu": shapely.Point(8.0, 0.0), "s": np.array([2.0, 2.0])},
    time={"horizon": np.float64(8.0)},
)
print(
    f"scenario: {scenario.robots.count} robots, {len(scenario.world.obstacles)} obstacles "
    f"(one MultiPolygon), {len(scenario.world.corridor)} corridor cells"
)

plan = planner.plan(scenario)
print(f"plan: {plan.status}, duration {plan.duration:.3g} s")
if not plan.success:
    raise SystemExit(f"no verified plan: {plan.diagnosis}")
mu_end = plan.sample(plan.duration)[0][:2]
x_end, y_end = (round(float(v), 3) + 0.0 for v in mu_end)  # + 0.0: no "-0.000"
print(f"final centroid ({x_end:.3f}, {y_end:.3f}), goal (8, 0)")
print(f"smallest clearance of the planned ellipse: {plan.verification.min_clearance:.3g}")
