"""Time one observer + control step of controller.simulate for N = 10^3 .. 10^6 robots.

One step = observe a = phi(q) ([BK04] (15), (28), (29)), the tracking controller (43),
law (41) as the affine rate of Remark 6, the robot speeds, and the exact affine step.
Target: <= 50 ms per step at N = 10^6 on a 2-core machine. Prints ms per step.

Run: PYTHONPATH=. python benchmarks/bench_controller_step.py [--steps 50]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller import Gains, simulate, stabilizing_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--sizes", type=int, nargs="*", default=[1_000, 10_000, 100_000, 1_000_000])
    args = parser.parse_args()
    goal = np.array([3.0, 23.0, 0.0, 10.8574, 0.3518])
    policy = stabilizing_policy(goal, Gains())
    for n in args.sizes:
        rng = np.random.default_rng(0)
        q0 = rng.normal(size=(n, 2)) * [4.0, 3.0]
        for label, kwargs in (
            ("exact", {}),
            ("observer noise", {"observer_noise": 0.05}),
            ("euler + saturation", {"max_speed": 5.0}),
        ):
            simulate(q0, policy, 2 * 0.01, dt=0.01, record_robots=100, rng=0, **kwargs)  # warm
            start = time.perf_counter()
            sim = simulate(
                q0,
                policy,
                args.steps * 0.01,
                dt=0.01,
                record_robots=100,
                record_every=10**9,
                rng=0,
                progress=False,
                **kwargs,
            )
            per_step = (time.perf_counter() - start) / args.steps
            print(
                f"N = {n:>9d}  {label:<20s} {1e3 * per_step:8.2f} ms/step "
                f"({sim.integrator}, {args.steps} steps)",
                flush=True,
            )


if __name__ == "__main__":
    main()
