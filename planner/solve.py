"""``plan(scenario_or_problem)``: precheck, transcribe, solve, verify, refine.

It never raises for infeasibility: the returned Plan says why.

1. :func:`planner.diagnostics.precheck` — a finding gives a Plan with status
   ``"infeasible"`` and the diagnosis, without solving.
2. The NLP of :mod:`planner.transcription` (built once per structure and cached) is
   solved by IPOPT from a guess (:mod:`planner.initial_guess`) or a warm start.
3. The plan is sampled densely between the nodes and checked by
   :func:`planner.verify.verify_trajectory`, independently of the NLP. If a region
   clips between nodes, the offending phase's intervals are doubled (and, from the
   second refinement on, the margin grown by the penetration), and the NLP re-solved
   warm, up to ``options.max_refinements`` times.
4. A failed solve is described by :func:`planner.diagnostics.describe_violation` on the
   last iterate, with IPOPT's status in words.

For a Scenario whose corridor is automatic, :func:`planner.corridor.find_corridor`
proposes routes and they are tried in order until one verifies.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import INDEX, STATE_DIM, concentration_constant, region_of
from planner.diagnostics import check_limits, describe_violation, precheck
from planner.energy import ENERGY_TERMS, energy_rate_terms
from planner.initial_guess import Guess, geometric_guess, guess_from_plan
from planner.limits import required_stretch
from planner.options import PlannerOptions
from planner.plan import Phase, Plan
from planner.problem import Cell, PlanningProblem
from planner.transcription import (
    Scaling,
    Structure,
    Transcription,
    get_transcription,
    goal_kind,
    scaling_for,
)
from planner.verify import verify_limits, verify_trajectory

__all__ = ["IPOPT_STATUS_WORDS", "plan", "plan_problem"]

#: IPOPT return statuses in plain words.
IPOPT_STATUS_WORDS: dict[str, str] = {
    "Solve_Succeeded": "the solver converged",
    "Solved_To_Acceptable_Level": "the solver converged to an acceptable (looser) tolerance",
    "Infeasible_Problem_Detected": "the solver found the constraints locally infeasible",
    "Restoration_Failed": "the solver could not restore feasibility (restoration failed)",
    "Maximum_Iterations_Exceeded": "the solver stopped at its iteration limit",
    "Maximum_CpuTime_Exceeded": "the solver stopped at its time limit",
    "Search_Direction_Becomes_Too_Small": "the solver's steps became too small to progress",
    "Diverging_Iterates": "the solver's iterates diverged",
    "Error_In_Step_Computation": "the solver failed to compute a step",
    "Invalid_Number_Detected": "the solver met a NaN or infinite value",
    "Not_Enough_Degrees_Of_Freedom": "the problem has too few degrees of freedom",
    "User_Requested_Stop": "the solver was stopped",
}


def _words(status: str) -> str:
    return IPOPT_STATUS_WORDS.get(status, f"the solver returned {status}")


def _is_scenario(obj: Any) -> bool:
    return hasattr(obj, "corridor_cells") and hasattr(obj, "to_problem")


def plan(
    scenario_or_problem: Any,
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
    if _is_scenario(scenario_or_problem):
        scenario = scenario_or_problem
        if options is None:
            options = scenario.planner
        if scenario.corridor_cells() is None:
            return _plan_automatic(scenario, options, warm_start)
        problem = scenario.to_problem()
    elif isinstance(scenario_or_problem, PlanningProblem):
        problem = scenario_or_problem
    else:
        raise TypeError(
            "plan: expected a Scenario or a PlanningProblem, "
            f"got a {type(scenario_or_problem).__name__}"
        )
    if options is None:
        options = PlannerOptions()
    if not isinstance(options, PlannerOptions):
        raise TypeError(f"options: expected PlannerOptions, got a {type(options).__name__}")
    return plan_problem(problem, options, warm_start=warm_start)


def _s_min(problem: PlanningProblem, options: PlannerOptions) -> float:
    start_s = (float(problem.start[3]), float(problem.start[4]))
    return options.resolve_s_min(start_s, problem.goal.s)


def _area_floor(problem: PlanningProblem, options: PlannerOptions) -> float | None:
    return options.area_floor((float(problem.start[3]), float(problem.start[4])))


def _infeasible(problem: PlanningProblem, diagnosis: str, **extra: Any) -> Plan:
    return Plan(status="infeasible", problem=problem, diagnosis=diagnosis, **extra)


def plan_problem(
    problem: PlanningProblem, options: PlannerOptions, *, warm_start: Plan | None = None
) -> Plan:
    """:func:`plan` for a PlanningProblem with its cells (no corridor search)."""
    s_min = _s_min(problem, options)
    findings = precheck(problem, s_min, area_floor=_area_floor(problem, options))
    findings += check_limits(problem)
    if findings:
        return _infeasible(
            problem,
            " ".join(f if f.endswith(".") else f + "." for f in findings),
            solver={"iterations": 0, "return_status": "not_run", "t_build": 0.0,
                    "t_solve": 0.0, "t_verify": 0.0, "cache_hit": False},
        )  # fmt: skip
    intervals = [options.intervals_per_phase] * len(problem.cells)
    margin = options.margin
    previous = warm_start
    totals = {"t_build": 0.0, "t_solve": 0.0, "t_verify": 0.0, "iterations": 0}
    refinement = 0
    while True:
        result = _solve_once(problem, options, tuple(intervals), margin, s_min, previous)
        for key in totals:
            totals[key] += result.solver[key]
        result.solver.update({f"{k}_total": v for k, v in totals.items()})
        result.solver["refinements"] = refinement
        if result.status != "verification_failed":
            return result
        if refinement == options.max_refinements:
            return result
        contained = result.verification.ok
        worst = int(result.limits.worst_phase if contained else result.verification.worst_phase)
        intervals[worst] *= 2
        if not contained and refinement >= 1 and math.isfinite(result.verification.min_clearance):
            margin += 2.0 * max(-result.verification.min_clearance, 0.0)
        previous = result
        refinement += 1


def _node_times(
    durations: NDArray, intervals: tuple[int, ...], tau: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Breakpoints (K + 1,), node times (K, d + 1) and interval phases (K,)."""
    phase = np.repeat(np.arange(len(intervals)), intervals)
    h = (durations / np.asarray(intervals))[phase]
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    return breaks, breaks[:-1, None] + h[:, None] * tau[None, :], phase


def _initial_point(
    tr: Transcription,
    problem: PlanningProblem,
    options: PlannerOptions,
    s_min: float,
    warm: Plan | None,
) -> tuple[Scaling, NDArray, dict[str, NDArray], bool]:
    """(scaling, z0, multipliers, warm) for a solve."""
    st = tr.structure
    data = None if warm is None else warm.warm
    if data is not None and data.get("structure") == st:
        # Same structure: start from the earlier solution vector (and, when the scaling
        # is unchanged, its multipliers with IPOPT's warm-start point).
        old: Scaling = data["scaling"]
        scaling = scaling_for(problem, problem.horizon if problem.horizon else old.time)
        if scaling == old:
            lam = {"lam_x0": data["lam_x"], "lam_g0": data["lam_g"]}
            return scaling, data["z"], lam, True
        durations_s, nodes_s, _ = tr.unpack(data["z"])
        z0 = tr.pack(durations_s * old.time / scaling.time, nodes_s * old.state / scaling.state)
        return scaling, z0, {}, True
    guess: Guess | None = None
    if warm is not None:
        guess = guess_from_plan(warm, st.n_phases)
    if guess is None:
        guess = geometric_guess(
            problem, s_min, inflation=options.region_inflation,
            area_floor=_area_floor(problem, options),
        )  # fmt: skip
    t_ref = problem.horizon if problem.horizon is not None else guess.duration
    scaling = scaling_for(problem, t_ref)
    durations = guess.durations * (t_ref / guess.duration) if problem.horizon else guess.durations
    _, node_t, _ = _node_times(durations, st.intervals, tr.colloc.tau)
    states = guess.at(node_t.ravel() * guess.duration / durations.sum()).reshape(
        *node_t.shape, 2 * STATE_DIM
    )
    states[0, 0] = np.concatenate([problem.start, np.zeros(STATE_DIM)])
    z0 = tr.pack(durations / t_ref, states / scaling.state)
    return scaling, z0, {}, warm is not None


def _solve_once(
    problem: PlanningProblem,
    options: PlannerOptions,
    intervals: tuple[int, ...],
    margin: float,
    s_min: float,
    warm: Plan | None,
) -> Plan:
    mu_goal, shape_goal = goal_kind(problem.goal)
    structure = Structure(
        scheme=options.scheme,
        degree=options.degree,
        intervals=intervals,
        halfplanes=max(len(c.offsets) for c in problem.cells),
        region=problem.region,
        mu_goal=mu_goal,
        shape_goal=shape_goal,
        area_limit=options.min_area_ratio is not None,
        speed_limit=problem.max_speed is not None,
        separation=options.separation if required_stretch(problem) is not None else "none",
    )
    area_floor = _area_floor(problem, options)
    t0 = time.perf_counter()
    tr, cache_hit = get_transcription(structure, options)
    scaling, z0, lam, warm_used = _initial_point(tr, problem, options, s_min, warm)
    solver, _ = tr.solver(warm=bool(lam))
    goal_shape = np.zeros(3)
    if problem.goal.theta is not None:
        goal_shape[0] = problem.goal.theta
    if problem.goal.s is not None:
        goal_shape[1:] = problem.goal.s
    p = tr.parameters(problem, scaling, options, margin, goal_shape)
    lbx, ubx, lbg, ubg = tr.bounds(problem, scaling, options, s_min, area_floor)
    _theta_window(tr, z0, lbx, ubx)
    z0 = np.clip(z0, lbx, ubx)
    t1 = time.perf_counter()
    t_build = t1 - t0  # transcription (unless cached), solver creation, guess, data
    sol = solver(x0=z0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **lam)
    t_solve = time.perf_counter() - t1
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    z = np.asarray(sol["x"]).ravel()

    durations_s, nodes_s, _ = tr.unpack(z)
    durations = durations_s * scaling.time
    breaks, _, phase = _node_times(durations, intervals, tr.colloc.tau)
    states = nodes_s * scaling.state
    T = float(breaks[-1])
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    phases = tuple(
        Phase(cell_index=k, label=cell.label, start=float(starts[k]), end=float(starts[k + 1]))
        for k, cell in enumerate(problem.cells)
    )
    cost = _cost(problem, tr, scaling, z, p, states, breaks)
    solver_info: dict[str, Any] = {
        "iterations": int(stats.get("iter_count", -1)),
        "return_status": status,
        "return_status_text": _words(status),
        "t_build": float(t_build),
        "t_solve": float(t_solve),
        "t_verify": 0.0,
        "cache_hit": bool(cache_hit),
        "warm_started": bool(warm_used),
        "n_variables": int(tr.n_z),
        "n_constraints": int(tr.n_g),
        "intervals": list(intervals),
        "scheme": options.scheme,
        "degree": options.degree,
        "s_min": float(s_min),
        "min_area_ratio": options.min_area_ratio,
        "margin": float(margin),
    }
    warm_data = {
        "structure": structure,
        "problem": problem,
        "scaling": scaling,
        "z": z,
        "lam_x": np.asarray(sol["lam_x"]).ravel(),
        "lam_g": np.asarray(sol["lam_g"]).ravel(),
    }
    common = {
        "problem": problem,
        "duration": T,
        "cost": cost,
        "phases": phases,
        "solver": solver_info,
        "scheme": options.scheme,
        "nodes": tr.colloc.tau,
        "breakpoints": breaks,
        "states": states,
        "interval_phase": phase,
        "warm": warm_data,
    }
    draft = Plan(status="solver_failed", diagnosis="", **common)
    if not bool(stats.get("success", False)):
        times = draft.sample_times(options.samples_per_interval)
        a, _ = draft.sample(times)
        try:
            where = describe_violation(problem, times, a, draft.phase_of(times), s_min=s_min)
        except ValueError as err:  # a degenerate last iterate
            where = f"the last iterate cannot be described ({err})"
        diagnosis = f"IPOPT status {status}: {_words(status)}. {where}"
        if options.min_area_ratio is not None:
            start = problem.start
            ratio = np.sqrt(np.maximum(a[:, 3] * a[:, 4], 0.0)) / math.sqrt(start[3] * start[4])
            if float(ratio.min()) <= options.min_area_ratio * (1.0 + 1e-3):
                diagnosis += (
                    f"; the density limit is active (planner.min_area_ratio = "
                    f"{options.min_area_ratio:g}: the region's area may not drop below that "
                    "fraction of the start's), so the group cannot shrink to pass"
                )
        return Plan(status="solver_failed", diagnosis=diagnosis, **common)

    t2 = time.perf_counter()
    times = draft.sample_times(options.samples_per_interval)
    a, _ = draft.sample(times)
    verification = verify_trajectory(problem, times, a, draft.phase_of(times))
    a_dot = draft.sample(times)[1]
    limits = verify_limits(problem, times, a, a_dot, draft.phase_of(times))
    solver_info["t_verify"] = time.perf_counter() - t2
    checked = {"verification": verification, "limits": limits, "warnings": limits.warnings}
    if verification.ok and limits.ok:
        return Plan(status="verified", diagnosis=None, **checked, **common)
    if not verification.ok:
        diagnosis = f"the solved plan leaves free space between the nodes: {verification.detail}"
    else:
        diagnosis = f"the solved plan breaks the robots' limits between the nodes: {limits.detail}"
    return Plan(status="verification_failed", diagnosis=diagnosis, **checked, **common)


def _theta_window(tr: Transcription, z0: NDArray, lbx: NDArray, ubx: NDArray) -> None:
    """Bound the unwrapped theta of every node to the initial point's value +- pi (in place).

    The goal conditions are periodic in theta and rotation is cheap when the shape is
    nearly round, so IPOPT's first steps could wander by several turns into a costly
    local minimum; a plan never needs to rotate by more than pi/2 from its guess
    modulo the symmetry, so this window is inactive at the solutions we want.
    """
    layout = tr.variable_layout
    blocks = layout.unpack(np.zeros(layout.size))
    for name in ("boundary_states", "collocation_states"):
        blocks[name][INDEX["theta"], :] = 1.0
    blocks["boundary_states"][INDEX["theta"], 0] = 0.0  # the start node is fixed
    theta = layout.pack(**blocks) > 0.0
    lbx[theta] = np.maximum(lbx[theta], z0[theta] - math.pi)
    ubx[theta] = np.minimum(ubx[theta], z0[theta] + math.pi)


def _cost(
    problem: PlanningProblem,
    tr: Transcription,
    scaling: Scaling,
    z: NDArray,
    p: NDArray,
    states: NDArray,
    breaks: NDArray,
) -> dict[str, float]:
    """Cost terms that sum to ``total``, and the raw quantities they weigh.

    ``energy`` = energy_weight x ``kinetic_energy`` (the quadrature of sum_i ||u_i||^2
    of [BK04] (40), length^2/s, split into ``kinetic_energy_mu``, ``_theta``, ``_s1``,
    ``_s2``), ``time`` = time_weight x ``duration`` (T, s), ``regularization`` (the
    acceleration regulariser in the units of ``total``), ``total`` their sum.
    """
    h = np.diff(breaks)
    colloc = tr.colloc
    a = states[:, 1:, :STATE_DIM]
    v = states[:, 1:, STATE_DIM:]
    terms = energy_rate_terms(a, v, problem.n_robots)  # (K, d, 4)
    integrals = np.einsum("k,j,kjt->t", h, colloc.B, terms)
    cost = {
        f"kinetic_energy_{name}": float(x) for name, x in zip(ENERGY_TERMS, integrals, strict=True)
    }
    kinetic = float(integrals.sum())
    duration = float(breaks[-1])
    parts = tr.objective_parts(z, p)
    regularization = float(parts["regularization"] * scaling.cost)
    energy = problem.energy_weight * kinetic
    time_term = problem.time_weight * duration
    cost.update(
        kinetic_energy=kinetic,
        duration=duration,
        energy=float(energy),
        time=float(time_term),
        regularization=regularization,
        total=float(energy + time_term + regularization),
    )
    return cost


def _plan_automatic(scenario: Any, options: PlannerOptions, warm_start: Plan | None) -> Plan:
    """Find an automatic corridor and try its routes in order until one verifies."""
    from planner.corridor import find_corridor

    start = scenario.start_state()
    kind = scenario.abstraction.region
    n, prob, r = scenario.robots.count, scenario.abstraction.probability, scenario.robots.radius
    goal = scenario.goal_spec()
    start_region = region_of(start, kind, n=n, p=prob, radius=r)
    goal_region = None
    if goal.mu is None:
        box = scenario.world.bounds
        problem = scenario.to_problem(cells=(Cell(shapely.box(*box), "world.bounds"),))
        return _infeasible(
            problem,
            "goal.mu: an automatic corridor needs a goal centroid to route to; "
            "give goal.mu or a hand-made world.corridor",
        )
    if goal.s is not None:
        theta = 0.0 if goal.theta is None else goal.theta
        goal_state = np.array([goal.mu[0], goal.mu[1], theta, goal.s[0], goal.s[1]])
        goal_region = region_of(goal_state, kind, n=n, p=prob, radius=r)
    kappa = float(n - 1) if kind == "rectangle" else concentration_constant(prob)
    start_s = (float(start[3]), float(start[4]))
    s_min = options.resolve_s_min(start_s, goal.s)
    min_width = 2.0 * (math.sqrt(kappa * s_min) + r)
    search = find_corridor(
        scenario.world.bounds,
        scenario.obstacle_polygons(),
        start_region=start_region,
        goal_center=goal.mu,
        goal_region=goal_region,
        min_width=min_width,
        max_routes=options.max_routes,
    )
    info: dict[str, Any] = {
        "cells": [
            {"label": c.label, "vertices": np.asarray(c.polygon.exterior.coords)[:-1].tolist()}
            for c in search.cells
        ],
        "graph": {"cells": len(search.cells), "edges": len(search.edges)},
        "min_width": min_width,
        "seconds": float(search.seconds),
        "route": None,
        "routes_tried": [],
    }
    if not search.routes:
        cells = search.cells[:1] or (Cell(shapely.box(*scenario.world.bounds), "world.bounds"),)
        problem = scenario.to_problem(cells=cells)
        diagnosis = search.diagnosis or "the corridor search found no route"
        return _infeasible(problem, diagnosis, corridor=info)
    best: Plan | None = None
    best_route = 0
    rank = {"verified": 0, "verification_failed": 1, "solver_failed": 2, "infeasible": 3}
    for i, route in enumerate(search.routes):
        problem = scenario.to_problem(cells=tuple(route.cells))
        result = plan_problem(problem, options, warm_start=warm_start)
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
        if best is None or rank[result.status] < rank[best.status]:
            best = result
            best_route = i
        if result.success:
            break
    if best is None:  # unreachable: routes is not empty
        raise RuntimeError("automatic corridor: no route was tried")
    info["route"] = info["routes_tried"][best_route]["indices"]
    tried = "; ".join(
        f"route {t['rank']} (cells {t['indices']}): {t['status']}" for t in info["routes_tried"]
    )
    if best.success:
        return _with(best, corridor=info)
    diagnosis = f"no route of the automatic corridor verified ({tried}). Best: {best.diagnosis}"
    return _with(best, corridor=info, diagnosis=diagnosis)


def _with(plan_: Plan, **changes: Any) -> Plan:
    return replace(plan_, **changes)
