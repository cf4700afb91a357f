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
   warm, up to ``options.max_refinements`` times. The first solve uses the
   regulariser's final weight (``options.final_regularization``) directly; only if it
   fails is the continuation run (cold with ``options.regularization``, then warm with
   the final weight). Error-driven mesh refinement follows (:func:`_polish`).
4. A failed solve is described by :func:`planner.diagnostics.describe_violation` on the
   last iterate, with IPOPT's status in words.

It receives PlanningProblems only: :func:`planner.pipeline.plan` turns a Scenario into
problems (through :func:`planner.corridor.search_corridor` when the corridor is automatic)
and is re-exported here as ``plan``.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller import INDEX, MU, S1, S2, STATE_DIM, region_of
from controller.state import variances
from planner import limits, progress
from planner.collocation import collocation, gauss_legendre, lagrange_basis
from planner.diagnostics import (
    check_limits,
    describe_violation,
    fastest_plan_hint,
    precheck,
    shortest_centroid_path,
    speed_limit_hint,
)
from planner.energy import ENERGY_TERMS, energy_rate, energy_rate_terms
from planner.initial_guess import Guess, geometric_guess, guess_from_plan
from planner.options import PlannerOptions
from planner.plan_result import Phase, Plan
from planner.problem import PlanningProblem
from planner.separation import separation_method
from planner.transcription import (
    Scaling,
    Structure,
    Transcription,
    get_transcription,
    goal_kind,
    multipliers_carry_over,
    replan_multipliers,
    scaling_for,
)
from planner.verify import LimitsCheck, verify_plan, verify_plan_limits

__all__ = [
    "DENSE_POINTS",
    "IPOPT_STATUS_WORDS",
    "dense_energy",
    "mesh_errors",
    "plan_problem",
    "planning_deadline",
    "prepare_replans",
    "replan",
]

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
    "Maximum_WallTime_Exceeded": "the solver stopped at the time limit (planner.time_limit)",
}

#: IPOPT's status when ``max_wall_time`` (``planner.time_limit``) stopped a solve.
TIME_LIMIT_STATUS = "Maximum_WallTime_Exceeded"

#: perf_counter() time after which no further solve starts (``planner.time_limit``).
_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar(
    "swarmplan_planning_deadline", default=None
)


@contextlib.contextmanager
def planning_deadline(options: PlannerOptions) -> Iterator[None]:
    """Within the block, no solve starts after ``options.time_limit`` seconds from now.

    Nested blocks keep the outermost deadline (the routes of an automatic corridor
    share the limit of the whole planning).
    """
    if options.time_limit is None or _DEADLINE.get() is not None:
        yield
        return
    token = _DEADLINE.set(time.perf_counter() + float(options.time_limit))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def _past_deadline() -> bool:
    deadline = _DEADLINE.get()
    return deadline is not None and time.perf_counter() >= deadline


def _words(status: str) -> str:
    return IPOPT_STATUS_WORDS.get(status, f"the solver returned {status}")


def __getattr__(name: str) -> Any:
    """``planner.solve.plan`` is :func:`planner.pipeline.plan` (the scenario → plan way)."""
    if name == "plan":
        from planner.pipeline import plan

        return plan
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _s_min(problem: PlanningProblem, options: PlannerOptions) -> float:
    start_s = variances(problem.start)
    return options.resolve_s_min(start_s, problem.goal.s)


def _area_floor(problem: PlanningProblem, options: PlannerOptions) -> float | None:
    return options.area_floor(variances(problem.start))


def _infeasible(problem: PlanningProblem, diagnosis: str, **extra: Any) -> Plan:
    return Plan(status="infeasible", problem=problem, diagnosis=diagnosis, **extra)


def plan_problem(
    problem: PlanningProblem, options: PlannerOptions, *, warm_start: Plan | None = None
) -> Plan:
    """Plan a PlanningProblem with its cells (no corridor search); see the module notes."""
    with planning_deadline(options):
        return _plan_problem(problem, options, warm_start)


def _plan_problem(
    problem: PlanningProblem, options: PlannerOptions, warm_start: Plan | None
) -> Plan:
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
    options = _objective_options(problem, _fit_start(problem, options))
    tight = _tight_horizon(problem, s_min)
    left_out = {
        "speed": options.speed_constraint == "auto"
        and _speed_checked_first(problem, options, tight),
        "acceleration": options.acceleration_constraint == "auto"
        and _acceleration_checked_first(problem),
    }
    first = _plan_solved(problem, _resolved(options, left_out), warm_start, tight)
    if not any(left_out.values()) or first.success or not _worth_the_constraint(first):
        return first
    limits = " and ".join(name for name, out in left_out.items() if out)
    progress.note(f"again with the {limits} limit in the NLP", part="solve")
    nlp = _resolved(options, dict.fromkeys(left_out, False))
    # Warm from the first plan (primal only: its NLP had fewer constraints). Measured on
    # paper-tunnel-bodies: max_acceleration 20, 122 IPOPT iterations and 9.0 s in all
    # against 213 and 14.5 s from the initial guess; a speed limit that binds (12.5 s),
    # 161 and 4.1 s against 204 and 5.2 s; the same plans.
    warm = warm_start if warm_start is not None or not first.has_trajectory else first
    return _after_check(_plan_solved(problem, nlp, warm, tight), first, left_out)


def _resolved(options: PlannerOptions, left_out: dict[str, bool]) -> PlannerOptions:
    """``options`` with each ``"auto"`` limit setting resolved: ``"check"`` where the
    limit is left out of the NLP first (``left_out``), ``"nlp"`` otherwise."""
    settings = {
        f"{name}_constraint": "check" if out else "nlp"
        for name, out in left_out.items()
        if getattr(options, f"{name}_constraint") == "auto"
    }
    return replace(options, **settings)


def _tight_horizon(problem: PlanningProblem, s_min: float) -> bool | None:
    """Whether a fixed horizon is at most :data:`TIGHT_HORIZON_FACTOR` times the speed
    limit's lower bound (the centroid's shortest path through the corridor / max_speed);
    None when there is no bound to compare with (no limit, a free horizon, no goal
    centre, no path)."""
    v_max, horizon = problem.max_speed, problem.horizon
    if v_max is None or horizon is None or problem.goal.mu is None:
        return None
    path = shortest_centroid_path(problem, s_min)
    if path is None:
        return None
    return horizon <= TIGHT_HORIZON_FACTOR * path / v_max


def _speed_checked_first(
    problem: PlanningProblem, options: PlannerOptions, tight: bool | None
) -> bool:
    """True when ``speed_constraint: auto`` solves without the speed limit in the NLP
    first: a fixed horizon longer than :data:`TIGHT_HORIZON_FACTOR` times the limit's
    lower bound (the centroid's shortest path / max_speed), the horizons that
    :func:`_fastest_first` leaves alone, unless the separation is exact (``flow``).

    ``flow`` converged worse without the limit's margins in the NLP, though the limit
    was not active: on the paper tunnel with r = 0.1, d0 = 2, max_speed 15, 172 IPOPT
    iterations and 6.5 s against 74 and 4.5 s; on paper-tunnel-bodies 493 iterations and
    20 s without a limit against 107 and 5.4 s with it in the NLP.
    """
    if problem.max_speed is None or problem.horizon is None:
        return False
    if separation_method(problem, options.separation) == "flow":
        return False
    if problem.goal.mu is None:
        return True  # no path to bound the time: the limit binds only if the plan makes it
    return tight is False  # a horizon with room to spare (no path found: not known)


def _acceleration_checked_first(problem: PlanningProblem) -> bool:
    """True when ``acceleration_constraint: auto`` solves without the acceleration limit
    in the NLP first: a fixed horizon (a free one is planned with it in the NLP, where
    it may bound the duration)."""
    return problem.max_acceleration is not None and problem.horizon is not None


def _worth_the_constraint(checked: Plan) -> bool:
    """True when a plan solved with a limit left out of the NLP failed in a way the
    limit in the NLP may mend: not when it stopped at a time limit or on a signal, and
    not when a precheck found the problem infeasible (the same with the limit)."""
    return checked.status in ("solver_failed", "verification_failed")


def _after_check(constrained: Plan, checked: Plan, left_out: dict[str, bool]) -> Plan:
    """The plan solved with the limits in the NLP, with the first attempt (with those of
    ``left_out`` left to the check) on record as ``speed_check_first`` and/or
    ``acceleration_check_first`` (the same attempt when both were left out), and its
    time and iterations in the totals once."""
    for name, out in left_out.items():
        if not out:
            continue
        peak = None if checked.limits is None else getattr(checked.limits, f"peak_{name}")
        constrained.solver[f"{name}_check_first"] = {
            "status": checked.status,
            f"peak_{name}": None if peak is None or not math.isfinite(peak) else float(peak),
            "iterations": int(checked.solver.get("iterations_total", 0)),
            "t_solve": float(checked.solver.get("t_solve_total", 0.0)),
        }
    for key in _TOTALS:
        total = f"{key}_total"
        if total in constrained.solver and total in checked.solver:
            constrained.solver[total] += checked.solver[total]
    return constrained


def _plan_solved(
    problem: PlanningProblem,
    options: PlannerOptions,
    warm_start: Plan | None,
    tight: bool | None,
) -> Plan:
    """:func:`_plan_problem` past the precheck, with ``options.speed_constraint``
    resolved to ``"nlp"`` or ``"check"`` (``tight``: :func:`_tight_horizon`)."""
    s_min = _s_min(problem, options)
    fastest = _fastest_first(problem, options, tight)
    if fastest is not None and fastest.success:
        if warm_start is None:
            warm_start = fastest  # time-stretched to the horizon: under the limit throughout
        if fastest.duration > problem.horizon:
            budget = min(options.max_iterations, TIGHT_HORIZON_ITERATIONS)
            options = replace(options, max_iterations=budget)
    intervals = [options.intervals_per_phase] * len(problem.cells)
    rounds_used = 0
    if warm_start is not None and warm_start.has_trajectory:
        # A warm start from a polished plan of as many phases: start on its refined
        # mesh. Its refinement rounds count against max_mesh_refinements, so that a warm
        # re-solve ends on the mesh a cold solve of the same problem would reach.
        mesh = warm_start.solver.get("intervals")
        if mesh is not None and len(mesh) == len(intervals):
            intervals = [max(int(n), m) for n, m in zip(mesh, intervals, strict=True)]
            rounds_used = int(warm_start.solver.get("mesh", {}).get("rounds", 0))
    totals = {"t_build": 0.0, "t_solve": 0.0, "t_verify": 0.0, "iterations": 0, "refinements": 0}
    first = _direct_options(problem, options)
    initial = list(intervals)
    result, margin = _solve_contained(
        problem, first, intervals, options.margin, s_min, warm_start, totals
    )
    direct: str | None = None
    if first is not options:
        if not _worth_the_continuation(result):
            options = first  # solved at the final weight: nothing left to continue
            direct = "kept"
        else:
            # The direct solve failed: the continuation, cold with ``regularization``
            # (smoother accelerations) and warm down to the final weight (_polish).
            direct = f"not kept: {result.diagnosis}"
            intervals = list(initial)
            result, margin = _solve_contained(
                problem, options, intervals, options.margin, s_min, warm_start, totals
            )
    if _numerical_failure(result):
        # IPOPT stopped on numerics (a step it could not compute, NaNs near s -> 0), not
        # on the problem: retry once, cold, on a mesh twice as fine with a ten times larger
        # regulariser (smoother accelerations) and variance floor (at most half the
        # start's smallest variance). The retry is verified like any plan.
        retry = replace(options, regularization=10.0 * options.regularization)
        intervals = [2 * n for n in intervals]
        first_status = result.solver.get("return_status")
        s_retry = max(s_min, min(10.0 * s_min, 0.5 * min(variances(problem.start))))
        result, margin = _solve_contained(
            problem, retry, intervals, options.margin, s_retry, None, totals
        )
        options, s_min = retry, s_retry
        polished = _polish(
            problem, options, intervals, margin, s_min, result, totals, rounds_used, direct
        )
        polished.solver["retried_after"] = first_status
        return _with_fastest(polished, fastest, options)
    polished = _polish(
        problem, options, intervals, margin, s_min, result, totals, rounds_used, direct
    )
    return _with_fastest(polished, fastest, options)


def _slowed_down(fastest: Plan, failed: Plan, options: PlannerOptions) -> Plan:
    """The minimum-time plan run slower to fill the failed plan's fixed horizon, verified.

    Time scaled by k = horizon / duration keeps the path (so containment and the
    separation), divides every rate by k (so every speed: under the limit, the rest at
    both ends kept) and the kinetic energy by k. It is a plan of the problem, not its
    energy optimum: it is returned only when the fixed-horizon solve failed, verified
    like any plan, with a warning saying so. Measured on paper-tunnel-bodies at a 10 s
    horizon (the fastest plan 9.88 s): the fixed solve broke the limit between its
    nodes three times (8.58 at the end), the slowed plan verifies.
    """
    problem = failed.problem
    k = problem.horizon / fastest.duration
    states = fastest.states.copy()
    states[..., STATE_DIM:] /= k
    breaks = fastest.breakpoints * k
    phases = tuple(replace(ph, start=ph.start * k, end=ph.end * k) for ph in fastest.phases)
    weights = collocation(fastest.degree, fastest.scheme).B
    record = {key: value for key, value in fastest.solver.items() if key != "fastest"}
    record["slowed_down"] = {
        "from_duration": float(fastest.duration),
        "factor": float(k),
        "fixed_solve": failed.diagnosis,
    }
    common = {
        "problem": problem,
        "duration": float(breaks[-1]),
        "cost": _cost_of(problem, weights, states, breaks, 0.0),
        "phases": phases,
        "solver": record,
        "scheme": fastest.scheme,
        "nodes": fastest.nodes,
        "breakpoints": breaks,
        "states": states,
        "interval_phase": fastest.interval_phase,
    }
    draft = Plan(status="solver_failed", diagnosis="", **common)
    slowed = _verified(draft, options, "Solve_Succeeded", common)
    warning = (
        f"the fixed-horizon solve failed ({failed.status}); this is the minimum-time plan "
        f"({fastest.duration:.4g} s) slowed down to the {problem.horizon:.4g} s horizon: "
        "verified, but not the energy optimum"
    )
    return replace(slowed, warnings=(*slowed.warnings, warning))


#: A fixed horizon shorter than this many times the speed limit's lower bound (the
#: centroid's shortest path / max_speed) is first compared with a minimum-time plan.
TIGHT_HORIZON_FACTOR = 2.0

#: IPOPT iterations of a fixed-horizon solve whose horizon is shorter than its fastest
#: plan. Warm from that plan sped up to the horizon, a plan near it would take few (the
#: energy plans take 30 to 60 from a cold guess); without one IPOPT presses on the limit
#: with a regularised, nonconvex KKT system (paper-tunnel-bodies at 8.5 s: 390 iterations
#: in 90 s, 4 to 7 line-search trials each, and no plan).
TIGHT_HORIZON_ITERATIONS = 30


def _fastest_first(
    problem: PlanningProblem, options: PlannerOptions, tight: bool | None
) -> Plan | None:
    """The minimum-time plan of a problem whose fixed horizon the speed limit may not
    allow, or None (no speed limit, a free horizon, or a horizon with room to spare).

    A horizon between the limit's lower bound (the precheck's) and the fastest plan the
    NLP has is what a fixed-horizon solve fails on slowly: paper-tunnel-bodies with
    horizon 8.5 s ran 390 IPOPT iterations in 90 s without a plan (stopped by a 90 s time
    limit), where its minimum-time plan (9.88 s) takes two solves and about 2 s; with
    the budget below the failure takes 4.6 s in all. Planned first, that plan
    is the fixed solve's warm start (time-stretched to the horizon it is under the limit
    everywhere), and when it is longer than the horizon the fixed solve gets
    :data:`TIGHT_HORIZON_ITERATIONS` iterations and its failure says how long the fastest
    plan takes (:func:`_with_fastest`). ``tight``: :func:`_tight_horizon` of the problem.
    """
    if tight is not True:
        return None
    progress.note("the fastest plan the speed limit allows", part="solve")
    fastest = replace(problem, horizon=None, energy_weight=0.0, time_weight=1.0)
    return _plan_problem(fastest, options, None)


def _with_fastest(result: Plan, fastest: Plan | None, options: PlannerOptions) -> Plan:
    """``result`` with the minimum-time plan of :func:`_fastest_first` on record. When
    ``result`` failed: if the fastest plan fits the horizon, that plan slowed down to it
    (:func:`_slowed_down`) when it verifies; if it is longer, the diagnosis says how long
    it takes and the top speed that would run it in the horizon (the same path with
    every speed scaled by duration / horizon: containment and separation do not depend
    on time)."""
    if fastest is None:
        return result
    result.solver["fastest"] = {
        "status": fastest.status,
        "duration": float(fastest.duration) if fastest.success else None,
        "iterations": int(fastest.solver.get("iterations_total", 0)),
    }
    horizon, v_max = result.problem.horizon, result.problem.max_speed
    if result.success or not fastest.success:
        return result
    if fastest.duration <= horizon:
        slowed = _slowed_down(fastest, result, options)
        return slowed if slowed.success else result
    hint = fastest_plan_hint(horizon, v_max, fastest.duration)
    return replace(result, diagnosis=f"{hint} The fixed horizon's solve: {result.diagnosis}")


def _objective_options(problem: PlanningProblem, options: PlannerOptions) -> PlannerOptions:
    """A minimum-time plan (energy weight 0, free horizon) keeps the regulariser at
    ``options.regularization``: no continuation, no error-driven mesh refinement.

    Its regulariser is what bounds the accelerations (nothing else does), and lowering
    it makes the shape rates chatter between the nodes: on paper-tunnel-bodies with
    point robots, one solve on the default mesh, the dense peak speed was 8.056, 8.169,
    9.011 and 9.052 against max_speed 8 at weights 1e-4, 1e-5, 1e-6 and 1e-7, for
    durations only 2.9 % shorter at the last (9.227 -> 8.956 s, and not verifiable).
    The mesh refinement follows the energy's collocation defect, which is not the
    objective here; the energy claim is still checked and refines when it fails.
    """
    if problem.energy_weight > 0.0 or problem.horizon is not None:
        return options
    return replace(options, final_regularization=None, max_mesh_refinements=0)


#: IPOPT iterations the first solve at the final weight may take before the continuation
#: takes over (the bundled tunnels took at most 79).
DIRECT_ITERATION_BUDGET = 150

#: The largest fraction of ``max_speed`` a refinement keeps free at the nodes.
_SPEED_MARGIN_CAP = 0.5


def _direct_options(problem: PlanningProblem, options: PlannerOptions) -> PlannerOptions:
    """The options of the first solve: directly at ``final_regularization`` when set.

    Solving cold at the final weight reached the plan of the continuation 1e-4 -> 1e-7
    (energies equal to 1e-9 on the paper tunnel and tunnel-angled) with one solve and
    one built solver instead of two: on the paper tunnel in 33 IPOPT iterations against
    53 for the continuation, on tunnel-angled in 79 against 66 (10 intervals of degree
    5), where it costs about the same. The continuation stays as the fallback
    (:func:`plan_problem`), and is the first solve of a problem with the speed limit
    or the exact separation (``separation: flow``) in the NLP: on paper-tunnel-bodies
    with the limit in the NLP the direct solve took 195 iterations and 54 s at a 12.5 s
    horizon, the continuation 191 and 5.5 s; with ``flow`` 643 iterations and 40 s
    against 493 and 20 s. With the variance bound (and the limit left to the check) the
    direct solve is the faster: 27 iterations and 0.44 s against 39 and 0.62 s on
    paper-tunnel-bodies, the same energy to 1e-9. The direct solve is also capped at
    :data:`DIRECT_ITERATION_BUDGET` iterations, so that a problem it suits badly falls
    back soon.
    """
    final = options.final_regularization
    if final is None or final >= options.regularization:
        return options
    if _speed_in_nlp(problem, options) or _acceleration_in_nlp(problem, options):
        return options
    if separation_method(problem, options.separation) == "flow":
        return options
    budget = min(options.max_iterations, DIRECT_ITERATION_BUDGET)
    return replace(options, regularization=final, max_iterations=budget)


def _worth_the_continuation(result: Plan) -> bool:
    """True when a direct solve at the final weight failed in a way the continuation
    (a cold solve with the larger weight first) may mend: not when it verified, and
    not when IPOPT found the constraints locally infeasible (a property of the problem).

    A failed energy claim alone counts: a plan that barely moves (an empty goal and a
    time weight: duration 2e-6 s, energy 2e-14) failed it directly at 1e-7 and
    verified by the continuation (found by tests/test_fuzz.py)."""
    if result.success:
        return False
    if result.status not in ("solver_failed", "verification_failed"):
        return False  # e.g. stopped by a time limit or a signal
    return result.solver.get("return_status") != "Infeasible_Problem_Detected"


#: IPOPT statuses that say the numerics failed rather than the problem.
_NUMERICAL_FAILURES = frozenset(
    {"Error_In_Step_Computation", "Restoration_Failed", "Invalid_Number_Detected"}
)


def _numerical_failure(result: Plan) -> bool:
    return (
        result.status == "solver_failed"
        and result.solver.get("return_status") in _NUMERICAL_FAILURES
    )


_TOTALS = ("t_build", "t_solve", "t_verify", "iterations")


def _add_totals(result: Plan, totals: dict[str, float]) -> None:
    for key in _TOTALS:
        totals[key] += result.solver[key]
    _keep_totals(result, totals)


def _solve_contained(
    problem: PlanningProblem,
    options: PlannerOptions,
    intervals: list[int],
    margin: float,
    s_min: float,
    warm: Plan | None,
    totals: dict[str, float],
) -> tuple[Plan, float]:
    """Solve, and refine the phase that clips between nodes (``intervals`` in place).

    A plan that breaks only the speed limit between its nodes (where the limit binds
    along an arc: a minimum-time plan) is re-solved warm on the same mesh (the same
    built solver, its multipliers reused) with twice the fraction of ``max_speed`` it
    overshot by kept free at the nodes (``speed_margin``, carried by the plan's
    ``solver`` record to the warm solves after it). The mesh is kept: a finer phase
    moved the overshoot to another phase rather than removing it (paper-tunnel-bodies
    at a 10 s horizon: 8.022 in phase 1, then 8.581 in phase 2 after doubling phase 1).
    Measured on paper-tunnel-bodies at minimum time: 8.021 against 8 at first, 7.976
    after one re-solve of 6 iterations. An acceleration limit broken between the nodes
    is treated alike (``acceleration_margin``): on paper-tunnel-bodies with
    max_acceleration 20 (before the rate was made continuous at interval starts),
    doubling the phases ended at 20.35 after two refinements.

    Returns the plan and the margin it was solved with.
    """
    previous = warm
    refinement = 0
    same = warm is not None and warm.problem is problem  # not the fastest plan's margin
    speed_margin = float(warm.solver.get("speed_margin", 0.0)) if same else 0.0
    push_margin = float(warm.solver.get("acceleration_margin", 0.0)) if same else 0.0
    while True:
        result = _solve_once(
            problem, options, tuple(intervals), margin, s_min, previous,
            speed_margin=speed_margin, acceleration_margin=push_margin,
        )  # fmt: skip
        _add_totals(result, totals)
        if result.status != "verification_failed":
            return result, margin
        contained = result.verification.contained
        limits_broken = result.limits is not None and not result.limits.ok
        if contained and not limits_broken:
            return result, margin  # a failed claim (goal, start...): refining won't fix it
        if refinement == options.max_refinements:
            return result, margin
        limits = result.limits
        over = _overshoot(limits, "speed") if contained else 1.0
        if over > 1.0 and not _speed_in_nlp(problem, options):
            return result, margin  # no speed constraint in the NLP to keep room under
        push = _overshoot(limits, "acceleration") if contained else 1.0
        if push > 1.0 and not _acceleration_in_nlp(problem, options):
            return result, margin  # no acceleration constraint in the NLP either
        if over > 1.0:  # keep the overshoot (and as much again) free at the nodes
            speed_margin = _grown_margin(speed_margin, over)
        if push > 1.0:
            push_margin = _grown_margin(push_margin, push)
        if not ((over > 1.0 or push > 1.0) and _separation_kept(limits)):
            worst = int(limits.worst_phase if contained else result.verification.worst_phase)
            intervals[worst] *= 2
        if not contained and refinement >= 1 and math.isfinite(result.verification.min_clearance):
            margin += 2.0 * max(-result.verification.min_clearance, 0.0)
        previous = result
        refinement += 1
        totals["refinements"] += 1


def _overshoot(limits: LimitsCheck | None, name: str) -> float:
    """peak / limit of a checked plan for ``name`` ("speed" or "acceleration"; 1 without
    that limit)."""
    limit = None if limits is None else getattr(limits, f"max_{name}")
    peak = None if limits is None else getattr(limits, f"peak_{name}")
    if limit is None or peak is None or not math.isfinite(peak):
        return 1.0
    return float(peak / limit)


def _grown_margin(margin: float, over: float) -> float:
    """The fraction of a limit kept free at the nodes after a plan overshot it between
    them by the factor ``over``: the overshoot and as much again (up to the cap)."""
    return min(1.0 - (1.0 - margin) / over**2, _SPEED_MARGIN_CAP)


def _separation_kept(limits: LimitsCheck) -> bool:
    """True unless the plan's pair distance bound is below what the bodies need."""
    bound, need = limits.pair_distance_bound, limits.required_pair_distance
    return bound is None or need is None or bound >= need


def _only_energy_failed(result: Plan) -> bool:
    """True when a plan verified except for its ``energy`` claim (a mesh too coarse)."""
    v = result.verification
    if result.status != "verification_failed" or v is None or not v.contained:
        return False
    if result.limits is not None and not result.limits.ok:
        return False
    return {c.name for c in v.claims if not c.ok} == {"energy"}


def _polish(
    problem: PlanningProblem,
    options: PlannerOptions,
    intervals: list[int],
    margin: float,
    s_min: float,
    result: Plan,
    totals: dict[str, float],
    rounds_used: int = 0,
    direct: str | None = None,
) -> Plan:
    """Regulariser continuation and error-driven mesh refinement of a solved plan.

    From a plan that verified (or failed only its ``energy`` claim): unless it was
    solved at ``options.final_regularization`` already (``direct``, see
    :func:`plan_problem`), re-solve warm with that weight on the same built solver; then, up to
    ``options.max_mesh_refinements - rounds_used`` times, double the intervals of every phase whose
    collocation defect energy (:func:`mesh_errors`) exceeds ``options.mesh_tolerance``
    and re-solve warm. Each re-solve that clips between nodes is refined like the
    first solve (:func:`_solve_contained`); a round whose plan still does not verify
    is discarded: the last verified plan is returned, with what happened in
    ``plan.solver["mesh"]``.
    """
    final = options.final_regularization
    record: dict[str, Any] = {
        "regularization": [float(options.regularization)],
        "rounds": rounds_used,  # counting those of the warm start's plan
        "stopped": "converged",
    }
    if direct is not None:
        record["direct"] = direct  # the first solve at the final weight: kept or why not
    if not (result.success or _only_energy_failed(result)):
        return _mesh_record(result, record)
    best = result
    binding = float(best.solver.get("speed_margin", 0.0)) > 0.0
    if binding and final is not None and final < options.regularization:
        # The plan needed room under the speed limit at its nodes (_solve_contained): the
        # limit binds along an arc, where a lower weight makes the rates chatter between
        # the nodes (see _objective_options). On paper-tunnel-bodies with a 10 s horizon
        # the continuation to 1e-7 broke the limit by 6 % and then failed after 637
        # iterations (63 s); the plan at the first weight had verified.
        record["stopped"] = (
            f"the speed limit binds (speed_margin {best.solver['speed_margin']:.3g}): the "
            f"regulariser stays at {options.regularization:g}"
        )
        return _mesh_record(_keep_totals(best, totals), record)
    if final is not None and final < options.regularization:
        options = replace(options, regularization=final)
        trial = list(intervals)
        candidate, trial_margin = _solve_contained(
            problem, options, trial, margin, s_min, best, totals
        )
        grew = float(candidate.solver.get("speed_margin", 0.0)) > 0.0
        if grew and (candidate.success or _only_energy_failed(candidate)):
            # The lower weight broke the speed limit between the nodes and verified only
            # with room kept under it (paper-tunnel-bodies, 12.5 s horizon: 9.063 at
            # 1e-7, then a 22 % speed margin and a peak of 7.09): slower than the plan
            # at the first weight (peak 7.93), so that plan is kept.
            record["stopped"] = (
                f"continuation to {final:g} not kept: it broke the speed limit between the "
                f"nodes (a speed margin of {candidate.solver['speed_margin']:.3g} was needed)"
            )
            return _mesh_record(_keep_totals(best, totals), record)
        if candidate.success or _only_energy_failed(candidate):
            intervals[:], margin = trial, trial_margin
            best = candidate
            record["regularization"].append(float(final))
        else:
            record["stopped"] = f"continuation to {final:g} not kept: {candidate.diagnosis}"
            return _mesh_record(_keep_totals(best, totals), record)
    budget = max(options.max_mesh_refinements - rounds_used, 0)
    while budget > 0 or _only_energy_failed(best):
        # A plan that fails only its energy claim is refined past the budget, up to the
        # interval cap: the NLP's Radau quadrature of the terms s_k'^2 / (4 s_k) of (40)
        # misses the dense integral where s_k grows by orders of magnitude in one
        # interval (the fuzz's 3 robots, s2 x 2550 from rest: 2.8 %, 0.36 %, 0.011 %
        # at 8, 16, 32 intervals), and a finer mesh is what fixes it (issue 10).
        budget -= 1
        # Where the defect sits is not where the energy is lost: on the paper tunnel,
        # doubling the two phases with the largest defect gained 0.0005 % of the
        # energy, doubling all three 0.09 %. So the sum decides and every phase is
        # refined (up to the interval cap).
        if best.success and sum(mesh_errors(best)) <= options.mesh_tolerance:
            break
        coarse = [
            k for k in range(len(intervals)) if 2 * intervals[k] <= limits.MAX_INTERVALS_PER_PHASE
        ]
        if not coarse:
            break
        trial = list(intervals)
        for k in coarse:
            trial[k] *= 2
        candidate, trial_margin = _solve_contained(
            problem, options, trial, margin, s_min, best, totals
        )
        record["rounds"] += 1
        if not (candidate.success or (_only_energy_failed(candidate) and not best.success)):
            record["stopped"] = f"round {record['rounds']} not kept: {candidate.diagnosis}"
            break
        # The finer NLP holds (nearly) the coarser solution, so a higher cost is another,
        # worse local minimum (seen once: the paper tunnel with N = 10, +5 %): not kept.
        # Unless the coarser plan failed its energy claim: its cost is then the coarse
        # quadrature's, too low (the fuzz's 3 robots in an octagon: 1.47265 reported,
        # its energy 4.1 % under the dense integral; the finer plan's 1.47339 verified).
        if best.success and candidate.cost["total"] > best.cost["total"] * (1.0 + 1e-4):
            record["stopped"] = (
                f"round {record['rounds']} not kept: a worse local minimum (total cost "
                f"{candidate.cost['total']:.9g} > {best.cost['total']:.9g})"
            )
            break
        best = candidate
        intervals[:], margin = trial, trial_margin
    if record["stopped"] == "converged" and sum(mesh_errors(best)) > options.mesh_tolerance:
        record["stopped"] = "mesh_tolerance not reached (max_mesh_refinements or the interval cap)"
    return _mesh_record(_keep_totals(best, totals), record)


def _keep_totals(result: Plan, totals: dict[str, float]) -> Plan:
    result.solver.update({f"{k}_total": totals[k] for k in _TOTALS})
    result.solver["refinements"] = int(totals["refinements"])  # of every solve so far
    return result


def _mesh_record(result: Plan, record: dict[str, Any]) -> Plan:
    """Store the refinement record and the final discrepancies in ``plan.solver``."""
    if result.has_trajectory and math.isfinite(result.cost.get("kinetic_energy", math.nan)):
        kinetic = result.cost["kinetic_energy"]
        record["mesh_errors"] = [float(e) for e in mesh_errors(result)]
        dense = float(dense_energy(result).sum())
        record["energy_discrepancy"] = abs(dense - kinetic) / kinetic if kinetic > 0 else 0.0
        energy = result.cost.get("energy", 0.0)
        record["regularization_share"] = (
            result.cost["regularization"] / energy if energy > 0 else math.nan
        )
    result.solver["mesh"] = record
    return result


#: Gauss-Legendre points per interval of the dense energy evaluations.
DENSE_POINTS = 24


def _dense_rates(plan_: Plan, points: int = DENSE_POINTS) -> tuple[NDArray, NDArray, NDArray]:
    """(rate(a, a'), rate(a, v), weights x h) at Gauss-Legendre points, (K, q) each."""
    tau, w = gauss_legendre(points)
    values, derivs = lagrange_basis(plan_.nodes, tau)
    h = np.diff(plan_.breakpoints)
    a_nodes = plan_.states[:, :, :STATE_DIM]
    a = np.einsum("qr,krc->kqc", values, a_nodes).reshape(-1, STATE_DIM)
    da = (np.einsum("qr,krc->kqc", derivs, a_nodes) / h[:, None, None]).reshape(-1, STATE_DIM)
    v = np.einsum("qr,krc->kqc", values, plan_.states[:, :, STATE_DIM:]).reshape(-1, STATE_DIM)
    n = plan_.problem.n_robots
    shape = (h.size, points)
    rate_da = energy_rate(a, da, n).reshape(shape)
    rate_v = energy_rate(a, v, n).reshape(shape)
    return rate_da, rate_v, h[:, None] * w[None, :]


def dense_energy(plan_: Plan, points: int = DENSE_POINTS) -> NDArray[np.float64]:
    """Kinetic energy of each interval of the plan's polynomials, shape (K,).

    sum_i ||u_i||^2 of [BK04] (40) at a(t) and its exact derivative (what
    :meth:`Plan.sample` and plan.csv give), integrated by Gauss-Legendre with
    ``points`` points per interval: the dense counterpart of the NLP's quadrature.
    """
    rate_da, _, weights = _dense_rates(plan_, points)
    return np.sum(rate_da * weights, axis=1)


def mesh_errors(plan_: Plan, points: int = DENSE_POINTS) -> list[float]:
    """Collocation defect energy of each phase, relative to the plan's kinetic energy.

    The NLP collocates a' = v only at the collocation points; between them the
    velocity state polynomial v and the derivative a' of the a polynomial differ, by
    the local error of the mesh. Per phase: the sum over its intervals of
    |integral of rate(a, v) - integral of rate(a, a')| (Gauss-Legendre, ``points`` per
    interval), divided by the plan's kinetic energy. It halves with each doubling of
    the intervals on the bundled tunnels, as the gap to a 4x finer solve does.
    """
    rate_da, rate_v, weights = _dense_rates(plan_, points)
    defect = np.abs(np.sum((rate_v - rate_da) * weights, axis=1))
    kinetic = float(plan_.cost.get("kinetic_energy", np.sum(rate_da * weights)))
    scale = kinetic if kinetic > 0 else 1.0
    phase = np.asarray(plan_.interval_phase)
    return [float(defect[phase == k].sum() / scale) for k in range(len(plan_.phases))]


def replan(
    previous: Plan,
    start: Any,
    t_now: float = 0.0,
    options: PlannerOptions | None = None,
    *,
    start_rate: Any = None,
) -> Plan:
    """Re-plan from an observed start state at time ``t_now`` of a previous plan, fast.

    The previous plan is re-timed from ``t_now`` (its polynomials sampled at the new
    node times shifted by ``t_now``; phases already finished are dropped, with their
    cells) and used as the initial point of one warm IPOPT solve on the same mesh: no
    continuation, no refinement, and no rebuild when nothing was dropped (the built
    solver is cached by structure). IPOPT stops at ``options.replan_tolerance``
    (default 1e-6) rather than ``options.tolerance``. The result is verified exactly
    as :func:`plan`'s (containment and every claim, the ``energy`` claim included); a
    plan that does not verify says why, and a full :func:`plan` of ``result.problem``
    may then help.

    Parameters
    ----------
    previous : Plan
        A plan with a trajectory, solved in this process (its ``warm`` data is used).
    start : array_like, shape (5,)
        The observed abstract state a = (mu_x, mu_y, theta, s1, s2) at ``t_now``.
    t_now : float
        Seconds since the previous plan's start, in [0, T).
    options : PlannerOptions, optional
        Defaults to ``PlannerOptions()``; the weight used is ``final_regularization``
        (the weight the previous plan ended with) when set, and IPOPT's tolerance
        ``replan_tolerance``.
    start_rate : array_like, shape (5,), optional
        a_dot at ``t_now``, the rate the group already moves at (the loop's last
        command): the new plan starts with it, so tracking it does not make the
        command jump. None: from rest (a_dot = 0 is imposed, as for every plan).

    The initial point starts at ``start`` and fades back onto the previous plan; the
    previous multipliers start IPOPT when the NLPs correspond
    (:func:`planner.transcription.replan_multipliers`). The density floor of
    ``min_area_ratio`` is the previous plan's (see :func:`_kept_area_floor`).

    Returns
    -------
    Plan
        With ``solver["replan"] = {"t_now": ..., "dropped_phases": ..., "multipliers":
        whether the previous multipliers were carried over}``.
    """
    if not isinstance(previous, Plan) or not previous.has_trajectory or not previous.warm:
        raise ValueError("previous: expected a solved Plan with a trajectory from this process")
    a0 = np.asarray(start, dtype=float)
    if a0.shape != (STATE_DIM,) or not np.all(np.isfinite(a0)):
        raise ValueError(
            f"start: expected 5 finite numbers (mu_x, mu_y, theta, s1, s2), got {start!r}"
        )
    if not (a0[S1] > 0.0 and a0[S2] > 0.0):
        raise ValueError(
            f"start: expected s1, s2 > 0 ([BK04] Remark 4), got s1 = {a0[S1]:.6g}, "
            f"s2 = {a0[S2]:.6g}"
        )
    T = float(previous.duration)
    if not (math.isfinite(t_now) and 0.0 <= t_now < T):
        raise ValueError(f"t_now: expected a time in [0, {T:.6g}) s, got {t_now!r}")
    options = _replan_options(previous, options)
    old = previous.problem
    first = int(previous.phase_of(np.array([t_now]))[0])
    horizon = None if old.horizon is None else old.horizon - t_now
    rate = None if start_rate is None else np.asarray(start_rate, dtype=float)
    problem = replace(old, start=a0, cells=old.cells[first:], horizon=horizon, start_rate=rate)
    s_min = _s_min(problem, options)
    options = _fit_start(problem, options)
    intervals = tuple(int(n) for n in previous.solver["intervals"][first:])
    margin = float(previous.solver.get("margin", options.margin))
    speed_margin = float(previous.solver.get("speed_margin", 0.0))
    push_margin = float(previous.solver.get("acceleration_margin", 0.0))
    # The shifted initial point: phase durations from t_now on, the previous plan's
    # (a, a_dot) state polynomials at the shifted node times.
    ends = np.array([ph.end for ph in previous.phases[first:]])
    begins = np.concatenate([[t_now], ends[:-1]])
    durations = np.maximum(ends - begins, 1e-9 * T)
    data = previous.warm
    old_scaling: Scaling = data["scaling"]
    scaling = scaling_for(problem, horizon if horizon is not None else old_scaling.time)
    tr, _ = get_transcription(_structure(problem, options, intervals), options)
    new_breaks, node_t, _ = _node_times(durations, intervals, tr.colloc.tau)
    states = _states_at(previous, t_now + node_t.ravel()).reshape(*node_t.shape, 2 * STATE_DIM)
    # From an observed start off the plan (a push), the plan's states rejoin the plan
    # over half of what is left of the current phase, and at least 2 % of what is left
    # of the plan (a current phase about to end would otherwise make the fade, and its
    # velocities, arbitrarily steep). Measured: the replan after paper-tunnel-push's
    # push took 14 IPOPT iterations (25 without the fade, 30 with a floor of 10 %), and
    # replans of l-corridor from a pushed start 1e-2, 1e-4 and 1e-6 s before its phase
    # switch 10, 14 and 9 (19, 56 and 363 without the floor).
    _blend_into(states, node_t, a0, max(0.5 * durations[0], 0.02 * float(durations.sum())))
    states[0, 0] = np.concatenate([a0, problem.initial_rate])
    t_ref = horizon if horizon is not None else old_scaling.time
    z0 = tr.pack(durations / t_ref, states / scaling.state)
    # The previous multipliers are a warm start too, each row's from the old row of the
    # same kind at the same time (the intervals of the current phase are shorter now:
    # each takes the rows of the old interval holding its midpoint), times the ratio of
    # the time scales: the scaled energy of a given motion is proportional to T_ref,
    # and the containment and collocation rows do not change with it, so their
    # multipliers scale with the objective. Measured on paper-tunnel-push, replanning
    # every 0.5 s: the replans of the later phases took 1 IPOPT iteration instead of 2.
    ratio = t_ref / old_scaling.time
    breaks = previous.breakpoints
    middle = t_now + 0.5 * (new_breaks[:-1] + new_breaks[1:])
    source = np.clip(np.searchsorted(breaks, middle, side="right") - 1, 0, breaks.size - 2)
    carried = replan_multipliers(
        data["structure"], data["g_blocks"], tr, first, source, data["lam_x"], data["lam_g"]
    )
    lam: dict[str, NDArray] = {}
    if carried is not None:
        lam = {"lam_x0": ratio * carried[0], "lam_g0": ratio * carried[1]}
    result = _solve_once(
        problem, options, intervals, margin, s_min, None, initial=(scaling, z0, lam),
        speed_margin=speed_margin, acceleration_margin=push_margin,
        tolerance=options.replan_tolerance, area_floor=_kept_area_floor(previous, a0),
    )  # fmt: skip
    result.solver["replan"] = {
        "t_now": float(t_now), "dropped_phases": first, "multipliers": carried is not None
    }  # fmt: skip
    return result


def prepare_replans(previous: Plan, options: PlannerOptions | None = None) -> float:
    """Build ahead of time the NLPs and solvers that :func:`replan` of ``previous`` uses.

    A replan solves the NLP of the phases left at ``t_now``: the previous plan's, or a
    shorter one once phases have finished. This builds each of them (the previous
    plan's and those without its first 1, 2, ... phases) with the IPOPT solver a replan
    picks at ``options.replan_tolerance`` (warm when the previous multipliers carry
    over, :func:`planner.transcription.replan_multipliers`, else cold), into the cache
    of built solvers. A replan then builds only for a problem whose NLP differs from
    its plan's in more than the phases left (the robots' separation of another kind,
    with the loop's new closest pair) or once more than the cache's 16 NLPs were built.
    On paper-tunnel-push (3 phases, replanning every 0.5 s, 2026-12-22) the first
    replan had taken 264 ms with a build of 102 ms, and the replans after a phase
    switch built for 36 to 68 ms each.

    Parameters
    ----------
    previous : Plan
        A plan with a trajectory, solved in this process.
    options : PlannerOptions, optional
        As given to :func:`replan`.

    Returns
    -------
    float
        Seconds spent (0 when everything was built already).
    """
    if not isinstance(previous, Plan) or not previous.has_trajectory or not previous.warm:
        raise ValueError("previous: expected a solved Plan with a trajectory from this process")
    t0 = time.perf_counter()
    options = _replan_options(previous, options)
    old = previous.problem
    intervals = tuple(int(n) for n in previous.solver["intervals"])
    base: Structure = previous.warm["structure"]
    for first in range(len(intervals)):
        structure = _structure(replace(old, cells=old.cells[first:]), options, intervals[first:])
        tr, _ = get_transcription(structure, options)
        carried = multipliers_carry_over(base, structure, first)
        tr.solver(warm=carried, tolerance=options.replan_tolerance)
    return time.perf_counter() - t0


def _blend_into(states: NDArray, node_t: NDArray, a0: NDArray, length: float) -> None:
    """Move the shifted previous plan's states (K, d + 1, 10) at the node times (from
    t_now) so that they start at a0 and rejoin the plan over ``length`` seconds: the
    offset a0 - a(t_now) fades by a smoothstep (multiplicatively for s1, s2, which stay
    positive), and the velocity states take the fade's derivative."""
    a = states[..., :STATE_DIM]
    v = states[..., STATE_DIM:]
    offset = a0 - a[0, 0]
    log_ratio = np.log(a0[[S1, S2]] / a[0, 0, [S1, S2]])
    x = np.clip(node_t / max(length, 1e-12), 0.0, 1.0)[..., None]
    fade = (1.0 - x) ** 2 * (1.0 + 2.0 * x)  # 1 -> 0, flat at both ends
    slope = np.where(x < 1.0, -6.0 * x * (1.0 - x), 0.0) / max(length, 1e-12)
    for k in (INDEX["mu_x"], INDEX["mu_y"], INDEX["theta"]):
        a[..., k] += offset[k] * fade[..., 0]
        v[..., k] += offset[k] * slope[..., 0]
    for j, k in enumerate((S1, S2)):
        factor = np.exp(log_ratio[j] * fade[..., 0])
        v[..., k] = v[..., k] * factor + a[..., k] * factor * log_ratio[j] * slope[..., 0]
        a[..., k] *= factor


def _kept_area_floor(previous: Plan, start: NDArray) -> float | None:
    """The density floor of a replan: its previous plan's, or the observed start's
    s1 s2 when a disturbance left the group denser than that. Down a chain of replans
    it is so the first plan's (``min_area_ratio`` of the group at its first start)
    until a disturbance lowers it, and the lower floor is then kept.

    A floor taken from each replan's own start would let the group get denser at every
    replan: on paper-tunnel-push (ratio 0.25), replanning at t = 3 s, where the area is
    already 0.25 of the start's, allowed 0.0625 of it (and took 7 IPOPT iterations
    against 2).
    """
    floor = previous.solver.get("area_floor")
    if floor is None:
        return None
    return min(float(floor), float(start[INDEX["s1"]] * start[INDEX["s2"]]))


def _replan_options(previous: Plan, options: PlannerOptions | None) -> PlannerOptions:
    """The options of a replan of ``previous``: the weight it ended with, and the same
    choices of where its limits are kept (so that its structure and multipliers are
    reused; a replan that breaks a limit says so, like any plan)."""
    options = PlannerOptions() if options is None else options
    if options.final_regularization is not None:
        options = replace(options, regularization=min(options.regularization,
                                                      options.final_regularization))  # fmt: skip
    if options.speed_constraint == "auto":  # the previous plan's choice (see plan_problem)
        kept = "check" if previous.solver.get("speed_constraint") == "check" else "nlp"
        options = replace(options, speed_constraint=kept)
    if options.acceleration_constraint == "auto":
        kept = "check" if previous.solver.get("acceleration_constraint") == "check" else "nlp"
        options = replace(options, acceleration_constraint=kept)
    return options


def _states_at(plan_: Plan, times: NDArray) -> NDArray[np.float64]:
    """The (a, a_dot) state polynomials of a plan at times (clipped to [0, T]), (m, 10)."""
    breaks = plan_.breakpoints
    t = np.clip(times, 0.0, breaks[-1])
    i = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, breaks.size - 2)
    tau = (t - breaks[i]) / (breaks[i + 1] - breaks[i])
    values, _ = lagrange_basis(plan_.nodes, tau)  # (m, d + 1)
    return np.einsum("mr,mrc->mc", values, plan_.states[i])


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
    if problem.start[S1] <= 0.0 or problem.start[S2] <= 0.0:
        return options
    region = region_of(
        problem.start, problem.region, n=problem.n_robots, p=problem.probability,
        radius=problem.radius,
    )  # fmt: skip
    normals, offsets = problem.cells[0].halfplanes
    support = region.support(normals)  # n . mu + spread + r, exact ([BK04] (21), (22))
    grown = support - normals @ problem.start[MU]  # spread + r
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
    states[0, 0] = np.concatenate([problem.start, problem.initial_rate])
    z0 = tr.pack(durations / t_ref, states / scaling.state)
    return scaling, z0, {}, warm is not None


def _solve_once(
    problem: PlanningProblem,
    options: PlannerOptions,
    intervals: tuple[int, ...],
    margin: float,
    s_min: float,
    warm: Plan | None,
    initial: tuple[Scaling, NDArray, dict[str, NDArray]] | None = None,
    *,
    speed_margin: float = 0.0,
    acceleration_margin: float = 0.0,
    tolerance: float | None = None,
    area_floor: float | None = None,
) -> Plan:
    """One IPOPT solve on a fixed mesh, then the independent verification.

    ``initial`` = (scaling, z0, multipliers) replaces the initial point taken from
    ``warm`` or the geometric guess (see :func:`replan`). ``speed_margin``,
    ``acceleration_margin``: the fractions of ``max_speed`` and ``max_acceleration``
    kept free at the nodes (see :func:`_solve_contained`). ``tolerance``: IPOPT's
    ``tol`` instead of ``options.tolerance`` (the replans'). ``area_floor``: the floor
    of s1 s2 of ``options.min_area_ratio`` instead of the one from ``problem.start``
    (a replan keeps its first plan's).
    """
    if _past_deadline():
        return Plan(
            status="time_limit",
            problem=problem,
            diagnosis=(
                f"planning stopped at the time limit of {options.time_limit:g} s "
                "(planner.time_limit, --time-limit) before a plan verified"
            ),
            solver={"iterations": 0, "return_status": "not_run", "t_build": 0.0,
                    "t_solve": 0.0, "t_verify": 0.0, "cache_hit": False},
        )  # fmt: skip
    progress.note(f"IPOPT on {sum(intervals)} intervals", part="solve")
    structure = _structure(problem, options, intervals)
    if area_floor is None or options.min_area_ratio is None:
        area_floor = _area_floor(problem, options)
    t0 = time.perf_counter()
    tr, cache_hit = get_transcription(structure, options)
    if initial is None:
        scaling, z0, lam, warm_used = _initial_point(tr, problem, options, s_min, warm)
    else:
        (scaling, z0, lam), warm_used = initial, True
    solver, _ = tr.solver(warm=bool(lam), tolerance=tolerance)
    p, bounds, z0 = _nlp_data(
        tr,
        problem,
        options,
        scaling,
        z0,
        (margin, speed_margin, acceleration_margin),
        s_min,
        area_floor,
    )
    t1 = time.perf_counter()
    t_build = t1 - t0  # transcription (unless cached), solver creation, guess, data
    lbx, ubx, lbg, ubg = bounds
    sol = solver(x0=z0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **lam)
    t_solve = time.perf_counter() - t1
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    solver_info = _solver_info(
        stats, tr, options, intervals, s_min, margin, speed_margin,
        t_build=t_build, t_solve=t_solve, cache_hit=cache_hit, warm_used=warm_used,
    )  # fmt: skip
    solver_info["tolerance"] = float(options.tolerance if tolerance is None else tolerance)
    solver_info["area_floor"] = area_floor
    if problem.max_speed is not None:  # kept in the NLP, or left to the plan's check
        solver_info["speed_constraint"] = "nlp" if structure.speed_limit else "check"
    if problem.max_acceleration is not None:
        solver_info["acceleration_margin"] = float(acceleration_margin)
        solver_info["acceleration_constraint"] = "nlp" if structure.acceleration_limit else "check"
    common = _plan_fields(problem, options, tr, scaling, structure, p, sol, solver_info)
    draft = Plan(status="solver_failed", diagnosis="", **common)
    if not bool(stats.get("success", False)):
        diagnosis = _solver_failure(draft, options, s_min, status)
        if status == TIME_LIMIT_STATUS:
            diagnosis = (
                f"planning stopped at the time limit of {options.time_limit:g} s "
                f"(planner.time_limit, --time-limit) after {solver_info['iterations']} "
                f"IPOPT iterations. {diagnosis}"
            )
            return Plan(status="time_limit", diagnosis=diagnosis, **common)
        return Plan(status="solver_failed", diagnosis=diagnosis, **common)
    return _verified(draft, options, status, common)


def _goal_shape(problem: PlanningProblem) -> NDArray[np.float64]:
    """The goal's shape (theta, s1, s2) as the NLP's parameter; zero where not set."""
    goal_shape = np.zeros(3)
    if problem.goal.theta is not None:
        goal_shape[0] = problem.goal.theta
    if problem.goal.s is not None:
        goal_shape[1:] = problem.goal.s
    return goal_shape


def _nlp_data(
    tr: Transcription,
    problem: PlanningProblem,
    options: PlannerOptions,
    scaling: Scaling,
    z0: NDArray,
    margins: tuple[float, float, float],
    s_min: float,
    area_floor: float | None,
) -> tuple[NDArray, tuple[NDArray, NDArray, NDArray, NDArray], NDArray]:
    """(parameters, (lbx, ubx, lbg, ubg), z0 clipped into the bounds) of one solve;
    ``margins`` = (containment margin, speed margin, acceleration margin)."""
    margin, speed_margin, push_margin = margins
    p = tr.parameters(
        problem, scaling, options, margin, _goal_shape(problem), speed_margin, push_margin,
        area_floor,
    )  # fmt: skip
    lbx, ubx, lbg, ubg = tr.bounds(problem, scaling, options, s_min, area_floor)
    _theta_window(tr, z0, lbx, ubx)
    return p, (lbx, ubx, lbg, ubg), np.clip(z0, lbx, ubx)


def _solver_info(
    stats: dict[str, Any],
    tr: Transcription,
    options: PlannerOptions,
    intervals: tuple[int, ...],
    s_min: float,
    margin: float,
    speed_margin: float,
    *,
    t_build: float,
    t_solve: float,
    cache_hit: bool,
    warm_used: bool,
) -> dict[str, Any]:
    """The ``Plan.solver`` record of one IPOPT call (``t_verify`` is set later)."""
    status = str(stats.get("return_status", "unknown"))
    return {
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
        "speed_margin": float(speed_margin),
        "region_inflation": float(options.region_inflation),
    }


def _plan_fields(
    problem: PlanningProblem,
    options: PlannerOptions,
    tr: Transcription,
    scaling: Scaling,
    structure: Structure,
    p: NDArray,
    sol: dict[str, Any],
    solver_info: dict[str, Any],
) -> dict[str, Any]:
    """The :class:`Plan` fields of a solution, in user units, with its warm-start data."""
    z = np.asarray(sol["x"]).ravel()
    durations_s, nodes_s, _ = tr.unpack(z)
    durations = durations_s * scaling.time
    breaks, _, phase = _node_times(durations, structure.intervals, tr.colloc.tau)
    states = nodes_s * scaling.state
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    phases = tuple(
        Phase(cell_index=k, label=cell.label, start=float(starts[k]), end=float(starts[k + 1]))
        for k, cell in enumerate(problem.cells)
    )
    warm_data = {
        "structure": structure,
        "problem": problem,
        "scaling": scaling,
        "z": z,
        "lam_x": np.asarray(sol["lam_x"]).ravel(),
        "lam_g": np.asarray(sol["lam_g"]).ravel(),
        "g_blocks": dict(tr.g_blocks),
    }
    return {
        "problem": problem,
        "duration": float(breaks[-1]),
        "cost": _cost(problem, tr, scaling, z, p, states, breaks),
        "phases": phases,
        "solver": solver_info,
        "scheme": options.scheme,
        "nodes": tr.colloc.tau,
        "breakpoints": breaks,
        "states": states,
        "interval_phase": phase,
        "warm": warm_data,
    }


def _solver_failure(draft: Plan, options: PlannerOptions, s_min: float, status: str) -> str:
    """Why IPOPT failed, in words: its status, where the last iterate breaks a claim."""
    problem = draft.problem
    times = draft.sample_times(options.samples_per_interval)
    a, a_dot = draft.sample(times)
    try:
        where = describe_violation(problem, times, a, draft.phase_of(times), s_min=s_min)
    except ValueError as err:  # a degenerate last iterate
        where = f"the last iterate cannot be described ({err})"
    diagnosis = f"IPOPT status {status}: {_words(status)}. {where}"
    speed = speed_limit_hint(problem, a, a_dot, s_min)  # issue 10: horizon or speed needed
    if speed:
        diagnosis += f"; {speed}"
    floor = draft.solver.get("area_floor") if draft.solver else None
    if options.min_area_ratio is not None and floor is not None:
        # Against the floor the solve imposed (a replan keeps its first plan's).
        if float(np.min(a[:, S1] * a[:, S2])) <= float(floor) * (1.0 + 2e-3):
            diagnosis += (
                f"; the density limit is active (planner.min_area_ratio = "
                f"{options.min_area_ratio:g}: the region's area may not drop below that "
                "fraction of the (first plan's) start's), so the group cannot shrink to pass"
            )
    return diagnosis


def _verified(draft: Plan, options: PlannerOptions, status: str, common: dict[str, Any]) -> Plan:
    """The independent verification of a solved plan, and its diagnosis if it fails."""
    problem = draft.problem
    t2 = time.perf_counter()
    verification = verify_plan(draft, options.samples_per_interval)
    times = draft.sample_times(options.samples_per_interval)
    a, a_dot = draft.sample(times)
    limit_check = verify_plan_limits(draft, times, a, a_dot)
    common["solver"]["t_verify"] = time.perf_counter() - t2
    checked = {
        "verification": verification, "limits": limit_check, "warnings": limit_check.warnings
    }  # fmt: skip
    if verification.passed and limit_check.ok:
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
        detail = limit_check.detail
        left = _limits_left_out(problem, options)
        where = (
            f"with the {' and '.join(left)} limit{'s' if len(left) > 1 else ''} left to "
            "the check (" + ", ".join(f"planner.{name}_constraint: check" for name in left) + ")"
            if left
            else "between the nodes"
        )
        diagnosis = f"the solved plan breaks the robots' limits {where}: {detail}"
    return Plan(status="verification_failed", diagnosis=diagnosis, **checked, **common)


def _limits_left_out(problem: PlanningProblem, options: PlannerOptions) -> list[str]:
    """The robots' limits of ``problem`` that its NLP leaves to the plan's check."""
    left = []
    if problem.max_speed is not None and not _speed_in_nlp(problem, options):
        left.append("speed")
    if problem.max_acceleration is not None and not _acceleration_in_nlp(problem, options):
        left.append("acceleration")
    return left


def _speed_in_nlp(problem: PlanningProblem, options: PlannerOptions) -> bool:
    """Whether the NLP of a problem has the speed limit (``options.speed_constraint``):
    always for a minimum-time plan (free horizon, energy weight 0), where it bounds the
    duration; never under ``"check"`` otherwise; and under ``"nlp"`` or an unresolved
    ``"auto"`` (see :func:`plan_problem`), whenever there is a limit."""
    if problem.max_speed is None:
        return False
    if problem.horizon is None and problem.energy_weight == 0.0:
        return True
    return options.speed_constraint != "check"


def _acceleration_in_nlp(problem: PlanningProblem, options: PlannerOptions) -> bool:
    """Whether the NLP of a problem has the acceleration limit
    (``options.acceleration_constraint``): never under ``"check"``, and under ``"nlp"``
    or an unresolved ``"auto"`` (see :func:`_plan_problem`) whenever there is a limit."""
    return problem.max_acceleration is not None and options.acceleration_constraint != "check"


def _structure(
    problem: PlanningProblem, options: PlannerOptions, intervals: tuple[int, ...]
) -> Structure:
    """The structure (cache key) of the NLP of a problem on a mesh."""
    mu_goal, shape_goal = goal_kind(problem.goal)
    return Structure(
        scheme=options.scheme,
        degree=options.degree,
        intervals=intervals,
        halfplanes=max(len(c.offsets) for c in problem.cells),
        region=problem.region,
        mu_goal=mu_goal,
        shape_goal=shape_goal,
        area_limit=options.min_area_ratio is not None,
        speed_limit=_speed_in_nlp(problem, options),
        acceleration_limit=_acceleration_in_nlp(problem, options),
        rate_continuous=problem.max_acceleration is not None,
        separation=separation_method(problem, options.separation),
    )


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
    parts = tr.objective_parts(z, p)
    return _cost_of(
        problem, tr.colloc.B, states, breaks, float(parts["regularization"] * scaling.cost)
    )


def _cost_of(
    problem: PlanningProblem,
    weights: NDArray,
    states: NDArray,
    breaks: NDArray,
    regularization: float,
) -> dict[str, float]:
    """:func:`_cost` from the node states, the quadrature weights and the regulariser's term."""
    h = np.diff(breaks)
    a = states[:, 1:, :STATE_DIM]
    v = states[:, 1:, STATE_DIM:]
    terms = energy_rate_terms(a, v, problem.n_robots)  # (K, d, 4)
    integrals = np.einsum("k,j,kjt->t", h, weights, terms)
    cost = {
        f"kinetic_energy_{name}": float(x) for name, x in zip(ENERGY_TERMS, integrals, strict=True)
    }
    kinetic = float(integrals.sum())
    duration = float(breaks[-1])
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
