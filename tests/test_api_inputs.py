"""The Python API's inputs (issue 12): a mapping, numpy arrays and scalars, shapely geometries.

Everything goes through the one validation of a scenario file, so a mapping built in
Python is the same scenario as the file it copies, and a bad one gets the file's
one-line error naming the key.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

import planner
from controller import abstract_state
from planner import ScenarioError, load_scenario, scenario_from
from planner.scenario_inputs import plain_scenario

TUNNEL = Path(__file__).resolve().parents[1] / "scenarios" / "paper-tunnel-ellipse.yaml"
WALLS = (shapely.box(14, -5, 34, 20.5), shapely.box(14, 25.5, 34, 45))
CELLS = (
    shapely.box(-25, -5, 14, 45),
    shapely.box(-10, 20.5, 62, 25.5),
    shapely.box(34, -5, 70, 45),
)


@pytest.fixture
def tunnel() -> dict:
    """The bundled tunnel scenario as the mapping its YAML file parses to."""
    return yaml.safe_load(TUNNEL.read_text())


def edited(data: dict, key: str, value) -> dict:
    """A deep copy of ``data`` with the dotted ``key`` set to ``value``."""
    out = copy.deepcopy(data)
    *head, last = key.split(".")
    node = out
    for part in head:
        node = node.setdefault(part, {})
    node[last] = value
    return out


def message(source) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(source)
    text = str(info.value)
    assert "\n" not in text
    return text


# --------------------------------------------------------------------------- mappings


def test_a_mapping_is_the_scenario_of_its_file(tunnel):
    from_file = load_scenario(TUNNEL)
    from_dict = load_scenario(tunnel)
    assert from_dict.model_dump() == from_file.model_dump()
    np.testing.assert_array_equal(from_dict.start_state(), from_file.start_state())


def test_a_scenario_is_returned_as_is():
    scenario = load_scenario("paper-tunnel-ellipse")
    assert load_scenario(scenario) is scenario


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("robots.count", -5),
        ("robots.cuont", 3),
        ("world.bounds", [0, 0, 1]),
        ("goal.mu", "here"),
        ("time.horizon", 0),
    ],
)
def test_a_bad_mapping_gets_the_error_of_the_same_file(tunnel, tmp_path, key, value):
    bad = edited(tunnel, key, value)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    assert message(bad) == message(path)
    assert message(bad).startswith(key + ":")


def test_the_mapping_given_is_not_changed(tunnel):
    tunnel["robots"]["initial"] = {"positions": np.random.default_rng(0).normal(size=(100, 2))}
    before = copy.deepcopy(tunnel)
    load_scenario(tunnel)
    assert tunnel.keys() == before.keys()
    np.testing.assert_array_equal(
        tunnel["robots"]["initial"]["positions"], before["robots"]["initial"]["positions"]
    )


def test_something_else_is_refused_in_one_line():
    assert message([1, 2]) == (
        "load_scenario: expected a path, a bundled scenario name or a mapping of scenario "
        "keys, got a list ([1, 2])"
    )
    with pytest.raises(ScenarioError, match=r"^scenario_from: expected a mapping of scenario keys"):
        scenario_from(42)


def test_keywords_replace_whole_top_level_keys(tunnel):
    scenario = scenario_from(tunnel, goal={"mu": (40, 23)}, name="moved")
    assert scenario.goal.mu == (40.0, 23.0) and scenario.goal.s is None
    assert scenario.name == "moved"
    assert scenario_from(**tunnel).model_dump() == load_scenario(TUNNEL).model_dump()


def test_scenario_from_is_exported():
    assert "scenario_from" in planner.__all__ and planner.scenario_from is scenario_from


# --------------------------------------------------------------------------- numpy


def test_numpy_positions_bounds_and_scalars(tunnel):
    q = np.random.default_rng(3).normal([-5.0, 12.0], 2.0, size=(100, 2))
    data = edited(tunnel, "robots.initial", {"positions": q})
    data = edited(data, "robots.count", np.int64(100))
    data = edited(data, "world.bounds", np.array([-25, -5, 70, 45]))
    data = edited(data, "time.horizon", np.float32(10.0))
    data = edited(data, "abstraction.probability", np.float64(0.99))
    data = edited(data, "goal.s", np.array([20.0, 20.0]))
    scenario = load_scenario(data)
    assert type(scenario.robots.count) is int and scenario.robots.count == 100
    assert scenario.world.bounds == (-25.0, -5.0, 70.0, 45.0)
    assert all(type(x) is float for x in scenario.world.bounds)
    assert type(scenario.time.horizon) is float and scenario.time.horizon == 10.0
    np.testing.assert_array_equal(scenario.initial_positions(), q)
    np.testing.assert_array_equal(scenario.start_state(), abstract_state(q))


def test_numpy_normal_start(tunnel):
    normal = {"mean": np.array([-5, 12]), "cov": np.array([[16.0, 4.0], [4.0, 9.0]])}
    scenario = load_scenario(edited(tunnel, "robots.initial", {"normal": normal}))
    assert scenario.model_dump() == load_scenario(TUNNEL).model_dump()


@pytest.mark.parametrize(
    ("key", "array", "expected"),
    [
        (
            "robots.initial",
            {"positions": np.zeros((100, 3))},
            "robots.initial.positions: expected an array of shape (N, 2), one row [x, y] per "
            "robot, got shape (100, 3)",
        ),
        (
            "robots.initial",
            {"positions": np.zeros(200)},
            "robots.initial.positions: expected an array of shape (N, 2), one row [x, y] per "
            "robot, got shape (200,)",
        ),
        (
            "world.bounds",
            np.array([[-25, -5], [70, 45]]),
            "world.bounds: expected an array of shape (4,), [xmin, ymin, xmax, ymax], got "
            "shape (2, 2)",
        ),
        (
            "world.obstacles",
            [np.zeros((4, 3))],
            "world.obstacles[0]: expected an array of shape (m, 2), one row [x, y] per vertex, "
            "got shape (4, 3)",
        ),
        (
            "goal.mu",
            np.array([50.0, 23.0, 0.0]),
            "goal.mu: expected an array of shape (2,), the point [x, y], got shape (3,)",
        ),
    ],
)
def test_a_numpy_array_of_the_wrong_shape_is_one_line(tunnel, key, array, expected):
    assert message(edited(tunnel, key, array)) == expected


def test_numpy_values_are_validated_like_yaml_values(tunnel):
    q = np.random.default_rng(3).normal([-5.0, 12.0], 2.0, size=(99, 2))
    assert message(edited(tunnel, "robots.initial", {"positions": q})) == (
        "robots.initial.positions: expected exactly robots.count = 100 rows, got 99"
    )
    assert message(edited(tunnel, "goal.mu", np.array([np.nan, 1.0]))) == (
        "goal.mu: expected a point [x, y] of two finite numbers, got [nan, 1]"
    )
    # A numpy boolean stays a boolean, refused where a number goes, like YAML's true.
    assert message(edited(tunnel, "robots.count", np.bool_(True))) == (
        "robots.count: expected an integer >= 3, got a boolean (true)"
    )
    assert message(edited(tunnel, "robots.count", np.int64(-5))) == (
        "robots.count: expected an integer >= 3, got -5"
    )


def test_plain_data_comes_out_as_builtins():
    plain = plain_scenario(
        {"a": np.float64(1.5), "b": np.int32(2), "c": (np.arange(3), [np.float32(0.5)])}
    ).data
    assert plain == {"a": 1.5, "b": 2, "c": [[0, 1, 2], [0.5]]}
    assert type(plain["a"]) is float and type(plain["b"]) is int
    assert all(type(x) is int for x in plain["c"][0]) and type(plain["c"][1][0]) is float


# --------------------------------------------------------------------------- shapely


def test_shapely_polygons_are_the_vertex_lists(tunnel):
    data = edited(tunnel, "world.obstacles", list(WALLS))
    data = edited(data, "world.corridor", list(CELLS))
    data = edited(data, "goal.mu", shapely.Point(50, 23))
    scenario = load_scenario(data)
    reference = load_scenario(TUNNEL)
    for got, want in zip(scenario.obstacle_polygons(), reference.obstacle_polygons(), strict=True):
        assert got.equals(want)
    for got, want in zip(scenario.corridor_cells(), reference.corridor_cells(), strict=True):
        assert got.polygon.equals(want.polygon)
    assert scenario.goal.mu == (50.0, 23.0)
    # shapely's exterior repeats its first vertex; the scenario keeps each vertex once.
    assert len(scenario.world.obstacles[0]) == 4


def test_a_multipolygon_gives_one_obstacle_per_part(tunnel):
    scenario = load_scenario(edited(tunnel, "world.obstacles", [shapely.MultiPolygon(WALLS)]))
    assert len(scenario.world.obstacles) == 2
    assert shapely.union_all(scenario.obstacle_polygons()).equals(shapely.MultiPolygon(WALLS))
    whole = load_scenario(edited(tunnel, "world.obstacles", shapely.MultiPolygon(WALLS)))
    assert whole.world.obstacles == scenario.world.obstacles


def test_errors_name_the_place_in_what_was_given(tunnel):
    too_tall = shapely.MultiPolygon([WALLS[0], shapely.box(14, 25.5, 34, 46)])
    assert message(edited(tunnel, "world.obstacles", [too_tall])) == (
        "world.obstacles[0].geoms[1]: expected a polygon inside world.bounds [-25, -5, 70, 45], "
        "got one reaching outside (its bounds [14, 25.5, 34, 46])"
    )
    # The item after a MultiPolygon keeps its own index, not its number after splitting.
    outside = shapely.box(60, 40, 80, 50)
    assert message(edited(tunnel, "world.obstacles", [shapely.MultiPolygon(WALLS), outside])) == (
        "world.obstacles[1]: expected a polygon inside world.bounds [-25, -5, 70, 45], got one "
        "reaching outside (its bounds [60, 40, 80, 50])"
    )


def test_a_polygon_with_a_hole_is_refused_naming_the_key(tunnel):
    holed = WALLS[0].difference(shapely.box(20, 0, 25, 5))
    assert message(edited(tunnel, "world.obstacles", [WALLS[1], holed])) == (
        "world.obstacles[1]: expected a filled polygon (an obstacle is solid, a corridor cell "
        "convex), got a shapely Polygon with 1 hole (area 485, 510 filled); pass "
        "shapely.Polygon(p.exterior) to fill it, or split it into parts without holes"
    )


def test_a_non_convex_shapely_cell_is_refused(tunnel):
    notched = shapely.Polygon([(-10, 20.5), (62, 20.5), (62, 25.5), (20, 22), (-10, 25.5)])
    cells = [CELLS[0], notched, CELLS[2]]
    assert message(edited(tunnel, "world.corridor", cells)) == (
        "world.corridor[1]: cell is not convex (area 234, convex hull 360)"
    )


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        (
            "goal.mu",
            shapely.Point(50, 23, 1),
            "goal.mu: expected a planar point [x, y], got a shapely Point with z coordinates",
        ),
        (
            "goal.mu",
            shapely.Point(),
            "goal.mu: expected a point [x, y], got an empty shapely Point",
        ),
        (
            "goal.mu",
            shapely.box(0, 0, 1, 1),
            "goal.mu: expected plain numbers or points here (shapely polygons are taken as the "
            "items of world.obstacles, world.corridor), got a shapely Polygon",
        ),
        (
            "world.obstacles",
            [shapely.Polygon()],
            "world.obstacles[0]: expected a polygon with at least 3 vertices, got an empty "
            "shapely Polygon",
        ),
        (
            "world.obstacles",
            [shapely.LineString([(0, 0), (1, 1)])],
            "world.obstacles[0]: expected numbers, points or (in world.obstacles, "
            "world.corridor) polygons, got a shapely LineString",
        ),
    ],
)
def test_bad_shapely_geometries_are_one_line(tunnel, key, value, expected):
    assert message(edited(tunnel, key, value)) == expected


def test_shapely_points_for_positions(tunnel):
    q = np.random.default_rng(5).normal([-5.0, 12.0], 2.0, size=(100, 2))
    as_points = load_scenario(
        edited(tunnel, "robots.initial", {"positions": shapely.MultiPoint(q)})
    )
    listed = [shapely.Point(p) for p in q]
    as_list = load_scenario(edited(tunnel, "robots.initial", {"positions": listed}))
    np.testing.assert_array_equal(as_points.initial_positions(), q)
    np.testing.assert_array_equal(as_list.initial_positions(), q)
