"""What ``report.json`` records of a replanning run: its ``replanning`` section.

Every attempt (time, wall time, IPOPT iterations, status, why, what the loop did),
the real-time factor (the longest replan's wall time over the period: above 1 the
loop could not keep up on this machine), the intervals during which the group's
region was outside free space, the disturbances and map changes applied, and how far
the group ended from the goal.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from controller.state import MU, S
from replanning.loop import ReplanRun

__all__ = ["goal_error", "replanning_section"]


def goal_error(run: ReplanRun, goal: Any) -> dict[str, float | None]:
    """Distance of the final centroid to ``goal.mu`` and the largest |s_k - s_k^goal|.

    From phi of the working robots at the last observation (in the description
    nearest the reference); None for a goal component left free.
    """
    final = run.rollout.states[-1]
    mu = None if goal.mu is None else float(np.linalg.norm(final[MU] - np.asarray(goal.mu)))
    s = None if goal.s is None else float(np.max(np.abs(final[S] - np.asarray(goal.s))))
    return {"mu": mu, "s": s}


def replanning_section(run: ReplanRun, scenario: Any) -> dict[str, Any]:
    """The ``replanning`` section of ``report.json`` for a run of the scenario."""
    switched = [r for r in run.records if r.action == "switched to the new plan"]
    factor = run.real_time_factor
    notes = [
        "The simulation pauses while a replan is solved; wall_time is the solve's own time "
        "on this machine, and real_time_factor the longest against replan.every (<= 1: the "
        "loop keeps up); real_time_factor_cpu uses the solve's CPU time instead (nearer its "
        "own cost on a shared machine).",
        "prepared_seconds is the time spent before the run building the NLPs and solvers "
        "of the replans (the plan's and those left after each phase); a replan whose NLP "
        "differs in more than the phases left (a body separation of another kind) still "
        "builds its own within its wall_time.",
        "region_outside_free_space is checked at every observation on the region of phi "
        "of the working robots (grown by the body radius), against the map of that time.",
    ]
    return {
        "enabled": run.replanning,
        "every": run.period,
        "attempts": len(run.records),
        "solved": len(run.solved),
        "switched": len(switched),
        "switch_times": [r.time for r in switched],
        "longest_replan_seconds": run.longest_replan if run.solved else None,
        "real_time_factor": factor,
        "real_time_factor_cpu": run.real_time_factor_cpu,
        "prepared_seconds": run.prepared_seconds,
        "replans": [asdict(r) for r in run.records],
        "region_outside_free_space": [
            {"from": a, "to": b, "seconds": b - a} for a, b in run.outside
        ],
        "seconds_region_outside_free_space": run.seconds_outside,
        "disturbances": run.disturbances,
        "map_changes": run.map_changes,
        "goal_error": goal_error(run, scenario.goal),
        "notes": notes,
    }
