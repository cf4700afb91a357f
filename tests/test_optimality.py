"""Optimality by default, honestly reported (issue 11), and the warm re-plan.

The default plan is solved cold directly with ``final_regularization`` (1e-7) on 9
intervals of degree 5 a phase; the continuation (a cold solve with ``regularization``,
1e-4, then warm with 1e-7) is its fallback when that solve fails. The mesh is refined
where the collocation defect energy is large (:func:`planner.solve.mesh_errors`); the
reported energy is checked against a dense evaluation by the ``energy`` claim of the
verification. Tolerances sit just above
what was measured on ``l-corridor``, the fastest bundled tunnel (see each test).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner import solve as solve_module
from planner.energy import energy_rate
from planner.options import PlannerOptions
from planner.plan_result import Plan
from planner.scenario import load_scenario
from planner.solve import dense_energy, mesh_errors, plan, replan
from planner.transcription import Structure, variable_layout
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
def test_regulariser_share_is_negligible_solved_directly(default_plan: Plan):
    assert default_plan.success
    share = default_plan.cost["regularization"] / default_plan.cost["energy"]
    # Measured 1.68e-4 (1e-4 weight alone: 1.7e-2); the target is <= 1e-3.
    assert share <= 1.9e-4
    record = default_plan.solver["mesh"]
    assert record["regularization"] == [1e-7]
    assert record["direct"] == "kept"
    assert record["regularization_share"] == pytest.approx(share)


def test_failed_direct_solve_falls_back_to_the_continuation(monkeypatch):
    """A direct solve at 1e-7 that fails (here: IPOPT stopped after one iteration) is
    replaced by the continuation 1e-4 -> 1e-7, which reaches the direct plan."""
    scenario = load_scenario(SCENARIO)
    original = solve_module._solve_once
    failed: list[str] = []

    def first_direct_fails(problem, options, intervals, margin, s_min, warm, initial=None, **kw):
        if not failed and options.regularization == options.final_regularization:
            result = original(
                problem, dataclasses.replace(options, max_iterations=1), intervals,
                margin, s_min, warm, initial, **kw,
            )  # fmt: skip
            failed.append(result.solver["return_status"])
            return result
        return original(problem, options, intervals, margin, s_min, warm, initial, **kw)

    monkeypatch.setattr(solve_module, "_solve_once", first_direct_fails)
    result = plan(scenario)
    assert failed == ["Maximum_Iterations_Exceeded"]
    assert result.success, result.diagnosis
    record = result.solver["mesh"]
    assert record["direct"].startswith("not kept: IPOPT status Maximum_Iterations_Exceeded")
    assert record["regularization"] == [1e-4, 1e-7]
    monkeypatch.undo()
    direct = plan(scenario)
    # The continuation's plan and the direct one: measured 2e-10 apart in energy.
    assert result.cost["kinetic_energy"] == pytest.approx(direct.cost["kinetic_energy"], rel=1e-7)


@pytest.mark.slow
def test_mesh_is_refined_where_the_collocation_defect_is_large(default_plan: Plan):
    # The default mesh: defect 2.6e-3 + 5.4e-3 < 2e-2, not refined.
    assert default_plan.solver["mesh"]["rounds"] == 0
    assert default_plan.solver["intervals"] == [9, 9]
    scenario = load_scenario(SCENARIO)
    coarse = plan(scenario, dataclasses.replace(scenario.planner, intervals_per_phase=2))
    assert coarse.success, coarse.diagnosis
    record = coarse.solver["mesh"]
    # Defect 1.2e-2 + 2.6e-2 at 2 intervals per phase > 2e-2: one round doubles both.
    assert record["rounds"] == 1
    assert coarse.solver["intervals"] == [4, 4]
    errors = mesh_errors(coarse)
    assert errors == pytest.approx(record["mesh_errors"])
    assert sum(errors) < 0.55 * (1.2e-2 + 2.6e-2)  # measured 1.87e-2: about half


@pytest.mark.slow
def test_reported_energy_is_the_dense_and_the_csv_energy(default_plan: Plan, tmp_path: Path):
    kinetic = default_plan.cost["kinetic_energy"]
    # Dense Gauss-Legendre of the polynomials: measured 4.5e-8 relative.
    assert float(dense_energy(default_plan).sum()) == pytest.approx(kinetic, rel=1e-6)
    claim = {c.name: c for c in default_plan.verification.claims}["energy"]
    assert claim.ok and claim.error < 1e-6
    # plan.csv by the trapezoid rule on its rows: measured -2.8e-4 (target 1e-3).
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
    # Measured 1.00172 against 32 intervals of degree 5 (24266.6). The plan of the
    # previous default (16 intervals of degree 3, 24340.4) was 1.00303 against it, and
    # 1.00187 against the earlier reference of 32 intervals of degree 3 (24294.9).
    assert 1.0 <= ratio <= 1.0019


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
    assert result.solver["replan"] == {
        "t_now": 0.0,
        "dropped_phases": 0,
        "multipliers": True,
    }
    np.testing.assert_allclose(result.sample(0.0)[0], start, atol=1e-12)
    # Measured 3 IPOPT iterations (a cold solve takes 20-40).
    assert result.solver["iterations"] <= 6


@pytest.mark.slow
def test_replan_stops_at_the_replan_tolerance(default_plan: Plan):
    """planner.replan_tolerance is IPOPT's tol of a replan: the default 1e-6 takes
    fewer iterations than the plan's 1e-8 from the same starts, to the same plans."""
    options = load_scenario(SCENARIO).planner
    tight_options = dataclasses.replace(options, replan_tolerance=1e-8)
    loose_its = tight_its = 0
    for offset in ([0.3, 0.2, -0.02], [0.4, -0.3, 0.02], [0.1, 0.1, 0.01]):
        start = default_plan.problem.start + np.array([*offset, 0.0, 0.0])
        loose = replan(default_plan, start, 0.0, options)
        tight = replan(default_plan, start, 0.0, tight_options)
        assert loose.success and tight.success, (loose.diagnosis, tight.diagnosis)
        assert loose.solver["tolerance"] == 1e-6 and tight.solver["tolerance"] == 1e-8
        energy, best = loose.cost["kinetic_energy"], tight.cost["kinetic_energy"]
        assert abs(energy - best) <= 1e-8 * best  # measured at most 2.7e-10
        loose_its += loose.solver["iterations"]
        tight_its += tight.solver["iterations"]
    assert loose_its < tight_its  # measured 8 against 9


@pytest.mark.slow
def test_replan_rescales_the_multipliers_with_the_remaining_horizon(default_plan, monkeypatch):
    """From t_now on the same phases, the previous multipliers start IPOPT multiplied by
    T_ref(new) / T_ref(old), the factor of the scaled objective (the remaining horizon):
    the later phase's rows, on the same mesh, and the goal's; and the current phase's
    intervals, which are shorter now, take the rows of the old interval at their time."""
    seen: list[dict] = []
    original = solve_module._solve_once

    def spy(*args, initial=None, **kw):
        seen.append(initial[2])
        return original(*args, initial=initial, **kw)

    monkeypatch.setattr(solve_module, "_solve_once", spy)
    t_now = 0.3 * default_plan.phases[0].end
    a_now, rate = default_plan.sample(t_now)
    result = replan(default_plan, a_now, t_now, load_scenario(SCENARIO).planner, start_rate=rate)
    assert result.success and result.solver["replan"]["dropped_phases"] == 0
    ratio = (default_plan.problem.horizon - t_now) / default_plan.warm["scaling"].time
    assert 0.5 < ratio < 1.0
    blocks, old, lam = default_plan.warm["g_blocks"], default_plan.warm["structure"], seen[0]
    per = (blocks["collocation"].stop - blocks["collocation"].start) // old.n_intervals
    later = slice(blocks["collocation"].start + per * old.intervals[0], blocks["collocation"].stop)
    for rows in (later, blocks["goal"], blocks["duration"]):
        np.testing.assert_allclose(lam["lam_g0"][rows], ratio * default_plan.warm["lam_g"][rows])
    # The first interval now ends at 0.7 of the old first interval's end... : each of the
    # current phase's intervals takes the rows of the old interval holding its midpoint.
    breaks = default_plan.breakpoints
    K0 = old.intervals[0]
    new_breaks = t_now + (breaks[: K0 + 1] - 0.0) * (breaks[K0] - t_now) / breaks[K0]
    middle = 0.5 * (new_breaks[:-1] + new_breaks[1:])
    source = np.searchsorted(breaks, middle, side="right") - 1
    assert source[0] > 0 and source[-1] == K0 - 1  # not the same intervals
    rows = blocks["collocation"].start + (source[:, None] * per + np.arange(per)).ravel()
    np.testing.assert_allclose(
        lam["lam_g0"][blocks["collocation"].start : later.start],
        ratio * default_plan.warm["lam_g"][rows],
    )


@pytest.mark.slow
@pytest.mark.parametrize(("scheme", "measured"), [("radau", 6), ("legendre", 5)])
def test_replan_at_a_phase_switch_keeps_the_multipliers_of_the_kept_phases(
    default_plan: Plan, scheme: str, measured: int
):
    """Past a phase switch the NLP loses the finished phase; the multipliers of the
    kept phases' rows still start IPOPT. From the plan's own state and rate at the
    switch, the rest of the plan is nearly optimal for the rest of the problem (the
    mesh of the later phases is the same), so the re-solve is short: measured 6 IPOPT
    iterations (Radau) and 5 (Legendre), against 28 without multipliers (the group is
    at its density floor there; 0.1 of the phase later, 2)."""
    scenario = load_scenario(SCENARIO)
    if scheme != scenario.planner.scheme:
        data = scenario.model_dump()
        data["planner"]["scheme"] = scheme
        scenario = type(scenario).model_validate(data)
        previous = plan(scenario)
    else:
        previous = default_plan
    switch = previous.phases[0].end + 1e-9
    a_now, rate = previous.sample(switch)
    result = replan(previous, a_now, switch, scenario.planner, start_rate=rate)
    assert result.success, result.diagnosis
    assert result.solver["replan"]["dropped_phases"] == 1
    assert result.solver["replan"]["multipliers"] is True
    assert result.solver["iterations"] <= measured + 1


def test_replan_multipliers_pick_the_rows_of_the_kept_nodes(default_plan: Plan):
    """Row by row against the old NLP, with each old multiplier set to its own row (or
    variable) index: the new NLP's rows come from the kept intervals' rows, its start
    node's containment rows from the old switch node's (Radau: the containment nodes
    are the start, the d K collocation points, then the switch nodes), its variables
    from the kept phases'; another number of half-planes per cell gives none."""
    from planner.transcription import get_transcription, replan_multipliers

    warm = default_plan.warm
    old: Structure = warm["structure"]
    blocks = warm["g_blocks"]
    assert old.scheme == "radau" and old.n_phases == 2
    options = load_scenario(SCENARIO).planner
    new_tr, _ = get_transcription(dataclasses.replace(old, intervals=old.intervals[1:]), options)
    n_x, n_g = warm["lam_x"].size, warm["lam_g"].size
    d, K, K0 = old.degree, old.n_intervals, old.intervals[0]
    source = K0 + np.arange(K - K0)  # at the switch: the kept intervals, the same times
    index_x, index_g = np.arange(n_x, dtype=float), np.arange(n_g, dtype=float)
    carried = replan_multipliers(old, blocks, new_tr, 1, source, index_x, index_g)
    x_of, g_of = (v.astype(int) for v in carried)
    assert x_of.size == new_tr.n_z and g_of.size == new_tr.n_g

    def rows(name, blocks_):
        return np.arange(blocks_[name].start, blocks_[name].stop)

    for name in ("goal", "duration"):
        if name in blocks:
            np.testing.assert_array_equal(g_of[new_tr.g_blocks[name]], rows(name, blocks))
    per = rows("collocation", blocks).size // K
    np.testing.assert_array_equal(
        g_of[new_tr.g_blocks["collocation"]], rows("collocation", blocks)[per * K0 :]
    )
    old_nodes = rows("containment", blocks).reshape(1 + d * K + 1, -1)
    new_nodes = g_of[new_tr.g_blocks["containment"]].reshape(-1, old_nodes.shape[1])
    np.testing.assert_array_equal(new_nodes[0], old_nodes[1 + d * K])  # the switch node
    np.testing.assert_array_equal(new_nodes[1:], old_nodes[1 + d * K0 : 1 + d * K])
    old_z = variable_layout(old).unpack(np.arange(n_x, dtype=float))
    new_z = new_tr.variable_layout.unpack(x_of.astype(float))
    np.testing.assert_array_equal(new_z["durations"], old_z["durations"][1:])
    np.testing.assert_array_equal(new_z["boundary_states"], old_z["boundary_states"][:, K0:])
    np.testing.assert_array_equal(
        new_z["collocation_states"], old_z["collocation_states"][:, d * K0 :]
    )
    other = dataclasses.replace(old, intervals=old.intervals[1:], halfplanes=old.halfplanes + 1)
    other_tr, _ = get_transcription(other, options)
    lam_x, lam_g = warm["lam_x"], warm["lam_g"]
    assert replan_multipliers(old, blocks, other_tr, 1, source, lam_x, lam_g) is None
    assert replan_multipliers(old, blocks, new_tr, 1, source[1:], lam_x, lam_g) is None


def test_the_shifted_plan_rejoins_the_plan_from_an_observed_start(default_plan: Plan):
    """The initial point of a replan from a start off the plan: it starts at the
    observed a0, fades back onto the plan (exactly, after the blend's length), keeps
    s1, s2 positive, and its velocity states are the derivative of its states."""
    t = np.linspace(0.0, 2.0, 201)
    states = solve_module._states_at(default_plan, 1.0 + t)[None, :, :]  # (1, m, 10)
    plan_states = states.copy()
    a0 = plan_states[0, 0, :5] + np.array([0.8, -0.5, 0.3, 0.0, 0.0])
    a0[3:] = plan_states[0, 0, 3:5] * np.array([5.0, 0.2])  # scattered, squeezed
    solve_module._blend_into(states, t[None, :], a0, 1.2)
    np.testing.assert_allclose(states[0, 0, :5], a0, rtol=1e-14)
    after = t >= 1.2
    np.testing.assert_array_equal(states[0, after], plan_states[0, after])
    assert np.all(states[0, :, 3:5] > 0.0)
    # v - plan v is the derivative of a - plan a: central differences at 0.01 s, within
    # 2e-3 of its largest value (measured 1.96e-3, the differences' own error)
    da = np.gradient(states[0, :, :5] - plan_states[0, :, :5], t, axis=0)
    dv = states[0, :, 5:] - plan_states[0, :, 5:]
    inner = slice(2, -2)
    np.testing.assert_allclose(dv[inner], da[inner], atol=2e-3 * np.abs(dv).max())


@pytest.mark.slow
@pytest.mark.parametrize("before_switch", [1e-2, 1e-4, 1e-6])
def test_replan_just_before_a_phase_switch_from_a_pushed_start(default_plan, before_switch):
    """What is left of the current phase may be a sliver: the initial point still fades
    back onto the plan over at least 2 % of what is left of the plan (a fade over half
    the sliver had velocities of about 9e3 at 1e-4 s, the solve's s1 fell below 0
    between the nodes, and the limits check raised on it). Measured 10, 14 and 9 IPOPT
    iterations; 19, 56 and 363 with the fade over half the sliver."""
    t_now = default_plan.phases[0].end - before_switch
    a_now, rate = default_plan.sample(t_now)
    start = a_now + np.array([0.3, -0.2, 0.02, 0.0, 0.0])
    start[3:] *= 1.05
    result = replan(default_plan, start, t_now, load_scenario(SCENARIO).planner, start_rate=rate)
    assert result.status == "verified", result.diagnosis
    assert result.solver["replan"]["dropped_phases"] == 0


def test_a_plan_whose_s_falls_to_zero_between_samples_fails_its_limits_check(default_plan):
    """verify_plan_limits of states with s <= 0 says where, instead of raising."""
    from planner.verify import verify_plan_limits

    times = default_plan.sample_times(4)
    a, a_dot = default_plan.sample(times)
    a[7, 3] = -1.14
    check = verify_plan_limits(default_plan, times, a, a_dot)
    assert not check.ok and check.worst_time == times[7]
    assert "are not both positive" in check.detail


@pytest.mark.slow
def test_replan_multipliers_give_each_legendre_node_one_source(default_plan: Plan):
    """Legendre: a node's containment rows and its density (area) rows come from the
    same old node, also in the current phase, where several new intervals take one old
    interval's rows (the area rows of the interval ends were one node late)."""
    from planner.transcription import get_transcription, replan_multipliers

    scenario = load_scenario(SCENARIO)
    data = scenario.model_dump()
    data["planner"]["scheme"] = "legendre"
    scenario = type(scenario).model_validate(data)
    previous = plan(scenario)
    warm = previous.warm
    old: Structure = warm["structure"]
    assert old.scheme == "legendre" and old.area_limit
    blocks = warm["g_blocks"]
    new_tr, _ = get_transcription(old, scenario.planner)  # the same phases, re-timed
    d, K = old.degree, old.n_intervals
    source = np.minimum(np.arange(K) // 2 + 2, K - 1)  # repeats, as in a shorter phase
    n_x, n_g = warm["lam_x"].size, warm["lam_g"].size
    index_x, index_g = np.arange(n_x, dtype=float), np.arange(n_g, dtype=float)
    _, g_of = replan_multipliers(old, blocks, new_tr, 0, source, index_x, index_g)
    g_of = g_of.astype(int)

    def node_of(name: str, nodes: list[str]) -> dict[int, str]:
        """Old row -> the old node it belongs to, for a per-node block of ``nodes``."""
        rows = np.arange(blocks[name].start, blocks[name].stop).reshape(len(nodes), -1)
        return {int(r): nodes[i] for i, row in enumerate(rows) for r in row}

    ends = [f"xs{c}" for c in range(1, K + 1)]
    coll = [f"xc{j}" for j in range(d * K)]
    switches = [f"switch{s}" for s in range(old.n_phases - 1)]
    contain = node_of("containment", [f"xs{c}" for c in range(K + 1)] + coll + switches)
    area_nodes = ends + coll + [f"mid{j}" for j in range(d * K)]
    area = node_of("area", area_nodes)
    new_contain = g_of[new_tr.g_blocks["containment"]].reshape(K + 1 + d * K + len(switches), -1)
    new_area = g_of[new_tr.g_blocks["area"]]
    for k in range(1, K + 1):  # the new interval ends: one old node each
        assert area[int(new_area[k - 1])] == contain[int(new_contain[k, 0])], k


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
        ("replan_tolerance", 0.0, "planner.replan_tolerance"),
    ],
)
def test_new_options_are_validated(field: str, value: float, message: str):
    with pytest.raises(ValueError, match=message):
        PlannerOptions(**{field: value})


def test_a_plan_that_barely_moves_verifies(tmp_path: Path):
    """An empty goal with a time weight: the best plan hardly moves. Solved directly at
    1e-7 it lasts about 2e-6 s with an energy of about 2e-14, round-off against the
    energy scale N L^2 / T (about 1e7 here), which the energy claim's floor accepts; it
    used to be refused for a meaningless 0.56 relative error (found by the fuzz)."""
    corridor = [[0.251488, -2.77597], [-1.6393, -2.20617], [-2.57338, -0.466273],
                [-2.00358, 1.42451], [-0.263686, 2.35859], [1.6271, 1.7888],
                [2.56118, 0.0489011], [1.99138, -1.84189]]  # fmt: skip
    data = {
        "name": "barely-moves",
        "robots": {"count": 3, "seed": 0, "radius": 0.0, "initial": {"positions": [
            [0.284936, -0.478937], [-0.954961, -1.00582], [0.651729, 0.858699]]}},
        "abstraction": {"region": "ellipse", "probability": 0.5},
        "world": {"bounds": [-4.95715, -5.15974, 4.94495, 4.74236], "obstacles": [],
                  "corridor": [corridor]},
        "goal": {},
        "time": {"horizon": "free"},
        "objective": {"energy": 1.0, "time": 1.0},
    }  # fmt: skip
    path = tmp_path / "barely-moves.yaml"
    path.write_text(json.dumps(data))
    result = plan(load_scenario(path))
    assert result.success, result.diagnosis
    assert result.solver["mesh"]["direct"] == "kept"
    # measured: 1.77e-6 s, 2.3e-14 reported against 5.4e-14 dense, at a floor of 1.7e-4
    assert result.duration < 2e-6 and result.cost["kinetic_energy"] < 1e-13
    energy = {c.name: c for c in result.verification.claims}["energy"]
    assert energy.ok and energy.error < 1e-9
    assert "of at least 1e-12 x N L^2 / T" in energy.detail
