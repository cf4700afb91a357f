"""Replanning in the loop (issue 14): scenario keys, disturbances, map changes, the loop.

The bundled scenarios ``paper-tunnel-push`` ([BK04] Fig. 2's tunnel, a fifth of the
robots knocked 5 units sideways at the mouth) and ``auto-gap-closes`` (an obstacle
closes the straight gap mid-run) run with and without replanning on the same seed;
the Remark 8 failures with the spanning rectangle (21) check that the replanned
rectangle uses the new N. Tolerances sit just above what was measured.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

from controller import region_of
from controller.state import MU, S
from planner import transcription as transcription_module
from planner.cli import main
from planner.plan_result import Plan
from planner.rollout_plots import robots_figure
from planner.scenario import ScenarioError, load_scenario, validate_scenario
from planner.solve import plan, prepare_replans, replan
from planner.transcription import clear_cache
from replanning import loop as replanning_loop
from replanning import run_replanning
from replanning.disturbances import chosen_robots, displace, drift_velocity
from replanning.summary import replanning_section
from replanning.world_timeline import MapTimeline

REPO = Path(__file__).resolve().parent.parent
TUNNEL = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())


def _with(**keys) -> dict:
    data = copy.deepcopy(TUNNEL)
    for path, value in keys.items():
        node = data
        *heads, last = path.split("__")
        for head in heads:
            node = node.setdefault(head, {})
        node[last] = value
    return data


# ---- scenario keys ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"simulation__replan": {"every": -1}}, "simulation.replan.every: expected a period > 0 s"),
        ({"simulation__replan": {"evry": 1}}, "simulation.replan.every: missing required key"),
        (
            {"disturbances": [{"at": 3, "push": [0, 5], "drift": [1, 0]}]},
            "disturbances[0]: expected exactly one of 'push', 'scatter', 'drift', got 'push', "
            "'drift'",
        ),
        (
            {"disturbances": [{"at": 3, "drift": [1, 0]}]},
            "disturbances[0].until: expected the drift's end > at = 3 s, got null",
        ),
        (
            {"disturbances": [{"at": 3, "scatter": 1, "until": 5}]},
            "disturbances[0].until: only a drift has an end, got one for a scatter",
        ),
        (
            {"disturbances": [{"at": 3, "scatter": 1, "robots": [1, 200]}]},
            "disturbances[0].robots[1]: expected a robot index in 0..99 (robots.count = 100), "
            "got 200",
        ),
        (
            {"disturbances": [{"at": 3, "push": [0, 1], "robots": 1.5}]},
            "disturbances[0].robots: expected a fraction in (0, 1] or a list of robot indices, "
            "got 1.5",
        ),
        (
            {"world__events": [{"at": 3, "goes": 5}]},
            "world.events[0].goes: expected the index of an obstacle present at t = 3 s (now "
            "[0, 1]",
        ),
        (
            {"world__events": [{"at": 3, "appears": [[0, 0], [100, 0], [1, 1]]}]},
            "world.events[0].appears: expected a polygon inside world.bounds [-25, -5, 70, 45], "
            "got one reaching outside (its bounds [0, 0, 100, 1])",
        ),
        (
            {"world__events": [{"at": 3}]},
            "world.events[0]: expected exactly one of 'appears' (a polygon) or 'goes'",
        ),
        (
            {"world__events": [{"at": 3, "goes": 0}, {"at": 1, "goes": 1}]},
            "world.events[1].at: expected events in time order (at >= 3, the event before), got 1",
        ),
    ],
)
def test_malformed_keys_say_which_in_one_line(keys: dict, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        validate_scenario(_with(**keys))
    text = str(err.value)
    assert message in text and "\n" not in text


def test_unicycles_are_refused_by_the_loop_in_one_line() -> None:
    data = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-unicycle.yaml").read_text())
    data.setdefault("simulation", {})["replan"] = {"every": 1.0}
    with pytest.raises(
        ScenarioError,
        match=r"^simulation\.replan: the replanning loop simulates "
        r"single-integrator robots only .* got robots\.dynamics: unicycle$",
    ):
        validate_scenario(data)


def test_the_keys_are_read() -> None:
    s = validate_scenario(
        _with(
            simulation__replan={"every": 0.5},
            disturbances=[
                {"at": 1, "push": [0, 5], "robots": 0.2, "seed": 3},
                {"at": 2, "drift": [0.5, 0], "until": 4},
            ],
            world__events=[{"at": 3, "appears": [[0, 0], [1, 0], [1, 1]]}, {"at": 4, "goes": 2}],
        )
    )
    assert s.simulation.replan.every == 0.5
    assert [d.kind for d in s.disturbances] == ["push", "drift"]
    timeline = MapTimeline.of(s.world)
    assert timeline.change_times == (3.0, 4.0)
    assert timeline.present(0.0) == (0, 1)
    assert timeline.present(3.0) == (0, 1, 2)
    assert timeline.present(4.0) == (0, 1)


# ---- disturbances ----------------------------------------------------------------------


def test_push_moves_the_fraction_and_scatter_its_std() -> None:
    s = validate_scenario(
        _with(
            disturbances=[
                {"at": 1, "push": [0, 5], "robots": 0.2, "seed": 3},
                {"at": 1, "scatter": 0.5, "robots": [0, 1, 2, 99], "seed": 1},
                {"at": 2, "drift": [0.5, -1], "until": 4},
            ]
        )
    )
    push, scatter, _ = s.disturbances
    q = np.zeros((100, 2))
    working = np.arange(1, 100)  # robot 0 failed: never moved
    moved = displace(q, push, working)
    assert moved.size == 20 and 0 not in moved
    assert np.array_equal(np.flatnonzero(q[:, 1] == 5.0), moved)
    assert np.array_equal(chosen_robots(push, working), moved)  # the same seed, the same robots
    before = q.copy()
    moved = displace(q, scatter, working)
    assert moved.tolist() == [1, 2, 99]
    assert np.all(q[[0]] == before[[0]])
    assert np.all(q[moved] != before[moved])
    assert drift_velocity(s.disturbances, 1.99).tolist() == [0.0, 0.0]
    assert drift_velocity(s.disturbances, 2.0).tolist() == [0.5, -1.0]
    assert drift_velocity(s.disturbances, 4.0).tolist() == [0.0, 0.0]


# ---- a plan that starts in motion ---------------------------------------------------------


@pytest.fixture(scope="module")
def push_runs():
    """paper-tunnel-push planned once, run with and without replanning (same seed)."""
    scenario = load_scenario("paper-tunnel-push")
    first = plan(scenario)
    assert first.success
    return (
        scenario,
        first,
        run_replanning(scenario, first),
        run_replanning(scenario, first, replanning=False),
    )


@pytest.mark.slow
def test_pushed_at_the_mouth_replanning_keeps_every_robot_in_free_space(push_runs) -> None:
    scenario, _, run, _ = push_runs
    assert run.disturbances == [{"index": 0, "time": 2.25, "kind": "push", "robots_moved": 20}]
    assert int(np.count_nonzero(run.monitor.left_free)) == 0
    # The region of phi(q) never left free space: the push at the mouth is planned from.
    assert run.outside == []
    push = next(r for r in run.records if "push" in r.why)
    assert push.status == "verified" and push.action == "switched to the new plan"
    # Its initial point rejoins the plan from the pushed state: measured 14 IPOPT
    # iterations, against 25 from the plan shifted with only its first node moved.
    assert push.iterations <= 16
    assert all(r.status == "verified" for r in run.records)
    goal = replanning_section(run, scenario)["goal_error"]
    assert goal["mu"] < 1e-9 and goal["s"] < 1e-8  # measured 1e-13 and 1e-9
    # Every new plan starts at the observed state with the observed rate ([BK04] (41)'s
    # command continues): the velocity state at its t = 0 is the rate handed over.
    for start, source in zip(run.reference.starts[1:], run.reference.sources[1:], strict=True):
        assert isinstance(source, Plan) and source.problem.start_rate is not None
        assert np.allclose(source.states[0, 0, 5:], source.problem.start_rate, atol=1e-9)
        assert start in [r.time for r in run.records]


@pytest.mark.slow
def test_no_replan_in_the_loop_builds_a_solver(push_runs) -> None:
    """The warm solvers of the plan and of what is left after each phase are built
    before the run (prepared_seconds); the loop's replans, past the phase switches
    included, then build none. Measured on paper-tunnel-push: the longest replan took
    94 ms, against 361 ms when the first replan and those after a switch built their own."""
    scenario, first, run, still = push_runs
    assert run.prepared_seconds > 0.0 and still.prepared_seconds == 0.0
    assert replanning_section(run, scenario)["prepared_seconds"] == run.prepared_seconds
    assert any(
        isinstance(source, Plan) and source.solver["replan"]["dropped_phases"] > 0
        for source in run.reference.sources[1:]
    )  # the loop does replan past a phase switch
    clear_cache()
    assert prepare_replans(first, scenario.planner) > 0.0
    cache = transcription_module._CACHE
    built = {key: set(tr._solvers) for key, tr in cache.items()}
    assert len(built) == len(first.phases)  # one NLP per number of phases left
    prepare_replans(first, scenario.planner)  # all there already: nothing new
    assert {key: set(tr._solvers) for key, tr in cache.items()} == built
    again = run_replanning(scenario, first)
    assert [r.status for r in again.records] == [r.status for r in run.records]
    assert {key: set(tr._solvers) for key, tr in cache.items()} == built
    with pytest.raises(ValueError, match="previous: expected a solved Plan"):
        prepare_replans(Plan(status="solver_failed", problem=first.problem))


@pytest.mark.slow
@pytest.mark.parametrize("t_now", [2.0, 3.0, 5.0])
def test_a_replan_keeps_the_first_plans_density_floor(push_runs, t_now: float) -> None:
    """planner.min_area_ratio bounds s1 s2 by ratio^2 times the first start's; a replan
    from a state where the group is already denser keeps that floor rather than one
    from its own start (which, on paper-tunnel-push, ratio 0.25, replanning at
    t = 3 s where the area is already 0.25 of the start's, allowed 0.0625 of it)."""
    scenario, first, _, _ = push_runs
    ratio = scenario.planner.min_area_ratio
    start = first.problem.start
    floor = ratio**2 * start[S][0] * start[S][1]
    assert first.solver["area_floor"] == pytest.approx(floor, rel=1e-12)
    a_now, rate = first.sample(t_now)
    again = replan(first, a_now, t_now, scenario.planner, start_rate=rate)
    assert again.success, again.diagnosis
    assert again.solver["area_floor"] == pytest.approx(min(floor, a_now[S][0] * a_now[S][1]))
    a, _ = again.sample(again.sample_times(scenario.planner.samples_per_interval))
    area = a[:, S][:, 0] * a[:, S][:, 1]
    assert area.min() >= floor * (1.0 - 1e-6)
    # ... and the re-solve from the first plan's own state is short: measured 2 to 3
    # IPOPT iterations, against 7 to 24 with a floor from the replan's start.
    assert again.solver["iterations"] <= 4


@pytest.mark.slow
def test_without_replanning_the_report_shows_the_difference(push_runs) -> None:
    _, _, run, still = push_runs
    assert not still.replanning and still.records == []
    assert still.disturbances == run.disturbances  # the same push on the same robots
    # Measured: the region of the pushed group was outside free space from 2.65 to
    # 5.97 s (3.32 s) while the one plan dragged it into the tunnel; 0 s with replanning.
    assert still.seconds_outside > 3.0 and run.seconds_outside == 0.0
    assert still.rollout.max_error()["mu_y"] > 0.99  # 1.0: the plan was not changed
    assert run.rollout.max_error()["mu_y"] < 1e-12


@pytest.mark.slow
def test_a_routine_switch_does_not_make_the_command_jump(push_runs) -> None:
    _, _, run, _ = push_runs
    rollout = run.rollout
    change = np.linalg.norm(np.diff(rollout.commanded, axis=0), axis=1)
    ticks = [r.time for r in run.records if r.why == "tick"]
    assert len(ticks) >= 8
    for t in ticks:
        k = int(np.searchsorted(rollout.times, t - 1e-9))
        # The change of the command over the switch against the largest over the 30
        # steps before: measured <= 0.99 (2.55 / 0.018 = 143 without the blend). Where
        # the command is steady (steps of 1.4e-6 on a command of 6 at t = 6 s, on the
        # degree-5 mesh) a change below 1e-6 of the command counts as none: measured
        # 2.2e-6 there.
        steady = 1e-6 * np.linalg.norm(rollout.commanded[k])
        assert change[k - 1] <= 1.5 * max(change[k - 31 : k - 1].max(), steady)


# ---- the map changes -------------------------------------------------------------------


@pytest.mark.slow
def test_a_gap_that_closes_mid_run_is_rerouted_through_the_other(tmp_path: Path) -> None:
    out = tmp_path / "gap"
    code = main(["run", "auto-gap-closes", "--out", str(out), "--quiet"])
    report = json.loads((out / "report.json").read_text())
    section = report["replanning"]
    assert code == 0, report["promise"]
    assert report["robots_left_free_space"] == 0
    assert section["map_changes"] == [{"time": 2.0, "obstacles": [0, 1, 2, 3]}]
    first = section["replans"][0]
    assert first["why"] == "tick, map changed" and first["method"] == "new route (cold)"
    assert first["status"] == "verified" and first["action"] == "switched to the new plan"
    assert section["real_time_factor"] == pytest.approx(
        max(r["wall_time"] for r in section["replans"]) / 2.0
    )
    assert section["region_outside_free_space"] == []
    rows = np.loadtxt(out / "tracking.csv", delimiter=",", skiprows=1)
    mu_x, mu_y = rows[:, 1], rows[:, 2]
    at_wall = np.abs(mu_x - 30.0) < 2.0
    # Through the upper gap (y = 30..38), not the closed lower one (y = 14..22).
    assert at_wall.any() and np.all((mu_y[at_wall] > 30.0) & (mu_y[at_wall] < 38.0))
    assert (out / "tracking.png").exists() and (out / "robots.png").exists()


# ---- failures and the spanning rectangle ------------------------------------------------


@pytest.mark.slow
def test_the_replanned_rectangle_uses_the_new_n() -> None:
    data = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-rectangle.yaml").read_text())
    data["simulation"] = {
        "replan": {"every": 20.0},  # no tick in the run: only the failures replan
        "failures": [{"robot": 2, "time": 1.0}, {"robot": 5, "time": 1.0}],
    }
    scenario = validate_scenario(data)
    first = plan(scenario)
    run = run_replanning(scenario, first)
    (record,) = run.records
    assert record.why == "failures (N = 8)" and record.n_robots == 8
    assert record.status == "verified" and record.action == "switched to the new plan"
    new = run.reference.sources[-1]
    assert new.problem.n_robots == 8 and run.monitor.region_n == 8
    a = new.sample(1.0)[0]
    # [BK04] (21) with the new N: half sides sqrt((N - 1) s_k), N = 8.
    assert np.allclose(region_of(a, "rectangle", n=8).half_axes, np.sqrt(7.0 * a[S]))
    assert int(np.count_nonzero(run.monitor.left_free)) == 0
    assert run.rollout.alive_count[-1] == 8
    final = run.rollout.states[-1]
    assert np.linalg.norm(final[MU] - np.array([50.0, 23.0])) < 2e-8  # measured 7.7e-9
    # robots.png marks the replan at the measured centroid of that time.
    _, drawn = robots_figure(first.problem, run.rollout, replans=[record.time])
    row = int(np.searchsorted(run.rollout.times, record.time))
    assert np.allclose(drawn["replans"].get_offsets(), [run.rollout.states[row, :2]])


def test_a_plan_without_warm_data_is_replanned_cold() -> None:
    # The minimum-time plan slowed down to a fixed horizon (planner.solve._slowed_down)
    # has no NLP solution to warm-start from: the loop plans the rest cold.
    data = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-rectangle.yaml").read_text())
    data["simulation"] = {
        "replan": {"every": 20.0},
        "failures": [{"robot": 2, "time": 1.0}],
    }
    scenario = validate_scenario(data)
    first = dataclasses.replace(plan(scenario), warm=None)
    run = run_replanning(scenario, first)
    (record,) = run.records
    assert record.method == "new route (cold)" and record.status == "verified"
    assert record.action == "switched to the new plan"


# ---- a replan that fails ---------------------------------------------------------------


def _failing(*args, **kwargs):
    previous = args[0]
    return Plan(status="solver_failed", problem=previous.problem, diagnosis="forced failure")


@pytest.mark.slow
def test_a_failed_replan_keeps_the_previous_plan_then_holds_once_the_region_is_out(
    push_runs, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario, first, _, still = push_runs
    monkeypatch.setattr(replanning_loop, "replan", _failing)
    run = run_replanning(scenario, first)
    kept = [r for r in run.records if r.time <= 2.25]
    assert [r.time for r in kept] == [1.0, 2.0, 2.25]
    assert all(r.status == "solver_failed" and r.detail == "forced failure" for r in kept)
    assert all(r.action == "kept the previous plan" for r in kept)
    # Until the next tick the run is the one without replanning (the same plan).
    early = run.rollout.times <= 3.0
    assert np.allclose(run.rollout.states[early], still.rollout.states[early], atol=1e-9)
    # At 3 s the dragged region is outside free space (as without replanning): the loop
    # holds the group at the plan's state of that time, whose region the plan verified,
    # and once it is back in free space a replan that fails leaves it held, at rest.
    recovery = run.records[len(kept)]
    assert recovery.time == 3.0 and recovery.status == "recovering"
    assert recovery.action.startswith("held the group at the previous plan's state")
    later = run.records[len(kept) + 1 :]
    assert later and all(r.action == "held the group still" for r in later)
    assert "back in free space after" in later[0].detail
    # Measured: out from 2.65 s (seen by the loop at its 3 s tick) to 3.37 s, 0.72 s;
    # 3.32 s without replanning.
    assert run.seconds_outside < 0.8
    assert int(np.count_nonzero(run.monitor.left_free)) == 0
    rest = run.rollout.times > 6.0
    assert np.max(np.abs(run.rollout.commanded[rest])) < 0.1


@pytest.mark.slow
def test_a_failed_new_route_holds_the_group_still(monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = load_scenario("auto-gap-closes")
    first = plan(scenario)
    request = []

    def failing_route(problem, options):
        request.append(problem)
        return Plan(status="infeasible", problem=problem, diagnosis="forced failure")

    monkeypatch.setattr(replanning_loop, "plan_automatic", failing_route)
    monkeypatch.setattr(replanning_loop, "replan", _failing)
    run = run_replanning(scenario, first)
    record = run.records[0]
    assert record.time == 2.0 and record.method == "new route (cold)"
    assert record.action == "held the group still"
    # The new route was asked from the observed state with its rate, the map of t = 2 s.
    assert request[0].start_rate is not None and len(request[0].obstacles) == 4
    rollout = run.rollout
    late = rollout.times > 4.0
    # Held: (43) with a constant reference, the command decays as exp(-2 t) to rest.
    assert np.max(np.abs(rollout.commanded[late])) < 0.2
    assert int(np.count_nonzero(run.monitor.left_free)) == 0
    held = rollout.states[-1]
    assert held[MU][0] < 28.0  # stopped before the wall


def test_the_closed_gap_blocks_the_first_route() -> None:
    scenario = load_scenario("auto-gap-closes")
    timeline = MapTimeline.of(scenario.world)
    closing = timeline.obstacles[3]
    lower_gap = shapely.box(28, 14, 32, 22)
    assert closing.equals(lower_gap) and timeline.present(2.0) == (0, 1, 2, 3)
    assert math.isinf(timeline.vanish[3])


@pytest.mark.slow
def test_a_drift_is_met_by_the_tracker_as_a_first_order_loop() -> None:
    data = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-rectangle.yaml").read_text())
    data["disturbances"] = [{"at": 2.0, "drift": [0.0, 1.0], "until": 3.0}]
    scenario = validate_scenario(data)
    first = plan(scenario)
    run = run_replanning(scenario, first, replanning=False)
    rollout = run.rollout
    # (43) with K_mu = 2 and the drift w = 1 added as w h after each step h = 0.01:
    # e_{k+1} = (1 - h K) e_k + w h, so after the 100 steps of the drift
    # e = (w / K) (1 - (1 - h K)^100) in mu_y, nothing in mu_x.
    expected = 0.5 * (1.0 - 0.98**100)
    at = int(np.searchsorted(rollout.times, 3.0 - 1e-9))
    assert rollout.errors[at, 1] == pytest.approx(expected, abs=1e-9)
    assert abs(rollout.errors[at, 0]) < 1e-9
    before = rollout.times < 2.0 - 1e-9
    assert np.max(np.abs(rollout.errors[before, :2])) < 1e-9
    assert rollout.final_error()["mu_y"] < 1e-6
