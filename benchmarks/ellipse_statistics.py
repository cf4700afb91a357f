"""How many robots leave the concentration ellipse, and touch a wall, over many seeds.

The 0.99 ellipse of [BK04] (22) bounds the expected fraction of normally distributed
robots outside it *at each instant* by 1 - p. This script plans and tracks a bundled
ellipse scenario for several robot seeds and reports, per run and on average: the
fraction ever outside the planned ellipse, the worst fraction outside at one instant,
and the fraction that ever left free space (touched a wall). It measures; it asserts
nothing.

Run: PYTHONPATH=. python benchmarks/ellipse_statistics.py [--seeds 20] [--count 100]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import yaml

from controller import track
from planner import plan
from planner.report import ContainmentMonitor, build_report, check_stride
from planner.scenario import bundled_scenarios, validate_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="paper-tunnel-ellipse")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--count", type=int, default=None, help="override robots.count")
    args = parser.parse_args()

    source = yaml.safe_load(bundled_scenarios()[args.scenario].read_text())
    if args.count is not None:
        source["robots"]["count"] = args.count
    rows = []
    previous = None
    for seed in range(args.seeds):
        source["robots"]["seed"] = seed
        scenario = validate_scenario(source, name=args.scenario)
        result = plan(scenario, warm_start=previous)
        if not result.success:
            print(f"seed {seed}: plan {result.status}: {result.diagnosis}")
            continue
        previous = result
        q0 = scenario.initial_positions()
        options = scenario.simulation
        n_steps = max(1, math.ceil((result.duration + options.settle_time) / options.dt))
        stride = check_stride(q0.shape[0], n_steps)
        monitor = ContainmentMonitor.for_plan(result, q0.shape[0])
        rollout = track(result, q0, options, monitor=monitor, monitor_every=stride)
        report = build_report(result, rollout, monitor, stride_steps=stride)
        rows.append(
            (
                report.fraction_left_region,
                report.max_instant_fraction_outside_region,
                report.fraction_left_free_space,
            )
        )
        print(
            f"seed {seed:2d}: ever outside the ellipse {rows[-1][0]:.3f}, "
            f"worst instant {rows[-1][1]:.3f}, ever touched a wall {rows[-1][2]:.3f}"
        )
    data = np.array(rows)
    n = scenario.robots.count
    p = scenario.abstraction.probability
    print(
        f"{args.scenario}, N = {n}, p = {p}, {len(rows)} seeds: mean fraction ever outside "
        f"the ellipse {data[:, 0].mean():.4f}, mean worst-instant fraction "
        f"{data[:, 1].mean():.4f}, mean fraction that ever touched a wall "
        f"{data[:, 2].mean():.4f} (1 - p = {1 - p:.4f})"
    )


if __name__ == "__main__":
    main()
