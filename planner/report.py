"""Robot-level report of a closed-loop rollout against the world and the plan.

The planner promises something about the *abstract* trajectory a^d(t): its group region
(the spanning rectangle (21) or the concentration ellipse (22) of [BK04], grown by the
robot radius) stays in free space. This module checks what the robots actually did:

- how many robot discs ever left free space (entered an obstacle or the outside of
  the world, with the radius r), checked for *every* robot at a bounded number of
  instants by :class:`ContainmentMonitor` during the simulation, vectorised with
  shapely (no Python loop over robots);
- how many robot centres ever left the planned region region_of(a^d(t));
- the tracking error per abstract variable, speeds, pairwise distances, failures;
- whether the abstraction's promise was kept: for the rectangle, no robot ever left
  free space; for the ellipse, the fraction that ever left is at most 1 - p plus a
  binomial margin of 3 standard deviations, 3 sqrt(p (1 - p) / N).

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
#: Above this many robots the pairwise distance is computed on the recorded subset only.
_PAIRWISE_EXACT_MAX = 3000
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
        self.free_space = free_space
        # Outer complement of free space: obstacles and the ring around the box.
        self._obstacles = shapely.union_all(obstacles) if obstacles else None
        self._box_edge = shapely.box(*self.bounds).exterior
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

    @classmethod
    def for_plan(cls, plan: Any, n_robots: int | None = None) -> ContainmentMonitor:
        """A monitor from a plan's :class:`planner.problem.PlanningProblem`."""
        problem = plan.problem
        return cls(
            problem.free_space,
            problem.bounds,
            problem.obstacles,
            problem.radius,
            problem.n_robots if n_robots is None else n_robots,
            reference=plan if plan.has_trajectory else None,
            region=problem.region,
            region_n=problem.n_robots,
            probability=problem.probability,
        )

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

    def __call__(self, t: float, q: NDArray[np.float64], ids: NDArray[np.int64]) -> None:
        """Check the working robots q (shape (n, 2), indices ``ids``) at time t."""
        start = _time.perf_counter()
        n = q.shape[0]
        out = self.outside_free_space(q)
        self.left_free[ids[out]] = True
        self.instant_free.append(float(np.count_nonzero(out)) / n)
        if self.reference is not None:
            a_ref = np.asarray(self.reference.sample(min(t, self.reference.duration))[0])
            region = region_of(a_ref, self.region, n=self.region_n, p=self.probability)
            outside = ~region.contains(q)
            self.left_region[ids[outside]] = True
            self.instant_region.append(float(np.count_nonzero(outside)) / n)
        self.times.append(float(t))
        self.checked.append(n)
        self.seconds += _time.perf_counter() - start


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
        Rectangle: no robot ever left free space. Ellipse: the fraction of robots that
        ever left free space is at most 1 - p + 3 sqrt(p (1 - p) / N).
    promise : str
        That statement with the numbers, in words.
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
    min_pairwise_distance : float or None
        Smallest centre distance between robots at the recorded instants; None when the
        radius is 0 (point robots).
    pairwise_basis : str
        Over which robots it was computed.
    collisions : bool or None
        min_pairwise_distance < 2 r (None when the radius is 0).
    failures : list of dict
        ``robot`` and ``time`` for each failure the observer applied.
    robots_left_free_space_ids, robots_left_region_ids : list of int
        The first up to 50 such robots, by index.
    integrator : str
    dt : float
    wall_time : dict of str to float
        ``simulation``, ``checks``, ``report`` seconds.
    notes : list of str
        Explanations (the per-instant vs whole-run subtlety of the ellipse, what was
        checked).
    """

    scenario: str
    region: str
    probability: float | None
    n_robots: int
    plan_status: str
    promise_kept: bool
    promise: str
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
    min_pairwise_distance: float | None
    pairwise_basis: str
    collisions: bool | None
    failures: list[dict[str, Any]]
    robots_left_free_space_ids: list[int]
    robots_left_region_ids: list[int]
    integrator: str
    dt: float
    wall_time: dict[str, float]
    notes: list[str] = field(default_factory=list)

    def to_json_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (non-finite floats become null)."""
        return _jsonable(asdict(self))

    def summary_line(self) -> str:
        """One line for stdout."""
        verdict = "promise kept" if self.promise_kept else "PROMISE BROKEN"
        region = (
            f", {self.robots_left_region} outside the planned {self.region}"
            if self.robots_left_region is not None
            else ""
        )
        err = max(self.max_tracking_error.values()) if self.max_tracking_error else math.nan
        return (
            f"{self.scenario}: {verdict}: {self.robots_left_free_space} of {self.n_robots} "
            f"robots left free space{region}; max tracking error {err:.3g}, "
            f"max speed {self.max_robot_speed:.3g}, {len(self.failures)} failures, "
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


def _pairwise_distance(rollout: Rollout, radius: float, n: int):
    """(smallest distance, what it was computed on, collisions) at the recorded instants.

    [BK04] Remark 7: no collisions while s1, s2 > 0.
    """
    recorded = rollout.recorded_robots.size
    if radius > 0.0:
        if recorded > _PAIRWISE_EXACT_MAX:
            stride = math.ceil(recorded / _PAIRWISE_EXACT_MAX)
            cols = np.arange(0, recorded, stride)
        else:
            cols = np.arange(recorded)
        frames = np.unique(
            np.linspace(0, rollout.record_times.size - 1, min(rollout.record_times.size, 50))
            .round()
            .astype(int)
        )
        dmin = math.inf
        for k in frames:
            alive = rollout.alive[k, cols]
            dmin = min(dmin, min_pairwise_distance(rollout.positions[k, cols[alive]]))
        basis = (
            f"exact over {'all' if cols.size == n else cols.size} of {n} robots at "
            f"{frames.size} recorded instants"
            + ("" if cols.size == n else " (a random subset: an upper bound on the true minimum)")
        )
        collisions = dmin < 2.0 * radius
    else:
        dmin, collisions = None, None
        basis = "not computed: robots are points (radius 0)"
    return dmin, basis, collisions


def build_report(
    plan: Any,
    rollout: Rollout,
    monitor: ContainmentMonitor,
    *,
    scenario_name: str | None = None,
    stride_steps: int | None = None,
) -> RunReport:
    """The :class:`RunReport` of a rollout that ran with ``monitor``.

    Parameters
    ----------
    plan : planner.plan.Plan
        The plan that was tracked (its problem gives the region, N, p, r).
    rollout : controller.Rollout
    monitor : ContainmentMonitor
        The monitor that saw the robots during the run.
    scenario_name : str, optional
        Defaults to ``plan.problem.name``.
    stride_steps : int, optional
        The monitor's stride, for the report text.
    """
    start = _time.perf_counter()
    problem = plan.problem
    n = rollout.n_robots
    kind = problem.region
    p = problem.probability if kind == "ellipse" else None
    left_free = int(np.count_nonzero(monitor.left_free))
    frac_free = left_free / n
    has_region = monitor.reference is not None and bool(monitor.instant_region)
    left_region = int(np.count_nonzero(monitor.left_region)) if has_region else None
    allowed, margin, kept, promise, notes = _promise(kind, p, n, left_free)
    if not plan.success:
        kept = False
        notes.append(f"The plan is not verified (status {plan.status}): {plan.diagnosis}")

    checked = _checked_summary(monitor, stride_steps, rollout.dt)
    notes.append(f"Checked {checked['what']}.")

    dmin, basis, collisions = _pairwise_distance(rollout, problem.radius, n)

    ids_free = np.flatnonzero(monitor.left_free)[:50].tolist()
    ids_region = np.flatnonzero(monitor.left_region)[:50].tolist() if has_region else []
    report = RunReport(
        scenario=scenario_name or problem.name,
        region=kind,
        probability=p,
        n_robots=n,
        plan_status=plan.status,
        promise_kept=bool(kept),
        promise=promise,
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
        min_pairwise_distance=dmin,
        pairwise_basis=basis,
        collisions=collisions,
        failures=[{"robot": r, "time": t} for r, t in rollout.failures_applied],
        robots_left_free_space_ids=ids_free,
        robots_left_region_ids=ids_region,
        integrator=rollout.integrator,
        dt=rollout.dt,
        wall_time={
            "simulation": rollout.wall_time,
            "checks": monitor.seconds,
            "report": _time.perf_counter() - start,
        },
        notes=notes,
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
