"""The all-pairs body check of the report (:class:`planner.pair_monitor.PairMonitor`).

N robots drawn from the paper tunnel's start (normal, mean (-5, 12), covariance
[[16, 4], [4, 9]]) are moved by an affine map that shrinks and shears them (as law (41)
does, [BK04] Remark 6), checked at ``--instants`` instants for every pair closer than
2 r; then one instant with robots knocked off the affine map is checked by a KD-tree of
the positions. Prints the seconds of the first instant (KD-tree of the start), of the
affine instants (per instant) and of the KD-tree instant.

Run: PYTHONPATH=. python benchmarks/bench_report.py [--count 1000000] [--radius 0.002]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planner.pair_monitor import PairMonitor


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--radius", type=float, default=0.002)
    parser.add_argument("--instants", type=int, default=25)
    args = parser.parse_args()
    for n in args.count:
        rng = np.random.default_rng(0)
        q0 = rng.multivariate_normal([-5.0, 12.0], [[16.0, 4.0], [4.0, 9.0]], size=n)
        ids = np.arange(n)
        monitor = PairMonitor(args.radius)
        start = time.perf_counter()
        monitor(0.0, q0, ids)
        first = time.perf_counter() - start
        start = time.perf_counter()
        for t in np.linspace(0.0, 1.0, args.instants)[1:]:
            A = (1.0 - t) * np.eye(2) + t * np.array([[0.9, 0.2], [0.0, 0.28]])
            monitor(float(t), q0 @ A.T + [10.0 * t, 0.0], ids)
        affine = (time.perf_counter() - start) / max(args.instants - 1, 1)
        q = q0 @ np.array([[0.9, 0.2], [0.0, 0.28]]).T
        q[:100] += rng.normal(scale=1.0, size=(100, 2))
        start = time.perf_counter()
        monitor(1.0, q, ids)
        tree = time.perf_counter() - start
        print(
            f"N = {n}: first instant {first:.3f} s, affine instant {affine:.3f} s, "
            f"KD-tree instant {tree:.3f} s; {monitor.colliding_count} pairs < 2r ever, "
            f"{monitor.colliding_at_start} at t = 0, min distance {monitor.min_distance:.3g}; "
            f"{monitor.basis()}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
