"""End-to-end tests of ``swarmplan run`` and ``swarmplan simulate`` on bundled scenarios."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from controller import Ensemble
from planner.cli import main
from planner.scenario import bundled_scenarios

OUTPUTS = (
    "tracking.csv",
    "robots.npz",
    "ensemble.npz",
    "report.json",
    "tracking.png",
    "robots.png",
)


def _report(out):
    return json.loads((out / "report.json").read_text())


@pytest.fixture(scope="module")
def rectangle_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rect") / "out"
    code = main(["run", "paper-tunnel-rectangle", "--out", str(out), "--quiet"])
    return code, out


def test_run_rectangle_keeps_the_promise(rectangle_run):
    # [BK04] Fig. 3: N = 10 with the spanning rectangle (21), a hard bound.
    code, out = rectangle_run
    assert code == 0
    for name in (*OUTPUTS, "plan.json", "plan.csv", "plan.png"):
        assert (out / name).is_file(), name
    assert not (out / "animation.gif").exists()
    report = _report(out)
    assert report["n_robots"] == 10 and report["region"] == "rectangle"
    assert report["robots_left_free_space"] == 0
    assert report["robots_left_region"] == 0
    assert report["promise_kept"] is True
    assert report["checked"]["robots_per_instant"] == [10, 10]
    # Measured 2.3e-6 (theta; mu below 1e-13) since the regulariser continues to 1e-7
    # (6.8e-7 before, with its sharper accelerations smoothed): (43) follows the plan.
    assert max(report["max_tracking_error"].values()) < 3e-6
    robots = np.load(out / "robots.npz")
    assert robots["positions"].shape[1:] == (10, 2)
    assert not robots["left_free_space"].any()
    table = np.loadtxt(out / "tracking.csv", delimiter=",", skiprows=1)
    assert table.shape[1] == 17 and np.all(np.isfinite(table))
    # ensemble.npz: every robot at every step from d(t), A(t) and the starts (Remark 6),
    # equal to the robots the simulator moved (measured 5.1e-13: 1000 steps, |q| ~ 50).
    ensemble = Ensemble.load(out / "ensemble.npz")
    q = ensemble.position(robots["recorded_robots"], robots["record_times"])
    assert np.max(np.abs(q - robots["positions"])) < 1e-12
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["ensemble_error"] == ensemble.reconstruction_error < 1e-12


def test_simulate_a_saved_plan_reproduces_the_run(rectangle_run, tmp_path, capsys):
    _, out = rectangle_run
    again = tmp_path / "again"
    code = main(
        [
            "simulate",
            "paper-tunnel-rectangle",
            "--plan",
            str(out / "plan.json"),
            "--out",
            str(again),
        ]
    )
    assert code == 0
    line = capsys.readouterr().out.strip().splitlines()
    assert len(line) == 1 and "promise kept" in line[0]
    a, b = _report(out), _report(again)
    assert a["max_tracking_error"] == pytest.approx(b["max_tracking_error"], rel=1e-9)
    assert b["robots_left_free_space"] == 0


def test_simulate_refuses_a_missing_or_foreign_plan(rectangle_run, tmp_path, capsys):
    _, out = rectangle_run
    code = main(
        [
            "simulate",
            "paper-tunnel-rectangle",
            "--plan",
            str(tmp_path / "nope.json"),
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--plan: expected a plan.json file" in err[0]
    code = main(
        [
            "simulate",
            "paper-tunnel-ellipse",
            "--plan",
            str(out / "plan.json"),
            "--out",
            str(tmp_path / "y"),
        ]
    )
    err = capsys.readouterr().err
    assert (
        code == 2 and "--plan: the plan was made for robots.count = 10, the scenario has 100" in err
    )
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_run_ellipse_fractions_against_one_minus_p(tmp_path, capsys):
    # [BK04] Fig. 2: N = 100, p = 0.99.
    out = tmp_path / "ell"
    code = main(["run", "paper-tunnel-ellipse", "--out", str(out), "--animate"])
    line = capsys.readouterr().out.strip().splitlines()
    # The plan's limits line (issue 10: how far the group was compressed), the plan's
    # line (status, cost, duration), then the simulation's.
    assert len(line) == 3
    assert line[0].startswith("paper-tunnel-ellipse: limits: compressed to")
    assert line[1].startswith("paper-tunnel-ellipse: verified, cost ")
    assert " duration 10 s, " in line[1] and "promise kept" in line[2]
    report = _report(out)
    p, n = 0.99, 100
    assert report["probability"] == p and report["n_robots"] == n
    allowed = 1 - p + 3 * (p * (1 - p) / n) ** 0.5
    assert report["allowed_fraction"] == pytest.approx(allowed)
    assert report["fraction_left_free_space"] <= allowed
    assert code == (0 if report["promise_kept"] else 1) and code == 0
    # Both fractions are reported; the whole-run one is at least the worst instant's.
    assert report["fraction_left_region"] >= report["max_instant_fraction_outside_region"]
    assert (out / "animation.gif").stat().st_size > 0


def test_run_with_an_infeasible_plan_exits_1_and_simulates_nothing(tmp_path, capsys):
    out = tmp_path / "bad"
    code = main(["run", "radius-too-large", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 1
    assert "nothing simulated" in captured.out
    assert (out / "plan.json").is_file()
    assert not (out / "report.json").exists()


def test_failure_in_the_scenario_is_applied_and_reported(tmp_path):
    source = yaml.safe_load(bundled_scenarios()["paper-tunnel-rectangle"].read_text())
    source["simulation"] = {"failures": [{"robot": 3, "time": 2.0}], "settle_time": 1.0}
    path = tmp_path / "fail.yaml"
    path.write_text(yaml.safe_dump(source))
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    report = _report(out)
    assert report["failures"] == [{"robot": 3, "time": 2.0}]
    # The broken robot stays behind, in the left room; the 9 others finish the task and
    # the spanning rectangle (21) of the living robots keeps them in free space: exit 0.
    assert code == 0 and report["promise_kept"] is True
    assert report["robots_left_free_space"] == 0
    # Measured 5.1e-6 (theta; mu 2e-9).
    assert max(report["final_error"].values()) < 1e-5


@pytest.mark.slow
def test_hundred_thousand_robots_run_completes(tmp_path):
    source = yaml.safe_load(bundled_scenarios()["paper-tunnel-ellipse"].read_text())
    source["robots"]["count"] = 100_000
    source["name"] = "tunnel-1e5"
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(source))
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    report = _report(out)
    assert report["n_robots"] == 100_000
    assert report["checked"]["robots_per_instant"] == [100_000, 100_000]
    assert report["checked"]["instants"] >= 2
    assert code == (0 if report["promise_kept"] else 1)
    assert report["fraction_left_free_space"] <= report["allowed_fraction"]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_run_every_bundled_scenario(name, tmp_path, capsys):
    # The main job on every bundled scenario: a verified plan is tracked and reported,
    # the spanning rectangle (21) keeps every robot in free space, an infeasible plan
    # exits 1 with nothing simulated.
    from test_scenarios_smoke import EXPECTED_INFEASIBLE

    out = tmp_path / name
    code = main(["run", name, "--out", str(out), "--quiet"])
    capsys.readouterr()
    if name in EXPECTED_INFEASIBLE:
        assert code == 1
        assert not (out / "report.json").exists()
        return
    assert code == 0
    report = _report(out)
    # ensemble.npz when the run was one affine map or of unicycles (their poses and
    # held (v, omega) at every step); else the manifest says why (e.g. a run of the
    # replanning loop, issue 14, whose disturbances move robots outside law (41)).
    listed = "ensemble.npz" in report["swarmplan_outputs"]
    assert listed or report["integrator"] != "unicycle-arc"
    for output in (*OUTPUTS, "plan.csv", "plan.json", "plan.png"):
        assert (out / output).is_file() or (output == "ensemble.npz" and not listed), output
    if not listed:
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["ensemble_missing"].startswith("no ensemble.npz: ")
        # Not one affine map: another integrator, or disturbances in the replanning loop.
        assert (
            report["integrator"] != "exact-affine" or "disturbances" in manifest["ensemble_missing"]
        )
    assert report["plan_status"] == "verified" and report["promise_kept"]
    if report["region"] == "rectangle":
        assert report["robots_left_free_space"] == 0
    assert all(np.isfinite(v) for v in report["max_tracking_error"].values())


@pytest.mark.slow
def test_simulate_reports_whether_the_plan_digest_matches(tmp_path, capsys):
    # A plan of paper-tunnel-rectangle, tracked with its own scenario (digest equal) and
    # with a copy that differs only in the cost weight, which simulate does not compare
    # (digest different: a warning line, and report.json says so).
    source = bundled_scenarios()["paper-tunnel-rectangle"]
    out = tmp_path / "out"
    assert main(["plan", str(source), "--out", str(out), "--no-plots", "-q"]) == 0
    plan_json = str(out / "plan.json")
    same = tmp_path / "same"
    assert main(["simulate", str(source), "--plan", plan_json, "--out", str(same),
                 "--no-plots", "-q"]) == 0  # fmt: skip
    assert _report(same)["plan_problem_digest_matches"] is True
    data = yaml.safe_load(source.read_text())
    data["objective"] = {"energy": 2.0, "time": 0.0}
    other = tmp_path / "weights.yaml"
    other.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    moved = tmp_path / "moved"
    assert main(["simulate", str(other), "--plan", plan_json, "--out", str(moved),
                 "--no-plots", "-q"]) == 0  # fmt: skip
    assert _report(moved)["plan_problem_digest_matches"] is False
    assert "the digest of the plan's problem differs" in capsys.readouterr().err


@pytest.mark.slow
def test_simulate_refuses_a_plan_that_breaks_the_scenarios_speed_limit(tmp_path, capsys):
    # A plan of paper-tunnel-rectangle (no speed limit; measured peak 13.3) simulated with
    # a copy that sets robots.max_speed 4: the plan is re-verified against the
    # scenario's limits before any robot moves, and refused in one line (exit 2).
    source = bundled_scenarios()["paper-tunnel-rectangle"]
    out = tmp_path / "out"
    assert main(["plan", str(source), "--out", str(out), "--no-plots", "-q"]) == 0
    data = yaml.safe_load(source.read_text())
    data["robots"]["max_speed"] = 4.0
    slower = tmp_path / "slower.yaml"
    slower.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    code = main(["simulate", str(slower), "--plan", str(out / "plan.json"), "--out",
                 str(tmp_path / "run"), "--no-plots", "-q"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    limits = "--plan: the robots' limits, checked against the scenario's: a robot may move at"
    assert limits in err[0]
    assert "faster than max_speed = 4" in err[0]
    assert not (tmp_path / "run").exists()


def test_docs_outputs_names_every_key_column_and_array(rectangle_run):
    # docs/outputs.md documents every output: each file name, each top-level key of the
    # JSON files, each column of the CSV files and each array of the npz files that a
    # run writes appears there as `name`.
    from pathlib import Path

    from planner.output import KNOWN_OUTPUTS

    _, out = rectangle_run
    doc = (Path(__file__).parents[1] / "docs" / "outputs.md").read_text()
    names = set(KNOWN_OUTPUTS)
    for name in ("plan.json", "report.json", "manifest.json"):
        names |= set(json.loads((out / name).read_text()))
    for name in ("plan.csv", "tracking.csv"):
        header = (out / name).read_text().splitlines()[0].split(",")
        names |= {
            "<name>" + c[c.rindex("_") :] if c.endswith(("_ref", "_err")) else c for c in header
        }
    for name in ("robots.npz", "ensemble.npz"):
        names |= set(np.load(out / name).files)
    missing = sorted(n for n in names if f"`{n}`" not in doc)
    assert not missing, f"docs/outputs.md does not mention {missing}"
