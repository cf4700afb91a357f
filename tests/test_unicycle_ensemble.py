"""Tests of controller.UnicycleEnsemble: every unicycle of a run at any time, exactly.

The simulator holds each unicycle's (v, omega) over a step and moves it along the exact
arc (controller.advance_poses); the record keeps every pose at every step and the
commands held, and rebuilds any instant by the same arc. Law (41) of [BK04] drives the
control points; x, y are the bodies' centres.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from controller import (
    Failure,
    TrackingOptions,
    Unicycle,
    UnicycleEnsemble,
    exact_ensemble,
    load_ensemble,
    simulate,
    stabilizing_policy,
    track,
)
from controller.ensemble import NoExactRecordError
from controller.laws import Gains
from controller.unicycle_ensemble import MAX_RECORD_NUMBERS, record_size_refusal
from planner.cli import main
from planner.commands.simulate import _ensemble
from planner.output import OutputSet


@dataclass(frozen=True)
class Curve:
    """A reference that turns, stretches and translates the group."""

    duration: float = 2.0

    def sample(self, t):
        a = np.array([t, 0.5 * np.sin(t), 0.3 * t, 2.0 + np.cos(t), 1.0 + 0.2 * t])
        a_dot = np.array([1.0, 0.5 * np.cos(t), 0.3, -np.sin(t), 0.2])
        return a, a_dot


N = 12
_rng = np.random.default_rng(0)
START = np.column_stack(
    (_rng.normal(size=(N, 2)) * [1.5, 1.0], _rng.uniform(-np.pi, np.pi, size=N))
)
# Limits the law's commands reach (v and omega clipped on some steps): still held.
UNICYCLE = Unicycle(0.2, max_speed=3.0, max_turn_rate=8.0)
FAILED, FAIL_TIME = 4, 0.5
OPTIONS = TrackingOptions(dt=0.01, record_robots=None, failures=(Failure(FAILED, FAIL_TIME),))
ALL = np.arange(N)


@pytest.fixture(scope="module")
def rollout():
    return track(Curve(), START, OPTIONS, dynamics=UNICYCLE, record_steps=True)


@pytest.fixture(scope="module")
def ensemble(rollout):
    return exact_ensemble(rollout, START)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, rollout):
    folder = tmp_path_factory.mktemp("unicycle") / "run"
    with OutputSet(folder, "simulate") as out:
        record = _ensemble(SimpleNamespace(name="curve"), rollout, START, out)
        record.save(out.path / "ensemble.npz")
        out.commit()
    return folder


def test_poses_at_every_step_are_the_simulated_ones(rollout, ensemble):
    # The clip bites (v, omega held at their limits on some steps) and one robot fails.
    assert rollout.saturated_steps > 0 and isinstance(ensemble, UnicycleEnsemble)
    t = rollout.times
    assert np.array_equal(ensemble.position(ALL, t), rollout.step_poses[..., :2])
    assert np.array_equal(ensemble.heading(ALL, t), rollout.step_poses[..., 2])
    # The recorded robots of robots.npz (body centres and headings) at every record time.
    recorded, times = rollout.recorded_robots, rollout.record_times
    assert np.array_equal(ensemble.position(recorded, times), rollout.positions)
    assert np.array_equal(ensemble.heading(recorded, times), rollout.headings)
    # Each step's arc ends where the simulator's next pose is: measured 8.9e-16.
    assert ensemble.reconstruction_error < 2e-15


def test_between_steps_the_robots_follow_the_closed_form_arc(rollout, ensemble):
    # x(tau) = x0 + (v / omega) (sin(phi0 + omega tau) - sin phi0), y likewise, an
    # independent formula of the arc at the held (v, omega). Measured 7.2e-14 (x) and
    # 6.5e-13 (y): the formula's own cancellation where omega is small.
    t = rollout.times
    tau = 0.37 * np.diff(t)
    poses = ensemble.at(t[:-1] + tau).poses(ALL)
    start, held = rollout.step_poses[:-1], rollout.step_commands[:-1]
    v, omega, phi0 = held[..., 0], held[..., 1], start[..., 2]
    turning = omega != 0.0  # all but the failed robot after its failure (v = omega = 0)
    assert np.count_nonzero(~turning) == np.count_nonzero(rollout.times[:-1] >= FAIL_TIME)
    phi = phi0 + omega * tau[:, None]
    radius = np.divide(v, omega, out=np.zeros_like(v), where=turning)
    x = start[..., 0] + radius * (np.sin(phi) - np.sin(phi0))
    y = start[..., 1] - radius * (np.cos(phi) - np.cos(phi0))
    assert np.max(np.abs(poses[..., 0] - x)) < 1e-12
    assert np.max(np.abs(poses[..., 1] - y)) < 1e-12
    assert np.max(np.abs(poses[..., 2] - phi)) < 2e-15  # measured 4.4e-16


def test_velocity_is_the_held_command_along_the_heading(rollout, ensemble):
    t = rollout.times
    mid = t[:-1] + 0.5 * np.diff(t)
    at = ensemble.at(mid)
    v, omega = at.commands(ALL)
    assert np.array_equal(v, rollout.step_commands[:-1, :, 0])
    assert np.array_equal(omega, rollout.step_commands[:-1, :, 1])
    phi = at.heading(ALL)
    expected = np.stack((v * np.cos(phi), v * np.sin(phi)), axis=-1)
    assert np.array_equal(at.velocity(ALL), expected)
    # ... and the derivative of the positions: central differences, measured 3.2e-10.
    eps = 1e-6
    diff = (ensemble.position(ALL, mid + eps) - ensemble.position(ALL, mid - eps)) / (2 * eps)
    assert np.max(np.abs(diff - at.velocity(ALL))) < 1e-9
    # At t_k the command issued at t_k; at t_final the end of the last step.
    assert np.array_equal(ensemble.at(t[:-1]).commands(ALL)[0], v)
    assert np.array_equal(ensemble.at(t[-1]).commands(ALL)[0], v[-1:])


def test_a_failed_robot_stands_still(rollout, ensemble):
    t = np.array([FAIL_TIME - 0.05, FAIL_TIME, 1.3, ensemble.duration])
    q = ensemble.position(FAILED, t)
    assert np.array_equal(q[1], q[2]) and np.array_equal(q[1], q[3])
    assert not np.array_equal(q[0], q[1])
    assert np.all(ensemble.velocity(FAILED, t[1:]) == 0.0)
    assert ensemble.alive([FAILED], t).ravel().tolist() == [True, False, False, False]
    assert np.array_equal(q[3], rollout.final_positions[FAILED])


def test_save_load_round_trip_is_bitwise(tmp_path, ensemble):
    path = tmp_path / "ensemble.npz"
    ensemble.save(path)
    back = load_ensemble(path)
    assert isinstance(back, UnicycleEnsemble)
    for name, value in ensemble.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], value)
    t = np.linspace(0.0, ensemble.duration, 33)
    assert np.array_equal(back.position([0, 7], t), ensemble.position([0, 7], t))
    arrays = ensemble.arrays()
    del arrays["turn_rates"]
    np.savez(tmp_path / "partial.npz", **arrays)
    with pytest.raises(ValueError, match="missing turn_rates"):
        load_ensemble(tmp_path / "partial.npz")


def test_runs_without_a_record_say_why():
    policy = stabilizing_policy(np.array([0.0, 0.0, 0.0, 2.0, 1.0]), Gains())
    points = simulate(START[:, :2], policy, 0.1, dt=0.01)
    with pytest.raises(ValueError, match="record_steps: expected only for unicycles"):
        simulate(START[:, :2], policy, 0.1, dt=0.01, record_steps=True)
    unrecorded = track(Curve(), START, OPTIONS, dynamics=UNICYCLE)
    assert unrecorded.step_poses is None
    with pytest.raises(NoExactRecordError, match="kept no per-step record"):
        exact_ensemble(unrecorded, START)
    with pytest.raises(NoExactRecordError, match="expected a run of unicycles"):
        UnicycleEnsemble.from_simulation(points)


def test_the_record_is_capped_and_the_manifest_says_why(tmp_path, capsys, monkeypatch):
    # 5 numbers per robot and observation: 12 robots x 201 observations fit; 10^6
    # robots x 1001 do not (the cap is stated in numbers and MB).
    assert record_size_refusal(N, 201) is None
    why = record_size_refusal(1_000_000, 1001)
    assert why.startswith("the exact record of 1000000 unicycles over 1001 observations")
    assert f"above the cap of {MAX_RECORD_NUMBERS:.3g} (400 MB)" in why
    # A run the cap refused keeps no record; the manifest and export repeat why.
    monkeypatch.setattr("controller.unicycle_ensemble.MAX_RECORD_NUMBERS", 1000)
    unrecorded = track(Curve(), START, OPTIONS, dynamics=UNICYCLE)
    folder = tmp_path / "capped"
    with OutputSet(folder, "simulate") as out:
        assert _ensemble(SimpleNamespace(name="curve"), unrecorded, START, out) is None
        (out.path / "report.json").write_text("{}")
        out.commit()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["ensemble_missing"].startswith(
        "no ensemble.npz: the exact record of 12 unicycles over 201 observations"
    )
    assert "above the cap of 1e+03" in manifest["ensemble_missing"]
    capsys.readouterr()
    assert main(["export", str(folder), "--format", "csv"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unicycles over 201 observations" in err[0]


def test_csv_has_heading_v_omega_of_the_bodies(run_dir, ensemble, tmp_path, capsys):
    out = tmp_path / "robots.csv"
    assert main(["export", str(run_dir), "--format", "csv", "--out", str(out), "-q"]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,robot,x,y,vx,vy,heading,v,omega"
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    t = ensemble.times
    assert table.shape == (t.size * N, 9)
    rows = table.reshape(t.size, N, 9)
    at = ensemble.at(t)
    v, omega = at.commands(ALL)
    for column, value in (
        (slice(2, 4), at.position(ALL)),
        (slice(4, 6), at.velocity(ALL)),
        (6, at.heading(ALL)),
        (7, v),
        (8, omega),
    ):
        assert np.allclose(rows[..., column], value, rtol=1e-11, atol=1e-11)


def test_npz_adds_headings_and_crazyswarm_fits_the_body_centres(run_dir, ensemble, tmp_path):
    out = tmp_path / "robots.npz"
    assert main(["export", str(run_dir), "--format", "npz", "--out", str(out), "-q"]) == 0
    data = np.load(out)
    at = ensemble.at(data["times"])
    assert np.array_equal(data["positions"], at.position(ALL))
    assert np.array_equal(data["headings"], at.heading(ALL))
    assert np.array_equal(data["forward_speeds"], at.commands(ALL)[0])
    assert np.array_equal(data["turn_rates"], at.commands(ALL)[1])
    folder = tmp_path / "cf"
    argv = ["export", str(run_dir), "--format", "crazyswarm", "--robots", "3", "--out", str(folder)]
    assert main([*argv, "-q"]) == 0
    fit = json.loads((folder / "fit.json").read_text())
    assert fit["dynamics"] == "unicycle" and "body centre" in fit["fitted"]
    assert max(r["max_error"] for r in fit["robots"]) <= fit["tolerance"]
    # The first piece starts at the body's centre, not at its control point.
    first = np.loadtxt(folder / "robot_00.csv", delimiter=",", skiprows=1)[0]
    assert np.allclose([first[1], first[9]], START[0, :2], atol=1e-9)
