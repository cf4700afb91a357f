"""``swarmplan plan``: one test per exit code, and what is (not) written for each.

Exit 0: a verified plan, with plan.csv, plan.json and plan.png. Exit 1: infeasible or a
solver failure: plan.json with the status and diagnosis, no plan.csv (a stale one is
removed). Exit 2: bad input: one line on stderr, no traceback, nothing written.
"""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.cli import main
from planner.output import atomic_output
from planner.plan_result import Plan

REPO = Path(__file__).resolve().parent.parent
CSV_HEADER = ["t", "mu_x", "mu_y", "theta", "s1", "s2", "dmu_x", "dmu_y", "dtheta", "ds1", "ds2"]


def _bad_scenario(tmp_path: Path) -> Path:
    doc = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())
    doc["robots"]["count"] = -5
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_exit_2_bad_input_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out" / "run"
    code = main(["plan", str(_bad_scenario(tmp_path)), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err == "swarmplan: robots.count: expected an integer >= 3, got -5\n"
    assert captured.out == ""
    assert not (tmp_path / "out").exists()


def test_exit_2_unknown_scenario_name(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(["plan", "paper-tunel-ellipse", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("swarmplan: paper-tunel-ellipse: no such file")
    assert "did you mean 'paper-tunnel-ellipse'?" in err
    assert err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_exit_2_subprocess_has_no_traceback(tmp_path: Path) -> None:
    """The console entry point as a user runs it: one line on stderr, status 2."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    bad = tmp_path / "broken.yaml"
    bad.write_text("robots: [1, 2\n")
    run = subprocess.run(
        [sys.executable, "-m", "planner.cli", "plan", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert run.stderr.startswith(f"swarmplan: {bad}: not valid YAML at line 2")
    assert run.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_usage_errors_and_version(capsys: pytest.CaptureFixture) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("swarmplan 0.1.0")
    assert main(["plan"]) == 2  # argparse: missing scenario
    assert main([]) == 2
    assert main(["list"]) == 0
    assert "paper-tunnel-ellipse" in capsys.readouterr().out.split()


def test_every_subcommand_is_registered(capsys: pytest.CaptureFixture) -> None:
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in ("plan", "corridor", "simulate", "run", "figures", "list", "schema"):
        assert re.search(rf"^\s+{name}\s", text, re.MULTILINE), f"{name} missing from --help"


def test_schema_subcommand_prints_the_shipped_schema(capsys: pytest.CaptureFixture) -> None:
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == (REPO / "planner" / "scenario.schema.json").read_text()


def test_atomic_output_replaces_the_whole_set_and_keeps_it_on_error(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with atomic_output(out) as staging:
        (staging / "plan.csv").write_text("old csv")
        (staging / "plan.json").write_text("old json")
    (out / "notes.txt").write_text("not ours")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(RuntimeError), atomic_output(out) as staging:
        (staging / "plan.json").write_text("half-written")
        raise RuntimeError("boom")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    with atomic_output(out) as staging:
        (staging / "plan.json").write_text("new json")
    # The old set goes whole (plan.csv is not in the new one); a foreign file stays.
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "notes.txt", "plan.json"]
    assert (out / "plan.json").read_text() == "new json"
    assert (out / "notes.txt").read_text() == "not ours"
    manifest = json.loads((out / "manifest.json").read_text())
    assert [f["name"] for f in manifest["files"]] == ["notes.txt", "plan.json"]
    assert manifest["files"][1]["bytes"] == len("new json")
    # Besides the folder, only its lock file (no temporary folder is left).
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.lock", "run"]


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.slow
def test_exit_0_verified_plan_writes_all_three(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "tunnel"
    code = main(["plan", "paper-tunnel-ellipse", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    limits, line = captured.out.strip().splitlines()  # the limits line (issue 10), the summary
    assert limits.startswith("paper-tunnel-ellipse: limits: compressed to ")
    assert line.startswith("paper-tunnel-ellipse: verified, cost ")
    assert "duration 10 s" in line and "wall " in line
    names = ["manifest.json", "plan.csv", "plan.json", "plan.png"]
    assert sorted(p.name for p in out.iterdir()) == names
    manifest = json.loads((out / "manifest.json").read_text())
    assert [f["name"] for f in manifest["files"]] == names[1:]
    header, rows = _read_csv(out / "plan.csv")
    assert header == CSV_HEADER
    assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(10.0)
    data = json.loads((out / "plan.json").read_text())
    assert data["status"] == "verified" and data["scenario"] == "paper-tunnel-ellipse"
    assert data["run_id"] == manifest["run_id"] and manifest["command"] == "plan"
    assert data["wall_time"] > 0
    # The CSV's goal end state: [BK04] Fig. 2 ends at mu = [50, 23], s1 = s2 = 20.
    np.testing.assert_allclose(rows[-1, 1:3], [50.0, 23.0], atol=1e-5)
    np.testing.assert_allclose(sorted(rows[-1, 4:6]), [20.0, 20.0], rtol=1e-5)
    assert (out / "plan.png").stat().st_size > 10_000
    # plan.json rebuilds the very polynomials the CSV was sampled from.
    rebuilt = Plan.from_json(out / "plan.json")
    a, a_dot = rebuilt.sample(rows[:, 0])
    np.testing.assert_allclose(np.column_stack([a, a_dot]), rows[:, 1:], rtol=1e-12, atol=1e-9)


def test_exit_2_out_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    target = tmp_path / "taken"
    target.write_text("a file, not a folder")
    code = main(["plan", "paper-tunnel-ellipse", "--out", str(target)])
    assert code == 2
    assert (
        capsys.readouterr().err == f"swarmplan: --out: expected a folder, got the file {target}\n"
    )
    assert target.read_text() == "a file, not a folder"


@pytest.mark.slow
def test_exit_1_infeasible_removes_stale_csv(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "fail"
    out.mkdir()
    (out / "plan.csv").write_text("stale from an earlier run\n")
    (out / "notes.txt").write_text("not ours")
    code = main(["plan", "radius-too-large", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 1
    assert captured.out.startswith("radius-too-large: infeasible")
    assert captured.err.startswith("swarmplan: radius-too-large: infeasible [too_narrow]: ")
    assert "world.corridor[1]" in captured.err
    assert not (out / "plan.csv").exists()
    assert (out / "notes.txt").read_text() == "not ours"
    data = json.loads((out / "plan.json").read_text())
    assert data["status"] == "infeasible" and data["success"] is False
    assert data["diagnosis_kind"] == "too_narrow"
    assert "world.corridor[1]" in data["diagnosis"]
    assert (out / "plan.png").exists()


def test_quiet_prints_nothing_on_stdout(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(["plan", str(_bad_scenario(tmp_path)), "--quiet"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "" and captured.err.startswith("swarmplan: robots.count")
