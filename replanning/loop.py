"""Replanning in the loop: the robots track a plan, the world disturbs them, the plan is re-solved.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

:func:`run_replanning` runs the closed loop of [BK04] Fig. 1 in segments between the
instants at which something happens: a replanning tick (``simulation.replan.every``),
a push or scatter (``disturbances``), the start or end of a drift, a change of the map
(``world.events``), a robot failure (Remark 8). Each segment is
:func:`controller.simulate` with one :class:`controller.Tracker` for the whole run (the
tracking controller (43) and law (41): the one implementation of tracking), its clock
the run's; the robots' positions carry over from one segment to the next, the failed
robots stand where they stopped. At each such instant, with replanning on:

1. observe a = phi(q) of the working robots ((15), (28), (29)) and its rate, the
   command a_dot the tracker was about to apply;
2. if the group's region (with the N still working) is outside free space, do not
   plan from there: keep tracking the previous plan, which (43) pulls the group back
   to (error decaying as exp(-k t)), checking every few steps, and replan as soon as
   the region is back in free space (the time it was out is reported);
3. otherwise re-solve from (a, a_dot): :func:`planner.solve.replan` (warm, re-timed
   from the current plan shifted in time, the remaining horizon kept, or the free
   time left free) on the remaining route, or a new automatic corridor
   (:func:`planner.pipeline.plan_automatic`, cold) when the map changed across the
   route; the new N enters the region ((21): half sides sqrt((N - 1) s_k));
4. a verified plan is switched in (:meth:`controller.Tracker.set_reference`): it
   starts at the observed state with the observed rate, and a routine switch (a tick,
   failures) blends into it over :data:`BLEND_TIME`, so the tracker's command does not
   jump; after a push, a recovery or a map change it is followed at once. A failed one
   is not used: the loop keeps the previous plan if its remaining route is clear of the
   current obstacles, else holds the group still (zero velocity: every robot stops, the
   region stays where it is).

Every attempt is recorded (:class:`ReplanRecord`). The simulation stops while a
replan is solved; the record's wall time against the period is the real-time factor.
A drift is applied as a translation of every working robot by w h after each step
(the segments are one step long while it lasts).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import (
    Rollout,
    Simulation,
    SingleIntegrator,
    Tracker,
    abstract_state,
    nearest_description,
    region_of,
    simulate,
)
from controller.state import MU, S1, S2, STATE_DIM, THETA
from planner.pipeline import plan_automatic
from planner.problem import Cell
from planner.report import ContainmentMonitor
from planner.solve import prepare_replans, replan
from planner.start_sampler import min_pair_distance
from replanning.disturbances import displace, drift_velocity
from replanning.reference import ExecutedReference, Hold
from replanning.world_timeline import MapTimeline

__all__ = ["ReplanRecord", "ReplanRun", "run_replanning"]

#: While the region is outside free space, check it again every this many steps.
RECOVERY_CHECK_STEPS = 5
#: A routine switch blends the old plan into the new one over this long, seconds (at
#: most half the replanning period; controller.Tracker.set_reference), so the commands
#: stay continuous: the new plan starts at the observed state and rate, but its a
#: polynomial's slope at t = 0 is not imposed by the collocation and may differ.
BLEND_TIME = 0.25
#: Do not replan when less than this remains of the plan, seconds (a plan that short
#: is ill-conditioned, and the group is nearly at the goal).
MIN_REMAINING = 0.5


@dataclass(frozen=True)
class ReplanRecord:
    """One replanning attempt of the loop.

    Attributes
    ----------
    time : float
        Run time of the attempt, seconds.
    why : str
        What triggered it ("tick", "push", "map changed", "failures (N = 8)", ...).
    status : str
        The new plan's status ("verified", "infeasible", ...), or "recovering" (the
        region was outside free space, no plan was made), or "skipped".
    action : str
        What the loop did: "switched to the new plan", "kept the previous plan",
        "held the group still", "tracked the previous plan back into free space",
        "none".
    wall_time : float
        Seconds spent solving (0 when nothing was solved).
    cpu_time : float
        CPU seconds of this process spent solving (on a shared machine, nearer the
        solve's own cost than the wall time).
    iterations : int
        IPOPT iterations (0 when nothing was solved).
    method : str
        "replan (warm)", "new route (cold)", or "" when nothing was solved.
    n_robots : int
        N the plan was made for (the robots still working).
    detail : str
        The failed plan's diagnosis, or why nothing was solved.
    """

    time: float
    why: str
    status: str
    action: str
    wall_time: float = 0.0
    cpu_time: float = 0.0
    iterations: int = 0
    method: str = ""
    n_robots: int = 0
    detail: str = ""


@dataclass
class ReplanRun:
    """What :func:`run_replanning` returns.

    Attributes
    ----------
    rollout : controller.Rollout
        The whole run, the segments joined (one row per observation).
    reference : ExecutedReference
        The reference the robots followed: the plans switched in and the holds.
    records : list of ReplanRecord
    monitor : planner.report.ContainmentMonitor
        Every robot checked against free space (as the map was at each check) and the
        executed reference's region.
    replanning : bool
        Whether replanning was on.
    period : float or None
        ``simulation.replan.every``, seconds.
    outside : list of (float, float)
        Intervals during which the group's region (the N working robots', grown by r)
        was outside free space, seconds, from the observed state at every observation.
    disturbances : list of dict
        Each disturbance applied: time, kind, robots moved.
    map_changes : list of dict
        Each change of the map: time, obstacles present.
    check_every : int
        The monitor's stride, steps.
    prepared_seconds : float
        Wall time spent before the run building the NLPs and solvers that the
        replans use (:func:`planner.solve.prepare_replans`, which says when a replan
        still builds); 0 without replanning.
    """

    rollout: Rollout
    reference: ExecutedReference
    records: list[ReplanRecord]
    monitor: ContainmentMonitor
    replanning: bool
    period: float | None
    outside: list[tuple[float, float]] = field(default_factory=list)
    disturbances: list[dict[str, Any]] = field(default_factory=list)
    map_changes: list[dict[str, Any]] = field(default_factory=list)
    check_every: int = 1
    prepared_seconds: float = 0.0

    @property
    def solved(self) -> list[ReplanRecord]:
        """The attempts that ran the solver."""
        return [r for r in self.records if r.method]

    @property
    def longest_replan(self) -> float:
        """The longest solve, seconds (0 without one)."""
        return max((r.wall_time for r in self.solved), default=0.0)

    @property
    def real_time_factor(self) -> float | None:
        """The longest replan's wall time over the period (<= 1: keeps up); None if none."""
        if not self.period or not self.solved:
            return None
        return self.longest_replan / self.period

    @property
    def real_time_factor_cpu(self) -> float | None:
        """As :attr:`real_time_factor` with the CPU time of the longest replan (shared machines)."""
        if not self.period or not self.solved:
            return None
        return max(r.cpu_time for r in self.solved) / self.period

    @property
    def seconds_outside(self) -> float:
        """Total time the group's region was outside free space, seconds."""
        return float(sum(b - a for a, b in self.outside))


class _Watcher:
    """The run's monitor: free-space checks and a fixed record of robots, on run time.

    :func:`controller.track` calls it at every step of every segment with the working
    robots; it checks them every ``check_every`` steps (and right after a disturbance
    or a change of the map) and records the chosen robots every ``record_every`` steps.
    """

    def __init__(self, monitor, n_total, record_robots, record_every, check_every, dt, seed):
        self.monitor = monitor
        self.dt = dt
        self.check_period = check_every * dt
        self.record_period = record_every * dt
        self.offset = 0.0
        self.next_check = 0.0
        self.next_record = 0.0
        if record_robots is None or record_robots >= n_total:
            self.robots = np.arange(n_total)
        else:
            rng = np.random.default_rng(seed)
            self.robots = np.sort(rng.choice(n_total, size=record_robots, replace=False))
        self.stopped = np.full((n_total, 2), np.nan)
        self.times: list[float] = []
        self.positions: list[NDArray] = []
        self.alive: list[NDArray] = []

    def check_now(self) -> None:
        self.next_check = -math.inf

    def __call__(self, t: float, q: NDArray, ids: NDArray) -> None:
        now = self.offset + t
        slack = 1e-6 * self.dt
        if now >= self.next_check - slack:
            self.monitor(now, q, ids)
            self.next_check = max(self.next_check, now - slack) + self.check_period
            self.next_check = max(self.next_check, now + self.check_period - slack)
        if now >= self.next_record - slack:
            self.record(now, q, ids)
            self.next_record = now + self.record_period - slack

    def record(self, now: float, q: NDArray, ids: NDArray) -> None:
        j = np.searchsorted(ids, self.robots)
        j = np.minimum(j, ids.size - 1)
        working = ids[j] == self.robots
        pos = self.stopped[self.robots].copy()
        pos[working] = q[j[working]]
        self.times.append(now)
        self.positions.append(pos)
        self.alive.append(working)


class _Loop:
    """The state of one replanning run (see the module docstring)."""

    def __init__(self, scenario, plan, replanning: bool, check_every: int | None, progress):
        self.scenario = scenario
        self.options = scenario.simulation
        self.dt = float(self.options.dt)
        self.replanning = replanning and self.options.replan is not None
        self.period = None if self.options.replan is None else float(self.options.replan.every)
        self.timeline = MapTimeline.of(scenario.world)
        self.q = np.array(scenario.initial_positions(), dtype=float)
        self.n_total = self.q.shape[0]
        self.alive = np.ones(self.n_total, dtype=bool)
        self.failures = sorted((f.time, f.robot) for f in self.options.failures)
        self.failed: list[tuple[int, float]] = []  # (robot, time the observer dropped it)
        # With map events, the pictures draw every obstacle the run ever had.
        drawn = self.timeline.obstacles if self.timeline.change_times else None
        self.reference = ExecutedReference(plan, drawn)
        # The one implementation of tracking ((43) and (41)), kept for the whole run and
        # switched to each new plan (controller.Tracker.set_reference).
        self.tracker = Tracker(
            plan, self.options.gains, dynamics=SingleIntegrator(self.options.max_speed),
            dt=self.dt, settle_time=self.options.settle_time, keep_history=True,
        )  # fmt: skip
        self.rng = np.random.default_rng(self.options.seed)
        self.plan = plan  # the last plan switched in (with a trajectory)
        self.plan_start = 0.0
        self.records: list[ReplanRecord] = []
        self.disturbances: list[dict[str, Any]] = []
        self.map_changes: list[dict[str, Any]] = []
        self.segments: list[tuple[float, Simulation, list]] = []
        self.command = np.zeros(STATE_DIM)  # the tracker's next a_dot (the observed rate)
        self.described = np.asarray(plan.sample(0.0)[0], dtype=float)  # ... its description
        self.recovering = False
        self.out_since = 0.0
        # The map the first plan was made for: world.obstacles (an event at t = 0 changes it).
        self.obstacles = self.timeline.obstacles[: len(scenario.world.obstacles)]
        self.progress = progress
        from planner.report import check_stride

        n_steps = max(1, math.ceil((plan.duration + self.options.settle_time) / self.dt))
        stride = check_stride(self.n_total, n_steps) if check_every is None else check_every
        self.check_every = int(stride)
        problem = plan.problem
        monitor = ContainmentMonitor(
            problem.free_space, problem.bounds, self.obstacles, problem.radius,
            self.n_total, reference=self.reference, region=problem.region,
            region_n=problem.n_robots, probability=problem.probability,
        )  # fmt: skip
        self.watcher = _Watcher(
            monitor, self.n_total, self.options.record_robots, self.options.record_every,
            stride, self.dt, self.options.seed,
        )  # fmt: skip

    # ---- time ----------------------------------------------------------------------
    @property
    def end(self) -> float:
        return self.reference.duration + float(self.options.settle_time)

    def _next_instant(self, t: float) -> float:
        """The next instant > t at which something happens (or the run ends)."""
        eps = 1e-9 * max(1.0, self.end)
        candidates = [self.end]
        if self.replanning:
            k = math.floor(t / self.period + 1e-9) + 1
            candidates.append(k * self.period)
            if self.recovering:
                candidates.append(t + RECOVERY_CHECK_STEPS * self.dt)
        for d in self.scenario.disturbances:
            candidates.append(d.at)
            if d.drift is not None:
                candidates.append(d.until)
                if d.at <= t + eps < d.until:
                    candidates.append(t + self.dt)
        candidates.extend(self.timeline.change_times)
        candidates.extend(when for when, _ in self.failures)
        return min(c for c in candidates if c > t + eps)

    # ---- the run -------------------------------------------------------------------
    def run(self) -> None:
        t = 0.0
        eps = 1e-9 * max(1.0, self.end)
        # What happens at t = 0 (a failure, a push, an obstacle appearing) happens before
        # the first step; the plan made before the start did not know of it.
        why = self._happenings(0.0, eps)
        if self.replanning and why:
            self._replan(0.0, why)
        while t < self.end - eps:
            t_next = min(self._next_instant(t), self.end)
            self._segment(t, t_next)
            t = t_next
            why = self._happenings(t, eps)
            if self.replanning and t < self.end - eps and why:
                self._replan(t, why)
        self.watcher.offset = t
        self.watcher.check_now()
        working = np.flatnonzero(self.alive)
        self.watcher(0.0, self.q[working], working)

    def _segment(self, t0: float, t1: float) -> None:
        """Run the loop from t0 to t1 with the robots as they are, the one tracker stepping."""
        failed = np.flatnonzero(~self.alive)
        self.watcher.offset = t0
        first = len(self.tracker.history)
        options = self.options

        def policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
            # The tracker's clock is the run's: the segment's t = 0 is t0.
            return self.tracker.command(t0 + t, a)

        sim = simulate(
            self.q, policy, t1 - t0, dt=self.dt,
            failures=[(int(r), 0.0) for r in failed],
            observer_noise=options.observer_noise, actuation_noise=options.actuation_noise,
            max_speed=options.max_speed, record_every=1 << 30, record_robots=1, rng=self.rng,
            monitor=self.watcher, monitor_every=1, progress=self.progress,
        )  # fmt: skip
        history = self.tracker.history[first:]
        self.q = np.array(sim.final_positions, dtype=float)
        self.command = np.asarray(sim.commanded[-1], dtype=float)
        self.described = np.asarray(sim.described[-1], dtype=float)
        self.segments.append((t0, sim, history))
        w = drift_velocity(self.scenario.disturbances, t0 + 1e-9 * max(1.0, self.end))
        if np.any(w != 0.0):
            self.q[self.alive] += w * (t1 - t0)

    def _happenings(self, t: float, eps: float) -> list[str]:
        """Apply what happens at t (failures, map changes, pushes); what a replan must answer."""
        why: list[str] = []
        k = round(t / self.period) if self.replanning else 0
        if k > 0 and abs(t / self.period - k) < 1e-9 * max(1.0, t):
            why.append("tick")
        dropped = [r for when, r in self.failures if when <= t + eps and self.alive[r]]
        if dropped:
            self.alive[dropped] = False
            self.failed.extend((int(r), float(t)) for r in dropped)
            self.watcher.stopped[dropped] = self.q[dropped]
            why.append(f"failures (N = {int(np.count_nonzero(self.alive))})")
        obstacles = self.timeline.obstacles_at(t + eps)
        if obstacles != self.obstacles:
            self.obstacles = obstacles
            self.watcher.monitor.change_world(self.timeline.free_space(t + eps), obstacles)
            self.watcher.check_now()
            self.map_changes.append({"time": t, "obstacles": list(self.timeline.present(t + eps))})
            why.append("map changed")
        working = np.flatnonzero(self.alive)
        for i, d in enumerate(self.scenario.disturbances):
            if d.kind == "drift" or abs(d.at - t) > eps:
                continue
            moved = displace(self.q, d, working)
            self.watcher.check_now()
            self.disturbances.append(
                {"index": i, "time": t, "kind": d.kind, "robots_moved": int(moved.size)}
            )
            why.append(d.kind)
        if self.recovering and "tick" not in why:
            why.append("recovery check")
        return why

    # ---- replanning ----------------------------------------------------------------
    def _observe(self, t: float) -> tuple[NDArray, NDArray, int]:
        """phi(q) of the working robots (with the observer's noise) and its rate.

        The rate is the command the tracker was about to apply, in the description the
        tracker used; both are put in the description nearest the last plan's state at
        t (theta + k pi/2, the s rates swapped for odd k, the symmetry of (29)), where a
        replan warm-starts from that plan.
        """
        working = np.flatnonzero(self.alive)
        points = self.q[working]
        noise = float(self.options.observer_noise)
        if noise > 0.0:  # the observer's measurement, as the tracker's (per robot, per axis)
            points = points + self.rng.normal(0.0, noise, size=points.shape)
        a_plan = self.plan.sample(min(t - self.plan_start, self.plan.duration))[0]
        a = nearest_description(abstract_state(points), a_plan)
        rate = self.command.copy()
        turns = round((a[THETA] - self.described[THETA]) / (0.5 * math.pi))
        if turns % 2:
            rate[[S1, S2]] = rate[[S2, S1]]
        return a, rate, int(working.size)

    def _region_free(self, a: NDArray, n: int, t: float) -> tuple[bool, float]:
        """Whether the region of a (N = n, grown by r) is in free space; how far out it is."""
        problem = self.plan.problem
        region = region_of(
            a, problem.region, n=n, p=problem.probability, radius=problem.radius
        ).polygon()
        free = self.timeline.free_space(t + 1e-9)
        if free.contains(region):
            return True, 0.0
        return False, float(region.difference(free).area)

    def _route_clear(self, plan, tau: float) -> bool:
        """Whether the plan's remaining cells are clear of the obstacles present now."""
        first = int(plan.phase_of(np.array([min(tau, plan.duration)]))[0])
        cells = [c.polygon for c in plan.problem.cells[first:]]
        return not any(
            cell.intersection(ob).area > 1e-9 * cell.area for cell in cells for ob in self.obstacles
        )

    def _replan(self, t: float, why: list[str]) -> None:
        reason = ", ".join(why)
        a, rate, n = self._observe(t)
        free, area_out = self._region_free(a, n, t)
        tau = t - self.plan_start
        if not free:
            self._recover(t, reason, a, n, tau, area_out)
            return
        resumed = ""
        if self.recovering:
            resumed = f"back in free space after {t - self.out_since:.3g} s outside it"
            self.recovering = False
        left = self.plan_start + self.plan.duration - t
        least = max(MIN_REMAINING, 2.0 * self.dt)
        if left < least:
            # Near or past the plan's end the tracker holds its final state, the goal's
            # region, which the plan verified.
            self.records.append(
                ReplanRecord(
                    t, reason, "skipped", "none", n_robots=n,
                    detail=f"{max(left, 0.0):.3g} s of the plan remain (< {least:g} s)",
                )
            )  # fmt: skip
            return
        remaining = None if self.plan.problem.horizon is None else left
        held = isinstance(self.reference.piece(t)[1], Hold)
        if held:
            rate = np.zeros(STATE_DIM)
        start, cpu = time.perf_counter(), time.process_time()
        result, method = self._solve(a, rate, n, tau, remaining)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        iterations = int(result.solver.get("iterations", 0) or 0) if result.solver else 0
        # A routine replan (a tick, failures) blends into the new plan so the command
        # stays continuous; after a push, a recovery or a map change the new plan,
        # which starts at the observed state, is followed at once.
        routine = not ({"push", "scatter", "map changed"} & set(why)) and not resumed
        if result.success:
            self._switch(t, result, blend=min(BLEND_TIME, 0.5 * self.period) if routine else 0.0)
            self.plan, self.plan_start = result, t
            self.watcher.monitor.region_n = result.problem.n_robots
            action = "switched to the new plan"
        elif self._route_clear(self.plan, tau) and not held:
            action = "kept the previous plan"
        else:
            if not held:
                self._switch(t, Hold(a, self._hold_length(t)))
            action = "held the group still"
        self.records.append(
            ReplanRecord(
                t, reason, result.status, action, wall, cpu, iterations, method, n,
                "; ".join(x for x in (resumed, "" if result.success else result.diagnosis) if x),
            )
        )  # fmt: skip

    def _recover(self, t: float, reason: str, a: NDArray, n: int, tau: float, area_out: float):
        """The region is outside free space: bring it back before planning from it.

        With the previous plan's route clear of the obstacles, the group is held at the
        plan's state at t, whose region the plan verified inside its cell (with the
        N working, the rectangle (21) is no larger): the tracker (43) pulls it there,
        the error decaying as exp(-k t), and stops. Otherwise it is held where it is
        (zero velocity, so the region does not move further out). The loop then checks
        every few steps and replans once the region is back in free space.
        """
        if self.recovering:
            return
        self.recovering, self.out_since = True, t
        if self._route_clear(self.plan, tau):
            target = nearest_description(self.plan.sample(min(tau, self.plan.duration))[0], a)
            action = "held the group at the previous plan's state (back into free space)"
        else:
            target = a
            action = "held the group still"
        self._switch(t, Hold(np.asarray(target, dtype=float), self._hold_length(t)))
        self.records.append(
            ReplanRecord(
                t, reason, "recovering", action, n_robots=n,
                detail=(
                    f"the region of the observed state (N = {n}) is outside free space "
                    f"(area {area_out:.3g} out): no plan starts from there"
                ),
            )
        )  # fmt: skip

    def _hold_length(self, t: float) -> float:
        """A hold lasts until the end of the run as it stands (at least a step)."""
        return max(self.end - t, self.dt)

    def _switch(self, t: float, source: Any, blend: float = 0.0) -> None:
        """Follow ``source`` from t on: the tracker and the executed reference."""
        self.tracker.set_reference(source, t, blend=blend)
        self.reference.switch(t, source)

    def _solve(self, a, rate, n, tau, remaining):
        """The new plan: warm on the remaining route, or a new route when the map crossed it."""
        options = self.scenario.planner
        base = self.plan
        problem = replace(base.problem, n_robots=n, obstacles=self.obstacles)
        if problem.min_pair_distance is not None:
            # The bodies' separation ([BK04] Remark 6) is planned from the formation the
            # new plan starts from: its own closest pair, not the first start's.
            closest = min_pair_distance(self.q[self.alive])
            problem = replace(problem, min_pair_distance=closest)
        # A plan without its NLP's warm data (the minimum-time plan slowed down to a fixed
        # horizon, planner.solve._slowed_down) is re-planned cold, like a changed map.
        if self._route_clear(base, tau) and tau < base.duration and base.warm:
            previous = replace(base, problem=problem)
            return replan(previous, a, tau, options, start_rate=rate), "replan (warm)"
        box = Cell(shapely.box(*problem.bounds), "world.bounds")
        request = replace(problem, start=a, start_rate=rate, horizon=remaining, cells=(box,))
        return plan_automatic(request, options), "new route (cold)"

    # ---- the joined rollout --------------------------------------------------------
    def rollout(self) -> Rollout:
        return _joined(
            self.segments, self.watcher, self.reference, self.options, self.q, self.failed
        )


def _joined(segments, watcher: _Watcher, reference, options, final_q, failures) -> Rollout:
    """One :class:`controller.Rollout` of the segments: rows on run time, the record joined.

    Each segment's last row (its final observation, whose command was not applied) is
    dropped but for the last segment's; per-row arrays are concatenated, counts summed,
    maxima taken. The reference rows are what the tracker compared at each observation.
    """
    sims = [sim for _, sim, _ in segments]
    rows = [slice(0, -1)] * (len(sims) - 1) + [slice(0, None)]
    m0 = sims[0].times.size
    values: dict[str, Any] = {}
    for f in fields(Simulation):
        first = getattr(sims[0], f.name)
        if isinstance(first, np.ndarray) and first.ndim >= 1 and first.shape[0] == m0:
            values[f.name] = np.concatenate(
                [getattr(sim, f.name)[k] for sim, k in zip(sims, rows, strict=True)]
            )
        else:
            values[f.name] = getattr(sims[-1], f.name)
    values["times"] = np.concatenate(
        [t0 + sim.times[k] for (t0, sim, _), k in zip(segments, rows, strict=True)]
    )
    history = [h for (_, _, hist), k in zip(segments, rows, strict=True) for h in hist[k]]
    values["record_times"] = np.asarray(watcher.times)
    values["recorded_robots"] = watcher.robots.astype(np.int64)
    values["positions"] = np.asarray(watcher.positions).reshape(-1, watcher.robots.size, 2)
    values["alive"] = np.asarray(watcher.alive).reshape(-1, watcher.robots.size)
    values["final_positions"] = final_q
    values["failures_applied"] = tuple(failures)
    values["max_speed"] = max(sim.max_speed for sim in sims)
    values["max_commanded_speed"] = max(sim.max_commanded_speed for sim in sims)
    for name in ("saturated_steps", "saturated_robot_steps", "euler_steps"):
        values[name] = sum(getattr(sim, name) for sim in sims)
    values["wall_time"] = sum(sim.wall_time for sim in sims)
    kinds = {sim.integrator for sim in sims}
    values["integrator"] = kinds.pop() if len(kinds) == 1 else "exact-affine+euler"
    ids, when, where = _first_over_limit(segments)
    values["over_limit_robots"], values["over_limit_times"] = ids, when
    values["over_limit_positions"] = where
    values["n_robots"] = final_q.shape[0]
    ref = np.array([a for a, _ in history])
    states = np.array(
        [nearest_description(a, r) for a, r in zip(values["exact"], ref, strict=True)]
    )
    return Rollout(
        **values,
        states=states,
        reference=ref,
        reference_rate=np.array([a_dot for _, a_dot in history]),
        errors=states - ref,
        duration=float(reference.duration),
        settle_time=float(options.settle_time),
    )


def _first_over_limit(segments):
    """Each robot's first commanded excess of the speed limit over all segments, on run time."""
    ids = np.concatenate([r.over_limit_robots for _, r, _ in segments])
    if ids.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2))
    times = np.concatenate([t0 + r.over_limit_times for t0, r, _ in segments])
    where = np.concatenate([r.over_limit_positions for _, r, _ in segments])
    order = np.lexsort((times, ids))
    ids, times, where = ids[order], times[order], where[order]
    keep = np.concatenate([[True], ids[1:] != ids[:-1]])
    return ids[keep].astype(np.int64), times[keep], where[keep]


def _outside_intervals(
    rollout: Rollout, timeline: MapTimeline, problem
) -> list[tuple[float, float]]:
    """Intervals in which the region of phi(q) (N working, grown by r) left free space."""
    out: list[tuple[float, float]] = []
    since = None
    for t, a, n in zip(rollout.times, rollout.exact, rollout.alive_count, strict=True):
        if a[S1] <= 0.0 or a[S2] <= 0.0 or not np.all(np.isfinite(a[MU])):
            inside = False
        else:
            region = region_of(
                a, problem.region, n=int(n), p=problem.probability, radius=problem.radius
            ).polygon()
            inside = timeline.free_space(float(t) + 1e-9).contains(region)
        if not inside and since is None:
            since = float(t)
        elif inside and since is not None:
            out.append((since, float(t)))
            since = None
    if since is not None:
        out.append((since, float(rollout.times[-1])))
    return out


def run_replanning(
    scenario: Any,
    plan: Any,
    *,
    replanning: bool = True,
    check_every: int | None = None,
    progress: bool | None = False,
) -> ReplanRun:
    """Track ``plan`` with the scenario's robots through its disturbances and map changes.

    Parameters
    ----------
    scenario : planner.scenario.Scenario
        Its ``simulation`` (with ``replan: {every}``), ``disturbances`` and
        ``world.events`` say what happens; its robots start at
        ``scenario.initial_positions()``.
    plan : planner.plan_result.Plan
        The verified plan made before the start (solved in this process, so a replan
        can warm-start from it).
    replanning : bool
        False runs the same disturbances and map changes with the one plan (to show
        what replanning changes), also when ``simulation.replan`` is set.
    check_every : int, optional
        Check every robot against free space every this many steps; defaults to the
        stride of :func:`planner.report.check_stride`.
    progress : bool or None
        Progress bars of the segments' simulations.

    Returns
    -------
    ReplanRun
    """
    if not plan.has_trajectory:
        raise ValueError(f"plan: expected a plan with a trajectory, got status {plan.status!r}")
    loop = _Loop(scenario, plan, replanning, check_every, progress)
    prepared = prepare_replans(plan, scenario.planner) if loop.replanning and plan.warm else 0.0
    loop.run()
    rollout = loop.rollout()
    outside = _outside_intervals(rollout, loop.timeline, plan.problem)
    return ReplanRun(
        rollout=rollout,
        reference=loop.reference,
        records=loop.records,
        monitor=loop.watcher.monitor,
        replanning=loop.replanning,
        period=loop.period,
        outside=outside,
        disturbances=loop.disturbances,
        map_changes=loop.map_changes,
        check_every=loop.check_every,
        prepared_seconds=prepared,
    )
