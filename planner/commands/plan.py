"""``swarmplan plan SCENARIO [--out DIR]``: plan, verify, and write plan.csv / plan.json / plan.png.

Exit 0 for a verified plan; 1 when the plan is infeasible or the solver or the
verification failed (plan.json carries the status and the diagnosis, plan.png is
drawn when it can be, and no plan.csv is left, not even a stale one); 2 for bad input
(nothing is written).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import planner
from planner.commands import (
    add_output_arguments,
    add_scenario_argument,
    load_from_args,
    output_dir,
    say,
    warn,
)
from planner.output import atomic_output
from planner.plots import plot_plan

__all__ = ["OUTPUT_FILES", "register", "run_plan"]

#: Files this command owns in the output folder.
OUTPUT_FILES = ("plan.csv", "plan.json", "plan.png")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` subcommand."""
    parser = subparsers.add_parser(
        "plan",
        help="plan a verified motion of the group region for a scenario",
        description=__doc__.split("\n")[0],
    )
    add_scenario_argument(parser)
    add_output_arguments(parser)
    parser.set_defaults(handler=run_plan)


def _fmt(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.6g}"


def run_plan(args: argparse.Namespace) -> int:
    """Run ``swarmplan plan``; returns the exit code."""
    scenario = load_from_args(args)
    out = output_dir(args, scenario)
    started = time.perf_counter()
    result = planner.plan(scenario)
    wall = time.perf_counter() - started

    data = result.to_json_dict()
    data["scenario"] = scenario.name
    data["scenario_source"] = str(args.scenario)
    data["wall_time"] = wall
    data["swarmplan_version"] = planner.__version__
    picture_error = None
    with atomic_output(out, remove=OUTPUT_FILES) as staging:
        if result.success:
            result.write_csv(staging / "plan.csv")
        try:
            plot_plan(result, staging / "plan.png")
        except Exception as err:  # a failed plan may be undrawable; a verified one must draw
            if result.success:
                raise
            picture_error = f"{type(err).__name__}: {err}"
            data["plot_error"] = picture_error
        (staging / "plan.json").write_text(json.dumps(data, indent=1, allow_nan=False))

    cost = result.cost or {}
    if result.has_trajectory and math.isfinite(result.duration):
        detail = (
            f"cost {_fmt(cost.get('total', math.nan))} "
            f"(weighted energy {_fmt(cost.get('energy', math.nan))}, "
            f"time {_fmt(cost.get('time', math.nan))}), "
            f"kinetic energy {_fmt(cost.get('kinetic_energy', math.nan))}, "
            f"duration {_fmt(result.duration)} s, "
        )
    else:
        detail = ""
    say(args, f"{scenario.name}: {result.status}, {detail}wall {wall:.2f} s -> {Path(out)}")
    if not result.success:
        warn(f"{scenario.name}: {result.status}: {result.diagnosis or 'no diagnosis given'}")
        if picture_error:
            warn(f"{scenario.name}: plan.png not drawn ({picture_error})")
        return 1
    return 0
