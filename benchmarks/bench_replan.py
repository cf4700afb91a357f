"""Speed of replanning in the loop (issue 14) on the paper tunnel ([BK04] Fig. 2).

Run with ``PYTHONPATH=. python benchmarks/bench_replan.py [--robots 1000000]``. It prints:

- ``replan`` latency, p50 and p99 of the wall time, target p99 <= 20 ms:
  - from ~100 perturbed starts at t = 0 (:func:`planner.replan` on the same mesh and
    built solver; the rows of ``benchmarks/bench_planner.py --replan-only``, reused);
  - in the loop: every replan of :func:`replanning.run_replanning` on the bundled
    ``paper-tunnel-push`` with ``simulation.replan.every`` = 0.5 s (from the observed
    state and rate at t_now > 0, the remaining horizon kept), with its IPOPT iterations;
- the overhead of replanning every 0.5 s on a run of ``--robots`` robots (default 10^6,
  the scenario ``paper-tunnel-ellipse``) against the same run without it, in one
  process: CPU seconds (``time.process_time``) and wall seconds of each, their ratio,
  and what the replans themselves took.

With the load average, since the machine is shared. It checks nothing and never fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from bench_planner import _replan_latency

from planner.scenario import load_scenario
from planner.solve import plan
from replanning import run_replanning

__all__ = ["main"]


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _loop_latency(every: float) -> list[str]:
    data = load_scenario("paper-tunnel-push").model_dump()
    data["simulation"]["replan"] = {"every": every}
    scenario = type(load_scenario("paper-tunnel-push")).model_validate(data)
    first = plan(scenario)
    run = run_replanning(scenario, first)
    solved = run.solved
    walls = [1e3 * r.wall_time for r in solved]
    cpus = [1e3 * r.cpu_time for r in solved]
    iterations = [r.iterations for r in solved]
    statuses = sorted({r.status for r in solved})
    return [
        f"replan in the loop (paper-tunnel-push, every {every:g} s, {len(solved)} replans, "
        f"load {_load()}): wall p50 {np.percentile(walls, 50):.1f} ms, p99 "
        f"{np.percentile(walls, 99):.1f} ms (target p99 <= 20 ms); CPU p50 "
        f"{np.percentile(cpus, 50):.1f} ms, p99 {np.percentile(cpus, 99):.1f} ms; iterations "
        "median "
        f"{statistics.median(iterations):g}, max {max(iterations)}; statuses {statuses}; "
        f"real-time factor {run.real_time_factor:.2f}"
    ]


def _overhead(robots: int, every: float) -> list[str]:
    data = load_scenario("paper-tunnel-ellipse").model_dump()
    data["robots"]["count"] = robots
    data["simulation"]["replan"] = {"every": every}
    data["simulation"]["record_robots"] = 1000
    data["simulation"]["record_every"] = 10
    scenario = type(load_scenario("paper-tunnel-ellipse")).model_validate(data)
    scenario.initial_positions()  # the draw of the start, outside the timing
    first = plan(scenario)
    rows = []
    for replanning in (False, True):
        cpu, wall = time.process_time(), time.perf_counter()
        run = run_replanning(scenario, first, replanning=replanning)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        solve = sum(r.wall_time for r in run.solved)
        solve_cpu = sum(r.cpu_time for r in run.solved)
        rows.append((cpu, wall, len(run.solved), solve, solve_cpu, run.rollout.wall_time))
    (cpu0, wall0, *_), (cpu1, wall1, count, solve, solve_cpu, sim1) = rows
    return [
        f"N = {robots}, {first.duration:g} s at dt = {scenario.simulation.dt:g} (load {_load()}):",
        f"  without replanning: CPU {cpu0:.1f} s, wall {wall0:.1f} s",
        f"  replanning every {every:g} s: CPU {cpu1:.1f} s, wall {wall1:.1f} s "
        f"({count} replans, {solve:.1f} s wall / {solve_cpu:.1f} s CPU solving, {sim1:.1f} s "
        "wall in the simulator)",
        f"  overhead: CPU x{cpu1 / cpu0:.2f}, wall x{wall1 / wall0:.2f}; without the solves "
        f"CPU x{(cpu1 - solve_cpu) / cpu0:.2f}, wall x{(wall1 - solve) / wall0:.2f}",
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--replans", type=int, default=100, help="perturbed re-plans (100)")
    parser.add_argument("--robots", type=int, default=1_000_000, help="N of the overhead run")
    parser.add_argument("--every", type=float, default=0.5, help="replanning period, s (0.5)")
    args = parser.parse_args()
    print("\n".join(_replan_latency(max(1, args.replans))))
    print("\n".join(_loop_latency(args.every)))
    print("\n".join(_overhead(args.robots, args.every)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
