"""Robot-level report of a closed-loop rollout against the world and the plan.

The planner promises something about the *abstract* trajectory a^d(t): its group region
(the spanning rectangle (21) or the concentration ellipse (22) of [BK04], grown by the
robot radius) stays in free space. This module checks what the robots actually did:

- how many robot discs ever left free space (entered an obstacle or the outside of
  the world, with the radius r), checked for *every* robot at a bounded number of
  instants by :class:`ContainmentMonitor` during the simulation, vectorised with
  shapely (no Python loop over robots);
- how many robot centres ever left the planned region region_of(a^d(t));
- every pair of robot bodies closer than 2 r, over all robots at the same instants
  (:class:`planner.pair_monitor.PairMonitor`);
- every robot commanded faster than the speed limit, at every step;
- the tracking error per abstract variable, failures;
- whether the promise was kept: the plan is verified; for the rectangle, no robot ever
  left free space; for the ellipse, the fraction that ever left is at most 1 - p plus a
  binomial margin of 3 standard deviations, 3 sqrt(p (1 - p) / N); with a radius, no
  two bodies overlapped; with a speed limit, no robot the plan's bound covers was
  commanded faster than it.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import STATE_NAMES, Rollout, region_of
from controller.simulator import SPEED_TOLERANCE
from planner.pair_monitor import PairMonitor

__all__ = [
    "ContainmentMonitor",
    "RunReport",
    "build_report",
    "check_stride",
    "min_pairwise_distance",
    "tracking_table",
]

#: Robot-instant checks a monitor may make in one run (0.1-0.3 s per 10^6 robots with shapely).
CHECK_BUDGET = 25_000_000
#: Number of standard deviations of the binomial margin of the ellipse promise.
_MARGIN_SIGMAS = 3.0


def check_stride(n_robots: int, n_steps: int, budget: int = CHECK_BUDGET) -> int:
    """Steps between two checks of all robots so that the checks stay within ``budget``.

    Parameters
    ----------
    n_robots : int
        N.
    n_steps : int
        Steps of the simulation.
    budget : int
        Total robot-instants to check.

    Returns
    -------
    int
        k >= 1: every k-th step (plus the first and last) is checked.
    """
    instants = max(2, budget // max(n_robots, 1))
    return max(1, math.ceil(n_steps / (instants - 1)))


class ContainmentMonitor:
    """Checks every working robot against free space and the planned region.

    An instance is a ``monitor`` for :func:`controller.simulate` /
    :func:`controller.track`: called with the true positions of all working robots, it
    marks each robot that is outside

    - free space with its radius: its centre is out of the world box shrunk by r, or
      within r of an obstacle (checked with ``shapely.contains_xy`` on the free space
      eroded by a slightly enlarged r, which errs on the side of flagging, then with
      exact ``shapely.distance`` for those flagged only);
    - the planned region region_of(a^d(t)) ((21) or (22), without the radius: the
      promise is on robot centres).

    Parameters
    ----------
    free_space : shapely geometry
        The bounds box minus the obstacles.
    bounds : tuple of float
        (xmin, ymin, xmax, ymax).
    obstacles : tuple of shapely.Polygon
    radius : float
        Robot radius r >= 0.
    n_robots : int
        N at the start (sizes the per-robot flags).
    reference : object with ``sample(t)`` and ``duration``, optional
        The plan; when given, robots are also checked against its region.
    region : {"rectangle", "ellipse"}
    region_n : int
        N used for the spanning rectangle (21) (the planned N).
    probability : float
        p of the ellipse (22).
    """

    def __init__(
        self,
        free_space: shapely.Geometry,
        bounds: tuple[float, float, float, float],
        obstacles: tuple[shapely.Polygon, ...],
        radius: float,
        n_robots: int,
        *,
        reference: Any = None,
        region: str = "ellipse",
        region_n: int | None = None,
        probability: float = 0.99,
    ) -> None:
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius: expected a robot radius >= 0, got {radius!r}")
        self.radius = float(radius)
        self.bounds = tuple(float(b) for b in bounds)
        self._box_edge = shapely.box(*self.bounds).exterior
        self.change_world(free_space, obstacles)
        self.reference = reference
        self.region = region
        self.region_n = n_robots if region_n is None else int(region_n)
        self.probability = float(probability)
        self.left_free = np.zeros(n_robots, dtype=bool)
        self.left_region = np.zeros(n_robots, dtype=bool)
        self.times: list[float] = []
        self.checked: list[int] = []
        self.instant_free: list[float] = []
        self.instant_region: list[float] = []
        self.seconds = 0.0
        # Where and when each robot first left free space (all robots, not a sample).
        self._exit_ids: list[NDArray[np.int64]] = []
        self._exit_times: list[NDArray[np.float64]] = []
        self._exit_positions: list[NDArray[np.float64]] = []
        #: Every pair of bodies closer than 2 r, at the same instants (None for points).
        self.pairs = PairMonitor(self.radius) if self.radius > 0.0 else None

    @classmethod
    def for_plan(
        cls, plan: Any, n_robots: int | None = None, *, radius: float | None = None
    ) -> ContainmentMonitor:
        """A monitor from a plan's :class:`planner.problem.PlanningProblem`.

        ``radius`` is the bodies' radius when it is not the problem's (unicycles: the
        problem's radius is r + lookahead, the bodies' r).
        """
        problem = plan.problem
        return cls(
            problem.free_space,
            problem.bounds,
            problem.obstacles,
            problem.radius if radius is None else radius,
            problem.n_robots if n_robots is None else n_robots,
            reference=plan if plan.has_trajectory else None,
            region=problem.region,
            region_n=problem.n_robots,
            probability=problem.probability,
        )

    def change_world(
        self, free_space: shapely.Geometry, obstacles: tuple[shapely.Polygon, ...]
    ) -> None:
        """Check from now on against a changed map (an obstacle appeared or went, issue 14).

        What was recorded so far (robots that left free space, instants) is kept.
        """
        self.free_space = free_space
        # Outer complement of free space: obstacles and the ring around the box.
        self._obstacles = shapely.union_all(obstacles) if obstacles else None
        if self.radius > 0.0:
            # buffer() inscribes its arcs; enlarging r by 1/cos(pi/(4 q)) circumscribes
            # them, so the eroded set is inside the exact one: never misses a robot.
            quad_segs = 16
            grow = 1.0 / math.cos(math.pi / (4 * quad_segs))
            self._screen = free_space.buffer(-self.radius * grow, quad_segs=quad_segs)
        else:
            self._screen = free_space
        shapely.prepare(self._screen)
        if self._obstacles is not None:
            shapely.prepare(self._obstacles)

    def outside_free_space(self, q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which robot discs (centres q, shape (n, 2)) are not inside free space, shape (n,)."""
        x, y = q[:, 0], q[:, 1]
        if self.radius == 0.0:
            # Closed free space: a centre on an obstacle's edge touches, it does not enter.
            return ~shapely.intersects_xy(self._screen, x, y)
        out = ~shapely.contains_xy(self._screen, x, y)
        flagged = np.flatnonzero(out)
        if flagged.size:
            pts = shapely.points(q[flagged])
            inside_box = shapely.intersects_xy(shapely.box(*self.bounds), *q[flagged].T)
            clearance = shapely.distance(self._box_edge, pts)
            if self._obstacles is not None:
                clearance = np.minimum(clearance, shapely.distance(self._obstacles, pts))
            # Robot disc in free space <=> centre in the box, >= r from its edge and the obstacles.
            out[flagged] = ~(inside_box & (clearance >= self.radius))
        return out

    def __call__(
        self,
        t: float,
        q: NDArray[np.float64],
        ids: NDArray[np.int64],
        points: NDArray[np.float64] | None = None,
    ) -> None:
        """Check the working robots q (shape (n, 2), indices ``ids``) at time t.

        ``points`` (unicycles, from :func:`controller.simulate`): the controlled points,
        shape (n, 2), which the planned region must hold; q are then the bodies.
        """
        start = _time.perf_counter()
        n = q.shape[0]
        out = self.outside_free_space(q)
        new = out & ~self.left_free[ids]
        if np.any(new):
            self._exit_ids.append(ids[new].astype(np.int64))
            self._exit_times.append(np.full(int(np.count_nonzero(new)), float(t)))
            self._exit_positions.append(np.array(q[new], dtype=float))
        self.left_free[ids[out]] = True
        self.instant_free.append(float(np.count_nonzero(out)) / n)
        if self.reference is not None:
            a_ref = np.asarray(self.reference.sample(min(t, self.reference.duration))[0])
            region = region_of(a_ref, self.region, n=self.region_n, p=self.probability)
            outside = ~region.contains(q if points is None else points)
            self.left_region[ids[outside]] = True
            self.instant_region.append(float(np.count_nonzero(outside)) / n)
        self.times.append(float(t))
        self.checked.append(n)
        self.seconds += _time.perf_counter() - start
        if self.pairs is not None:
            self.pairs(t, q, ids)

    def first_exits(self) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """(robots, times, positions (k, 2)) where each robot was first seen out of free space.

        Every robot that left free space appears once, sorted by index, whether or not
        it was among the recorded robots.
        """
        if not self._exit_ids:
            return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2))
        ids = np.concatenate(self._exit_ids)
        order = np.argsort(ids, kind="stable")
        times = np.concatenate(self._exit_times)[order]
        return ids[order], times, np.concatenate(self._exit_positions)[order]


def min_pairwise_distance(points: NDArray[np.float64]) -> float:
    """Smallest distance between two of the points (shape (n, 2)), exact, chunked O(n^2)."""
    n = points.shape[0]
    if n < 2:
        return math.inf
    best = math.inf
    chunk = max(1, 2_000_000 // n)
    for i in range(0, n - 1, chunk):
        block = points[i : i + chunk]
        d2 = np.sum((block[:, None, :] - points[None, i + 1 :, :]) ** 2, axis=2)
        # Only pairs (i + a, j) with j > i + a: mask the lower part of the block.
        rows = np.arange(block.shape[0])[:, None]
        cols = np.arange(n - i - 1)[None, :]
        d2 = np.where(cols >= rows, d2, np.inf)
        if d2.size:
            best = min(best, float(d2.min()))
    return math.sqrt(best)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class RunReport:
    """What the robots did, measured against the world and the plan.

    Attributes
    ----------
    scenario : str
        Scenario name.
    region : {"rectangle", "ellipse"}
    probability : float or None
        p of the ellipse (22); None for the rectangle.
    n_robots : int
        N at the start.
    plan_status : str
    promise_kept : bool
        All of ``promise_parts`` hold: the plan is verified; containment (rectangle: no
        robot ever left free space; ellipse: the fraction of robots that ever left free
        space is at most 1 - p + 3 sqrt(p (1 - p) / N)); with a radius r > 0, no two
        bodies closer than 2 r at any checked instant; with a speed limit, no covered
        robot commanded faster than it.
    promise : str
        Those statements with the numbers, in words.
    promise_parts : dict of str to bool or None
        ``plan``, ``containment``, ``separation`` (None for point robots) and ``speed``
        (None without a speed limit): which part held.
    robots_left_free_space : int
        Robots whose disc (radius r) was outside free space at some checked instant.
    fraction_left_free_space : float
    max_instant_fraction_outside_free_space : float
        Largest fraction outside free space at one checked instant.
    robots_left_region : int
        Robots whose centre was outside the planned region at some checked instant.
    fraction_left_region : float
    max_instant_fraction_outside_region : float
        Largest fraction outside the planned region at one instant: what (22) bounds
        by 1 - p in probability at each instant.
    allowed_fraction : float or None
        1 - p + margin for the ellipse; None for the rectangle (zero allowed).
    margin : str
        How the margin is computed.
    checked : dict
        ``instants`` checked, ``stride_steps``, ``robots_per_instant`` (min, max),
        ``first_time``, ``last_time``, ``seconds`` spent, and a sentence ``what``.
    max_tracking_error, final_error : dict of str to float
        Per abstract variable (modulo the symmetry of (29)).
    max_robot_speed : float
        Length units per second.
    saturated : bool
        Whether the speed saturation ever clipped.
    speed_limit : float or None
        The robots' top speed, length units per second (None: not checked).
    speed_tolerance : float
        Relative round-off allowed on it: faster means above speed_limit (1 + tolerance).
    max_commanded_speed : float
        Largest speed law (41) commanded to any robot at any step, before saturation.
    robots_over_speed_limit : int or None
        Robots commanded faster than the limit at some step (every robot, every step);
        None without a limit, or when the run did not record them per robot.
    robots_over_speed_limit_outside_region : int or None
        Ellipse: of those, how many were outside the planned ellipse at their first
        excess (not covered by the plan's speed bound). None for the rectangle.
    robots_over_speed_limit_ids : list of int
        The first up to 50 of them, by index.
    radius : float
        Robot body radius r.
    min_pairwise_distance : float or None
        Smallest centre distance between two working robots over all robots and all
        checked instants, exact; None when the radius is 0 (point robots).
    pairwise_basis : str
        How it was computed.
    collisions : bool or None
        Some pair closer than 2 r at a checked instant (None when the radius is 0).
    colliding_pairs_at_start : int or None
        Pairs of bodies closer than 2 r at the first checked instant (t = 0).
    colliding_pairs : int or None
        Distinct pairs closer than 2 r at some checked instant.
    max_instant_colliding_pairs : int or None
        The most pairs closer than 2 r at one checked instant ...
    max_instant_colliding_time : float or None
        ... and when, seconds.
    closest_pair : dict or None
        ``robots`` [i, j], ``time``, ``distance`` and ``positions`` of the closest pair.
    failures : list of dict
        ``robot`` and ``time`` for each failure the observer applied.
    robots_left_free_space_ids, robots_left_region_ids : list of int
        The first up to 50 such robots, by index.
    integrator : str
    dt : float
    wall_time : dict of str to float
        ``simulation``, ``checks`` (free space and region), ``pair_checks`` and
        ``report`` seconds.
    notes : list of str
        Explanations (the per-instant vs whole-run subtlety of the ellipse, what was
        checked).
    unicycle : dict or None
        Unicycles: ``lookahead``, ``max_forward_speed`` and ``max_turn_rate`` commanded
        (before saturation, every robot, every step), ``forward_speed_limit`` and
        ``turn_rate_limit``; the speed part of the promise is then that no robot was
        commanded above either limit (``robots_over_speed_limit`` counts them; the
        region and the pairs are checked on the bodies, radius r). None otherwise.
    acceleration : dict or None
        With ``robots.max_acceleration``: ``acceleration_limit``,
        ``max_commanded_acceleration`` (the largest change of any robot's command
        between consecutive steps, per second, from rest before t = 0),
        ``max_commanded_acceleration_in_region`` (ellipse: a bound over the robots inside
        the planned ellipse, which the plan's bound covers), and how many steps were
        checked and not (see ``promise_parts["acceleration"]``). None without a limit.
    """

    scenario: str
    region: str
    probability: float | None
    n_robots: int
    plan_status: str
    promise_kept: bool
    promise: str
    promise_parts: dict[str, bool | None]
    robots_left_free_space: int
    fraction_left_free_space: float
    max_instant_fraction_outside_free_space: float
    robots_left_region: int | None
    fraction_left_region: float | None
    max_instant_fraction_outside_region: float | None
    allowed_fraction: float | None
    margin: str
    checked: dict[str, Any]
    max_tracking_error: dict[str, float]
    final_error: dict[str, float]
    max_robot_speed: float
    saturated: bool
    speed_limit: float | None
    speed_tolerance: float
    max_commanded_speed: float
    robots_over_speed_limit: int | None
    robots_over_speed_limit_outside_region: int | None
    robots_over_speed_limit_ids: list[int]
    radius: float
    min_pairwise_distance: float | None
    pairwise_basis: str
    collisions: bool | None
    colliding_pairs_at_start: int | None
    colliding_pairs: int | None
    max_instant_colliding_pairs: int | None
    max_instant_colliding_time: float | None
    closest_pair: dict[str, Any] | None
    failures: list[dict[str, Any]]
    robots_left_free_space_ids: list[int]
    robots_left_region_ids: list[int]
    integrator: str
    dt: float
    wall_time: dict[str, float]
    notes: list[str] = field(default_factory=list)
    unicycle: dict[str, Any] | None = None
    acceleration: dict[str, Any] | None = None

    def to_json_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (non-finite floats become null)."""
        return _jsonable(asdict(self))

    def summary_line(self) -> str:
        """One line for stdout: the verdict, then bodies, speed, containment, tracking."""
        verdict = "promise kept" if self.promise_kept else "promise broken"
        parts = []
        if self.colliding_pairs is not None:
            at_start = self.colliding_pairs_at_start or 0
            noun = "pair" if self.colliding_pairs == 1 else "pairs"
            pairs = f"{self.colliding_pairs} {noun} closer than 2r = {2.0 * self.radius:.3g}"
            if self.colliding_pairs:
                pairs += f" ({at_start} at t = 0)"
            if self.closest_pair is not None:
                closest = self.closest_pair
                pairs += f", closest {closest['distance']:.3g} at t = {closest['time']:.3g} s"
            parts.append(pairs)
        if self.speed_limit is not None:
            over = "?" if self.robots_over_speed_limit is None else self.robots_over_speed_limit
            robots = "robot" if over == 1 else "robots"
            speed = f"{over} {robots} commanded above {self.speed_limit:.3g} per s"
            if self.robots_over_speed_limit_outside_region:
                speed += f" ({self.robots_over_speed_limit_outside_region} outside the ellipse)"
            parts.append(speed)
        if self.acceleration is not None:
            push = self.acceleration
            top = push["max_commanded_acceleration_in_region"]
            top = push["max_commanded_acceleration"] if top is None else top
            limit = f"max_acceleration {push['acceleration_limit']:.3g}"
            if push["acceleration_unchecked_steps"]:
                parts.append(f"{limit}: {push['acceleration_unchecked_steps']} steps unchecked")
            else:
                parts.append(f"peak commanded acceleration {top:.3g} against {limit}")
        region = (
            f", {self.robots_left_region} outside the planned {self.region}"
            if self.robots_left_region is not None
            else ""
        )
        parts.append(f"{self.robots_left_free_space} of {self.n_robots} left free space{region}")
        err = max(self.max_tracking_error.values()) if self.max_tracking_error else math.nan
        plan = "" if self.promise_parts.get("plan", True) else f" (plan {self.plan_status})"
        return (
            f"{self.scenario}: {verdict}{plan}: {'; '.join(parts)}; max tracking error "
            f"{err:.3g}, max speed {self.max_robot_speed:.3g}, {len(self.failures)} "
            f"failure{'' if len(self.failures) == 1 else 's'}, "
            f"simulated in {self.wall_time.get('simulation', math.nan):.2f} s"
        )


def _promise(kind: str, p: float | None, n: int, left_free: int):
    """(allowed fraction, margin text, kept, promise text, notes) of the region's promise."""
    frac_free = left_free / n
    notes: list[str] = []
    if kind == "rectangle":
        allowed = None
        margin = "none: the spanning rectangle (21) is a hard bound for any distribution"
        kept = left_free == 0
        promise = f"spanning rectangle (21): no robot may leave free space; {left_free} of {n} did"
    else:
        sigma = math.sqrt(p * (1.0 - p) / n)
        allowed = (1.0 - p) + _MARGIN_SIGMAS * sigma
        margin = (
            f"{_MARGIN_SIGMAS:g} binomial standard deviations, "
            f"3 sqrt(p (1 - p) / N) = {_MARGIN_SIGMAS * sigma:.4g}"
        )
        kept = frac_free <= allowed
        promise = (
            f"concentration ellipse (22), p = {p:g}: the fraction of robots that ever left "
            f"free space, {frac_free:.4g} ({left_free} of {n}), must be at most "
            f"1 - p + margin = {allowed:.4g}"
        )
        notes.append(
            "The ellipse (22) bounds, at each instant and in probability, the fraction of "
            "normally distributed robots outside it by 1 - p. 'Ever left over the whole "
            "run' counts a robot once if it was outside at any checked instant, so it can "
            "exceed 1 - p even when every instant is within the bound; both fractions are "
            "reported (fraction_left_region and max_instant_fraction_outside_region). "
            "Robots stay normally distributed under law (41) only if they start so "
            "([BK04] Remark 6: affine maps preserve normality)."
        )
    return allowed, margin, kept, promise, notes


def _checked_summary(monitor: ContainmentMonitor, stride_steps: int | None, dt: float) -> dict:
    """What the monitor checked, for ``RunReport.checked``."""
    counts = monitor.checked
    return {
        "instants": len(monitor.times),
        "stride_steps": stride_steps,
        "robots_per_instant": [min(counts), max(counts)] if counts else [0, 0],
        "first_time": monitor.times[0] if monitor.times else None,
        "last_time": monitor.times[-1] if monitor.times else None,
        "seconds": monitor.seconds,
        "what": (
            f"every working robot at {len(monitor.times)} instants"
            + (f" (every {stride_steps} steps of {dt:g} s, and the last)" if stride_steps else "")
            + "; between instants robots move continuously and are not checked"
        ),
    }


def _separation(monitor: ContainmentMonitor) -> dict[str, Any]:
    """The pair fields of the report and the separation promise, from the monitor's pairs.

    [BK04] Remark 7: law (41) keeps distinct robots distinct while s1, s2 > 0, but not
    2 r apart; that is checked here, for every pair of working robots.
    """
    pairs = monitor.pairs
    if pairs is None:
        return {
            "kept": None,
            "text": "",
            "fields": {
                "min_pairwise_distance": None,
                "pairwise_basis": "not computed: robots are points (radius 0)",
                "collisions": None,
                "colliding_pairs_at_start": None,
                "colliding_pairs": None,
                "max_instant_colliding_pairs": None,
                "max_instant_colliding_time": None,
                "closest_pair": None,
            },
        }
    two_r = 2.0 * monitor.radius
    count = pairs.colliding_count
    text = (
        f"bodies of radius r = {monitor.radius:g}: no two centres may come closer than "
        f"2 r = {two_r:g}; {count} pairs did ({pairs.colliding_at_start} at t = 0), "
        f"closest {pairs.min_distance:.4g}"
    )
    return {
        "kept": count == 0,
        "text": text,
        "fields": {
            "min_pairwise_distance": pairs.min_distance,
            "pairwise_basis": pairs.basis(),
            "collisions": count > 0,
            "colliding_pairs_at_start": pairs.colliding_at_start,
            "colliding_pairs": count,
            "max_instant_colliding_pairs": pairs.max_instant_pairs,
            "max_instant_colliding_time": (
                pairs.max_instant_time if pairs.max_instant_pairs else None
            ),
            "closest_pair": pairs.closest,
        },
    }


def _outside_planned_region(plan: Any, times, positions) -> NDArray[np.bool_]:
    """Whether each position was outside the planned region region_of(a^d(t)) at its time."""
    problem = plan.problem
    outside = np.zeros(times.size, dtype=bool)
    for t in np.unique(times):
        at = times == t
        a_ref = np.asarray(plan.sample(min(float(t), plan.duration))[0])
        region = region_of(a_ref, problem.region, n=problem.n_robots, p=problem.probability)
        outside[at] = ~region.contains(positions[at])
    return outside


def _speed(plan: Any, rollout: Rollout, limit: float | None) -> dict[str, Any]:
    """The speed fields of the report and the speed promise.

    The simulator saturates at its ``max_speed``, so no simulated robot is faster; what
    is checked is what law (41) commanded before saturation, for every robot at every
    step. The rectangle's corners bound every robot's speed (it is convex in q), so for
    the rectangle any excess breaks the promise; the ellipse's bound covers the robots
    inside it only, so a robot that was outside the planned ellipse at its first excess
    is reported but does not break it.
    """
    fields: dict[str, Any] = {
        "speed_limit": limit,
        "speed_tolerance": SPEED_TOLERANCE,
        "max_commanded_speed": rollout.max_commanded_speed,
        "robots_over_speed_limit": None,
        "robots_over_speed_limit_outside_region": None,
        "robots_over_speed_limit_ids": [],
    }
    if limit is None:
        return {"kept": None, "text": "", "fields": fields}
    if not (math.isfinite(limit) and limit > 0.0):
        raise ValueError(f"max_speed: expected a speed limit > 0 or None, got {limit!r}")
    allowed = limit * (1.0 + SPEED_TOLERANCE)
    sim_limit = rollout.speed_limit
    if sim_limit is not None and abs(sim_limit - limit) > SPEED_TOLERANCE * limit:
        raise ValueError(
            f"max_speed: expected the speed the simulation saturated at, {sim_limit:g}, "
            f"got {limit:g}"
        )
    if sim_limit is None and rollout.max_commanded_speed > allowed:
        # No saturation: the top speed is known, not which robots reached it.
        text = (
            f"top speed {limit:g}: the run commanded {rollout.max_commanded_speed:.4g} "
            "(robots not counted: the simulation had no speed limit)"
        )
        return {"kept": False, "text": text, "fields": fields}
    ids, covered = _count_over_limit(plan, rollout, fields)
    if plan.problem.region == "ellipse":
        text = (
            f"top speed {limit:g}: no robot inside the planned ellipse may be commanded "
            f"faster; {ids.size} robots were commanded faster, {covered} of them inside it"
        )
    else:
        text = (
            f"top speed {limit:g}: no robot may be commanded faster (the rectangle's corners "
            f"bound them all); {ids.size} were"
        )
    return {"kept": covered == 0, "text": text, "fields": fields}


def _acceleration(
    plan: Any, rollout: Rollout, limit: float | None, start: NDArray | None
) -> dict[str, Any]:
    """The acceleration fields of the report and the acceleration promise.

    The simulator does not saturate accelerations; what is checked is the change of the
    commanded velocity between consecutive steps, (u_i(t_k+1) - u_i(t_k)) / (t_k+1 - t_k),
    from rest before t_0, for every robot. Under law (41) an exact step moves every robot
    by one affine map (``rollout.step_maps``, [BK04] Remark 6) and commands
    u = mu'_k + M_k (q - mu_k) (M_k = :func:`controller.affine_rate` of the step's
    description and command), so that change is an affine function of the robot's
    start position: its largest norm over all robots is at a vertex of the start's
    convex hull, and its largest over the robots inside the planned ellipse at t_k is
    bounded by :func:`controller.speed_bound.affine_peak_over_ellipse` (the plan's
    bound covers those, [BK04] (22)). Steps that are not one affine map (Euler steps of
    saturation or actuation noise) and the steps after a failure are not checked, and
    then the promise is not kept: it was not checked.
    """
    fields: dict[str, Any] = {
        "acceleration_limit": limit,
        "max_commanded_acceleration": None,
        "max_commanded_acceleration_in_region": None,
        "acceleration_checked_steps": 0,
        "acceleration_unchecked_steps": 0,
    }
    if limit is None:
        return {"kept": None, "text": "", "fields": fields}
    from scipy.spatial import ConvexHull

    from controller import affine_rate
    from controller.speed_bound import affine_peak_over_ellipse

    maps = rollout.step_maps[:-1]  # the last row has no step
    applied = maps.shape[0]
    first_failure = min((t for _, t in rollout.failures_applied), default=math.inf)
    exact = ~np.isnan(maps).any(axis=(1, 2)) & (rollout.times[:-1] < first_failure)
    usable = int(np.argmin(exact)) if not exact.all() else applied  # exact steps from t_0
    if start is None or rollout.described.shape[1] != 5 or usable == 0:
        fields["acceleration_unchecked_steps"] = applied
        return {"kept": False, "text": _unchecked_acceleration(limit, applied), "fields": fields}
    q = np.asarray(start, dtype=float)[ConvexHull(np.asarray(start, dtype=float)).vertices].T
    problem = plan.problem
    u_before = np.zeros_like(q)  # at rest before t_0
    t_before = float(rollout.times[0]) - float(rollout.dt)
    top_all, top_region = 0.0, 0.0
    a_plan, _ = plan.sample(rollout.times[:usable])
    G_prev, o_prev = np.zeros((2, 2)), np.zeros(2)  # the command before t_0: none
    for k in range(usable):
        a, a_dot = rollout.described[k], rollout.commanded[k]
        G = affine_rate(a, a_dot)
        o = a_dot[:2] - G @ a[:2]  # u_k(q) = G q + o, law (41)
        u = G @ q + o[:, None]
        h = float(rollout.times[k]) - t_before
        top_all = max(top_all, float(np.max(np.hypot(*(u - u_before)))) / h)
        if problem.region == "ellipse":
            # A robot at q at t_k was at E^-1 (q - b) at t_k-1 (the step's map), so the
            # change of its command is (G - G_prev E^-1) q + o + G_prev E^-1 b - o_prev.
            if k == 0:
                D, d = G, o
            else:
                E_inv = np.linalg.inv(maps[k - 1, :, :2])
                D = G - G_prev @ E_inv
                d = o + G_prev @ E_inv @ maps[k - 1, :, 2] - o_prev
            planned = np.concatenate([a_plan[k, :3], np.maximum(a_plan[k, 3:], 0.0)])
            ellipse = region_of(planned, "ellipse", n=problem.n_robots, p=problem.probability)
            peak = affine_peak_over_ellipse(d, D, ellipse) / h
            top_region = max(top_region, peak)
        G_prev, o_prev = G, o
        q = maps[k, :, :2] @ q + maps[k, :, 2:]  # the hull robots, to t_k+1
        u_before, t_before = u, float(rollout.times[k])
    fields["max_commanded_acceleration"] = top_all
    fields["acceleration_checked_steps"] = usable
    fields["acceleration_unchecked_steps"] = applied - usable
    allowed = limit * (1.0 + SPEED_TOLERANCE)
    if problem.region == "ellipse":
        fields["max_commanded_acceleration_in_region"] = top_region
        covered = top_region
        text = (
            f"top acceleration {limit:g}: no robot inside the planned ellipse may be "
            f"commanded to accelerate more; the bound over it reached {top_region:.4g} "
            f"(every robot: {top_all:.4g})"
        )
    else:
        covered = top_all
        text = f"top acceleration {limit:g}: the run commanded at most {top_all:.4g}"
    if usable < applied:
        text += f"; {applied - usable} of {applied} steps unchecked (not one affine map)"
        return {"kept": False, "text": text, "fields": fields}
    return {"kept": covered <= allowed, "text": text, "fields": fields}


def _unchecked_acceleration(limit: float, steps: int) -> str:
    return (
        f"top acceleration {limit:g}: not checked on the {steps} steps (they were not one "
        "affine map of law (41): saturation, actuation noise or a failure from the start)"
    )


def _count_over_limit(
    plan: Any, rollout: Rollout, fields: dict[str, Any]
) -> tuple[NDArray[np.int64], int]:
    """The robots commanded above a limit, into ``fields``; (their ids, how many count).

    With the ellipse only robots inside the planned region at their first excess count
    (the plan's bound covers those, [BK04] (22)); with the rectangle every robot does.
    """
    ids = rollout.over_limit_robots
    fields["robots_over_speed_limit"] = int(ids.size)
    fields["robots_over_speed_limit_ids"] = ids[:50].tolist()
    if plan.problem.region != "ellipse":
        return ids, int(ids.size)
    outside = _outside_planned_region(plan, rollout.over_limit_times, rollout.over_limit_positions)
    fields["robots_over_speed_limit_outside_region"] = int(np.count_nonzero(outside))
    return ids, int(np.count_nonzero(~outside))


def _unicycle_speed(plan: Any, rollout: Rollout) -> dict[str, Any]:
    """The speed fields and promise of unicycles: v and omega against their limits.

    The plan bounds each controlled point's speed ||u_p|| by min(v_max, omega_max l),
    which bounds |v| <= ||u_p|| and |omega| <= ||u_p|| / l (controller.unicycle); what is
    checked is the (v, omega) commanded before the wheels saturate, for every robot at
    every step. As for single integrators, the ellipse's bound covers the robots inside
    it only (classified by their points at their first excess).
    """
    limits = {"forward speed": rollout.forward_speed_limit, "turn rate": rollout.turn_rate_limit}
    fields: dict[str, Any] = {
        "speed_limit": rollout.forward_speed_limit,
        "speed_tolerance": SPEED_TOLERANCE,
        "max_commanded_speed": rollout.max_commanded_speed,
        "robots_over_speed_limit": None,
        "robots_over_speed_limit_outside_region": None,
        "robots_over_speed_limit_ids": [],
    }
    record = {
        "lookahead": rollout.lookahead,
        "max_forward_speed": rollout.max_forward_speed,
        "forward_speed_limit": rollout.forward_speed_limit,
        "max_turn_rate": rollout.max_turn_rate,
        "turn_rate_limit": rollout.turn_rate_limit,
    }
    given = [name for name, value in limits.items() if value is not None]
    if not given:
        return {"kept": None, "text": "", "fields": fields, "unicycle": record}
    ids, covered = _count_over_limit(plan, rollout, fields)
    tops = (
        f"v up to {rollout.max_forward_speed:.4g} (limit {rollout.forward_speed_limit}), "
        f"omega up to {rollout.max_turn_rate:.4g} (limit {rollout.turn_rate_limit})"
    )
    if plan.problem.region == "ellipse":
        text = (
            f"unicycle {' and '.join(given)} limits: no robot inside the planned ellipse may "
            f"be commanded above them; {ids.size} were, {covered} of them inside it ({tops})"
        )
    else:
        text = (
            f"unicycle {' and '.join(given)} limits: no robot may be commanded above them; "
            f"{ids.size} were ({tops})"
        )
    return {"kept": covered == 0, "text": text, "fields": fields, "unicycle": record}


def build_report(
    plan: Any,
    rollout: Rollout,
    monitor: ContainmentMonitor,
    *,
    scenario_name: str | None = None,
    stride_steps: int | None = None,
    radius: float | None = None,
    max_speed: float | None = None,
    max_acceleration: float | None = None,
    start_positions: NDArray | None = None,
) -> RunReport:
    """The :class:`RunReport` of a rollout that ran with ``monitor``.

    Parameters
    ----------
    plan : planner.plan_result.Plan
        The plan that was tracked (its problem gives the region, N, p).
    rollout : controller.Rollout
    monitor : ContainmentMonitor
        The monitor that saw the robots during the run (free space, region, pairs).
    scenario_name : str, optional
        Defaults to ``plan.problem.name``.
    stride_steps : int, optional
        The monitor's stride, for the report text.
    radius : float, optional
        Robot body radius r; defaults to the monitor's, and must equal it (the monitor
        checked the bodies at that radius).
    max_speed : float, optional
        The robots' top speed, length units per second; None checks no speed.
    max_acceleration : float, optional
        The robots' top acceleration, length units per second squared; None checks no
        acceleration.
    start_positions : ndarray, shape (N, 2), optional
        The robots' positions at t = 0 (their convex hull bounds every robot's commanded
        acceleration); without them a ``max_acceleration`` is reported unchecked.

    Raises
    ------
    ValueError
        If ``radius`` differs from the monitor's or ``max_speed`` from the simulation's.
    """
    start = _time.perf_counter()
    problem = plan.problem
    if radius is not None and abs(float(radius) - monitor.radius) > 1e-12 * max(radius, 1.0):
        raise ValueError(
            f"radius: expected the radius the monitor checked, {monitor.radius:g}, got {radius!r}"
        )
    n = rollout.n_robots
    kind = problem.region
    p = problem.probability if kind == "ellipse" else None
    left_free = int(np.count_nonzero(monitor.left_free))
    frac_free = left_free / n
    has_region = monitor.reference is not None and bool(monitor.instant_region)
    left_region = int(np.count_nonzero(monitor.left_region)) if has_region else None
    allowed, margin, contained, promise, notes = _promise(kind, p, n, left_free)
    separation = _separation(monitor)
    unicycle = getattr(rollout, "dynamics", "single_integrator") == "unicycle"
    speed = _unicycle_speed(plan, rollout) if unicycle else _speed(plan, rollout, max_speed)
    push = _acceleration(plan, rollout, max_acceleration, start_positions)
    parts = {
        "plan": bool(plan.success),
        "containment": bool(contained),
        "separation": separation["kept"],
        "speed": speed["kept"],
    }
    if max_acceleration is not None:
        parts["acceleration"] = push["kept"]
    kept = all(v is not False for v in parts.values())
    texts = (promise, separation["text"], speed["text"], push["text"])
    promise = "; ".join(x for x in texts if x)
    if not plan.success:
        notes.append(f"The plan is not verified (status {plan.status}): {plan.diagnosis}")

    checked = _checked_summary(monitor, stride_steps, rollout.dt)
    notes.append(f"Checked {checked['what']}.")
    if monitor.pairs is not None and rollout.failures_applied:
        notes.append(
            "Pairs are checked among the working robots; a failed robot, standing where "
            "it stopped, is not checked against the others."
        )
    if speed["fields"]["robots_over_speed_limit_outside_region"]:
        notes.append(
            "A robot is classified inside or outside the planned ellipse at its first "
            "commanded excess of the speed limit; the ellipse's speed bound covers only "
            "the robots inside it."
        )

    ids_free = np.flatnonzero(monitor.left_free)[:50].tolist()
    ids_region = np.flatnonzero(monitor.left_region)[:50].tolist() if has_region else []
    pair_seconds = monitor.pairs.seconds if monitor.pairs is not None else 0.0
    report = RunReport(
        scenario=scenario_name or problem.name,
        region=kind,
        probability=p,
        n_robots=n,
        plan_status=plan.status,
        promise_kept=bool(kept),
        promise=promise,
        promise_parts=parts,
        robots_left_free_space=left_free,
        fraction_left_free_space=frac_free,
        max_instant_fraction_outside_free_space=max(monitor.instant_free, default=0.0),
        robots_left_region=left_region,
        fraction_left_region=None if left_region is None else left_region / n,
        max_instant_fraction_outside_region=(max(monitor.instant_region) if has_region else None),
        allowed_fraction=allowed,
        margin=margin,
        checked=checked,
        max_tracking_error=rollout.max_error(),
        final_error=rollout.final_error(),
        max_robot_speed=rollout.max_speed,
        saturated=rollout.saturated,
        **speed["fields"],
        radius=monitor.radius,
        **separation["fields"],
        failures=[{"robot": r, "time": t} for r, t in rollout.failures_applied],
        robots_left_free_space_ids=ids_free,
        robots_left_region_ids=ids_region,
        integrator=rollout.integrator,
        dt=rollout.dt,
        wall_time={
            "simulation": rollout.wall_time,
            "checks": monitor.seconds,
            "pair_checks": pair_seconds,
            "report": _time.perf_counter() - start,
        },
        notes=notes,
        unicycle=speed.get("unicycle"),
        acceleration=None if max_acceleration is None else push["fields"],
    )
    return report


def tracking_table(rollout: Rollout) -> tuple[list[str], NDArray[np.float64]]:
    """Columns and rows of ``tracking.csv``: t, a(t), a^d(t), error, per observation.

    Returns
    -------
    header : list of str
        ``t``, ``<name>``, ``<name>_ref``, ``<name>_err`` for each of STATE_NAMES, and
        ``alive``.
    rows : ndarray, shape (m, 17)
    """
    header = ["t", *STATE_NAMES, *(f"{s}_ref" for s in STATE_NAMES)]
    header += [f"{s}_err" for s in STATE_NAMES]
    header.append("alive")
    rows = np.column_stack(
        [rollout.times, rollout.states, rollout.reference, rollout.errors, rollout.alive_count]
    )
    return header, rows
