"""Plan: sample() against the NLP nodes and its own derivative, JSON round trip, CSV."""

from __future__ import annotations

import csv
import json

import casadi
import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from planner.collocation import gauss_legendre, lagrange_basis
from planner.options import PlannerOptions
from planner.plan_result import CSV_COLUMNS, Plan
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.solve import plan


@pytest.fixture(scope="module", params=["radau", "legendre"])
def solved(request) -> Plan:
    bounds = (0.0, 0.0, 60.0, 40.0)
    problem = PlanningProblem(
        start=np.array([8.0, 20.0, 0.2, 4.0, 1.5]),
        goal=GoalSpec(mu=(45.0, 30.0), theta=1.2, s=(3.0, 0.8)),
        region="ellipse",
        n_robots=40,
        probability=0.95,
        radius=0.2,
        cells=(
            Cell(shapely.box(0, 10, 35, 30), "west"),
            Cell(shapely.box(30, 10, 60, 40), "east"),
        ),
        bounds=bounds,
        horizon=8.0,
    )
    result = plan(problem, PlannerOptions(scheme=request.param, intervals_per_phase=6))
    assert result.success, result.diagnosis
    return result


def test_sample_at_the_nodes_equals_the_nlp_states(solved):
    for i in range(solved.n_intervals):
        t0, t1 = solved.breakpoints[i], solved.breakpoints[i + 1]
        # Stay strictly inside the interval (its end belongs to the next one).
        times = t0 + (t1 - t0) * np.minimum(solved.nodes, 1.0 - 1e-12)
        a, _ = solved.sample(times)
        np.testing.assert_allclose(a, solved.states[i, :, :5], rtol=1e-9, atol=1e-9)


def test_sampled_velocity_is_the_derivative_of_the_sampled_state(solved):
    h = 1e-6
    times = np.linspace(0.01, solved.duration - 0.01, 97)
    a_plus, _ = solved.sample(times + h)
    a_minus, _ = solved.sample(times - h)
    _, a_dot = solved.sample(times)
    # Away from interval boundaries a central difference is accurate to O(h^2).
    inside = np.all(np.abs(times[:, None] - solved.breakpoints[None, :]) > 2 * h, axis=1)
    fd = (a_plus - a_minus) / (2 * h)
    np.testing.assert_allclose(fd[inside], a_dot[inside], rtol=1e-5, atol=1e-5)


def test_sampled_velocity_matches_the_velocity_state_at_collocation_points(solved):
    # The NLP imposes a' = a_dot at the collocation points tau_1..tau_d.
    for i in range(solved.n_intervals):
        t0, t1 = solved.breakpoints[i], solved.breakpoints[i + 1]
        times = t0 + (t1 - t0) * np.minimum(solved.nodes[1:], 1.0 - 1e-12)
        _, a_dot = solved.sample(times)
        scale = np.abs(solved.states[:, :, 5:]).max(axis=(0, 1)) + 1.0
        np.testing.assert_allclose(a_dot / scale, solved.states[i, 1:, 5:] / scale, atol=1e-6)


def test_sample_shapes_and_ends(solved):
    a, a_dot = solved.sample(1.0)
    assert a.shape == (5,) and a_dot.shape == (5,)
    a, a_dot = solved.sample(np.array([0.0, 1.0, 2.0]))
    assert a.shape == (3, 5) and a_dot.shape == (3, 5)
    a0, _ = solved.sample(0.0)
    np.testing.assert_allclose(a0, solved.problem.start, atol=1e-9)
    # Outside [0, T] the plan holds its end state at rest.
    a_late, v_late = solved.sample(solved.duration + 5.0)
    a_end, _ = solved.sample(solved.duration)
    np.testing.assert_allclose(a_late, a_end)
    np.testing.assert_array_equal(v_late, 0.0)
    with pytest.raises(ValueError, match="t: expected a finite float"):
        solved.sample(np.array([[0.0, 1.0]]))


def test_phases_cover_the_horizon(solved):
    assert [p.label for p in solved.phases] == ["west", "east"]
    assert solved.phases[0].start == 0.0
    assert solved.phases[0].end == pytest.approx(solved.phases[1].start)
    assert solved.phases[-1].end == pytest.approx(solved.duration)
    assert solved.duration == pytest.approx(8.0)


def test_json_round_trip_gives_identical_samples(solved, tmp_path):
    times = np.linspace(-0.5, solved.duration + 0.5, 333)
    path = tmp_path / "plan.json"
    solved.write_json(path)
    for rebuilt in (Plan.from_json(path), Plan.from_json(json.loads(path.read_text()))):
        a, v = solved.sample(times)
        a2, v2 = rebuilt.sample(times)
        np.testing.assert_array_equal(a, a2)
        np.testing.assert_array_equal(v, v2)
        assert rebuilt.status == solved.status and rebuilt.success
        assert rebuilt.cost == solved.cost
        assert rebuilt.phases == solved.phases
        assert rebuilt.verification == solved.verification
        assert rebuilt.problem.cells[1].label == "east"
        np.testing.assert_array_equal(rebuilt.problem.start, solved.problem.start)
    d = json.loads(path.read_text())
    for key in ("status", "region", "n_robots", "probability", "c", "radius", "start", "goal",
                "duration", "cost", "phases", "cells", "solver", "verification", "diagnosis",
                "corridor", "polynomials"):  # fmt: skip
        assert key in d
    assert d["verification"]["samples_checked"] > 0
    assert d["solver"]["return_status"] == "Solve_Succeeded"


def test_from_json_rejects_other_formats():
    with pytest.raises(ValueError, match=r"plan\.format: expected 'swarmplan-plan/1', got None"):
        Plan.from_json({"status": "verified"})


def test_csv_columns_and_density(solved, tmp_path):
    path = tmp_path / "plan.csv"
    solved.write_csv(path)
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert CSV_COLUMNS == ("t", "mu_x", "mu_y", "theta", "s1", "s2",
                           "dmu_x", "dmu_y", "dtheta", "ds1", "ds2")  # fmt: skip
    data = np.array(rows[1:], dtype=float)
    assert len(data) >= 10 * solved.n_intervals
    for i in range(solved.n_intervals):
        t0, t1 = solved.breakpoints[i], solved.breakpoints[i + 1]
        assert np.count_nonzero((data[:, 0] >= t0) & (data[:, 0] < t1)) >= 10
    a, v = solved.sample(data[:, 0])
    np.testing.assert_allclose(data[:, 1:6], a, rtol=1e-15)
    np.testing.assert_allclose(data[:, 6:], v, rtol=1e-15)
    with pytest.raises(ValueError, match="rows_per_interval: expected an integer >= 10, got 3"):
        solved.write_csv(path, rows_per_interval=3)


def test_plan_validation_names_the_field(solved):
    with pytest.raises(ValueError, match=r"plan\.status: expected one of"):
        Plan(status="done", problem=solved.problem)
    with pytest.raises(ValueError, match=r"plan\.problem: expected a PlanningProblem, got a dict"):
        Plan(status="infeasible", problem={})
    empty = Plan(status="infeasible", problem=solved.problem, diagnosis="too narrow")
    assert not empty.success and not empty.has_trajectory
    with pytest.raises(ValueError, match="this plan has no trajectory"):
        empty.sample(0.0)


@given(
    nodes=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=6, unique=True).filter(
        lambda xs: min(np.diff(sorted(xs))) > 0.05
    ),
    tau=st.floats(0.0, 1.0),
)
def test_lagrange_basis_reproduces_its_nodes_and_sums_to_one(nodes, tau):
    nodes = np.sort(nodes)
    values, _ = lagrange_basis(nodes, nodes)
    np.testing.assert_allclose(values, np.eye(nodes.size), atol=1e-9)
    v, d = lagrange_basis(nodes, [tau])
    assert v.sum() == pytest.approx(1.0, abs=1e-8)  # partition of unity
    assert d.sum() == pytest.approx(0.0, abs=1e-6)
    assert (v @ nodes)[0] == pytest.approx(tau, abs=1e-8)  # reproduces degree 1


@given(
    nodes=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=7, unique=True).filter(
        lambda xs: min(np.diff(sorted(xs))) > 0.05
    ),
    tau=st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=5),
)
def test_lagrange_basis_derivative_reproduces_the_top_degree_polynomial(nodes, tau):
    # Sum_r l_r'(tau) x_r^d = d tau^(d - 1): exact for the degree-d interpolant, at the
    # nodes too (the derivative is formed without dividing by tau - x_j).
    nodes = np.sort(nodes)
    d = nodes.size - 1
    points = np.concatenate([tau, nodes])
    values, derivs = lagrange_basis(nodes, points)
    np.testing.assert_allclose(values @ nodes**d, points**d, atol=1e-9)
    np.testing.assert_allclose(derivs @ nodes**d, d * points ** (d - 1), atol=1e-7)


@pytest.mark.parametrize("points", [1, 5, 24])
def test_gauss_legendre_is_exact_to_degree_2n_minus_1_on_the_unit_interval(points):
    tau, w = gauss_legendre(points)
    assert np.all((tau > 0.0) & (tau < 1.0)) and not w.flags.writeable
    for k in range(2 * points):  # integral of tau^k over [0, 1] is 1 / (k + 1)
        assert abs(float(w @ tau**k) - 1.0 / (k + 1)) < 1e-15  # measured <= 5.6e-16
    if points <= 5:  # and not of degree 2n (error 1.4e-6 at 5 points)
        assert abs(float(w @ tau ** (2 * points)) - 1.0 / (2 * points + 1)) > 1e-7
    assert gauss_legendre(points) is gauss_legendre(points)  # computed once


def test_lagrange_basis_is_the_same_across_its_blocks():
    from planner import collocation

    nodes = np.array([0.0, *casadi.collocation_points(5, "radau")])
    tau = np.linspace(0.0, 1.0, 2 * collocation._BASIS_BLOCK + 7)
    values, derivs = lagrange_basis(nodes, tau)
    for start in (0, collocation._BASIS_BLOCK - 1, 2 * collocation._BASIS_BLOCK):
        v, d = lagrange_basis(nodes, tau[start : start + 3])
        np.testing.assert_array_equal(v, values[start : start + 3])
        np.testing.assert_array_equal(d, derivs[start : start + 3])


# --- a plan cannot claim what was not checked --------------------------------------


def test_verified_needs_a_passing_verification_of_every_claim(solved):
    from dataclasses import replace

    from planner.verify import verify_trajectory

    with pytest.raises(
        ValueError, match=r"plan\.verification: status 'verified' needs .* got none"
    ):
        replace(solved, verification=None)
    # Containment alone (verify_trajectory) is not enough: the claims were not checked.
    times = solved.sample_times(4)
    a, _ = solved.sample(times)
    contained = verify_trajectory(solved.problem, times, a, solved.phase_of(times))
    assert contained.ok and not contained.passed
    with pytest.raises(ValueError, match=r"plan\.verification: .* did not pass"):
        replace(solved, verification=contained)
    assert solved.verification.passed
    assert {c.name for c in solved.verification.claims} >= {"goal.mu", "goal.shape"}


def test_from_json_refuses_verified_without_a_passing_record(solved, tmp_path):
    d = json.loads(json.dumps(solved.to_json_dict()))
    for broken in (None, {**d["verification"], "claims": []}):
        bad = {**d, "verification": broken}
        with pytest.raises(ValueError, match=r"plan\.status: 'verified' without a passing"):
            Plan.from_json(bad)
    claims = [dict(c) for c in d["verification"]["claims"]]
    claims[0] = {**claims[0], "ok": False}
    with pytest.raises(ValueError, match=r"verification\.ok: expected False"):
        Plan.from_json({**d, "verification": {**d["verification"], "claims": claims}})


def test_plan_json_records_the_digest_of_its_problem(solved):
    from planner.plan_result import problem_digest

    d = json.loads(json.dumps(solved.to_json_dict()))
    assert d["problem_digest"] == problem_digest(solved.problem)
    assert len(d["problem_digest"]) == 64
    # The name is not part of the problem; everything the planner used is.
    from dataclasses import replace

    assert problem_digest(replace(solved.problem, name="other")) == d["problem_digest"]
    assert problem_digest(replace(solved.problem, radius=0.21)) != d["problem_digest"]
    # A plan.json whose problem was edited (here: an obstacle added) is refused.
    edited = json.loads(json.dumps(d))
    edited["problem"]["obstacles"] = [{"exterior": [[1, 1], [2, 1], [2, 2]], "holes": []}]
    with pytest.raises(ValueError, match=r"plan\.problem_digest: the plan's problem was changed"):
        Plan.from_json(edited)
