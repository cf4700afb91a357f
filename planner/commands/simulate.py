"""``swarmplan simulate SCENARIO --plan DIR/plan.json [--out DIR] [--animate]``: track a saved plan.

Loads the plan with ``Plan.from_json`` (the same polynomials the planner verified),
tracks it with the scenario's robots under law (41) and the tracking controller (43)
of [BK04], checks every robot against free space and the planned region, and writes
``tracking.csv``, ``robots.npz``, ``ensemble.npz`` (every robot, exactly, when the run
is one affine map, or of unicycles within the record's cap), ``report.json``,
``tracking.png``, ``robots.png`` (and ``animation.gif`` with ``--animate``) as one set
(:mod:`planner.output`; docs/outputs.md describes every file). Exit 0 when the run
kept the abstraction's promise, 1 when it did not or the plan is not verified, 2 on
bad input. ``--set``, ``--count``, ``--seed`` and ``--horizon`` override
the scenario's keys (validated like the file); the plan must still match it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner import interrupts, progress
from planner.commands import (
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
from planner.commands.plan import OUTPUT_FILES
from planner.output import SIMULATION_FILES

if TYPE_CHECKING:  # numpy, the simulator and matplotlib load when the command runs
    from controller import Ensemble, Rollout, UnicycleEnsemble
    from planner.output import OutputSet
    from planner.progress import Progress
    from planner.report import ContainmentMonitor, RunReport
    from planner.scenario import Scenario

#: The pictures among :data:`SIMULATION_FILES`, left out by ``--no-plots``.
SIMULATION_PICTURES = ("tracking.png", "robots.png")

__all__ = ["SIMULATION_FILES", "SIMULATION_PICTURES", "register", "run_simulate", "simulate_into"]


# The simulator and the pictures, imported on first call: the command's module stays
# light for ``swarmplan --version`` and ``--no-plots``, and these names remain the
# module's own (a test can replace them).
def track(*args: Any, **kwargs: Any) -> Any:
    """:func:`controller.track`, imported on first call."""
    from controller import track as track_plan

    return track_plan(*args, **kwargs)


def plot_tracking(*args: Any, **kwargs: Any) -> Any:
    """:func:`planner.rollout_plots.plot_tracking`, imported (with matplotlib) on first call."""
    from planner import rollout_plots

    return rollout_plots.plot_tracking(*args, **kwargs)


def plot_robots(*args: Any, **kwargs: Any) -> Any:
    """:func:`planner.rollout_plots.plot_robots`, imported (with matplotlib) on first call."""
    from planner import rollout_plots

    return rollout_plots.plot_robots(*args, **kwargs)


def animate_rollout(*args: Any, **kwargs: Any) -> Any:
    """:func:`planner.rollout_plots.animate_rollout`, imported (with matplotlib) on first call."""
    from planner import rollout_plots

    return rollout_plots.animate_rollout(*args, **kwargs)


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
        description=describe(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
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
    add_no_plots_argument(parser)
    add_override_arguments(parser, planning=False)
    parser.set_defaults(handler=run_simulate)


def _load_plan(path: Path) -> tuple[Any, Path, bytes]:
    """Read a plan.json (or the one in a folder): the Plan, its path and its bytes.

    Raises
    ------
    ScenarioError
        One line naming ``--plan`` when the file is missing, unreadable, not JSON,
        not a JSON object or not a plan of ``swarmplan plan``.
    """
    from planner.plan_result import Plan
    from planner.scenario import ScenarioError

    if path.is_dir():
        path = path / "plan.json"
    if not path.is_file():
        raise ScenarioError(f"--plan: expected a plan.json file, got {str(path)!r} (not found)")
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ScenarioError(f"--plan: cannot read {path}: {err.strerror}") from None
    try:
        data = json.loads(raw)
    except (ValueError, RecursionError) as err:
        raise ScenarioError(f"--plan: expected JSON in {path}, got invalid JSON: {err}") from None
    if not isinstance(data, dict):
        raise ScenarioError(
            f"--plan: expected a JSON object (a plan.json of 'swarmplan plan') in {path}, "
            f"got a JSON {_json_kind(data)}"
        )
    try:
        return Plan.from_json(data), path, raw
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as err:
        raise ScenarioError(
            f"--plan: expected a plan.json of 'swarmplan plan', got {path}: {err}"
        ) from None


def _json_kind(value: Any) -> str:
    if isinstance(value, list):
        return "array"
    if isinstance(value, str):
        return "string"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    return "number"


def _scenario_problem(scenario: Scenario, plan: Any) -> Any:
    """The scenario's own PlanningProblem; an automatic corridor takes the plan's cells."""
    if scenario.corridor_cells() is not None:
        return scenario.to_problem()
    return scenario.to_problem(cells=tuple(plan.problem.cells))


def _digest_matches(scenario: Scenario, plan: Any) -> bool:
    """Whether the problem digest of the plan equals that of this scenario's problem."""
    from planner.plan_result import problem_digest

    return problem_digest(_scenario_problem(scenario, plan)) == problem_digest(plan.problem)


def _check_match(scenario: Scenario, plan: Any, source: str) -> None:
    """Refuse a plan that is not a verified plan for this scenario (exit 2, one line).

    Builds the scenario's own PlanningProblem (an automatic corridor takes the plan's
    cells), compares world, obstacles, radius, p, region, N, start, goal and horizon,
    and re-verifies the plan's trajectory against the scenario's free space
    (:func:`planner.verify.check_plan_against`); then says whether the digest of the
    problem recorded in the plan matches the scenario's.
    """
    from planner.scenario import ScenarioError
    from planner.verify import check_plan_against

    problem = _scenario_problem(scenario, plan)
    differences = check_plan_against(plan, problem)
    if differences:
        more = f" (and {len(differences) - 2} more)" if len(differences) > 2 else ""
        raise ScenarioError(f"--plan: {'; '.join(differences[:2])}{more} ({source})")
    if not _digest_matches(scenario, plan):
        warn(
            f"{scenario.name}: the digest of the plan's problem differs from this scenario's "
            "(same world, robots, start and goal; other data such as the cost weights differ)"
        )


def _write_outputs(
    staging: Path,
    scenario: Scenario,
    plan: Any,
    rollout: Rollout,
    monitor: ContainmentMonitor,
    report: RunReport,
    animate: bool,
    stamp: dict[str, Any],
    plots: bool = True,
    ensemble: Ensemble | UnicycleEnsemble | None = None,
    shown: Progress | None = None,
    replans: tuple[float, ...] = (),
) -> None:
    import numpy as np

    from planner.progress import Progress as _Progress
    from planner.report import tracking_table

    shown = shown if shown is not None else _Progress("off", sys.stderr)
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
    if ensemble is not None:
        ensemble.save(staging / "ensemble.npz")
    data = report.to_json_dict()
    data.update(stamp)
    data["swarmplan_outputs"] = [
        n
        for n in SIMULATION_FILES
        if (animate or n != "animation.gif")
        and (plots or n not in SIMULATION_PICTURES)
        and (ensemble is not None or n != "ensemble.npz")
    ]
    (staging / "report.json").write_text(json.dumps(data, indent=1, allow_nan=False))
    if plots:  # matplotlib loads only when a picture is drawn
        # replans: the times the replanning loop switched plans (issue 14), marked.
        with shown.stage("drawing tracking.png"):
            plot_tracking(rollout, staging / "tracking.png", title=scenario.name, replans=replans)
        with shown.stage("drawing robots.png"):
            plot_robots(
                plan.problem,
                rollout,
                staging / "robots.png",
                left_free=monitor.left_free,
                monitor=monitor,
                title=scenario.name,
                replans=replans,
            )
    if animate:
        with shown.stage("drawing animation.gif"):
            animate_rollout(plan.problem, rollout, staging / "animation.gif")


def simulate_into(
    args: argparse.Namespace,
    scenario: Scenario,
    plan: Any,
    out: OutputSet,
    plan_path: Path,
    plan_bytes: bytes,
) -> tuple[int, RunReport | None, str]:
    """Track ``plan`` with the scenario's robots and write the simulation files into ``out``.

    ``report.json`` carries the set's ``run_id`` and the ``plan_run_id`` and
    ``plan_sha256`` of the plan.json tracked (``plan_bytes``, read from ``plan_path``).

    Returns
    -------
    (exit code, report or None, summary line)
    """
    from planner.report import ContainmentMonitor, build_report, check_stride

    if not plan.has_trajectory:
        warn(f"{scenario.name}: the plan has no trajectory ({plan.status}): {plan.diagnosis}")
        return 1, None, ""
    options = scenario.simulation
    unicycle = getattr(scenario.robots, "dynamics", "single_integrator") == "unicycle"
    q0 = scenario.initial_poses() if unicycle else scenario.initial_positions()  # bodies' poses
    n_steps = max(1, math.ceil((plan.duration + options.settle_time) / options.dt - 1e-9))
    stride = check_stride(q0.shape[0], n_steps)
    # The bodies' radius r (for unicycles the plan's radius is r + lookahead).
    monitor = ContainmentMonitor.for_plan(plan, q0.shape[0], radius=scenario.robots.radius)
    shown = progress_of(args)
    t_end = n_steps * options.dt
    # Unicycles: every pose and held (v, omega), the exact record, unless it is too large
    # (then _ensemble says why there is no ensemble.npz).
    record_steps = False
    if unicycle:
        from controller.unicycle_ensemble import record_size_refusal

        record_steps = record_size_refusal(q0.shape[0], n_steps + 1) is None

    def watched(t: float, q: Any, ids: Any, points: Any = None) -> None:
        # The monitor, and where the run is (unicycles: the bodies q and the points).
        monitor(t, q, ids, points=points)
        progress.note(f"t = {t:.3g} of {t_end:.3g} s", part="time")

    # In a terminal the simulator draws its own bar (controller.track decides when); in a
    # log this stage prints its lines. The containment checks run inside the loop.
    with shown.stage(f"tracking the plan with {q0.shape[0]} robots", own_bar=True):
        rollout = track(
            plan,
            q0,
            options,
            monitor=watched,
            monitor_every=stride,
            progress=None if shown.terminal else False,
            dynamics=scenario.robots.unicycle() if unicycle else None,
            record_steps=record_steps,
        )
    interrupts.check()
    # The scenario's own limits (the plan was checked against them by _check_match).
    max_speed = getattr(scenario.robots, "max_speed", None) or options.max_speed
    with shown.stage("checking the run (speeds, regions)"):
        report = build_report(
            plan,
            rollout,
            monitor,
            scenario_name=scenario.name,
            stride_steps=stride,
            radius=scenario.robots.radius,
            max_speed=max_speed,
            max_acceleration=scenario.robots.max_acceleration,
            start_positions=None if unicycle else q0,
        )
    try:
        plan_run_id = json.loads(plan_bytes).get("run_id")
    except (ValueError, AttributeError):
        plan_run_id = None
    stamp = {
        "run_id": out.run_id,
        "plan_run_id": plan_run_id,
        "plan_sha256": hashlib.sha256(plan_bytes).hexdigest(),
        "plan_source": str(plan_path),
        # The plan was checked against this scenario before any robot moved (_check_match);
        # this says whether even the data it does not compare (e.g. cost weights) agree.
        "plan_problem_digest_matches": _digest_matches(scenario, plan),
    }
    out.note(plan_run_id=plan_run_id, plan_sha256=stamp["plan_sha256"])
    with shown.stage("reconstructing every robot (ensemble.npz)"):
        ensemble = _ensemble(scenario, rollout, q0, out)
    _write_outputs(
        out.path,
        scenario,
        plan,
        rollout,
        monitor,
        report,
        bool(getattr(args, "animate", False)),
        stamp,
        plots=not getattr(args, "no_plots", False),
        ensemble=ensemble,
        shown=shown,
    )
    summary = report.summary_line() + f" -> {out.given}"
    if not report.promise_kept:
        warn(f"{scenario.name}: {report.promise}")
        return 1, report, summary
    return 0, report, summary


def _ensemble(
    scenario: Scenario, rollout: Rollout, q0: Any, out: OutputSet
) -> Ensemble | UnicycleEnsemble | None:
    """Every robot of the run exactly, or None (with why) if there is no exact record.

    Single integrators: q_i(t) = d(t) + A(t) q_i(0) (:class:`controller.Ensemble`);
    unicycles: every pose and held (v, omega) (:class:`controller.UnicycleEnsemble`),
    kept when :func:`controller.unicycle_ensemble.record_size_refusal` allows. The
    manifest records either the reconstruction error checked against the simulated
    robots (``ensemble_error``) or why no ``ensemble.npz`` was written
    (``ensemble_missing``), which ``swarmplan export`` repeats.
    """
    from controller.ensemble import NoExactRecordError
    from controller.exact_record import exact_ensemble

    try:
        if rollout.dynamics == "unicycle" and rollout.step_poses is None:
            from controller.unicycle_ensemble import record_size_refusal

            too_large = record_size_refusal(rollout.n_robots, rollout.times.size)
            if too_large is not None:
                raise NoExactRecordError(too_large)
        ensemble = exact_ensemble(rollout, q0)
    except NoExactRecordError as err:
        why = f"no ensemble.npz: {err}"
        warn(f"{scenario.name}: {why}")
        out.note(ensemble_missing=why)
        return None
    out.note(ensemble_error=ensemble.reconstruction_error)
    return ensemble


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.is_dir() and b.is_dir() and os.path.samefile(a, b)
    except OSError:
        return False


def run_simulate(args: argparse.Namespace) -> int:
    """Run ``swarmplan simulate``; returns the exit code.

    When ``--out`` is the folder of ``--plan``, the new set is that plan's files
    (plan.json, plan.csv, plan.png, carried byte for byte) plus the simulation's, under
    a new run id; ``report.json`` and ``manifest.json`` name the plan's run id.
    Elsewhere the set is the simulation's files only, and ``report.json`` names the
    plan file it tracked. With ``--no-plots`` the set has no tracking.png / robots.png
    (a plan.png carried from the plan's folder stays, byte for byte).
    """
    from planner.scenario import ScenarioError

    scenario = load_from_args(args)
    if scenario.simulation.replan is not None or scenario.disturbances or scenario.world.events:
        # Issue 14: a saved plan.json cannot be warm-started; `run` replans in the loop.
        warn(
            f"{scenario.name}: simulation.replan, disturbances and world.events are simulated "
            "by `swarmplan run`; `simulate` tracks the saved plan without them"
        )
    plan, plan_path, plan_bytes = _load_plan(Path(args.plan))  # bad input: nothing touched
    _check_match(scenario, plan, str(args.plan))
    with open_output(args, scenario, "simulate") as out:
        # Once more under the folder's lock: the bytes tracked are the bytes kept.
        seen = plan_bytes
        plan, plan_path, plan_bytes = _load_plan(Path(args.plan))
        if plan_bytes != seen:
            _check_match(scenario, plan, str(args.plan))
        if _same_folder(plan_path.parent, out.target):
            out.carry(OUTPUT_FILES)  # the plan's files, byte for byte (hard links)
            if (out.path / "plan.json").read_bytes() != plan_bytes:
                raise ScenarioError(f"--plan: {plan_path} changed while it was read")
        if not plan.success:
            warn(f"{scenario.name}: the plan is not verified ({plan.status}); tracking it anyway")
        code, _, summary = simulate_into(args, scenario, plan, out, plan_path, plan_bytes)
        if summary:
            out.commit()
    if summary:
        say(args, summary)
    return code if plan.success else 1
