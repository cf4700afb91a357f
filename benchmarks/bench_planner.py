"""Speed of the collocation planner on the paper tunnel ([BK04] Section VII-A1, Fig. 2).

Run with ``PYTHONPATH=. python benchmarks/bench_planner.py [--repeat 7]``. It prints, as
a small table, the median and the minimum wall time over ``--repeat`` runs of:

- ``cold``: load the scenario ``paper-tunnel-ellipse`` + build the NLP (solver cache
  cleared) + solve + verify -- target <= 0.3 s on the reference machine (2 shared cores);
- ``warm``: re-solve with the built solver and the previous plan as a warm start, once
  the same problem and once with the start and goal moved a little (replanning as the
  group goes) -- target <= 50 ms;
- ``N = 10`` and ``N = 10^6``: the same scenario with 10 and 10^6 robots, cold and warm
  (each N its own seeded draw; the start state phi(q) is computed outside the timing and
  reported on its own line), and cold with the N = 100 start state and only N changed --
  target: the two within 20 % of each other, since N enters the NLP only as a weight;
- ``verify_trajectory`` alone on 289 and 5000 samples, against a per-sample loop;
- ``replan``: :func:`planner.replan` from ~100 starts perturbed by a few percent of the
  corridor (centroid by N(0, 0.3) per axis on a 50-wide tunnel, orientation by
  N(0, 0.02) rad, variances by N(0, 2 %)), warm on the same mesh and built solver: p50
  and p99 of the wall time and of its parts (IPOPT, verification), and the iterations
  -- target p99 <= 20 ms;

with, for each, the IPOPT iterations and the split between build, solve and verify as
the planner records it in ``plan.solver``. It checks nothing and never fails: it reports.
Figures depend on the machine's load; rerun when they look noisy.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from controller import region_of
from planner.problem import PlanningProblem
from planner.scenario import load_scenario
from planner.solve import plan, replan
from planner.transcription import clear_cache
from planner.verify import verify_trajectory

__all__ = ["main"]

SCENARIO = "paper-tunnel-ellipse"


def _with_count(scenario: Any, count: int) -> Any:
    """The scenario with ``robots.count`` replaced, validated afresh.

    (``model_copy`` would keep the cached initial positions of the original count.)
    """
    data = scenario.model_dump()
    data["robots"]["count"] = count
    return type(scenario).model_validate(data)


def _runs(fn: Callable[[], Any], repeat: int) -> tuple[list[float], list[Any]]:
    times, results = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        results.append(fn())
        times.append(time.perf_counter() - t0)
    return times, results


def _row(name: str, times: list[float], plans: list[Any], target: str) -> str:
    solver = [p.solver for p in plans]

    def med(key: str) -> float:
        return statistics.median(float(s.get(key, float("nan"))) for s in solver)

    iterations = sorted({int(s.get("iterations", -1)) for s in solver})
    status = sorted({p.status for p in plans})
    return (
        f"{name:<27} {1e3 * statistics.median(times):>9.1f} {1e3 * min(times):>9.1f} "
        f"{1e3 * med('t_build'):>8.1f} {1e3 * med('t_solve'):>8.1f} {1e3 * med('t_verify'):>8.1f} "
        f"{','.join(map(str, iterations)):>6} {','.join(status):<10} {target}"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per measurement (default 7)")
    parser.add_argument("--replans", type=int, default=100, help="perturbed re-plans (100)")
    parser.add_argument("--replan-only", action="store_true", help="only the replan rows")
    args = parser.parse_args(argv)
    repeat = max(1, args.repeat)
    if args.replan_only:
        print("\n".join(_replan_latency(max(1, args.replans))))
        return 0

    lines = [
        f"{'measurement':<27} {'median ms':>9} {'min ms':>9} {'build':>8} {'solve':>8} "
        f"{'verify':>8} {'iters':>6} {'status':<10} target",
    ]

    # Imports and the first CasADi/IPOPT call pay one-off costs: run once untimed.
    clear_cache()
    plan(load_scenario(SCENARIO))

    def cold() -> Any:
        clear_cache()
        return plan(load_scenario(SCENARIO))

    times, plans = _runs(cold, repeat)
    lines.append(_row("cold: load+build+solve", times, plans, "<= 300 ms"))
    load_times, _ = _runs(lambda: load_scenario(SCENARIO).to_problem(), repeat)

    scenario = load_scenario(SCENARIO)
    problem = scenario.to_problem()
    first = plan(problem, scenario.planner)
    times, plans = _runs(lambda: plan(problem, scenario.planner, warm_start=first), repeat)
    lines.append(_row("warm, same problem", times, plans, "<= 50 ms"))
    # Replanning as the group goes: the observed start and the goal have moved a little
    # (centroid by ~0.4, orientation by 0.02 rad, variances by 3 %), warm from the old plan.
    moved_start = problem.start + np.array([0.3, 0.25, 0.02, 0.0, 0.0])
    moved_start[3:] *= 1.03
    goal = problem.goal
    moved = dataclasses.replace(
        problem,
        start=moved_start,
        goal=dataclasses.replace(goal, mu=(goal.mu[0] + 0.5, goal.mu[1] - 0.3)),
    )
    times, plans = _runs(lambda: plan(moved, scenario.planner, warm_start=first), repeat)
    lines.append(_row("warm, start and goal moved", times, plans, "<= 50 ms"))

    by_count: dict[int, dict[str, Any]] = {}
    for count in (10, 10**6):
        t0 = time.perf_counter()
        problem_n = _with_count(scenario, count).to_problem()
        t_state = time.perf_counter() - t0

        def cold_n(problem_n: Any = problem_n) -> Any:
            clear_cache()
            return plan(problem_n, scenario.planner)

        times_cold, plans_cold = _runs(cold_n, repeat)
        lines.append(_row(f"N = {count:g} cold", times_cold, plans_cold, "within 20 %"))
        warm_from = plans_cold[-1]
        times_warm, plans_warm = _runs(
            lambda p=problem_n, w=warm_from: plan(p, scenario.planner, warm_start=w), repeat
        )
        lines.append(_row(f"N = {count:g} warm", times_warm, plans_warm, "within 20 %"))
        by_count[count] = {
            "cold": (statistics.median(times_cold), min(times_cold)),
            "warm": (statistics.median(times_warm), min(times_warm)),
            "state": t_state,
            "energy": float(plans_cold[-1].cost.get("kinetic_energy", float("nan"))),
        }

    # The same start state with only N changed isolates N (a weight in the NLP) from
    # the shape of each N's own seeded draw.
    same_start: dict[int, tuple[float, float]] = {}
    for count in (10, 10**6):
        problem_n = dataclasses.replace(problem, n_robots=count)

        def cold_same(problem_n: PlanningProblem = problem_n) -> Any:
            clear_cache()
            return plan(problem_n, scenario.planner)

        times_same, plans_same = _runs(cold_same, repeat)
        lines.append(_row(f"N = {count:g} cold, same a(0)", times_same, plans_same, "within 20 %"))
        same_start[count] = (statistics.median(times_same), min(times_same))

    verify_lines = _verify_speed(first, repeat)

    print(f"swarmplan planner benchmark: {SCENARIO}, {repeat} runs per row (times in ms)")
    print("\n".join(lines))
    print(
        f"load scenario + to_problem (N = 100): median {1e3 * statistics.median(load_times):.1f} "
        f"ms, min {1e3 * min(load_times):.1f} ms"
    )
    small, large = by_count[10], by_count[10**6]
    # Under a shared load the minimum is the steadier figure; both are printed.
    pairs = [(f"{kind}, own draws", large[kind], small[kind]) for kind in ("cold", "warm")]
    pairs.append(("cold, same start state", same_start[10**6], same_start[10]))
    for label, big, few in pairs:
        print(
            f"N = 10^6 / N = 10, {label}: median {big[0] / few[0]:.3f}, "
            f"min {big[1] / few[1]:.3f} (target 0.8 .. 1.2)"
        )
    print(
        "scenario with N robots + start state phi(q), outside the timing: "
        f"N = 10 {1e3 * small['state']:.1f} ms, N = 10^6 {1e3 * large['state']:.1f} ms"
    )
    print(
        f"energy / N: N = 10 {small['energy'] / 10:.4g}, N = 10^6 {large['energy'] / 1e6:.4g} "
        "(length^2/s per robot; the start shapes differ: each N is its own seeded draw)"
    )
    print("\n".join(verify_lines))
    print("\n".join(_replan_latency(max(1, args.replans))))
    return 0


def _replan_latency(count: int) -> list[str]:
    """p50 / p99 of planner.replan from perturbed starts (see the module docstring)."""
    import os

    scenario = load_scenario(SCENARIO)
    first = plan(scenario)
    rng = np.random.default_rng(11)
    walls, solves, verifies, iterations, statuses = [], [], [], [], set()
    for _ in range(count + 3):
        start = first.problem.start.copy()
        start[:2] += rng.normal(0.0, 0.3, 2)
        start[2] += rng.normal(0.0, 0.02)
        start[3:] *= 1.0 + rng.normal(0.0, 0.02, 2)
        t0 = time.perf_counter()
        result = replan(first, start, 0.0, scenario.planner)
        walls.append(time.perf_counter() - t0)
        solves.append(result.solver["t_solve"])
        verifies.append(result.solver["t_verify"])
        iterations.append(result.solver["iterations"])
        statuses.add(result.status)
    # The first few calls create the warm solver variant: not part of the latency.
    walls, solves, verifies, iterations = (x[3:] for x in (walls, solves, verifies, iterations))

    def pct(values: list[float], q: float) -> float:
        return 1e3 * float(np.percentile(values, q))

    return [
        f"replan ({count} perturbed starts, mesh {first.solver['intervals']}, load average "
        f"{os.getloadavg()[0]:.2f}): wall p50 {pct(walls, 50):.1f} ms, p99 {pct(walls, 99):.1f} "
        "ms (target p99 <= 20 ms)",
        f"  IPOPT p50 {pct(solves, 50):.1f} ms p99 {pct(solves, 99):.1f} ms; verification p50 "
        f"{pct(verifies, 50):.1f} ms p99 {pct(verifies, 99):.1f} ms; iterations median "
        f"{statistics.median(iterations):g}, max {max(iterations)}; statuses {sorted(statuses)}",
    ]


def _verify_speed(reference: Any, repeat: int) -> list[str]:
    """verify_trajectory (vectorised) on the plan's grid and on 5000 samples, and a loop."""
    problem = reference.problem
    out = []
    for m in (289, 5000):
        times = np.linspace(0.0, reference.duration, m)
        states, _ = reference.sample(times)
        phases = reference.phase_of(times)
        runs, _ = _runs(
            lambda t=times, a=states, k=phases: verify_trajectory(problem, t, a, k), repeat
        )
        out.append(
            f"verify_trajectory, {m} samples: median {1e3 * statistics.median(runs):.1f} ms, "
            f"min {1e3 * min(runs):.1f} ms"
        )
    times = np.linspace(0.0, reference.duration, 289)
    states, _ = reference.sample(times)
    free = problem.free_space

    def loop() -> bool:
        return all(
            free.contains(
                region_of(
                    a, problem.region, n=problem.n_robots, p=problem.probability,
                    radius=problem.radius,
                ).polygon()
            )
            for a in states
        )  # fmt: skip

    runs, _ = _runs(loop, max(1, repeat // 2))
    out.append(
        f"per-sample Python loop (containment only), 289 samples: median "
        f"{1e3 * statistics.median(runs):.1f} ms"
    )
    return out


if __name__ == "__main__":
    raise SystemExit(main())
