"""Settings of the collocation planner (the scenario key ``planner:``).

:class:`PlannerOptions` is a stdlib frozen dataclass, validated in ``__post_init__``;
pydantic validates it with ``extra="forbid"`` when a scenario embeds it, like
:class:`controller.Gains`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from controller import validation
from planner import limits

__all__ = ["CollocationScheme", "PlannerOptions"]

CollocationScheme = Literal["radau", "legendre"]


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    rule = validation.nonnegative if allow_zero else validation.positive
    rule(value, f"planner.{name}")


def _integer(name: str, value: int, low: int) -> None:
    validation.integer(value, f"planner.{name}", low)


def _at_most(name: str, value: int, cap: int) -> None:
    if value > cap:
        raise validation.InvalidValue(
            f"planner.{name}", f"an integer <= {cap} (the cap in planner.limits)", value
        )


@dataclass(frozen=True)
class PlannerOptions:
    """How the multi-phase direct-collocation planner transcribes, solves and verifies.

    Attributes
    ----------
    scheme : {"radau", "legendre"}
        Collocation points from ``casadi.collocation_points``: Radau IIA (the interval
        end is a collocation point) or Gauss-Legendre (interior points only).
    degree : int
        Degree d >= 3 of the state polynomial on each collocation interval. The
        default 5 with 9 intervals a phase (45 collocation points) keeps the bundled
        tunnels' energy within 0.2 % of a converged solve (4x the intervals;
        ``benchmarks/bench_optimality.py``), which degree 3 with 16 intervals (48
        points) missed on ``l-corridor`` (+0.30 % against 32 intervals of degree 5).
        The energy converges slowly in the mesh: on ``l-corridor`` 24294.9 at 32
        intervals of degree 3, 24266.6 at 32 of degree 5, 24258.3 at 48 of degree 6.
    intervals_per_phase : int
        Number of collocation intervals in each phase (one phase per corridor cell)
        before any refinement, at most :data:`planner.limits.MAX_INTERVALS_PER_PHASE`.
    s_min : float or None
        Lower bound on the variances s1, s2, length units squared, imposed as bounds on
        the NLP variables so no iterate leaves the domain of sqrt(s) and 1/s. None
        (default) means ``s_min_fraction`` times the smallest variance of the start and
        goal shapes.
    s_min_fraction : float
        Fraction of the smallest start/goal variance used when ``s_min`` is None,
        in (0, 1). The default 0.01 lets each half-axis shrink to a tenth of the
        narrowest given one. The floor is a numerical guard (no iterate reaches sqrt(0)
        or 1/0), not a shape limit: on the bundled tunnels it is inactive at the
        solution (their smallest planned variance is > 10 x the floor) and costs no
        energy (measured: the same energy to 7 digits with 1e-4). Lowering it shrinks
        the automatic corridor's smallest accepted gap with it.
    min_area_ratio : float or None
        Density limit: a real group cannot be compressed without limit, so at every
        collocation node the region's area stays at least this fraction of the start
        region's area, sqrt(s1 s2) >= ratio sqrt(s1(0) s2(0)) (the area of the regions
        (21), (22) is proportional to sqrt(s1 s2)), in (0, 1]. Imposed smoothly as
        s1 s2 >= ratio^2 s1(0) s2(0), which is regular at s1 = s2. With it a group
        passes a narrow gap by elongating and turning instead of shrinking to a blob.
        None (default) imposes no density limit (only ``s_min``). A replan
        (:func:`planner.solve.replan`) keeps the floor of the plan it replans, so down
        a replanning loop the start is the first plan's (or the observed s1 s2, once
        a disturbance has left the group denser than that).
    separation : {"variance", "flow"}
        How the plan keeps robot bodies apart when the problem has a radius (or a
        clearance) and the start's smallest pair distance d0. Both keep
        sigma_min(A(t)) d0 >= 2 r + clearance for the affine map A of [BK04] Remark 6
        (see :mod:`controller.affine_flow`). ``"variance"`` (default) imposes the
        state-only bound min(s1, s2)(t) >= ((2 r + clearance) / d0)^2 max(s1, s2)(0)
        where the start meets it; a start elongated beyond max(s) / min(s) =
        (d0 / (2 r + clearance))^2 fails it at t = 0, and then only the verification
        checks the separation. ``"flow"`` imposes the exact constraint for every
        start: A carried as 4 more NLP states per node (A' = M A, A(0) = I) with
        lambda_min(A^T A) >= k at the collocation points and midway between the
        nodes. Measured on the paper tunnel with r = 0.1, d0 = 2 (benchmarks/
        bench_bodies.py): the same cost, 287 IPOPT iterations against 95, 5 to 6 times the
        CPU time; on an elongated start whose separation is active it did not converge
        within 1000 iterations (tests/test_solve.py _corridor_problem, d0 = 0.5).
    speed_constraint : {"auto", "nlp", "check"}
        Where ``robots.max_speed`` is kept. ``"nlp"``: the top speed of every robot of
        the region is a constraint of the NLP at every node (12 margins a node, see
        :mod:`controller.speed_bound`), and a plan that overshoots it between the nodes is
        re-solved with room kept at the nodes. ``"check"``: the NLP leaves it out and the
        plan's verification checks it (a plan faster than the limit fails it); a plan
        that keeps it is also a (local) optimum with it: it is feasible there, and
        leaving a constraint out can only widen the search. A minimum-time plan (free
        horizon, energy weight 0) always has it in the NLP: there it is what bounds the
        duration. ``"auto"`` (default):
        ``"check"`` first when the horizon is fixed and longer than
        :data:`planner.solve.TIGHT_HORIZON_FACTOR` times the speed limit's lower bound
        (the centroid's shortest path through the corridor / max_speed), where the limit
        rarely binds, and the separation is not ``"flow"`` (which converged worse
        without the limit's margins), then ``"nlp"`` (warm from that plan) if that
        plan does not verify;
        ``"nlp"`` otherwise.
        Measured (2-core machine, load about 1): the margins take the paper tunnel's
        NLP from 1770 to 3390 constraints; on ``paper-tunnel-bodies`` with point robots
        (its 15 s horizon, peak 7.56 against 8) the limit in the NLP took 3.76 s and 146
        IPOPT iterations, against 0.43 s and 39 with the limit left to the check and
        0.39 s and 33 with no limit (medians of 3), for the same plan (energy 23188.5).
    acceleration_constraint : {"auto", "nlp", "check"}
        Where ``robots.max_acceleration`` is kept. With the limit the kinematics
        a' = a_dot are imposed at each interval's start as well, so the velocity the
        robots follow is continuous and starts from rest, whatever this setting.
        ``"nlp"``: the top acceleration of every robot of the region is a constraint at
        every collocation point and interval start (see
        :func:`controller.speed_bound.acceleration_margins`), solved by the
        regulariser's continuation. ``"check"``: the NLP leaves it out and the plan's
        verification checks it. ``"auto"`` (default): ``"check"`` first for a fixed
        horizon, solved directly at the final regulariser weight, then ``"nlp"`` (warm
        from that plan, with the speed limit in the NLP too) if that plan does not
        verify; ``"nlp"`` for a free horizon. Measured on
        ``paper-tunnel-bodies`` (2-core machine, load about 1): a limit of 1000, which
        does not bind (peak 215.6), 22 IPOPT iterations and 0.9 s left to the check
        against 89 and 10.4 s in the NLP (each the first plan of a process), the same
        plan; a limit of 20, which binds,
        122 iterations and 9.0 s in all (the check's plan broke it: 48.9), and the
        direct solve with the limit in the NLP did not converge in 150 iterations.
    regularization : float
        Weight w of the acceleration regulariser w * integral ||a_ddot||^2 in scaled
        units (lengths / reference length, time / reference time), dimensionless,
        >= 0. Minimising only kinetic energy from rest to rest has no attained minimum;
        the default 1e-4 keeps the energy of a straight translation within about 1 % of
        the infimum N ||Delta mu||^2 / T. When ``final_regularization`` is set, this is
        the weight the continuation starts from: see there.
    final_regularization : float or None
        The weight of the plan, >= 0. Without the speed limit or the exact separation
        (``separation: flow``) in the NLP, the NLP is solved cold with it directly (at
        most 150 IPOPT iterations); if that solve fails (other than by local
        infeasibility), and always with those in the NLP, the continuation runs: a cold solve with
        ``regularization``, then a warm re-solve (same built solver: the weight is an
        NLP parameter) with this weight. The default 1e-7
        leaves the regulariser <= 4e-4 of the energy on the bundled tunnels (1e-4 left
        1-4 %). None (or a weight >= ``regularization``) solves with
        ``regularization`` only.
    mesh_tolerance : float
        Error-driven mesh refinement: when the collocation defect energy of the plan
        (:func:`planner.solve.mesh_errors` summed over the phases: per interval, the
        dense Gauss-Legendre energy with the velocity state polynomial v against that
        with the derivative a' of the a polynomial, in absolute value, relative to the
        plan's kinetic energy) exceeds this, the intervals of every phase are doubled
        and the NLP is re-solved warm, > 0. The defect overstates the energy error:
        on the default mesh the bundled tunnels show 1.5e-3 to 8.0e-3 while their energy
        is within 0.18 % of a converged solve. The default 2e-2 so refines a mesh
        clearly too coarse only (2 intervals a phase on ``l-corridor``: 3.8e-2).
    max_mesh_refinements : int
        Rounds of that refinement, >= 0 (0: none). Each round builds a larger NLP
        (about the cost of a cold solve), so the default is 1. A plan whose only
        failed claim is its energy (the NLP's quadrature off the dense integral by
        more than 0.1 %) is refined past this, up to the interval cap.
    region_inflation : float
        Relative growth epsilon of the region in the containment constraints: the NLP
        keeps (1 + epsilon) (spread + r) inside each half-plane, so that the independent
        polygonal verification (which circumscribes the ellipse and the radius disc,
        excess about 1.2e-3 at 64 vertices) passes where a constraint is active. >= 0.
    margin : float
        Extra clearance kept from every cell edge, length units, >= 0.
    min_phase_fraction : float
        Lower bound of each phase duration as a fraction of the reference duration
        (the horizon, or the guessed duration when time is free), in (0, 1).
    max_duration_factor : float
        With a free horizon, each phase lasts at most this many reference durations, > 1.
    max_iterations : int
        IPOPT ``max_iter``, at most :data:`planner.limits.MAX_ITERATIONS`.
    tolerance : float
        IPOPT ``tol`` on the scaled NLP, > 0.
    replan_tolerance : float
        IPOPT ``tol`` of the warm re-solves of :func:`planner.solve.replan` (the
        replanning loop, ``simulation.replan``), > 0. The default 1e-6 stops a re-solve
        once its scaled NLP error is that small instead of 1e-8: on 100 replans of
        paper-tunnel-ellipse from perturbed starts (2-core machine, 2026-12-22, load
        0.3) the median went from 3 to 2 IPOPT iterations and the wall time's p50 from
        37 to 31 ms and p99 from 51 to 38 ms, each energy within 2.6e-6 (relative) of
        the tighter solve's. A replan is verified like any plan, whatever its tolerance.
    print_level : int
        IPOPT ``print_level`` 0-12; 0 (default) is silent (``swarmplan plan -v`` sets 5,
        IPOPT's iteration log).
    time_limit : float or None
        Wall-time limit of planning, seconds, > 0 (``--time-limit``); None (default) for
        none. Each IPOPT solve is capped at it (IPOPT ``max_wall_time``) and no further
        solve (refinement, continuation, next route) starts once it has passed since
        planning began, so planning ends within about twice the limit at worst. A plan
        stopped by it before one verified has the status ``"time_limit"``; a verified
        plan found before is kept (its later polishing is skipped).
    linear_solver : str
        IPOPT ``linear_solver`` (``"mumps"`` ships with CasADi).
    mu_strategy : {"adaptive", "monotone"}
        IPOPT ``mu_strategy`` of the cold solve (the warm re-solve starts from a small
        barrier parameter). "adaptive" (default) took 20-40 % fewer iterations than
        IPOPT's own default "monotone" on the bundled scenarios, at equal cost.
    samples_per_interval : int
        Verification density: samples of the plan per collocation interval, >= 2,
        checked by :func:`planner.verify.verify_trajectory` between the nodes.
    max_refinements : int
        How many times a plan that clips between nodes is refined (the offending phase's
        intervals doubled, the margin grown) and re-solved warm, >= 0.
    max_routes : int
        Number of routes of an automatic corridor to try, >= 1.
    cache : bool
        Reuse a built solver for a problem of the same structure (phases, intervals,
        half-planes per cell, region kind, goal kind, scheme and degree).
    disk_cache : bool
        Also save built IPOPT solvers to disk and load them in later processes:
        ``$SWARMPLAN_CACHE_DIR``, else ``$XDG_CACHE_HOME/swarmplan``; keyed by the
        structure, the IPOPT settings, the CasADi version and the planner's NLP source,
        written atomically (temporary file + rename); a missing, stale or corrupt file
        is rebuilt. Off by default: for the paper tunnel a saved solver is 15 MB and
        loads in about 0.18 s, slower than building it (0.12 s with the block-assembled
        Hessian) on the 2-core reference machine; it can pay off for larger NLPs.
    """

    scheme: CollocationScheme = "radau"
    degree: int = 5
    intervals_per_phase: int = 9
    s_min: float | None = None
    s_min_fraction: float = 0.01
    min_area_ratio: float | None = None
    separation: Literal["variance", "flow"] = "variance"
    speed_constraint: Literal["auto", "nlp", "check"] = "auto"
    acceleration_constraint: Literal["auto", "nlp", "check"] = "auto"
    regularization: float = 1e-4
    final_regularization: float | None = 1e-7
    mesh_tolerance: float = 2e-2
    max_mesh_refinements: int = 1
    region_inflation: float = 2e-3
    margin: float = 0.0
    min_phase_fraction: float = 1e-3
    max_duration_factor: float = 20.0
    max_iterations: int = 1000
    tolerance: float = 1e-8
    replan_tolerance: float = 1e-6
    print_level: int = 0
    time_limit: float | None = None
    linear_solver: str = "mumps"
    mu_strategy: Literal["adaptive", "monotone"] = "adaptive"
    samples_per_interval: int = 12
    max_refinements: int = 2
    max_routes: int = 5
    cache: bool = True
    disk_cache: bool = False

    __pydantic_config__ = {"extra": "forbid"}  # noqa: RUF012  (read by pydantic when a schema embeds PlannerOptions)

    def __post_init__(self) -> None:
        if self.scheme not in ("radau", "legendre"):
            raise ValueError(f"planner.scheme: expected 'radau' or 'legendre', got {self.scheme!r}")
        _integer("degree", self.degree, 3)
        if self.degree > 9:
            raise ValueError(f"planner.degree: expected an integer in 3..9, got {self.degree!r}")
        _integer("intervals_per_phase", self.intervals_per_phase, 1)
        _at_most("intervals_per_phase", self.intervals_per_phase, limits.MAX_INTERVALS_PER_PHASE)
        if self.s_min is not None:
            _positive("s_min", self.s_min)
        _positive("s_min_fraction", self.s_min_fraction)
        if self.s_min_fraction >= 1.0:
            raise ValueError(
                f"planner.s_min_fraction: expected a number in (0, 1), got {self.s_min_fraction!r}"
            )
        if self.min_area_ratio is not None:
            validation.number_in(
                self.min_area_ratio,
                "planner.min_area_ratio",
                0.0,
                1.0,
                open_high=False,
                expected="a number in (0, 1] or null",
            )
        if self.separation not in ("variance", "flow"):
            raise ValueError(
                f"planner.separation: expected 'variance' or 'flow', got {self.separation!r}"
            )
        for key in ("speed_constraint", "acceleration_constraint"):
            if getattr(self, key) not in ("auto", "nlp", "check"):
                raise ValueError(
                    f"planner.{key}: expected 'auto', 'nlp' or 'check', got {getattr(self, key)!r}"
                )
        _positive("regularization", self.regularization, allow_zero=True)
        if self.final_regularization is not None:
            _positive("final_regularization", self.final_regularization, allow_zero=True)
        _positive("mesh_tolerance", self.mesh_tolerance)
        _integer("max_mesh_refinements", self.max_mesh_refinements, 0)
        _positive("region_inflation", self.region_inflation, allow_zero=True)
        _positive("margin", self.margin, allow_zero=True)
        _positive("min_phase_fraction", self.min_phase_fraction)
        if self.min_phase_fraction >= 1.0:
            raise ValueError(
                "planner.min_phase_fraction: expected a number in (0, 1), "
                f"got {self.min_phase_fraction!r}"
            )
        _positive("max_duration_factor", self.max_duration_factor)
        if self.max_duration_factor <= 1.0:
            raise ValueError(
                "planner.max_duration_factor: expected a number > 1, "
                f"got {self.max_duration_factor!r}"
            )
        _integer("max_iterations", self.max_iterations, 1)
        _at_most("max_iterations", self.max_iterations, limits.MAX_ITERATIONS)
        _positive("tolerance", self.tolerance)
        _positive("replan_tolerance", self.replan_tolerance)
        _integer("print_level", self.print_level, 0)
        if self.print_level > 12:
            raise ValueError(
                f"planner.print_level: expected an integer in 0..12, got {self.print_level!r}"
            )
        if self.time_limit is not None:
            _positive("time_limit", self.time_limit)
        if not isinstance(self.linear_solver, str) or not self.linear_solver:
            raise ValueError(
                "planner.linear_solver: expected an IPOPT linear solver name, "
                f"got {self.linear_solver!r}"
            )
        if self.mu_strategy not in ("adaptive", "monotone"):
            raise ValueError(
                f"planner.mu_strategy: expected 'adaptive' or 'monotone', got {self.mu_strategy!r}"
            )
        _integer("samples_per_interval", self.samples_per_interval, 2)
        _integer("max_refinements", self.max_refinements, 0)
        _integer("max_routes", self.max_routes, 1)
        if not isinstance(self.cache, bool):
            raise ValueError(f"planner.cache: expected true or false, got {self.cache!r}")
        if not isinstance(self.disk_cache, bool):
            raise ValueError(f"planner.disk_cache: expected true or false, got {self.disk_cache!r}")

    def area_floor(self, start_s: tuple[float, float]) -> float | None:
        """The floor of s1 s2 imposed by ``min_area_ratio``, length units to the fourth.

        Parameters
        ----------
        start_s : tuple of float
            (s1(0), s2(0)) of the start.

        Returns
        -------
        float or None
            ratio^2 s1(0) s2(0), or None when no density limit is set.
        """
        if self.min_area_ratio is None:
            return None
        return float(self.min_area_ratio) ** 2 * float(start_s[0]) * float(start_s[1])

    def resolve_s_min(
        self, start_s: tuple[float, float], goal_s: tuple[float, float] | None
    ) -> float:
        """The variance floor s_min for a problem, length units squared.

        Parameters
        ----------
        start_s : tuple of float
            (s1, s2) of the start.
        goal_s : tuple of float or None
            (s1, s2) of the goal, if given.
        """
        if self.s_min is not None:
            return float(self.s_min)
        smallest = min(start_s) if goal_s is None else min(*start_s, *goal_s)
        return self.s_min_fraction * float(smallest)
