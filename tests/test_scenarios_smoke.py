"""Every bundled scenario runs through ``swarmplan plan`` (new ones are picked up by name).

A verified plan is checked here independently of the planner and of planner/verify.py:
the test reads plan.csv, rebuilds the group region of every row with
``controller.region_of(..., radius=r).polygon()`` (an outer approximation of the exact
region (21) / (22) of [BK04] grown by the robot radius) and asserts with shapely that
free space (bounds minus obstacles, from the scenario) contains it. A scenario meant to
be infeasible must end with exit status 1 and a diagnosis.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from controller import region_of
from planner.cli import main
from planner.scenario import bundled_scenarios, load_scenario

#: Bundled scenarios built to fail, with a phrase the diagnosis must contain.
EXPECTED_INFEASIBLE = {
    "radius-too-large": "world.corridor[1]",  # the tunnel cell
    "auto-no-route": "narrowest gap",  # engineer D's automatic corridor without a route
}


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def _sigma(theta: float, s1: float, s2: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag([s1, s2]) @ R.T


def test_expected_infeasible_names_exist() -> None:
    assert set(EXPECTED_INFEASIBLE) <= set(bundled_scenarios())


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_bundled_scenario_plans(name: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    scenario = load_scenario(name)
    out = tmp_path / name
    code = main(["plan", name, "--out", str(out)])
    captured = capsys.readouterr()
    data = json.loads((out / "plan.json").read_text())

    if name in EXPECTED_INFEASIBLE:
        assert code == 1, captured.out + captured.err
        assert data["status"] in ("infeasible", "solver_failed")
        assert EXPECTED_INFEASIBLE[name] in (data["diagnosis"] or "")
        assert not (out / "plan.csv").exists()
        return

    assert code == 0, captured.out + captured.err
    assert data["status"] == "verified"
    header, rows = _rows(out / "plan.csv")
    assert header[:6] == ["t", "mu_x", "mu_y", "theta", "s1", "s2"]
    times = rows[:, 0]
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    free = scenario.free_space()
    shapely.prepare(free)
    kind = scenario.abstraction.region
    for row in rows:
        region = region_of(
            row[1:6],
            kind,
            n=scenario.robots.count,
            p=scenario.abstraction.probability,
            radius=scenario.robots.planning_radius(),  # unicycles: r + lookahead
        ).polygon()
        assert free.contains(region), f"{name}: region at t = {row[0]:.4g} leaves free space"
    # The end state meets the goal. Compare covariances Sigma = R(theta) diag(s1, s2) R^T
    # of [BK04] (19): the same region whatever description (theta + k pi/2, s swapped).
    end = rows[-1]
    goal = scenario.goal
    if goal.mu is not None:
        np.testing.assert_allclose(end[1:3], goal.mu, atol=1e-4 * (1 + np.abs(goal.mu).max()))
    if goal.s is not None:
        np.testing.assert_allclose(sorted(end[4:6]), sorted(goal.s), rtol=1e-4)
        if goal.theta is not None:
            scale = max(goal.s)
            np.testing.assert_allclose(
                _sigma(end[3], *end[4:6]) / scale, _sigma(goal.theta, *goal.s) / scale, atol=1e-4
            )
    if scenario.time.horizon != "free":
        assert times[-1] == pytest.approx(scenario.time.horizon, rel=1e-9)
    assert (out / "plan.png").stat().st_size > 0
