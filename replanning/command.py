"""The hook of ``swarmplan run`` for a scenario with replanning, disturbances or map events.

``swarmplan run`` calls :func:`replan_into` when the scenario sets
``simulation.replan``, ``disturbances`` or ``world.events``. It runs the loop on the
plan just made (in memory: a replan warm-starts from its solver state) and writes
the same files as ``swarmplan simulate``, through the same writer, with
``report.json``'s ``replanning`` section (:func:`replanning.summary.replanning_section`)
and the replans marked in
``tracking.png`` and ``robots.png``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any

from planner import interrupts
from planner.commands import warn
from planner.commands.simulate import _digest_matches, _ensemble, _write_outputs
from planner.report import build_report
from replanning.loop import run_replanning
from replanning.summary import replanning_section

__all__ = ["replan_into"]


def replan_into(
    args: argparse.Namespace,
    scenario: Any,
    plan: Any,
    out: Any,
    plan_path: Path,
    plan_bytes: bytes,
) -> tuple[int, Any, str]:
    """Run the replanning loop on ``plan`` and write the simulation files into ``out``.

    Returns
    -------
    (exit code, report, summary line)
        As ``planner.commands.simulate.simulate_into``: 0 when the run kept the
        abstraction's promise, else 1.
    """
    run = run_replanning(scenario, plan, replanning=scenario.simulation.replan is not None)
    interrupts.check()
    max_speed = getattr(scenario.robots, "max_speed", None) or scenario.simulation.max_speed
    report = build_report(
        run.reference, run.rollout, run.monitor, scenario_name=scenario.name,
        stride_steps=run.check_every, radius=scenario.robots.radius, max_speed=max_speed,
    )  # fmt: skip
    try:
        plan_run_id = json.loads(plan_bytes).get("run_id")
    except (ValueError, AttributeError):
        plan_run_id = None
    section = replanning_section(run, scenario)
    stamp = {
        "run_id": out.run_id,
        "plan_run_id": plan_run_id,
        "plan_sha256": hashlib.sha256(plan_bytes).hexdigest(),
        "plan_source": str(plan_path),
        "plan_problem_digest_matches": _digest_matches(scenario, plan),
        "replanning": section,
    }
    out.note(plan_run_id=plan_run_id, plan_sha256=stamp["plan_sha256"])
    # Every robot as one affine map when the run is one (no push, no scatter, no drift);
    # else the manifest says why not (a disturbance moves robots outside law (41)).
    if scenario.disturbances:
        why = (
            "no ensemble.npz: the scenario's disturbances move robots outside law (41)'s one "
            "affine map (Remark 6), so q = d + A q0 does not hold"
        )
        warn(f"{scenario.name}: {why}")
        out.note(ensemble_missing=why)
        ensemble = None
    else:
        ensemble = _ensemble(scenario, run.rollout, scenario.initial_positions(), out)
    _write_outputs(
        out.path, scenario, run.reference, run.rollout, run.monitor, report,
        bool(getattr(args, "animate", False)), stamp,
        plots=not getattr(args, "no_plots", False), ensemble=ensemble,
        replans=tuple(section["switch_times"]),
    )  # fmt: skip
    factor = section["real_time_factor"]
    summary = (
        report.summary_line()
        + f"; {section['switched']} of {section['attempts']} replans switched in"
        + ("" if factor is None else f", real-time factor {factor:.2f}")
        + (
            f", region outside free space {section['seconds_region_outside_free_space']:.3g} s"
            if run.outside
            else ""
        )
        + f" -> {out.given}"
    )
    if not report.promise_kept:
        warn(f"{scenario.name}: {report.promise}")
        return 1, report, summary
    return 0, report, summary
