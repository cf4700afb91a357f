"""Scenario files: every malformed input gives a one-line ScenarioError naming its key.

The base document is the paper's tunnel ([BK04] Section VII-A1, Fig. 2); each row of
the table changes one key and states the message expected (a regular expression
matched from the start of the line).
"""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given
from hypothesis import strategies as st

from controller import abstract_state, concentration_constant, region_of
from controller.tracking import TrackingOptions
from planner.options import PlannerOptions
from planner.problem import PlanningProblem
from planner.scenario import (
    MAX_ROBOTS,
    Scenario,
    ScenarioError,
    bundled_scenarios,
    load_scenario,
    scenario_schema,
    validate_scenario,
)

REPO = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())

_DELETE = object()


def _with(path: str, value: object) -> dict:
    """A copy of the base document with the dotted key ``path`` set (or deleted)."""
    doc = copy.deepcopy(BASE)
    keys = path.split(".")
    node = doc
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


ROOM = [[-25, -5], [14, -5], [14, 45], [-25, 45]]
STRIP = [[-10, 20.5], [62, 20.5], [62, 25.5], [-10, 25.5]]
RIGHT = [[34, -5], [70, -5], [70, 45], [34, 45]]
COLLINEAR_40 = [[float(i), 2.0 * i] for i in range(40)]

# (key path, value, expected message as a regular expression)
MALFORMED = [
    ("robots.count", -5, r"robots\.count: expected an integer >= 3, got -5$"),
    ("robots.count", 2, r"robots\.count: expected an integer >= 3, got 2$"),
    ("robots.count", True, r"robots\.count: expected an integer >= 3, got a boolean \(true\)$"),
    ("robots.count", 3.5, r"robots\.count: expected an integer >= 3, got 3\.5$"),
    ("robots.count", "ten", r"robots\.count: expected an integer >= 3, got a string \('ten'\)$"),
    ("robots.count", 10**8, r"robots\.count: expected at most 5e\+07 robots .*got 100000000$"),
    ("robots.count", _DELETE, r"robots\.count: missing required key$"),
    ("robots.cuont", 5, r"robots\.cuont: unknown key \(did you mean 'count'\?\)$"),
    ("robots.seed", -1, r"robots\.seed: expected an integer >= 0, got -1$"),
    ("robots.radius", -0.5, r"robots\.radius: expected a finite number >= 0, got -0\.5$"),
    ("robots.radius", math.nan, r"robots\.radius: expected a finite number >= 0, got nan$"),
    (
        "robots.initial.normal.cov",
        [[1, 2], [2, 1]],
        r"robots\.initial\.normal\.cov: expected a symmetric positive definite 2 x 2 matrix, "
        r"got \[\[1, 2\], \[2, 1\]\]$",
    ),
    (
        "robots.initial.normal.cov",
        [[1, 0.5], [0, 1]],
        r"robots\.initial\.normal\.cov: expected a symmetric positive definite",
    ),
    (
        "robots.initial.normal.cov",
        [[1, 0], [0, math.inf]],
        r"robots\.initial\.normal\.cov: expected a symmetric positive definite .*inf",
    ),
    (
        "robots.initial.normal.mean",
        [1, math.nan],
        r"robots\.initial\.normal\.mean: expected a point \[x, y\] of two finite numbers, "
        r"got \[1, nan\]$",
    ),
    (
        "robots.initial.normal.mean",
        [True, 1],
        r"robots\.initial\.normal\.mean: expected a point \[x, y\]",
    ),
    (
        "robots.initial.uniform",
        {"low": [0, 0], "high": [1, 1]},
        r"robots\.initial: expected exactly one of 'normal', 'uniform', 'positions', "
        r"got 'normal', 'uniform'$",
    ),
    (
        "robots.initial",
        {},
        r"robots\.initial: expected exactly one of 'normal', 'uniform', 'positions', got none$",
    ),
    (
        "robots.initial",
        {"uniform": {"low": [0, 0], "high": [0, 1]}},
        r"robots\.initial\.uniform\.high: expected a corner above and right of low \[0, 0\], "
        r"got \[0, 1\]$",
    ),
    (
        "robots.initial",
        {"positions": [[0, 0], [1, 0], [0, 1]]},
        r"robots\.initial\.positions: expected exactly robots\.count = 100 rows, got 3$",
    ),
    (
        "robots.initial",
        {"positions": [[0, 0], [1, 0], [0, "a"]]},
        r"robots\.initial\.positions\[2\]: expected a point \[x, y\] of two finite numbers",
    ),
    (
        "robots",
        {"count": 40, "initial": {"positions": COLLINEAR_40}},
        r"robots\.initial\.positions: expected robots not all on one line \(s2 > 0, "
        r"\[BK04\] Remark 4\), got all 40 on a line$",
    ),
    ("robots", 5, r"robots: expected a mapping of keys, got 5$"),
    (
        "abstraction.region",
        "circle",
        r"abstraction\.region: expected 'ellipse' or 'rectangle', got a string \('circle'\)$",
    ),
    (
        "abstraction.probability",
        1.0,
        r"abstraction\.probability: expected a probability 0 < p < 1, got 1$",
    ),
    (
        "abstraction.probability",
        0,
        r"abstraction\.probability: expected a probability 0 < p < 1, got 0$",
    ),
    (
        "world.bounds",
        [0, 0, -1, 1],
        r"world\.bounds: expected \[xmin, ymin, xmax, ymax\] with xmin < xmax and ymin < ymax",
    ),
    ("world.bounds", [0, 0, 1], r"world\.bounds: expected \[xmin, ymin, xmax, ymax\]"),
    ("world.bounds", _DELETE, r"world\.bounds: missing required key$"),
    (
        "world.obstacles",
        [[[0, 0], [1, 1], [1, 0], [0, 1]]],
        r"world\.obstacles\[0\]: polygon is not simple",
    ),
    (
        "world.obstacles",
        [[[0, 0], [1, 1]]],
        r"world\.obstacles\[0\]: expected a polygon \[\[x, y\], \.\.\.\] with at least 3 "
        r"vertices, got 2 vertices$",
    ),
    (
        "world.obstacles",
        [[[0, 0], [1, 1], [2, 2]]],
        r"world\.obstacles\[0\]: polygon has zero area",
    ),
    (
        "world.obstacles",
        [[[0, 0], [1, 0], [1, math.inf]]],
        r"world\.obstacles\[0\]\[2\]: expected a point \[x, y\] of two finite numbers",
    ),
    (
        "world.obstacles",
        [[[60, 0], [100, 0], [100, 2]]],
        r"world\.obstacles\[0\]: expected a polygon inside world\.bounds \[-25, -5, 70, 45\], "
        r"got one reaching outside",
    ),
    (
        "world.corridor",
        [[[0, 0], [10, 0], [10, 10], [5, 2], [0, 10]]],
        r"world\.corridor\[0\]: cell is not convex",
    ),
    (
        "world.corridor",
        [ROOM, [[0, 20], [50, 20], [50, 25.5], [0, 25.5]], RIGHT],
        r"world\.corridor\[1\]: cell crosses world\.obstacles\[0\] \(overlap area 10\)$",
    ),
    (
        "world.corridor",
        [ROOM, RIGHT],
        r"world\.corridor\[1\]: expected a cell overlapping world\.corridor\[0\]",
    ),
    (
        "world.corridor",
        [[[-25, -5], [14, -5], [14, 46], [-25, 46]], STRIP, RIGHT],
        r"world\.corridor\[0\]: expected a cell inside world\.bounds",
    ),
    ("world.corridor", [], r"world\.corridor: expected 'auto' or a list of convex cells"),
    ("world.corridor", "manual", r"world\.corridor: expected 'auto' or a list of convex cells"),
    ("world.corridr", "auto", r"world\.corridr: unknown key \(did you mean 'corridor'\?\)$"),
    (
        "goal.mu",
        [100, 0],
        r"goal\.mu: expected a point inside world\.bounds \[-25, -5, 70, 45\], got \[100, 0\]$",
    ),
    (
        "goal.mu",
        [20, 0],
        r"goal\.mu: expected a point in free space, got \[20, 0\] inside world\.obstacles\[0\]$",
    ),
    (
        "goal.s",
        [0, 1],
        r"goal\.s: expected two variances \[s1, s2\], both finite and > 0, got \[0, 1\]$",
    ),
    ("goal.s", [1, -1], r"goal\.s: expected two variances"),
    ("goal.theta", "up", r"goal\.theta: expected a finite number, got a string \('up'\)$"),
    ("goal.thta", 1.0, r"goal\.thta: unknown key \(did you mean 'theta'\?\)$"),
    (
        "time.horizon",
        "free",
        r"objective\.time: expected a weight > 0 when time\.horizon is 'free'",
    ),
    (
        "time.horizon",
        -1,
        r"time\.horizon: expected a duration > 0 \(seconds\) or 'free', got -1$",
    ),
    ("time.horizon", True, r"time\.horizon: expected a duration > 0 .*got a boolean \(true\)$"),
    ("time", _DELETE, r"time: missing required key$"),
    ("objective.energy", -1, r"objective\.energy: expected a finite number >= 0, got -1$"),
    ("objective", {"energy": 0, "time": 0}, r"objective: expected energy or time weight > 0"),
    ("planner.degree", 1, r"planner\.degree: expected an integer >= 3, got 1$"),
    ("planner.degre", 4, r"planner\.degre: unknown key \(did you mean 'degree'\?\)$"),
    ("planner.degree", True, r"planner\.degree: expected a number, got a boolean \(true\)$"),
    ("planner.cache", 1, r"planner\.cache: expected true or false, got 1$"),
    ("planner.cache", "yes", r"planner\.cache: expected true or false, got a string \('yes'\)$"),
    ("planner.scheme", "euler", r"planner\.scheme: expected 'radau' or 'legendre'"),
    ("planner", 3, r"planner: expected a mapping of keys, got 3$"),
    ("simulation.dt", -1, r"simulation\.dt: expected a time step > 0 s, got -1"),
    ("simulation.gains", {"k_theta": -1}, r"simulation\.gains\.k_theta: expected a number > 0"),
    (
        "simulation.gains",
        {"k_thta": 1},
        r"simulation\.gains\.k_thta: unknown key \(did you mean 'k_theta'\?\)$",
    ),
    (
        "simulation.failures",
        [{"robot": 100, "time": 1.0}],
        r"simulation\.failures\[0\]\.robot: expected a robot index in 0\.\.99 "
        r"\(robots\.count = 100\), got 100$",
    ),
    ("name", "a b", r"name: expected a name of letters, digits"),
    ("extra", 1, r"extra: unknown key \(known keys: name, robots, "),
    ("objectiv", {}, r"objectiv: unknown key \(did you mean 'objective'\?\)$"),
]


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    MALFORMED,
    ids=[f"{i:02d}-{row[0]}" for i, row in enumerate(MALFORMED)],
)
def test_malformed_input_names_key(path: str, value: object, expected: str) -> None:
    with pytest.raises(ScenarioError) as info:
        validate_scenario(_with(path, value))
    message = str(info.value)
    assert "\n" not in message
    assert re.match(expected, message), message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", r".*bad\.yaml: expected a scenario mapping, got an empty file$"),
        ("# only a comment\n", r".*bad\.yaml: expected a scenario mapping, got an empty file$"),
        ("- 1\n- 2\n", r".*bad\.yaml: expected a mapping of keys at the top level, got a list"),
        ("robots: [1, 2\n", r".*bad\.yaml: not valid YAML at line 2, column 1: "),
        ("a: b: c\n", r".*bad\.yaml: not valid YAML at line 1"),
        ("!!python/object:os.system {}\n", r".*bad\.yaml: not valid YAML"),
    ],
)
def test_file_errors_are_one_line(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "\n" not in str(info.value)
    assert re.match(expected, str(info.value)), str(info.value)


def test_missing_file_and_unknown_name() -> None:
    with pytest.raises(ScenarioError, match=r"^no-such\.yaml: no such file"):
        load_scenario("no-such.yaml")
    with pytest.raises(ScenarioError, match=r"did you mean 'paper-tunnel-ellipse'\?"):
        load_scenario("paper-tunnel-elipse")


def test_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="expected a scenario file, got a directory"):
        load_scenario(tmp_path)


def test_name_defaults_to_file_stem(tmp_path: Path) -> None:
    doc = copy.deepcopy(BASE)
    del doc["name"]
    path = tmp_path / "my-run.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert load_scenario(path).name == "my-run"


def test_bundled_names_resolve_and_match_their_files() -> None:
    bundled = bundled_scenarios()
    assert "paper-tunnel-ellipse" in bundled
    for name, path in bundled.items():
        scenario = load_scenario(name)
        assert scenario.name == name == path.stem, f"{path}: name {scenario.name!r}"


def test_paper_tunnel_numbers() -> None:
    """The tunnel world holds the paper's ellipses ([BK04] Section VII-A1).

    Gathered at [3, 23] with semi-axes sqrt(c s) = 10 x 1.8 (s = 10.8574, 0.3518 with
    c = 9.2103), the ellipse fits the strip through the tunnel; the final circle of
    s1 = s2 = 20 around [50, 23] (radius 13.6) fits the right room.
    """
    s = load_scenario("paper-tunnel-ellipse")
    assert concentration_constant(s.abstraction.probability) == pytest.approx(9.2103, abs=1e-4)
    cells = s.corridor_cells()
    assert [c.label for c in cells] == [f"world.corridor[{k}]" for k in range(3)]
    gathered = region_of([3.0, 23.0, 0.0, 10.8574, 0.3518], "ellipse", p=0.99)
    assert gathered.half_axes == pytest.approx((10.0, 1.8), abs=1e-3)
    assert cells[1].polygon.contains(gathered.polygon())
    passed = region_of([50.0, 23.0, 0.0, 10.8574, 0.3518], "ellipse", p=0.99)
    assert cells[1].polygon.contains(passed.polygon())
    spread = region_of([50.0, 23.0, 0.0, 20.0, 20.0], "ellipse", p=0.99)
    assert spread.half_axes[0] == pytest.approx(13.57, abs=0.01)
    assert cells[2].polygon.contains(spread.polygon())
    assert s.free_space().contains(spread.polygon())
    start = region_of(s.start_state(), "ellipse", p=0.99)
    assert cells[0].polygon.contains(start.polygon())


def test_rectangle_scenario_sides_fit() -> None:
    """Spanning rectangle h_k = sqrt((N - 1) s_k), [BK04] (21): paper's 20 x 3.6 fits the tunnel."""
    s = load_scenario("paper-tunnel-rectangle")
    n = s.robots.count
    gathered = region_of([3.0, 23.0, 0.0, 11.1111, 0.36], "rectangle", n=n)
    assert gathered.half_axes == pytest.approx((10.0, 1.8), abs=1e-3)
    cells = s.corridor_cells()
    assert cells[1].polygon.contains(gathered.polygon())
    final = region_of([50.0, 23.0, 0.0, 20.0, 20.0], "rectangle", n=n)
    assert cells[2].polygon.contains(final.polygon())
    assert cells[0].polygon.contains(region_of(s.start_state(), "rectangle", n=n).polygon())


def test_expansion_scenario_matches_fig4() -> None:
    """[BK04] Fig. 4: 30 robots on three concentric circles, s1 + s2 = 400 at the goal."""
    s = load_scenario("paper-expansion")
    q = s.initial_positions()
    assert q.shape == (30, 2)
    radii = np.sort(np.round(np.linalg.norm(q, axis=1), 4))
    assert np.unique(radii).tolist() == [1.0, 2.0, 3.0]
    assert sum(s.goal.s) == pytest.approx(400.0)
    assert s.goal.mu == pytest.approx(s.start_state()[:2], abs=1e-6)


def test_to_problem_carries_every_field() -> None:
    s = load_scenario("paper-tunnel-ellipse")
    p = s.to_problem()
    assert isinstance(p, PlanningProblem)
    np.testing.assert_allclose(p.start, abstract_state(s.initial_positions()))
    assert p.goal.mu == (50.0, 23.0) and p.goal.s == (20.0, 20.0) and p.goal.theta is None
    assert (p.region, p.n_robots, p.probability, p.radius) == ("ellipse", 100, 0.99, 0.0)
    assert p.bounds == (-25.0, -5.0, 70.0, 45.0)
    assert len(p.obstacles) == 2 and len(p.cells) == 3
    assert p.horizon == 10.0 and (p.energy_weight, p.time_weight) == (1.0, 0.0)
    assert p.name == "paper-tunnel-ellipse"
    assert p.free_space.equals(s.free_space())


def test_free_horizon_and_options() -> None:
    doc = _with("time.horizon", "free")
    doc["objective"] = {"energy": 1.0, "time": 0.5}
    doc["planner"] = {"degree": 4, "intervals_per_phase": 6}
    doc["simulation"] = {
        "dt": 0.02,
        "gains": {"k_theta": 3.0},
        "failures": [{"robot": 3, "time": 1}],
    }
    s = validate_scenario(doc)
    assert s.to_problem().horizon is None
    assert isinstance(s.planner, PlannerOptions) and s.planner.degree == 4
    assert isinstance(s.simulation, TrackingOptions) and s.simulation.gains.k_theta == 3.0
    assert s.simulation.failures[0].robot == 3
    defaults = validate_scenario({k: v for k, v in BASE.items() if k != "planner"})
    assert defaults.planner == PlannerOptions() and defaults.simulation == TrackingOptions()


def test_probability_with_rectangle_is_allowed_but_checked() -> None:
    doc = _with("abstraction", {"region": "rectangle", "probability": 0.9})
    assert validate_scenario(doc).abstraction.probability == 0.9
    with pytest.raises(ScenarioError, match=r"^abstraction\.probability: expected a probability"):
        validate_scenario(_with("abstraction", {"region": "rectangle", "probability": 2}))


def test_automatic_corridor_needs_cells() -> None:
    for value in ("auto", _DELETE):
        s = validate_scenario(_with("world.corridor", value))
        assert s.automatic_corridor and s.corridor_cells() is None
        with pytest.raises(ValueError, match=r"world\.corridor: the corridor is automatic"):
            s.to_problem()
        cells = load_scenario("paper-tunnel-ellipse").corridor_cells()
        assert s.to_problem(cells).cells == cells


def test_positions_are_cached_and_read_only() -> None:
    s = validate_scenario(_with("robots.count", 1000))
    q = s.initial_positions()
    assert q is s.initial_positions()
    assert not q.flags.writeable
    again = validate_scenario(_with("robots.count", 1000)).initial_positions()
    np.testing.assert_array_equal(q, again)  # deterministic from robots.seed
    other = validate_scenario(_with("robots.seed", 7) | {}).initial_positions()
    assert not np.array_equal(other[:10], validate_scenario(BASE).initial_positions()[:10])


@given(
    mean=st.tuples(st.floats(-20, 10), st.floats(0, 20)),
    sx=st.floats(1.0, 20.0),
    sy=st.floats(1.0, 20.0),
    rho=st.floats(-0.9, 0.9),
    seed=st.integers(0, 2**32 - 1),
)
def test_normal_sample_statistics(mean, sx, sy, rho, seed) -> None:
    """Sampled robots follow N(mean, cov): the sample moments of 20 000 robots agree."""
    cov = [[sx, rho * math.sqrt(sx * sy)], [rho * math.sqrt(sx * sy), sy]]
    doc = _with(
        "robots",
        {"count": 20000, "seed": seed, "initial": {"normal": {"mean": list(mean), "cov": cov}}},
    )
    q = validate_scenario(doc).initial_positions()
    assert q.shape == (20000, 2)
    tol = 5.0 * math.sqrt(max(sx, sy) / 20000)  # five standard errors of the mean
    np.testing.assert_allclose(q.mean(axis=0), mean, atol=tol)
    np.testing.assert_allclose(np.cov(q.T), cov, atol=0.1 * max(sx, sy))


@given(
    low=st.tuples(st.floats(-20, 0), st.floats(-5, 10)),
    size=st.tuples(st.floats(0.5, 10), st.floats(0.5, 10)),
    n=st.integers(3, 300),
)
def test_uniform_sample_stays_in_box(low, size, n) -> None:
    high = [low[0] + size[0], low[1] + size[1]]
    doc = _with("robots", {"count": n, "initial": {"uniform": {"low": list(low), "high": high}}})
    q = validate_scenario(doc).initial_positions()
    assert q.shape == (n, 2)
    assert np.all(q >= np.array(low)) and np.all(q <= np.array(high))


@given(
    angle=st.floats(0.0, 2 * math.pi),
    k=st.integers(3, 12),
    scale=st.floats(0.5, 20.0),
    dx=st.floats(-10, 60),
    dy=st.floats(-4, 40),
)
def test_regular_polygons_are_convex_cells(angle, k, scale, dx, dy) -> None:
    """A regular k-gon anywhere inside the bounds is accepted as a cell; with one vertex
    moved to the centre (k >= 5) it is not convex and is refused."""
    t = angle + 2 * math.pi * np.arange(k) / k
    pts = np.column_stack([dx + scale * np.cos(t), dy + scale * np.sin(t)])
    box = shapely.box(-25, -5, 70, 45)
    poly = shapely.Polygon(pts)
    doc = _with("world", {"bounds": [-25, -5, 70, 45], "corridor": [pts.tolist()]})
    if box.contains(poly):
        assert len(validate_scenario(doc).corridor_cells()) == 1
    # The centre lies strictly inside the chord between the neighbours of vertex 0 when
    # k >= 5 (distance scale cos(2 pi / k) > 0 from it): moving vertex 0 there dents it.
    dented = pts.copy()
    dented[0] = [dx, dy]
    doc["world"]["corridor"] = [dented.tolist()]
    if k >= 5 and box.contains(shapely.Polygon(dented)):
        with pytest.raises(ScenarioError, match=r"^world\.corridor\[0\]: cell is not convex"):
            validate_scenario(doc)


def test_scenario_is_frozen() -> None:
    s = load_scenario("paper-tunnel-ellipse")
    with pytest.raises(Exception, match="frozen"):
        s.name = "other"  # type: ignore[misc]


def test_schema_file_is_current() -> None:
    """planner/scenario.schema.json equals what the models generate (regenerate with
    ``swarmplan schema --write planner/scenario.schema.json``)."""
    shipped = (REPO / "planner" / "scenario.schema.json").read_text()
    assert shipped == scenario_schema()
    schema = json.loads(shipped)
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"robots", "world", "time"}
    assert set(schema["properties"]) == set(Scenario.model_fields)


def test_max_robots_is_refused_before_sampling() -> None:
    with pytest.raises(ScenarioError, match="beyond what this machine"):
        validate_scenario(_with("robots.count", MAX_ROBOTS + 1))
