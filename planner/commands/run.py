"""``swarmplan run SCENARIO --out DIR [--animate]``: plan, then track the plan with the robots.

The plan step is exactly ``swarmplan plan`` (plan.csv, plan.json, plan.png, written by
:func:`planner.commands.plan.run_plan`); the simulation step is exactly ``swarmplan
simulate`` on the plan.json just written (so the robots track the polynomials that
were verified). Exit 0 when the plan is verified and the run kept the abstraction's
promise; 1 when the plan failed (nothing is simulated) or the promise was broken; 2 on
bad input.
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

from planner.commands import (
    add_output_arguments,
    add_scenario_argument,
    load_from_args,
    output_dir,
    say,
)
from planner.commands.plan import run_plan
from planner.commands.simulate import _load_plan, add_animate_argument, simulate_plan

__all__ = ["register", "run_run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="plan a scenario, then simulate the robots tracking the plan",
        description=__doc__.split("\n")[0],
    )
    add_scenario_argument(parser)
    add_output_arguments(parser)
    add_animate_argument(parser)
    parser.set_defaults(handler=run_run)


def run_run(args: argparse.Namespace) -> int:
    """Run ``swarmplan run``; returns the exit code."""
    scenario = load_from_args(args)
    out = output_dir(args, scenario)
    plan_args = copy.copy(args)
    plan_args.out = out
    plan_args.quiet = True  # one summary line for the whole run, printed below
    code = run_plan(plan_args)
    plan_json = Path(out) / "plan.json"
    if code != 0:
        status = "failed"
        if plan_json.is_file():
            status = json.loads(plan_json.read_text()).get("status", status)
        say(args, f"{scenario.name}: plan {status}; nothing simulated -> {out}")
        return 1
    plan = _load_plan(plan_json)
    code, _ = simulate_plan(args, scenario, plan, Path(out))
    return code
