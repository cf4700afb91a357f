"""The bundled paper-tunnel-bodies: [BK04] Fig. 2's tunnel for robots with a body and a top speed.

100 robots of radius 0.05, started at least 0.8 apart, top speed 8. The plan keeps every
pair at least sigma_min(A(t)) d0 >= 2 r apart (Remark 6) and every robot inside the
ellipse under 8; the run checks every pair of the 100 robots and every commanded speed.
"""

from __future__ import annotations

import json

import pytest
import yaml

import planner
from planner.cli import main
from planner.scenario import bundled_scenarios, load_scenario, validate_scenario


@pytest.mark.slow
def test_paper_tunnel_bodies_runs_without_collisions_or_speed_violations(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "paper-tunnel-bodies", "--out", str(out), "--no-plots"])
    lines = capsys.readouterr().out.strip().splitlines()
    plan = json.loads((out / "plan.json").read_text())
    report = json.loads((out / "report.json").read_text())
    assert code == 0, lines
    assert plan["status"] == "verified"
    limits = plan["limits"]
    # measured: sigma_min(A) >= 0.1289 x d0 = 0.806 -> 0.1039 >= 2 r = 0.1; peak 7.01 <= 8
    assert limits["ok"] and limits["required_pair_distance"] == pytest.approx(0.1)
    assert limits["pair_distance_bound"] >= 0.1 and limits["peak_speed"] <= 8.0
    assert lines[0].startswith("paper-tunnel-bodies: limits: compressed to ")
    assert "bodies need 0.1); peak speed" in lines[0]
    assert report["promise_kept"] is True
    assert report["promise_parts"] == {
        "plan": True,
        "containment": True,
        "separation": True,
        "speed": True,
    }
    assert report["n_robots"] == 100 and report["radius"] == 0.05
    assert report["checked"]["robots_per_instant"] == [100, 100]  # every robot
    assert report["colliding_pairs"] == 0 and report["collisions"] is False
    assert report["min_pairwise_distance"] >= 0.1
    assert report["speed_limit"] == 8.0 and report["robots_over_speed_limit"] == 0
    assert "0 pairs closer than 2r = 0.1" in lines[-1]


@pytest.mark.slow
def test_paper_tunnel_bodies_is_faster_with_a_time_objective():
    # The same robots with time.horizon: free and objective: {energy: 0, time: 1}:
    # issue 10 section 4, the minimum-time plan with the speed limit active on it.
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["time"]["horizon"] = "free"
    data["objective"] = {"energy": 0.0, "time": 1.0}
    # Measured 2.2 s (two solves, 35 + 6 IPOPT iterations); 60 s bounds what a failing
    # solve costs the suite.
    data.setdefault("planner", {})["time_limit"] = 60.0
    energy = planner.plan(load_scenario("paper-tunnel-bodies"))
    fastest = planner.plan(validate_scenario(data))
    assert energy.success and energy.duration == pytest.approx(15.0, rel=1e-12)
    assert fastest.status == "verified", fastest.diagnosis
    # measured 9.881 s, against 15 s for the energy plan; the lower bound of the speed
    # limit alone (the centroid's shortest path 57.9 / 8) is 7.23 s
    assert fastest.duration == pytest.approx(9.881, rel=2e-3)
    # bounded by the speed limit alone, it is active on it: measured peak 7.976 against
    # 8 (the first solve overshot between its nodes to 8.021; the re-solve kept 0.52 %
    # of the limit free at the nodes: speed_margin)
    assert 7.96 <= fastest.limits.peak_speed <= 8.0
    assert 0.0 < fastest.solver["speed_margin"] < 0.007
    assert fastest.solver["mesh"]["regularization"] == [1e-4]  # no continuation
    assert fastest.limits.pair_distance_bound >= 0.1


@pytest.mark.slow
def test_a_horizon_shorter_than_the_fastest_plan_says_how_long_it_takes():
    # 8.5 s is above the precheck's bound (7.23 s) and below the minimum-time plan
    # (9.881 s): the fixed solve fails within its 30 iterations (measured 4.6 s in all)
    # and the diagnosis gives the horizon and the top speed that have a plan.
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["time"]["horizon"] = 8.5
    result = planner.plan(validate_scenario(data))
    assert result.status == "solver_failed"
    assert result.solver["fastest"]["status"] == "verified"
    assert result.solver["fastest"]["duration"] == pytest.approx(9.881, rel=2e-3)
    assert result.solver["iterations"] <= 30
    assert result.diagnosis.startswith(
        "horizon: 8.5 s is shorter than the fastest plan found with max_speed = 8, a "
        "verified minimum-time plan of 9.88 s: time.horizon >= 9.89 s allows that plan "
        "slowed down, and max_speed >= 9.3 allows it sped up to 8.5 s (time-scaled: the "
        "same path, every speed scaled). The fixed horizon's solve: IPOPT status"
    )
    # 11 s, longer than that plan, verifies (the fixed solve, warm from it slowed down)
    data["time"]["horizon"] = 11.0
    slower = planner.plan(validate_scenario(data))
    assert slower.status == "verified", slower.diagnosis
    assert "slowed_down" not in slower.solver and slower.limits.peak_speed <= 8.0
    # 10 s, 1.2 % longer: the fixed solve broke the limit between its nodes on every
    # re-solve (measured 8.58 at the end), so the plan is the fastest one slowed down,
    # verified on its own and said to be no energy optimum
    data["time"]["horizon"] = 10.0
    tight = planner.plan(validate_scenario(data))
    assert tight.status == "verified", tight.diagnosis
    assert tight.duration == pytest.approx(10.0, rel=1e-12)
    slowed = tight.solver["slowed_down"]
    assert slowed["factor"] == pytest.approx(10.0 / slowed["from_duration"], rel=1e-12)
    assert slowed["fixed_solve"].startswith("the solved plan breaks the robots' limits")
    assert any("slowed down to the 10 s horizon" in w for w in tight.warnings)
    # every rate divided by the factor: peak speed 7.976 / 1.012, the energy likewise
    assert tight.limits.peak_speed == pytest.approx(7.976 / slowed["factor"], rel=2e-3)
    assert tight.cost["regularization"] == 0.0


@pytest.mark.slow
def test_a_speed_limit_that_does_not_bind_is_left_to_the_check_and_the_plan_is_the_same():
    # planner.speed_constraint: auto, at the bundled 15 s (more than twice the limit's
    # lower bound 7.23 s): the NLP without the 12 margins a node, the limit checked on
    # the plan. The same plan as with the limit in the NLP, which it does not bind.
    checked = planner.plan(load_scenario("paper-tunnel-bodies"))
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["planner"] = {"speed_constraint": "nlp"}
    in_nlp = planner.plan(validate_scenario(data))
    assert checked.status == in_nlp.status == "verified"
    assert checked.solver["speed_constraint"] == "check"
    assert in_nlp.solver["speed_constraint"] == "nlp"
    # measured 1770 against 3390 constraints
    assert checked.solver["n_constraints"] == 1770 and in_nlp.solver["n_constraints"] == 3390
    assert "speed_check_first" not in checked.solver
    # measured: energies equal to 6e-11, peak 7.617 in both
    energy = in_nlp.cost["kinetic_energy"]
    assert checked.cost["kinetic_energy"] == pytest.approx(energy, rel=1e-9)
    assert checked.limits.peak_speed == pytest.approx(in_nlp.limits.peak_speed, rel=1e-6)
    assert checked.limits.peak_speed <= 8.0


@pytest.mark.slow
def test_auto_puts_the_speed_limit_in_the_nlp_when_the_checked_plan_breaks_it(monkeypatch):
    import planner.solve as solve

    # With the threshold lowered to 1 x the lower bound (7.23 s), 12.5 s is planned with
    # the limit left to the check first: that plan peaks at 8.37 > 8 (measured), so it
    # is planned again with the limit in the NLP, and the first attempt is on record.
    monkeypatch.setattr(solve, "TIGHT_HORIZON_FACTOR", 1.0)
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["time"]["horizon"] = 12.5
    result = planner.plan(validate_scenario(data))
    assert result.status == "verified", result.diagnosis
    assert result.solver["speed_constraint"] == "nlp"
    first = result.solver["speed_check_first"]
    assert first["status"] == "verification_failed"
    assert first["peak_speed"] == pytest.approx(8.366, rel=1e-3)
    assert result.solver["iterations_total"] > first["iterations"] > 0
    assert result.limits.peak_speed <= 8.0  # measured 7.932
    # planner.speed_constraint: check does not fall back: the plan fails, saying why
    data["planner"] = {"speed_constraint": "check"}
    checked = planner.plan(validate_scenario(data))
    assert checked.status == "verification_failed"
    assert checked.solver["speed_constraint"] == "check"
    assert "faster than max_speed = 8" in checked.diagnosis
