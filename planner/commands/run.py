"""``swarmplan run SCENARIO [--out DIR] [--animate] [--no-plots]``: plan, then track it with robots.

The plan step is exactly ``swarmplan plan`` (plan.csv, plan.json, plan.png, written by
:func:`planner.commands.plan.run_plan`); the simulation step is exactly ``swarmplan
simulate`` on the plan.json just written (so the robots track the polynomials that
were verified). Both steps write into one output set, swapped in at once with one
run id (:mod:`planner.output`): a failed plan leaves only its plan.json and plan.png
(no report of an earlier run), an interrupt leaves the folder as it was. Exit 0 when
the plan is verified and the run kept the abstraction's promise; 1 when the plan
failed (nothing is simulated) or the promise was broken; 2 on bad input. It prints
two lines: the plan's (status, cost, duration) and the simulation's. The overrides
(``--set``, ``--count``, ``--seed``, ``--horizon``, ``--time-limit``) and ``-v`` are
those of ``swarmplan plan``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.commands import (
    SOLVER_HELP,
    add_no_plots_argument,
    add_output_arguments,
    add_override_arguments,
    add_scenario_argument,
    describe,
    load_from_args,
    open_output,
    say,
)
from planner.commands.plan import plan_into
from planner.commands.simulate import _load_plan, add_animate_argument, simulate_into

__all__ = ["register", "run_run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="plan a scenario, then simulate the robots tracking the plan",
        description=describe(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_argument(parser)
    add_output_arguments(parser, SOLVER_HELP)
    add_animate_argument(parser)
    add_no_plots_argument(parser)
    add_override_arguments(parser)
    parser.set_defaults(handler=run_run)


def run_run(args: argparse.Namespace) -> int:
    """Run ``swarmplan run``; returns the exit code."""
    scenario = load_from_args(args)
    with open_output(args, scenario, "run") as out:
        code, result, plan_summary = plan_into(args, scenario, out)
        if code != 0:
            out.commit()  # the failed plan's set: plan.json (diagnosis), plan.png; no report
            say(args, plan_summary)
            say(args, f"{scenario.name}: plan {result.status}; nothing simulated -> {out.given}")
            return 1
        plan, _, plan_bytes = _load_plan(out.path / "plan.json")
        final_plan = Path(out.given) / "plan.json"  # where it is once the set is swapped in
        code, _, summary = simulate_into(args, scenario, plan, out, final_plan, plan_bytes)
        out.commit()
    say(args, plan_summary)
    say(args, summary)
    return code
