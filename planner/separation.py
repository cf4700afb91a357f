"""The robots' physical limits as the planner states them: body separation and top speed.

The maths is robot-level and lives in :mod:`controller.affine_flow` (the affine map of
[BK04] Remark 6 and the spacing it keeps) and :mod:`controller.speed_bound` (the
fastest robot of a region under law (41)); this module turns a
:class:`planner.problem.PlanningProblem` into the numbers the NLP, the prechecks and
the verification compare against.
"""

from __future__ import annotations

import math

from controller import INDEX
from controller.affine_flow import separation_ratio
from planner.problem import PlanningProblem

__all__ = [
    "goal_stretch",
    "imposed_variance_floor",
    "required_stretch",
    "separation_method",
    "variance_bound_applies",
    "variance_floor",
]


def required_stretch(problem: PlanningProblem) -> float | None:
    """The least sigma_min(A(t)) that keeps every pair of bodies apart, or None.

    (2 r + clearance) / d0 ([BK04] Remark 6): every pair then stays at least
    2 r + clearance apart. None when d0 (``problem.min_pair_distance``) is unknown or
    there is nothing to keep (r = 0 and no clearance).
    """
    d0 = problem.min_pair_distance
    gap = 2.0 * problem.radius + problem.separation_clearance
    if d0 is None or gap <= 0.0:
        return None
    return separation_ratio(problem.radius, problem.separation_clearance, d0)


def variance_floor(problem: PlanningProblem, inflation: float = 0.0) -> float | None:
    """The floor of s1, s2 that the variance bound needs, length units squared, or None.

    sigma_min(A(t))^2 >= min(s1, s2)(t) / max(s1, s2)(0) (:mod:`controller.affine_flow`),
    so min(s1, s2)(t) >= ((1 + inflation) stretch)^2 max(s1, s2)(0) keeps the bodies
    apart, with stretch :func:`required_stretch`.
    """
    stretch = required_stretch(problem)
    if stretch is None:
        return None
    s_max0 = max(float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]]))
    return ((1.0 + inflation) * stretch) ** 2 * s_max0


def variance_bound_applies(problem: PlanningProblem, inflation: float = 0.0) -> bool:
    """Whether the start and a fixed goal shape meet the variance bound's floor.

    The bound min(s1, s2)(t) >= k max(s1, s2)(0) is only sufficient: at t = 0, where
    A = I keeps every pair at its start distance, a start with s1/s2 > 1/k already
    fails it; so does a fixed goal shape with min(s_goal) below the floor, though the
    aligned map A = diag(sqrt(s_goal / s(0))) may keep every pair apart (only
    :func:`goal_stretch` below (2 r + clearance) / d0 rules a goal out). For such a
    start or goal the default NLP does not impose the separation (the exact one,
    ``planner.separation: flow``, does: :func:`separation_method`); the plan's
    verification checks it exactly either way, with A integrated along the plan
    (:func:`planner.verify.verify_limits`), so a plan that brings two bodies closer
    than 2 r + clearance is never verified.
    """
    floor = variance_floor(problem, inflation)
    if floor is None:
        return False
    s = [float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]])]
    if problem.goal.s is not None:
        s += [float(x) for x in problem.goal.s]
    return min(s) >= floor


def goal_stretch(problem: PlanningProblem) -> float | None:
    """The largest sigma_min(A(T)) any plan can end with at a fixed goal shape, or None.

    A(T) takes the start covariance to the goal's, Sigma_g = A Sigma_0 A^T ([BK04]
    Remark 6). With s0 <= S0 the start's variances and g <= G the goal's,
    g >= s0 sigma_min(A)^2 (Rayleigh quotient at the goal's minor axis) and
    S0 <= G / sigma_min(A)^2 (at the start's major axis), so
    sigma_min(A)^2 <= min(g / s0, G / S0); the aligned map (major axis to major axis)
    attains it. None without a fixed goal shape.
    """
    if problem.goal.s is None:
        return None
    s0, S0 = sorted((float(problem.start[INDEX["s1"]]), float(problem.start[INDEX["s2"]])))
    g, G = sorted(float(x) for x in problem.goal.s)
    return math.sqrt(min(g / s0, G / S0))


def imposed_variance_floor(problem: PlanningProblem) -> float | None:
    """:func:`variance_floor` where the NLP imposes it (see :func:`variance_bound_applies`)."""
    return variance_floor(problem) if variance_bound_applies(problem) else None


def separation_method(problem: PlanningProblem, option: str) -> str:
    """How the NLP keeps the bodies apart: ``"none"``, ``"variance"`` or ``"flow"``.

    ``"none"`` when there is nothing to keep (:func:`required_stretch` is None);
    ``option == "variance"`` (``PlannerOptions.separation``, the default) gives the
    variance bound where the start and goal meet it (:func:`variance_bound_applies`) and
    ``"none"`` where it does not (the verification alone then checks the separation);
    ``"flow"`` gives the exact constraint with A as NLP states, for every start.
    """
    if required_stretch(problem) is None:
        return "none"
    if option == "flow":
        return "flow"
    return "variance" if variance_bound_applies(problem) else "none"
