"""Optimality by default, honestly reported (issue 11), and the warm re-plan.

The default plan is solved with the regulariser of the cold solve (1e-4), re-solved
warm with ``final_regularization`` and refined where the collocation defect energy is
large (:func:`planner.solve.mesh_errors`); its reported energy is checked against a
dense evaluation by the ``energy`` claim of the verification. Tolerances sit just above
what was measured on ``l-corridor``, the fastest bundled tunnel (see each test).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from planner.energy import energy_rate
from planner.options import PlannerOptions
from planner.plan_result import Plan
from planner.scenario import load_scenario
from planner.solve import dense_energy, mesh_errors, plan, replan
from planner.verify import check_claims

SCENARIO = "l-corridor"


@pytest.fixture(scope="module")
def default_plan() -> Plan:
    return plan(load_scenario(SCENARIO))


def _csv_energy(result: Plan, path: Path) -> float:
    result.write_csv(path)
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    rate = energy_rate(rows[:, 1:6], rows[:, 6:11], result.problem.n_robots)
    return float(np.trapezoid(rate, rows[:, 0]))


@pytest.mark.slow
def test_regulariser_share_is_negligible_after_the_continuation(default_plan: Plan):
    assert default_plan.success
    share = default_plan.cost["regularization"] / default_plan.cost["energy"]
    # Measured 1.22e-4 (1e-4 weight alone: 1.7e-2); the target is <= 1e-3.
    assert share <= 1.5e-4
    assert default_plan.solver["mesh"]["regularization"] == [1e-4, 1e-7]
    assert default_plan.solver["mesh"]["regularization_share"] == pytest.approx(share)


@pytest.mark.slow
def test_mesh_is_refined_where_the_collocation_defect_is_large(default_plan: Plan):
    record = default_plan.solver["mesh"]
    # Defect 5.1e-3 + 1.2e-2 at 8 intervals per phase > 2e-3: one round doubles both.
    assert record["rounds"] == 1
    assert default_plan.solver["intervals"] == [16, 16]
    errors = mesh_errors(default_plan)
    assert errors == pytest.approx(record["mesh_errors"])
    assert sum(errors) < 0.5 * (5.1e-3 + 1.2e-2)  # measured 8.4e-3: it halves


@pytest.mark.slow
def test_reported_energy_is_the_dense_and_the_csv_energy(default_plan: Plan, tmp_path: Path):
    kinetic = default_plan.cost["kinetic_energy"]
    # Dense Gauss-Legendre of the polynomials: measured 7e-8 relative.
    assert float(dense_energy(default_plan).sum()) == pytest.approx(kinetic, rel=1e-6)
    claim = {c.name: c for c in default_plan.verification.claims}["energy"]
    assert claim.ok and claim.error < 1e-6
    # plan.csv by the trapezoid rule on its rows: measured -2.3e-4 (target 1e-3).
    assert _csv_energy(default_plan, tmp_path / "plan.csv") == pytest.approx(kinetic, rel=3e-4)


@pytest.mark.slow
def test_default_energy_is_within_0_2_percent_of_a_fine_solve(default_plan: Plan):
    scenario = load_scenario(SCENARIO)
    fine_options = dataclasses.replace(
        scenario.planner, intervals_per_phase=32, regularization=1e-8,
        final_regularization=None, max_mesh_refinements=0, tolerance=1e-10,
        s_min_fraction=1e-5,
    )  # fmt: skip
    fine = plan(scenario, fine_options)
    assert fine.success
    ratio = default_plan.cost["kinetic_energy"] / fine.cost["kinetic_energy"]
    # Measured 1.00187 (1.0135 before the continuation and the refinement).
    assert 1.0 <= ratio <= 1.002


@pytest.mark.slow
def test_energy_claim_fails_when_the_reported_energy_is_off(default_plan: Plan):
    cost = dict(default_plan.cost, kinetic_energy=default_plan.cost["kinetic_energy"] * 1.002)
    tampered = dataclasses.replace(default_plan, status="verification_failed", cost=cost)
    claim = {c.name: c for c in check_claims(tampered)}["energy"]
    assert not claim.ok
    assert claim.error == pytest.approx(0.002, rel=1e-3)
    assert "energy" in claim.detail and "tolerance 0.001" in claim.detail


@pytest.mark.slow
def test_replan_from_a_moved_start_is_warm_on_the_same_mesh(default_plan: Plan):
    start = default_plan.problem.start + np.array([0.4, -0.3, 0.02, 0.0, 0.0])
    result = replan(default_plan, start, 0.0, load_scenario(SCENARIO).planner)
    assert result.success, result.diagnosis
    assert result.solver["cache_hit"] and result.solver["warm_started"]
    assert result.solver["intervals"] == default_plan.solver["intervals"]
    assert result.solver["replan"] == {"t_now": 0.0, "dropped_phases": 0}
    np.testing.assert_allclose(result.sample(0.0)[0], start, atol=1e-12)
    # Measured 3 IPOPT iterations (a cold solve takes 20-40).
    assert result.solver["iterations"] <= 6


@pytest.mark.slow
def test_replan_later_drops_the_finished_phase(default_plan: Plan):
    switch = default_plan.phases[0].end
    t_now = switch + 0.1 * (default_plan.duration - switch)
    a_now, _ = default_plan.sample(t_now)
    result = replan(default_plan, a_now, t_now, load_scenario(SCENARIO).planner)
    assert result.success, result.diagnosis
    assert result.solver["replan"]["dropped_phases"] == 1
    assert len(result.phases) == len(default_plan.phases) - 1
    assert result.problem.cells == default_plan.problem.cells[1:]
    # The remaining trip costs less than the whole one and ends at the same goal.
    assert result.cost["kinetic_energy"] < default_plan.cost["kinetic_energy"]
    np.testing.assert_allclose(
        result.sample(result.duration)[0][:2], default_plan.sample(default_plan.duration)[0][:2],
        atol=1e-6,
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(
    ("start", "t_now", "message"),
    [
        ([1.0, 2.0], 0.0, "start: expected 5 finite numbers"),
        ([1.0, 2.0, 0.0, 1.0, math.nan], 0.0, "start: expected 5 finite numbers"),
        (None, -1.0, "t_now: expected a time in"),
        (None, 1e9, "t_now: expected a time in"),
    ],
)
def test_replan_rejects_bad_input_in_one_line(default_plan: Plan, start, t_now, message):
    start = default_plan.problem.start if start is None else start
    with pytest.raises(ValueError, match=message):
        replan(default_plan, start, t_now)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("final_regularization", -1e-7, "planner.final_regularization"),
        ("mesh_tolerance", 0.0, "planner.mesh_tolerance"),
        ("max_mesh_refinements", -1, "planner.max_mesh_refinements"),
    ],
)
def test_new_options_are_validated(field: str, value: float, message: str):
    with pytest.raises(ValueError, match=message):
        PlannerOptions(**{field: value})
