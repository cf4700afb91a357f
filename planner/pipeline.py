"""``plan(scenario_or_problem)``: the way from a scenario to a plan.

Data flow one way: scenario → corridor → problem(s) → plan.

1. A :class:`planner.scenario.Scenario` becomes a :class:`planner.problem.PlanningProblem`
   (:meth:`Scenario.to_problem`). With a hand-made ``world.corridor`` its cells are the
   corridor and :func:`planner.solve.plan_problem` solves it.
2. With an automatic corridor, the problem is first made with the bounds box as a
   stand-in cell; :func:`planner.corridor.search_corridor` finds the cells and routes
   for it (the start and goal regions, kappa and the thinnest width all from the
   problem's own properties), and each route's cells replace that stand-in, best route
   first, until one plan verifies.

The solver (:mod:`planner.solve`) only ever receives PlanningProblems.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from planner import progress
from planner.options import PlannerOptions
from planner.plan_result import Plan
from planner.problem import Cell, PlanningProblem
from planner.scenario import Scenario
from planner.solve import plan_problem, planning_deadline

if TYPE_CHECKING:
    from planner.corridor import CorridorSearch

__all__ = ["plan", "plan_automatic", "plan_scenario"]

#: Plan statuses, best first: the route whose plan ranks best is reported.
_RANK = {
    "verified": 0,
    "verification_failed": 1,
    "time_limit": 2,
    "solver_failed": 3,
    "infeasible": 4,
}


def plan(
    scenario_or_problem: Scenario | PlanningProblem,
    options: PlannerOptions | None = None,
    *,
    warm_start: Plan | None = None,
) -> Plan:
    """Plan an abstract trajectory a^d(t) whose region stays in free space, or say why not.

    Parameters
    ----------
    scenario_or_problem : planner.scenario.Scenario or PlanningProblem
        A Scenario (its corridor hand-made or automatic) or a problem with its cells.
    options : PlannerOptions, optional
        Defaults to ``scenario.planner`` for a Scenario, else ``PlannerOptions()``.
    warm_start : Plan, optional
        An earlier plan to start from (same structure: its solver state is reused).

    Returns
    -------
    Plan
        Never None; ``plan.status`` and ``plan.diagnosis`` say what happened.
    """
    if isinstance(scenario_or_problem, Scenario):
        from planner.free_space_fit import with_uniform_start_hint

        result = plan_scenario(scenario_or_problem, options, warm_start=warm_start)
        return with_uniform_start_hint(scenario_or_problem, result)
    if not isinstance(scenario_or_problem, PlanningProblem):
        raise TypeError(
            "plan: expected a Scenario or a PlanningProblem, "
            f"got a {type(scenario_or_problem).__name__}"
        )
    return plan_problem(scenario_or_problem, _checked(options), warm_start=warm_start)


def plan_scenario(
    scenario: Scenario, options: PlannerOptions | None = None, *, warm_start: Plan | None = None
) -> Plan:
    """:func:`plan` for a Scenario: its problem, through its automatic corridor if it has one.

    ``options`` defaults to ``scenario.planner``.
    """
    options = _checked(scenario.planner if options is None else options)
    with planning_deadline(options):  # the corridor search and every route share the limit
        if not scenario.automatic_corridor:
            return plan_problem(scenario.to_problem(), options, warm_start=warm_start)
        bounds_cell = Cell(shapely.box(*scenario.world.bounds), "world.bounds")
        return plan_automatic(scenario.to_problem(cells=(bounds_cell,)), options, warm_start)


def _checked(options: PlannerOptions | None) -> PlannerOptions:
    if options is None:
        return PlannerOptions()
    if not isinstance(options, PlannerOptions):
        raise TypeError(f"options: expected PlannerOptions, got a {type(options).__name__}")
    return options


def _corridor_info(search: CorridorSearch) -> dict[str, Any]:
    """What plan.json records of the corridor search: cells, graph size, widths, timing."""
    return {
        "cells": [
            {"label": c.label, "vertices": np.asarray(c.polygon.exterior.coords)[:-1].tolist()}
            for c in search.cells
        ],
        "graph": {"cells": len(search.cells), "edges": len(search.edges)},
        "min_width": search.min_width,
        "seconds": float(search.seconds),
        "route": None,
        "routes_tried": [],
    }


def plan_automatic(
    request: PlanningProblem, options: PlannerOptions, warm_start: Plan | None = None
) -> Plan:
    """Find the corridor of a problem, then plan its routes in order until one verifies.

    Parameters
    ----------
    request : PlanningProblem
        The problem without its corridor: its cells are a stand-in (the bounds box),
        replaced by each route's cells.
    options : PlannerOptions
        Planner options (``max_routes``, ``s_min`` and the solver's).
    warm_start : Plan, optional
        Passed to every route's solve.

    Returns
    -------
    Plan
        The first verified plan, else the best-ranked failure with every route's status
        in the diagnosis; ``plan.corridor`` records the search.
    """
    if request.goal.mu is None:
        return Plan(
            status="infeasible",
            problem=request,
            diagnosis=(
                "goal.mu: an automatic corridor needs a goal centroid to route to; "
                "give goal.mu or a hand-made world.corridor"
            ),
        )
    from planner.corridor import search_corridor  # loaded for automatic corridors only

    progress.note("finding the corridor", part="route")
    search = search_corridor(request, options)
    info = _corridor_info(search)
    if not search.routes:
        problem = replace(request, cells=search.cells[:1]) if search.cells else request
        diagnosis = search.diagnosis or "the corridor search found no route"
        return Plan(status="infeasible", problem=problem, diagnosis=diagnosis, corridor=info)
    best: Plan | None = None
    best_route = 0
    for i, route in enumerate(search.routes):
        progress.note(f"route {i + 1} of {len(search.routes)}", part="route")
        result = plan_problem(replace(request, cells=route.cells), options, warm_start=warm_start)
        info["routes_tried"].append(
            {
                "rank": i,
                "indices": [int(j) for j in route.indices],
                "estimated_cost": float(route.estimated_cost),
                "narrowest_gap": float(route.narrowest_gap),
                "status": result.status,
                "diagnosis": result.diagnosis,
                "cost": result.cost.get("total"),
            }
        )
        if best is None or _RANK[result.status] < _RANK[best.status]:
            best, best_route = result, i
        if result.success or result.status == "time_limit":
            break  # a verified plan, or no time left for the next route
    if best is None:  # unreachable: routes is not empty
        raise RuntimeError("automatic corridor: no route was tried")
    info["route"] = info["routes_tried"][best_route]["indices"]
    from planner.corridor import route_choice  # why this route: length, squeeze, next

    statuses = [t["status"] for t in info["routes_tried"]]
    info["route_choice"] = route_choice(search, best_route, statuses)
    if best.success:
        return replace(best, corridor=info)
    tried = "; ".join(
        f"route {t['rank']} (cells {t['indices']}): {t['status']}" for t in info["routes_tried"]
    )
    diagnosis = f"no route of the automatic corridor verified ({tried}). Best: {best.diagnosis}"
    return replace(best, corridor=info, diagnosis=diagnosis)
