"""Start and goal regions outside free space: which obstacle or side, by how much, what fits.

The numbers are checked against hand computations on boxes and discs; the geometry is
controller.region_geometry.fit_in_free_space, the sentences planner.free_space_fit.
"""

from __future__ import annotations

import math

import pytest
import shapely

from controller import Region
from controller.region_geometry import fit_in_free_space
from planner import load_scenario, plan
from planner.free_space_fit import describe_outside_free_space, uniform_start_hint


def test_a_region_in_free_space_fits_as_it_is() -> None:
    fit = fit_in_free_space(
        "ellipse", (5, 5), 0.0, (2, 1), radius=0.5, bounds=(0, 0, 20, 10), obstacles=[]
    )
    assert fit.fits and fit.largest_scale == 1.0 and fit.move == (0.0, 0.0)


def test_crossing_a_non_convex_obstacle_gives_the_shortest_clearing_move() -> None:
    # An L-shaped wall: the disc of radius 2 at (7, 5) reaches 1 into its upright x >= 8
    # (the outer 64-gon is tangent to the circle on the axes).
    wall = shapely.Polygon([(7, 0), (9, 0), (9, 8), (8, 8), (8, 1), (7, 1)])
    fit = fit_in_free_space(
        "ellipse", (7, 5), 0.0, (2, 2), radius=0.0, bounds=(0, 0, 20, 10), obstacles=[wall]
    )
    assert [k for k, _ in fit.obstacles] == [0]
    assert fit.obstacles[0][1] == pytest.approx(1.0, abs=1e-9)
    assert fit.largest_scale == pytest.approx(0.5, rel=1e-9)
    assert fit.move == pytest.approx((-1.0, 0.0), abs=1e-9)
    moved = Region("ellipse", fit.nearest_center, 0.0, (2, 2)).polygon()
    free = shapely.box(0, 0, 20, 10).difference(wall)
    assert free.buffer(1e-9).covers(moved)  # shapely, independently


def test_a_region_larger_than_the_room_fits_nowhere() -> None:
    fit = fit_in_free_space(
        "rectangle", (5, 5), 0.0, (6, 4), radius=0.0, bounds=(0, 0, 10, 10), obstacles=[]
    )
    assert [(side, at) for side, at, _ in fit.sides] == [("left", 0.0), ("right", 10.0)]
    assert [past for _, _, past in fit.sides] == pytest.approx([1.0, 1.0])
    assert fit.nearest_center is None and fit.largest_scale == pytest.approx(5 / 6)


def test_the_sentence_names_the_largest_p_and_the_move() -> None:
    # Semi-axes 3 at x = 2: 1 past x = 0; semi-axes 2 fit.
    region = Region("ellipse", (2.0, 5.0), 0.0, (3.0, 3.0))
    line = describe_outside_free_space(
        "the goal region", region, bounds=(0, 0, 20, 10), obstacles=[], probability=0.99
    )
    k = 2 / 3  # the 64-gon is tangent to the ellipse at its axes
    p_fit = 1 - math.exp(-0.5 * k * k * -2 * math.log(0.01))
    assert line == (
        "the goal region (concentration ellipse, semi-axes 3 x 3) is not inside free space: "
        "it crosses the left side of the bounds (x = 0) by 1; about the same centre it fits "
        f"with abstraction.probability <= {p_fit:.3g} (semi-axes 2 x 2); it fits moved by "
        "(1, 0) to (3, 5)"
    )
    assert "\n" not in line


def test_uniform_start_hint_gives_the_factors() -> None:
    # [BK04] (22): a box of half side a has variance a^2/3, semi-axes sqrt(c/3) a.
    hint = uniform_start_hint((0, 0), (10, 4), n_robots=8, probability=0.99, region_kind="ellipse")
    assert "half sides 5 x 2" in hint
    assert "sqrt(c/3) = 1.75 x" in hint and "sqrt((N - 1)/3) = 1.53 x (N = 8)" in hint
    assert "the spanning rectangle (abstraction.region: rectangle) is the smaller bound" in hint
    many = uniform_start_hint(
        (0, 0), (10, 4), n_robots=100, probability=0.99, region_kind="ellipse"
    )
    assert "the spanning rectangle is larger still" in many


def test_a_uniform_start_filling_its_room_is_explained() -> None:
    scenario = load_scenario(
        {
            "name": "room",
            "robots": {"count": 8, "initial": {"uniform": {"low": [0, 0], "high": [10, 10]}}},
            "world": {
                "bounds": [0, 0, 30, 10],
                "obstacles": [
                    [[10, 0], [12, 0], [12, 4], [10, 4]],
                    [[10, 6], [12, 6], [12, 10], [10, 10]],
                ],
            },
            "goal": {"mu": [20, 5]},
            "time": {"horizon": 10},
        }
    )
    result = plan(scenario)
    assert result.status == "infeasible"
    assert result.diagnosis.startswith("the start region (concentration ellipse, semi-axes")
    assert "is not inside free space: it crosses" in result.diagnosis
    assert "a uniform start box (half sides 5 x 5)" in result.diagnosis
    assert "abstraction.region: rectangle) is the smaller bound for N = 8" in result.diagnosis
