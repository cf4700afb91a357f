"""Cost of the robots' bodies and speed limit in the planner (issue 10), measured.

Run with ``PYTHONPATH=. python benchmarks/bench_bodies.py [--repeat 3]``. It prints:

- ``bodies`` against ``bodies-free``: planning ``paper-tunnel-bodies`` as bundled (radius,
  spacing, max_speed) against the same scenario without them (point robots, no speed
  limit: no separation or speed constraint anywhere); median wall time of each and
  their ratio (target <= 1.5);
- ``free`` against ``limited``: planning ``paper-tunnel-ellipse`` as bundled (point
  robots, no speed limit) against the same with a radius, a start spacing d0 and a
  speed limit, and their ratio (target <= 1.5); ``limited-nlp`` is ``limited`` with
  ``planner.speed_constraint: nlp`` (the limit in the NLP even where it does not bind,
  against the default ``auto``, which leaves it to the plan's check first there);
- ``accel-loose`` and ``accel-tight``: ``bodies`` with ``robots.max_acceleration``
  1000 (it does not bind: left to the plan's check) and 20 (it binds: put in the NLP
  after the check), against ``bodies``: the cost of the continuous rate and of the
  acceleration constraint;
- ``exact``: ``limited`` planned with ``planner.separation: flow`` (the affine map A as
  NLP states, the exact separation) against ``limited`` with the default variance
  bound: time, iterations and cost;
- the minimum-time plan (free horizon, ``objective: {energy: 0, time: 1}``) with that
  speed limit: its duration against the lower bound path / max_speed, with path
  :func:`planner.diagnostics.shortest_centroid_path` (the centroid moves no faster than
  the region's speed bound); or, when it does not plan, its status and diagnosis.

Every run clears the solver cache first, and the runs alternate so that the machine's
load hits all alike. It checks nothing and never fails: it reports. Figures depend on
the machine's load, printed with them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

from planner.diagnostics import limits_summary, shortest_centroid_path
from planner.pipeline import plan
from planner.scenario import load_scenario
from planner.transcription import clear_cache

__all__ = ["main"]


def _timed(problem, options) -> tuple[float, object]:
    clear_cache()
    t0 = time.perf_counter()
    result = plan(problem, options)
    return time.perf_counter() - t0, result


def main() -> None:
    """Parse the arguments, run the measurements, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each (default 3)")
    parser.add_argument("--radius", type=float, default=0.1)
    parser.add_argument("--spacing", type=float, default=2.0, help="start spacing d0")
    parser.add_argument("--max-speed", type=float, default=15.0)
    parser.add_argument("--loose-acceleration", type=float, default=1000.0)
    parser.add_argument("--tight-acceleration", type=float, default=20.0)
    parser.add_argument(
        "--min-time-iterations", type=int, default=300, help="IPOPT iterations, min-time plan"
    )
    args = parser.parse_args()

    bundled = load_scenario("paper-tunnel-bodies")
    bodies = bundled.to_problem()
    bodies_free = dataclasses.replace(bodies, radius=0.0, min_pair_distance=None, max_speed=None)
    scenario = load_scenario("paper-tunnel-ellipse")
    options = scenario.planner
    free = scenario.to_problem()
    limited = dataclasses.replace(
        free, radius=args.radius, min_pair_distance=args.spacing, max_speed=args.max_speed
    )
    in_nlp = dataclasses.replace(options, speed_constraint="nlp")
    exact = dataclasses.replace(options, separation="flow")
    loose = dataclasses.replace(bodies, max_acceleration=args.loose_acceleration)
    tight = dataclasses.replace(bodies, max_acceleration=args.tight_acceleration)
    runs = (
        ("bodies", bodies, bundled.planner),
        ("bodies-free", bodies_free, bundled.planner),
        ("accel-loose", loose, bundled.planner),
        ("accel-tight", tight, bundled.planner),
        ("free", free, options),
        ("limited", limited, options),
        ("limited-nlp", limited, in_nlp),
        ("exact", limited, exact),
    )
    times: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    last = {}
    for _ in range(args.repeat):
        for name, problem, opts in runs:
            elapsed, result = _timed(problem, opts)
            times[name].append(elapsed)
            last[name] = result
    load = os.getloadavg()
    print(f"{args.repeat} runs each, alternating, cold solver cache")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    for name, _, _ in runs:
        result = last[name]
        print(
            f"  {name:11s} median {statistics.median(times[name]):7.3f} s  "
            f"min {min(times[name]):7.3f} s  {result.status}, "
            f"{result.solver.get('iterations_total', result.solver.get('iterations'))} it; "
            f"speed limit: {result.solver.get('speed_constraint', 'none')}; "
            f"acceleration limit: {result.solver.get('acceleration_constraint', 'none')}; "
            f"cost {result.cost.get('total', float('nan')):.9g}; {limits_summary(result)}"
        )

    def ratio(a: str, b: str) -> float:
        return statistics.median(times[a]) / statistics.median(times[b])

    print(f"  paper-tunnel-bodies: bodies / bodies-free = {ratio('bodies', 'bodies-free'):.2f}"
          " (target <= 1.5)")  # fmt: skip
    print(
        f"  paper-tunnel-ellipse: limited / free = {ratio('limited', 'free'):.2f} (target <= 1.5;"
        f" r = {args.radius:g}, d0 = {args.spacing:g}, max_speed = {args.max_speed:g}); "
        f"limited-nlp / free = {ratio('limited-nlp', 'free'):.2f}"
    )

    def energy(name: str) -> float:
        return last[name].cost["kinetic_energy"] / last["bodies"].cost["kinetic_energy"]

    print(
        f"  paper-tunnel-bodies with max_acceleration: accel-loose / bodies = "
        f"{ratio('accel-loose', 'bodies'):.2f} ({args.loose_acceleration:g}), accel-tight / "
        f"bodies = {ratio('accel-tight', 'bodies'):.2f} ({args.tight_acceleration:g}); energy "
        f"{energy('accel-loose'):.4f} and {energy('accel-tight'):.4f} x bodies'"
    )
    exact_ratio = ratio("exact", "limited")
    print(f"  exact (separation: flow) / limited (variance bound) = {exact_ratio:.2f}")

    minimum_time = dataclasses.replace(limited, horizon=None, energy_weight=0.0, time_weight=1.0)
    capped = dataclasses.replace(options, max_iterations=args.min_time_iterations)
    path = shortest_centroid_path(minimum_time)
    bound = path / args.max_speed
    elapsed, result = _timed(minimum_time, capped)
    print(
        f"minimum time (horizon free, energy 0, time 1, max_speed = {args.max_speed:g}, "
        f"at most {args.min_time_iterations} iterations): {result.status} in {elapsed:.2f} s"
    )
    if result.success:
        print(
            f"  duration {result.duration:.3f} s, lower bound path / max_speed = "
            f"{path:.3f} / {args.max_speed:g} = {bound:.3f} s, ratio {result.duration / bound:.2f}"
            f"; {limits_summary(result)}"
        )
    else:
        print(f"  lower bound {bound:.3f} s; {result.diagnosis}")


if __name__ == "__main__":
    main()
