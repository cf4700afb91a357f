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
@pytest.mark.xfail(
    strict=True,
    reason="minimum time with a speed limit in the NLP (issue 10 section 4) is not solved "
    "yet: IPOPT runs to its iteration limit with the speed limit binding (1223 iterations, "
    "441 s measured), so the test stops it at planner.time_limit",
)
def test_paper_tunnel_bodies_is_faster_with_a_time_objective():
    # The same robots with time.horizon: free and objective: {energy: 0, time: 1}.
    data = yaml.safe_load(bundled_scenarios()["paper-tunnel-bodies"].read_text())
    data["time"]["horizon"] = "free"
    data["objective"] = {"energy": 0.0, "time": 1.0}
    # The energy plan takes about 2 s; 30 s bounds what a failing solve costs the suite.
    data.setdefault("planner", {})["time_limit"] = 30.0
    energy = planner.plan(load_scenario("paper-tunnel-bodies"))
    fastest = planner.plan(validate_scenario(data))
    assert energy.success and energy.duration == pytest.approx(15.0, rel=1e-12)
    assert fastest.status == "verified", fastest.diagnosis
    assert fastest.duration < energy.duration
    # a minimum-time plan is bounded by the speed limit alone: it is active on it
    assert fastest.limits.peak_speed == pytest.approx(8.0, rel=1e-3)
    assert fastest.limits.pair_distance_bound >= 0.1
