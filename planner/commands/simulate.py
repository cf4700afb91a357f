"""``swarmplan simulate SCENARIO --plan DIR/plan.json --out DIR [--animate]``: track a saved plan.

Loads the plan with ``Plan.from_json`` (the same polynomials the planner verified),
tracks it with the scenario's robots under law (41) and the tracking controller (43)
of [BK04], checks every robot against free space and the planned region, and writes
``tracking.csv``, ``robots.npz``, ``report.json``, ``tracking.png``, ``robots.png``
(and ``animation.gif`` with ``--animate``) atomically. Exit 0 when the run kept the
abstraction's promise, 1 when it did not or the plan is not verified, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from controller import Rollout, track
from planner.commands import (
    add_output_arguments,
    add_scenario_argument,
    load_from_args,
    output_dir,
    say,
    warn,
)
from planner.output import atomic_output
from planner.report import ContainmentMonitor, RunReport, build_report, check_stride, tracking_table
from planner.rollout_plots import animate_rollout, plot_robots, plot_tracking
from planner.scenario import Scenario, ScenarioError

__all__ = ["SIMULATION_FILES", "register", "run_simulate", "simulate_plan"]

#: Files this command owns in the output folder.
SIMULATION_FILES = (
    "tracking.csv",
    "robots.npz",
    "report.json",
    "tracking.png",
    "robots.png",
    "animation.gif",
)


def add_animate_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--animate`` (write animation.gif)."""
    parser.add_argument(
        "--animate", action="store_true", help="also write animation.gif (bounded frames/robots)"
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand."""
    parser = subparsers.add_parser(
        "simulate",
        help="track a saved plan with the scenario's robots and report what they did",
        description=__doc__.split("\n")[0],
    )
    add_scenario_argument(parser)
    parser.add_argument(
        "--plan",
        metavar="PLAN_JSON",
        type=Path,
        required=True,
        help="plan.json written by 'swarmplan plan' (or its folder)",
    )
    add_output_arguments(parser)
    add_animate_argument(parser)
    parser.set_defaults(handler=run_simulate)


def _load_plan(path: Path) -> Any:
    from planner.plan import Plan

    if path.is_dir():
        path = path / "plan.json"
    if not path.is_file():
        raise ScenarioError(f"--plan: expected a plan.json file, got {str(path)!r} (not found)")
    try:
        return Plan.from_json(path)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise ScenarioError(
            f"--plan: expected a plan.json of 'swarmplan plan', got {path}: {err}"
        ) from None


def _check_match(scenario: Scenario, plan: Any, source: str) -> None:
    problem = plan.problem
    if problem.n_robots != scenario.robots.count:
        raise ScenarioError(
            f"--plan: expected a plan for robots.count = {scenario.robots.count}, got "
            f"{source} planned for N = {problem.n_robots}"
        )
    if problem.region != scenario.abstraction.region:
        raise ScenarioError(
            f"--plan: expected a plan for the {scenario.abstraction.region}, got {source} "
            f"planned for the {problem.region}"
        )
    start = scenario.start_state()
    gap = np.abs(np.asarray(problem.start) - start)
    scale = max(1.0, float(np.max(np.abs(start))))
    if np.max(gap) > 1e-6 * scale:
        raise ScenarioError(
            f"--plan: expected a plan that starts at this scenario's robots "
            f"phi(q(0)) = {np.round(start, 4).tolist()}, got {source} starting at "
            f"{np.round(problem.start, 4).tolist()}"
        )


def _write_outputs(
    staging: Path,
    scenario: Scenario,
    plan: Any,
    rollout: Rollout,
    monitor: ContainmentMonitor,
    report: RunReport,
    animate: bool,
) -> None:
    header, rows = tracking_table(rollout)
    np.savetxt(
        staging / "tracking.csv",
        rows,
        delimiter=",",
        header=",".join(header),
        comments="",
        fmt="%.10g",
    )
    np.savez(
        staging / "robots.npz",
        **rollout.robot_record(),
        left_free_space=monitor.left_free,
        left_region=monitor.left_region,
        check_times=np.asarray(monitor.times),
    )
    data = report.to_json_dict()
    data["swarmplan_outputs"] = [n for n in SIMULATION_FILES if animate or n != "animation.gif"]
    (staging / "report.json").write_text(json.dumps(data, indent=1, allow_nan=False))
    plot_tracking(rollout, staging / "tracking.png", title=scenario.name)
    plot_robots(
        plan.problem,
        rollout,
        staging / "robots.png",
        left_free=monitor.left_free,
        monitor=monitor,
        title=scenario.name,
    )
    if animate:
        animate_rollout(plan.problem, rollout, staging / "animation.gif")


def simulate_plan(
    args: argparse.Namespace, scenario: Scenario, plan: Any, out: Path
) -> tuple[int, RunReport | None]:
    """Track ``plan`` with the scenario's robots, write the outputs, print one line.

    Returns
    -------
    (exit code, report or None)
    """
    if not plan.has_trajectory:
        warn(f"{scenario.name}: the plan has no trajectory ({plan.status}): {plan.diagnosis}")
        return 1, None
    options = scenario.simulation
    q0 = scenario.initial_positions()
    n_steps = max(1, math.ceil((plan.duration + options.settle_time) / options.dt - 1e-9))
    stride = check_stride(q0.shape[0], n_steps)
    monitor = ContainmentMonitor.for_plan(plan, q0.shape[0])
    rollout = track(plan, q0, options, monitor=monitor, monitor_every=stride)
    max_speed = getattr(scenario.robots, "max_speed", None) or options.max_speed
    report = build_report(
        plan,
        rollout,
        monitor,
        scenario_name=scenario.name,
        stride_steps=stride,
        radius=plan.problem.radius,
        max_speed=max_speed,
    )
    with atomic_output(out, remove=SIMULATION_FILES) as staging:
        _write_outputs(
            staging, scenario, plan, rollout, monitor, report, bool(getattr(args, "animate", False))
        )
    say(args, report.summary_line() + f" -> {out}")
    if not report.promise_kept:
        warn(f"{scenario.name}: {report.promise}")
        return 1, report
    return 0, report


def run_simulate(args: argparse.Namespace) -> int:
    """Run ``swarmplan simulate``; returns the exit code."""
    scenario = load_from_args(args)
    out = output_dir(args, scenario)
    plan = _load_plan(Path(args.plan))
    _check_match(scenario, plan, str(args.plan))
    if not plan.success:
        warn(f"{scenario.name}: the plan is not verified ({plan.status}); tracking it anyway")
    code, _ = simulate_plan(args, scenario, plan, out)
    return code if plan.success else 1
