"""``plan_problem(problem)``: precheck, transcribe, solve, verify, refine.

It never raises for infeasibility: the returned Plan says why.

1. :func:`planner.diagnostics.precheck` — a finding gives a Plan with status
   ``"infeasible"`` and the diagnosis, without solving.
2. The NLP of :mod:`planner.transcription` (built once per structure and cached) is
   solved by IPOPT from a guess (:mod:`planner.initial_guess`) or a warm start.
3. The plan is sampled densely between the nodes and checked by
   :func:`planner.verify.verify_plan`, independently of the NLP: containment, and the
   goal, start, rest, duration, phases, continuity and cost in user units. If a region
   clips between nodes, the offending phase's intervals are doubled (and, from the
   second refinement on, the margin grown by the penetration), and the NLP re-solved
   warm, up to ``options.max_refinements`` times.
4. A failed solve is described by :func:`planner.diagnostics.describe_violation` on the
   last iterate, with IPOPT's status in words.

It receives PlanningProblems only: :func:`planner.pipeline.plan` turns a Scenario into
problems (through :func:`planner.corridor.search_corridor` when the corridor is automatic)
and is re-exported here as ``plan``.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller import INDEX, STATE_DIM, region_of
from planner.diagnostics import check_limits, describe_violation, precheck
from planner.energy import ENERGY_TERMS, energy_rate_terms
from planner.initial_guess import Guess, geometric_guess, guess_from_plan
from planner.options import PlannerOptions
from planner.plan import Phase, Plan
from planner.problem import PlanningProblem
from planner.separation import variance_bound_applies
from planner.transcription import (
    Scaling,
    Structure,
    Transcription,
    get_transcription,
    goal_kind,
    scaling_for,
)
from planner.verify import verify_limits, verify_plan

__all__ = ["IPOPT_STATUS_WORDS", "plan_problem"]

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


def __getattr__(name: str) -> Any:
    """``planner.solve.plan`` is :func:`planner.pipeline.plan` (the scenario → plan way)."""
    if name == "plan":
        from planner.pipeline import plan

        return plan
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    """Plan a PlanningProblem with its cells (no corridor search); see the module notes."""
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
    options = _fit_start(problem, options)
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
        if result.verification.contained:
            return result  # a failed claim (goal, start...): refining the grid won't fix it
        if refinement == options.max_refinements:
            return result
        contained = result.verification.ok
        worst = int(result.limits.worst_phase if contained else result.verification.worst_phase)
        intervals[worst] *= 2
        if not contained and refinement >= 1 and math.isfinite(result.verification.min_clearance):
            margin += 2.0 * max(-result.verification.min_clearance, 0.0)
        previous = result
        refinement += 1


def _fit_start(problem: PlanningProblem, options: PlannerOptions) -> PlannerOptions:
    """Options whose inflation and margin the fixed start node can meet.

    The NLP imposes containment with the region grown by (1 + region_inflation) and
    the cell edges moved in by ``margin`` at every node, the fixed start included; the
    precheck tests the exact start region against its cell. A start that fits its cell
    with less room than that (e.g. 5e-3 of room where the inflation asks for 1e-2)
    would make the NLP infeasible at a node it cannot move, a false failure: then the
    inflation and the margin are lowered to half of what the start leaves (the
    independent verification still decides). Unchanged when the start has room.
    """
    if problem.start[INDEX["s1"]] <= 0.0 or problem.start[INDEX["s2"]] <= 0.0:
        return options
    region = region_of(
        problem.start, problem.region, n=problem.n_robots, p=problem.probability,
        radius=problem.radius,
    )  # fmt: skip
    normals, offsets = problem.cells[0].halfplanes
    support = region.support(normals)  # n . mu + spread + r, exact ([BK04] (21), (22))
    grown = support - normals @ problem.start[:2]  # spread + r
    slack = offsets - support  # >= 0 (up to the precheck's tolerance)
    need = options.margin + options.region_inflation * grown
    if np.all(need <= slack):
        return options
    room = float(max(np.min(slack), 0.0))
    margin = min(options.margin, 0.5 * room)
    ratio = np.min((np.maximum(slack, 0.0) - margin) / np.maximum(grown, 1e-300))
    inflation = min(options.region_inflation, 0.5 * max(float(ratio), 0.0))
    return replace(options, region_inflation=inflation, margin=margin)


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
        # The variance bound where the start meets it; else the separation is checked
        # only, exactly, by the verification (planner.separation.variance_bound_applies).
        separation=options.separation if variance_bound_applies(problem) else "none",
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
        "region_inflation": float(options.region_inflation),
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
    verification = verify_plan(draft, options.samples_per_interval)
    times = draft.sample_times(options.samples_per_interval)
    a, a_dot = draft.sample(times)
    limits = verify_limits(problem, times, a, a_dot, draft.phase_of(times))
    solver_info["t_verify"] = time.perf_counter() - t2
    checked = {"verification": verification, "limits": limits, "warnings": limits.warnings}
    if verification.passed and limits.ok:
        return Plan(status="verified", diagnosis=None, **checked, **common)
    failed = [c for c in verification.claims if not c.ok]
    if failed:
        # The solver reported success, but its scaled residuals hide an error in user
        # units (e.g. a goal shape far off in a large world): say which claim fails.
        diagnosis = (
            f"IPOPT reported {status} ({_words(status)}), but the independent check "
            f"of the plan fails: {'; '.join(c.detail for c in failed)}"
        )
        if not verification.contained:
            diagnosis += f"; and the plan leaves free space: {verification.detail}"
    elif not verification.contained:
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
