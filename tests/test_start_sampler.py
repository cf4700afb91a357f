"""Robots with a body and a speed limit in the scenario (issue 10, sections 1 and 2).

The keys ``robots.spacing``, ``robots.max_speed``, the
deprecated alias ``simulation.max_speed``, the minimum-time objective, and the
hard-core start sampler of :mod:`planner.start_sampler`: every pair of a sampled
start at least ``spacing`` apart, close to the requested distribution, deterministic.
Messages are matched whole.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from planner.cli import main
from planner.problem import PlanningProblem
from planner.scenario import ScenarioError, ScenarioWarning, load_scenario, validate_scenario
from planner.start_sampler import (
    SpacingNotReached,
    min_pair_distance,
    packing_area,
    sample_hard_core,
)

REPO = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())


def _doc(**robots: object) -> dict:
    """The paper tunnel with keys of ``robots:`` set (None deletes)."""
    doc = copy.deepcopy(BASE)
    for key, value in robots.items():
        if value is None:
            doc["robots"].pop(key, None)
        else:
            doc["robots"][key] = value
    return doc


def _error(doc: dict) -> str:
    with pytest.raises(ScenarioError) as err:
        s = validate_scenario(doc)
        s.initial_positions()
    return str(err.value)


def _closest(q: np.ndarray) -> float:
    d, _ = cKDTree(q).query(q, k=2)
    return float(d[:, 1].min())


# ------------------------------------------------------------------------- keys


def test_spacing_defaults_to_two_and_a_half_radii_and_zero_for_points() -> None:
    s = validate_scenario(_doc(radius=0.2))
    assert s.robots.spacing is None and s.robots.start_spacing() == pytest.approx(0.5)
    assert validate_scenario(_doc()).robots.start_spacing() == 0.0
    assert validate_scenario(_doc(radius=0.2, spacing=0.4)).robots.start_spacing() == 0.4


def test_spacing_below_two_radii_is_refused_with_both_numbers() -> None:
    assert _error(_doc(radius=0.2, spacing=0.3)) == (
        "robots.spacing: expected a centre distance >= 2 x robots.radius = 0.4 (bodies must "
        "not overlap), got 0.3"
    )
    assert _error(_doc(spacing=-1)) == "robots.spacing: expected a finite number >= 0, got -1"


def test_max_speed_and_acceleration_keys() -> None:
    s = validate_scenario(_doc(max_speed=4))
    assert s.robots.max_speed == 4.0
    assert s.simulation.max_speed == 4.0  # the simulator saturates at the robots' top speed
    none = validate_scenario(_doc())
    assert none.robots.max_speed is None
    assert none.simulation.max_speed is None
    assert _error(_doc(max_speed=0)) == "robots.max_speed: expected a finite number > 0, got 0"
    # The acceleration limit is a limit on the plan (the problem carries it) that the
    # run checks; it is not saturated. Single integrators only, and one plan only.
    limited = validate_scenario(_doc(max_acceleration=2))
    assert limited.robots.max_acceleration == 2.0
    assert limited.to_problem().max_acceleration == 2.0
    assert none.to_problem().max_acceleration is None
    assert _error(_doc(max_acceleration=0)) == (
        "robots.max_acceleration: expected a finite number > 0, got 0"
    )
    unicycles = _doc(
        max_acceleration=2, dynamics="unicycle", lookahead=0.1, max_speed=1, max_turn_rate=2
    )
    assert _error(unicycles) == (
        "robots.max_acceleration: expected only for single integrators (a unicycle's plan "
        "bounds its controlled point, not the body's v' and omega'), got 2 for unicycles"
    )
    replanned = _doc(max_acceleration=2)
    replanned["simulation"] = {"replan": {"every": 0.5}}
    assert _error(replanned) == (
        "simulation.replan: the replanning loop does not check robots.max_acceleration (the "
        "run's acceleration check follows one plan), got robots.max_acceleration 2"
    )


def test_simulation_max_speed_is_a_deprecated_alias() -> None:
    doc = _doc()
    doc["simulation"] = {"max_speed": 3}
    with pytest.warns(ScenarioWarning) as caught:
        s = validate_scenario(doc)
    assert [str(w.message) for w in caught] == [
        "simulation.max_speed is deprecated: write robots.max_speed (the robots' top speed, "
        "also a limit on the plan)"
    ]
    assert s.robots.max_speed == 3.0 and s.simulation.max_speed == 3.0
    same = _doc(max_speed=3)
    same["simulation"] = {"max_speed": 3}
    with pytest.warns(ScenarioWarning):
        assert validate_scenario(same).robots.max_speed == 3.0
    differ = _doc(max_speed=2)
    differ["simulation"] = {"max_speed": 3}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _error(differ) == (
            "simulation.max_speed: deprecated alias of robots.max_speed, got 3 there and "
            "robots.max_speed 2; give robots.max_speed only"
        )
    bad = _doc(max_speed=2)
    bad["simulation"] = {"max_speed": -1}
    assert _error(bad) == "simulation.max_speed: expected a finite number >= 0, got -1.0"


def test_the_cli_prints_the_deprecation_as_one_line(tmp_path: Path, capsys) -> None:
    doc = copy.deepcopy(BASE)
    doc["simulation"] = {"max_speed": "x"}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (
        "swarmplan: simulation.max_speed: expected a number, got a string ('x')\n"
    )
    doc["simulation"] = {"max_speed": 3}
    doc["robots"]["count"] = 10**8  # refused after the alias was read: no solve
    path.write_text(yaml.safe_dump(doc))
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (
        "swarmplan: simulation.max_speed is deprecated: write robots.max_speed (the robots' "
        "top speed, also a limit on the plan)"
    )
    assert err[1].startswith("swarmplan: robots.count: expected at most 5e+07 robots")
    assert len(err) == 2


def test_minimum_time_needs_a_top_speed() -> None:
    doc = _doc()
    doc["time"] = {"horizon": "free"}
    doc["objective"] = {"energy": 0, "time": 1}
    assert _error(doc) == (
        "objective: a minimum-time plan (energy 0) needs robots.max_speed (without a top speed "
        "the duration has no lower bound)"
    )
    doc["robots"]["max_speed"] = 5
    assert validate_scenario(doc).robots.max_speed == 5.0


def test_minimum_time_without_top_speed_exits_2(tmp_path: Path, capsys) -> None:
    doc = copy.deepcopy(BASE)
    doc["time"] = {"horizon": "free"}
    doc["objective"] = {"energy": 0, "time": 1}
    path = tmp_path / "fast.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (
        "swarmplan: objective: a minimum-time plan (energy 0) needs robots.max_speed "
        "(without a top speed the duration has no lower bound)\n"
    )
    assert not (tmp_path / "out").exists()


def test_to_problem_passes_the_limits_it_knows() -> None:
    s = validate_scenario(_doc(radius=0.1, max_speed=4))
    known = {f.name for f in dataclasses.fields(PlanningProblem)}
    problem = s.to_problem()
    expected = {"max_speed": 4.0, "min_pair_distance": None}
    expected["min_pair_distance"] = s.min_pair_distance()
    for name, value in expected.items():
        if name in known:
            assert getattr(problem, name) == value
    assert s.min_pair_distance() == pytest.approx(_closest(s.initial_positions()), rel=1e-12)
    assert s.min_pair_distance() >= 0.25  # the default spacing 2.5 r


# ------------------------------------------------------------------------- explicit start


def test_explicit_positions_closer_than_two_radii_name_both_robots() -> None:
    doc = _doc(count=4, radius=0.3, initial={"positions": [[0, 0], [3, 0], [0, 3], [2.5, 0.1]]})
    assert _error(doc) == (
        "robots.initial.positions: robots 1 [3, 0] and 3 [2.5, 0.1] are 0.5099 apart, "
        "closer than 2 x robots.radius = 0.6"
    )
    doc["robots"]["radius"] = 0.25
    s = validate_scenario(doc)  # 0.5099 >= 0.5: bodies apart
    assert s.start_sample_report() is None
    assert s.min_pair_distance() == pytest.approx(math.hypot(0.5, 0.1))
    doc["robots"]["spacing"] = 0.6  # given: checked against the spacing
    assert _error(doc) == (
        "robots.initial.positions: robots 1 [3, 0] and 3 [2.5, 0.1] are 0.5099 apart, "
        "closer than robots.spacing = 0.6"
    )


def test_point_robots_start_exactly_as_before() -> None:
    # Without a radius nothing is redrawn: the plain sample of the seed.
    s = validate_scenario(_doc())
    rng = np.random.default_rng(BASE["robots"]["seed"])
    normal = BASE["robots"]["initial"]["normal"]
    plain = rng.multivariate_normal(normal["mean"], normal["cov"], size=BASE["robots"]["count"])
    np.testing.assert_array_equal(s.initial_positions(), plain)
    assert s.start_sample_report() is None


# ------------------------------------------------------------------------- sampled start


@pytest.mark.parametrize("count", [100, 10_000])
@pytest.mark.parametrize("kind", ["normal", "uniform"])
def test_sampled_start_keeps_the_spacing(count: int, kind: str) -> None:
    # Spacing chosen so a tenth to a third of the robots conflict in the plain sample.
    initial = (
        {"normal": {"mean": [-5, 12], "cov": [[16, 4], [4, 9]]}}
        if kind == "normal"
        else {"uniform": {"low": [-15, 5], "high": [5, 19]}}
    )
    spacing = 3.0 / math.sqrt(count)
    s = validate_scenario(_doc(count=count, radius=spacing / 2.5, initial=initial))
    q = s.initial_positions()
    assert q.shape == (count, 2) and not q.flags.writeable
    report = s.start_sample_report()
    assert report is not None and report.spacing == pytest.approx(spacing)
    assert _closest(q) >= spacing
    assert report.min_distance == pytest.approx(_closest(q), rel=1e-12)
    assert 0.0 < report.redrawn_fraction < 0.5 and report.rounds >= 1
    if kind == "uniform":
        assert np.all((q >= [-15, 5]) & (q <= [5, 19]))
    # Fidelity, measured (mean error, cov error): N = 100 normal 0.106, 0.092, uniform
    # 0.032, 0.112; N = 10^4 normal 0.0104, 0.0377 (plain sample 0.0141, 0.0213),
    # uniform 0.0084, 0.0094. Redrawing widens the normal: robots leave its dense middle.
    mean_tol, cov_tol = (0.12, 0.13) if count == 100 else (0.012, 0.042)
    assert report.mean_error <= mean_tol and report.cov_error <= cov_tol
    again = validate_scenario(_doc(count=count, radius=spacing / 2.5, initial=initial))
    np.testing.assert_array_equal(again.initial_positions(), q)  # deterministic by seed
    other = validate_scenario(
        _doc(count=count, radius=spacing / 2.5, initial=initial, seed=BASE["robots"]["seed"] + 1)
    )
    assert not np.array_equal(other.initial_positions(), q)


def test_a_start_too_small_for_the_robots_is_refused_by_area() -> None:
    doc = _doc(
        count=200, radius=0.2, spacing=0.4, initial={"uniform": {"low": [0, 10], "high": [4, 14]}}
    )
    assert _error(doc) == (
        "robots.spacing: 200 robots 0.4 apart need at least 27.71 area units (hexagonal "
        "packing), the start's uniform box has 16"
    )
    assert packing_area(200, 0.4) == pytest.approx(200 * math.sqrt(3) / 2 * 0.16)
    normal = _doc(
        count=100, radius=0.5, initial={"normal": {"mean": [-5, 12], "cov": [[1, 0], [0, 1]]}}
    )
    assert _error(normal) == (
        "robots.spacing: 100 robots 1.25 apart need at least 135.3 area units (hexagonal "
        "packing), the start's normal distribution has 28.94 in its 99 % ellipse"
    )


def test_a_start_that_fits_by_area_but_not_by_sampling_says_what_it_reached() -> None:
    # 70 % of the densest packing: more than a random placement can fill.
    doc = _doc(count=100, spacing=1.0, initial={"uniform": {"low": [-10, 10], "high": [-0.9, 20]}})
    assert _error(doc) == (
        "robots.spacing: 100 robots 1 apart do not fit the sampled start: after 200 rounds of "
        "redrawing, 31 robots are still closer than 1 to another; hexagonal packing needs 86.6 "
        "area units and the start's uniform box has 91 (a random placement fills only about "
        "60 % of the densest packing): widen robots.initial or lower robots.spacing"
    )


def test_sampler_alone_and_min_pair_distance() -> None:
    rng = np.random.default_rng(3)
    q, report = sample_hard_core(
        lambda k: rng.uniform(0, 1, (k, 2)), 1000, 0.01, np.full(2, 0.5), np.eye(2) / 12
    )
    assert _closest(q) >= 0.01 and report.rounds >= 1
    assert report.as_dict()["spacing"] == 0.01
    assert min_pair_distance(q) == pytest.approx(_closest(q), rel=1e-12)
    assert min_pair_distance(q[:1]) == math.inf
    with pytest.raises(SpacingNotReached, match=r"after 5 rounds of redrawing, \d+ robots"):
        sample_hard_core(
            lambda k: rng.uniform(0, 1, (k, 2)),
            1000,
            0.05,
            np.full(2, 0.5),
            np.eye(2) / 12,
            max_rounds=5,
        )


def test_bundled_scenarios_with_a_radius_start_apart() -> None:
    for name in (
        "auto-maze",
        "auto-notch-room",
        "auto-two-gaps",
        "auto-no-route",
        "radius-too-large",
    ):
        s = load_scenario(name)
        r = s.robots.radius
        assert r > 0.0
        sampled = s.robots.initial.positions is None
        least = s.robots.start_spacing() if sampled else 2.0 * r  # positions: checked at 2 r
        assert least >= 2.0 * r and _closest(s.initial_positions()) >= least
