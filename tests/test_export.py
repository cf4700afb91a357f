"""Tests of planner.export and ``swarmplan export``: csv, npz and Crazyswarm exports of a run."""

from __future__ import annotations

import json
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from controller import Ensemble, Failure, TrackingOptions, robot_velocities, track
from planner import export
from planner.cli import main
from planner.commands.simulate import _ensemble
from planner.output import OutputSet
from planner.scenario import ScenarioError


@dataclass(frozen=True)
class Curve:
    """A reference that turns, stretches and translates the group, with a kink at t = 1."""

    duration: float = 2.0

    def sample(self, t):
        # The speed of mu_x jumps from 1 to 2 at t = 1: a velocity jump of the robots.
        x, vx = (t, 1.0) if t < 1.0 else (1.0 + 2.0 * (t - 1.0), 2.0)
        a = np.array([x, 0.5 * np.sin(t), 0.3 * t, 2.0 + np.cos(t), 1.0 + 0.2 * t])
        a_dot = np.array([vx, 0.5 * np.cos(t), 0.3, -np.sin(t), 0.2])
        return a, a_dot


N = 12
START = np.random.default_rng(2).normal(size=(N, 2)) * [1.5, 1.0]


@pytest.fixture(scope="module")
def rollout():
    options = TrackingOptions(dt=0.01, record_robots=None, failures=(Failure(4, 0.5),))
    return track(Curve(), START, options)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, rollout):
    folder = tmp_path_factory.mktemp("export") / "run"
    with OutputSet(folder, "simulate") as out:
        ensemble = _ensemble(SimpleNamespace(name="curve"), rollout, START, out)
        ensemble.save(out.path / "ensemble.npz")
        out.commit()
    return folder


def _one_line_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    return err[0]


def test_csv_round_trips_the_simulated_robots(run_dir, rollout, tmp_path, capsys):
    path = tmp_path / "robots.csv"
    assert main(["export", str(run_dir), "--format", "csv", "--out", str(path)]) == 0
    assert capsys.readouterr().out.startswith(f"csv: {N} robots x {rollout.times.size} instants")
    assert path.read_text().splitlines()[0] == "t,robot,x,y,vx,vy"
    table = np.loadtxt(path, delimiter=",", skiprows=1).reshape(rollout.times.size, N, 6)
    assert np.array_equal(table[:, :, 1], np.broadcast_to(np.arange(N), (rollout.times.size, N)))
    np.testing.assert_allclose(table[:, 0, 0], rollout.times, rtol=0, atol=1e-12)
    # 12 significant digits: measured 4e-12 against the simulated positions.
    assert np.max(np.abs(table[:, :, 2:4] - rollout.positions)) < 1e-10
    k = 150  # after robot 4 failed: its velocity is zero, the others follow (41)
    alive = rollout.alive[k]
    u = robot_velocities(rollout.positions[k][alive], rollout.described[k], rollout.commanded[k])
    assert np.max(np.abs(table[k, alive, 4:6] - u)) < 1e-9
    assert np.all(table[k, ~alive, 4:6] == 0.0)


def test_npz_round_trips_positions_and_velocities(run_dir, rollout, tmp_path, capsys):
    path = tmp_path / "robots.npz"
    argv = ["export", str(run_dir), "--format", "npz", "--robots", "0,4-6", "--out", str(path)]
    assert main(argv) == 0
    data = np.load(path)
    assert data["robots"].tolist() == [0, 4, 5, 6]
    assert data["positions"].shape == data["velocities"].shape == (rollout.times.size, 4, 2)
    # Measured 1e-14: the ensemble reconstructs the simulator's robots to round-off.
    assert np.max(np.abs(data["positions"] - rollout.positions[:, [0, 4, 5, 6]])) < 1e-12
    assert np.array_equal(data["alive"], rollout.alive[:, [0, 4, 5, 6]])


def test_dt_grid_ends_at_the_final_time(run_dir, tmp_path):
    path = tmp_path / "grid.npz"
    result = export.export_run(run_dir, "npz", dt=0.3, robots=3, out=path)
    times = np.load(path)["times"]
    np.testing.assert_allclose(times, [0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.0], atol=1e-12)
    assert result.times == 8 and result.robots.tolist() == [0, 1, 2]


def test_csv_too_large_is_refused_with_its_size(run_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(export, "MAX_CSV_ROWS", 1000)
    path = tmp_path / "big.csv"
    line = _one_line_error(capsys, ["export", str(run_dir), "--format", "csv", "--out", str(path)])
    assert f"the csv would have 201 instants x {N} robots = 2.41e+03 rows" in line
    assert "choose at most 4 robots with --robots" in line
    assert not path.exists()
    assert (
        main(["export", str(run_dir), "--format", "csv", "--robots", "4", "--out", str(path)]) == 0
    )
    assert len(path.read_text().splitlines()) == 1 + 201 * 4


def _read_uav_trajectory(path):
    """A reader of Crazyswarm's uav_trajectory csv written for the test: pieces by rows."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(33), ndmin=2)
    return data[:, 0], data[:, 1:9], data[:, 9:17], data[:, 17:25], data[:, 25:33]


def _evaluate_piece_rows(durations, coeffs, t):
    starts = np.concatenate(([0.0], np.cumsum(durations)[:-1]))
    j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, durations.size - 1)
    tau = t - starts[j]
    return np.polynomial.polynomial.polyval(tau, coeffs[j].T, tensor=False)


def test_crazyswarm_pieces_evaluate_to_the_trajectory_within_tolerance(run_dir, tmp_path, capsys):
    out = tmp_path / "cf"
    tolerance = 1e-4
    argv = ["export", str(run_dir), "--format", "crazyswarm", "--out", str(out)]
    assert main([*argv, "--tolerance", str(tolerance), "--altitude", "0.7"]) == 0
    assert "largest fitting error" in capsys.readouterr().out
    fit = json.loads((out / "fit.json").read_text())
    assert fit["tolerance"] == tolerance and len(fit["robots"]) == N
    ensemble = Ensemble.load(run_dir / "ensemble.npz")
    # Checked here at times the export never looked at.
    t = np.sort(np.random.default_rng(0).uniform(0.0, ensemble.duration, 3000))
    at = ensemble.at(t)
    worst = 0.0
    for record in fit["robots"]:
        durations, px, py, pz, pyaw = _read_uav_trajectory(out / record["file"])
        assert durations.size == record["pieces"]
        assert durations.sum() == pytest.approx(ensemble.duration, abs=1e-9)
        assert np.all(pz[:, 0] == 0.7) and np.all(pz[:, 1:] == 0) and np.all(pyaw == 0)
        xy = np.stack(
            (_evaluate_piece_rows(durations, px, t), _evaluate_piece_rows(durations, py, t)), -1
        )
        error = np.max(np.linalg.norm(xy - at.position(record["robot"]), axis=-1))
        assert error <= tolerance
        assert record["max_error"] <= tolerance
        worst = max(worst, error)
        # The pieces join continuously (the values of consecutive pieces agree).
        ends = np.polynomial.polynomial.polyval(durations[:-1], px[:-1].T, tensor=False)
        assert np.max(np.abs(ends - px[1:, 0]), initial=0.0) < 1e-9
    assert worst > tolerance / 100  # the check is not trivially met


def test_crazyswarm_refuses_an_unreachable_tolerance(run_dir, tmp_path, capsys):
    out = tmp_path / "cf"
    line = _one_line_error(
        capsys,
        [
            "export",
            str(run_dir),
            "--format",
            "crazyswarm",
            "--out",
            str(out),
            "--tolerance",
            "1e-14",
        ],
    )
    assert line.startswith("swarmplan: --tolerance: robot ") and "raise --tolerance" in line
    assert not out.exists()


def test_run_without_exact_ensemble_says_why(tmp_path, capsys):
    # Actuation noise: the robots do not follow one affine map; the run writes no
    # ensemble.npz and says why, and export repeats it.
    noisy = track(Curve(), START, TrackingOptions(dt=0.01, actuation_noise=0.01))
    folder = tmp_path / "noisy"
    with OutputSet(folder, "simulate") as out:
        assert _ensemble(SimpleNamespace(name="curve"), noisy, START, out) is None
        (out.path / "report.json").write_text("{}")
        out.commit()
    assert (
        "no ensemble.npz: 200 of 200 steps moved each robot by its own step"
        in capsys.readouterr().err
    )
    line = _one_line_error(capsys, ["export", str(folder), "--format", "csv"])
    assert "has no ensemble.npz: 200 of 200 steps moved each robot by its own step" in line
    assert "not by one affine map of the group" in line


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--format", "svg"], "--format: expected one of csv, crazyswarm, npz, got 'svg'"),
        ([], "--format: expected one of csv, crazyswarm, npz, got None"),
        (["--format", "csv", "--robots", "13"], "--robots: expected a count from 1 to 12"),
        (["--format", "csv", "--robots", "3,x"], "--robots: expected a count K or robot ids"),
        (["--format", "csv", "--robots", "2-40"], "--robots: expected ids from 0 to 11"),
        (["--format", "csv", "--dt", "0"], "--dt: expected a time step > 0 s, got 0.0"),
        (["--format", "csv", "--dt", "fast"], "--dt: expected a number, got 'fast'"),
        (["--format", "crazyswarm", "--tolerance", "-1"], "--tolerance: expected a positive"),
    ],
)
def test_cli_errors_are_one_line(run_dir, capsys, extra, message):
    assert message in _one_line_error(capsys, ["export", str(run_dir), *extra])


def test_missing_or_changed_run_folder_is_refused(run_dir, tmp_path, capsys):
    line = _one_line_error(capsys, ["export", str(tmp_path / "nope"), "--format", "csv"])
    assert "RUN_DIR: expected the folder of a 'swarmplan run' or 'simulate'" in line
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("ensemble.npz", "manifest.json"):
        (copy / name).write_bytes((run_dir / name).read_bytes())
    with open(copy / "ensemble.npz", "r+b") as fh:
        fh.seek(-200, 2)
        fh.write(b"\0" * 8)
    line = _one_line_error(capsys, ["export", str(copy), "--format", "csv"])
    assert "differs from the sha256 in its manifest.json" in line


def test_parse_robots():
    assert export.parse_robots(None, 4).tolist() == [0, 1, 2, 3]
    assert export.parse_robots("2", 4).tolist() == [0, 1]
    assert export.parse_robots("3,0-1,1", 4).tolist() == [0, 1, 3]
    with pytest.raises(ScenarioError, match="--robots: expected ids from 0 to 3"):
        export.parse_robots("5-6", 4)
