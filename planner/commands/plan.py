"""``swarmplan plan SCENARIO [--out DIR] [--no-plots]``: plan, verify, write plan.csv/json/png.

Exit 0 for a verified plan; 1 when the plan is infeasible, the solver or the
verification failed or the time limit was hit (plan.json carries the status, the
diagnosis and its machine-readable ``diagnosis_kind``, plan.png is drawn when it can
be, and there is no plan.csv); 2 for bad input (nothing is written). The scenario's
keys can be overridden with ``--set key.path=value``, ``--count``, ``--seed``,
``--horizon`` and ``--time-limit`` (validated like the file); ``-v`` shows IPOPT's
iterations. With ``--no-plots`` there is no plan.png (and matplotlib is never
imported). The folder's whole set is replaced at once (:mod:`planner.output`): the
files of an earlier ``run`` there (report.json, ...) go with it.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import TYPE_CHECKING

import planner
from planner import interrupts
from planner.commands import (
    SOLVER_HELP,
    add_no_plots_argument,
    add_output_arguments,
    add_override_arguments,
    add_scenario_argument,
    describe,
    load_from_args,
    open_output,
    progress_of,
    say,
    warn,
)
from planner.output import PLAN_FILES

if TYPE_CHECKING:  # the planner and matplotlib load when the command runs
    from planner.output import OutputSet
    from planner.plan_result import Plan
    from planner.scenario import Scenario

__all__ = ["OUTPUT_FILES", "plan_into", "plan_line", "register", "run_plan"]

#: Files this command owns in the output folder (their one list: :mod:`planner.output`).
OUTPUT_FILES = PLAN_FILES


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` subcommand."""
    parser = subparsers.add_parser(
        "plan",
        help="plan a verified motion of the group region for a scenario",
        description=describe(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_argument(parser)
    add_output_arguments(parser, SOLVER_HELP)
    add_no_plots_argument(parser)
    add_override_arguments(parser)
    parser.set_defaults(handler=run_plan)


def _fmt(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.6g}"


def plan_into(
    args: argparse.Namespace, scenario: Scenario, out: OutputSet
) -> tuple[int, Plan, str]:
    """Plan ``scenario`` and write plan.csv (if verified), plan.json, plan.png into ``out``.

    plan.png is left out when ``args.no_plots`` is set.

    Returns
    -------
    (exit code, plan, summary line)
        0 for a verified plan, 1 otherwise (the diagnosis is printed on stderr). An
        interrupted solve raises :class:`planner.interrupts.Interrupted` instead.
    """
    shown = progress_of(args)
    started = time.perf_counter()
    # -v: IPOPT's own iteration log is the progress (a bar would cut through it).
    with shown.stage(f"planning {scenario.name}", own_bar=bool(getattr(args, "verbose", False))):
        result = planner.plan(scenario)
    wall = time.perf_counter() - started
    interrupts.check_plan(result)  # a solve stopped by a signal is not a solver failure

    data = result.to_json_dict()
    data["run_id"] = out.run_id
    data["scenario"] = scenario.name
    data["scenario_source"] = str(args.scenario)
    data["wall_time"] = wall
    data["swarmplan_version"] = planner.__version__
    picture_error = None
    if result.success:
        result.write_csv(out.path / "plan.csv")
    if not getattr(args, "no_plots", False):
        try:
            with shown.stage("drawing plan.png"):
                from planner.plots import plot_plan  # matplotlib loads only when a plot is drawn

                plot_plan(result, out.path / "plan.png")
        except OSError:
            raise
        except Exception as err:  # a failed plan may be undrawable; a verified one must draw
            if result.success:
                raise
            picture_error = f"{type(err).__name__}: {err}"
            data["plot_error"] = picture_error
            (out.path / "plan.png").unlink(missing_ok=True)
    (out.path / "plan.json").write_text(json.dumps(data, indent=1, allow_nan=False))

    summary = plan_line(scenario.name, result, wall) + f" -> {out.given}"
    from planner.diagnostics import plan_notes  # issue 10: compression, speed, warnings

    for note in plan_notes(result):
        say(args, f"{scenario.name}: {note}")
    if not result.success:
        kind = f" [{result.diagnosis_kind}]" if result.diagnosis_kind else ""
        warn(f"{scenario.name}: {result.status}{kind}: {result.diagnosis or 'no diagnosis given'}")
        if picture_error:
            warn(f"{scenario.name}: plan.png not drawn ({picture_error})")
        return 1, result, summary
    return 0, result, summary


def plan_line(name: str, result: Plan, wall: float) -> str:
    """The plan's summary line: status, cost, energy, duration and wall time."""
    cost = result.cost or {}
    if result.has_trajectory and math.isfinite(result.duration):
        detail = (
            f"cost {_fmt(cost.get('total', math.nan))} "
            f"(weighted energy {_fmt(cost.get('energy', math.nan))}, "
            f"time {_fmt(cost.get('time', math.nan))}, "
            f"regularization {_fmt(cost.get('regularization', math.nan))}), "
            f"kinetic energy {_fmt(cost.get('kinetic_energy', math.nan))}, "
            f"duration {_fmt(result.duration)} s, "
        )
    else:
        detail = ""
    return f"{name}: {result.status}, {detail}wall {wall:.2f} s"


def run_plan(args: argparse.Namespace) -> int:
    """Run ``swarmplan plan``; returns the exit code."""
    scenario = load_from_args(args)
    with open_output(args, scenario, "plan") as out:
        code, result, summary = plan_into(args, scenario, out)
        out.commit()
    say(args, summary)
    if (result.corridor or {}).get("route_choice"):  # an automatic corridor: why this route
        from planner.corridor import describe_route_choice

        say(args, f"{scenario.name}: {describe_route_choice(result.corridor['route_choice'])}")
    return code
