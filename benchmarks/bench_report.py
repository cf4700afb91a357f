"""The all-pairs body check of the report (:class:`planner.pair_monitor.PairMonitor`).

N robots are drawn from the paper tunnel's start (normal, mean (-5, 12), covariance
[[16, 4], [4, 9]]) with every pair at least ``--spacing`` r apart (the hard-core sampler
of the start, as ``swarmplan run`` does), then moved by an affine map (as law (41) does,
[BK04] Remark 6) that turns them and squeezes them across to ``--squeeze`` (sigma_min(A))
in the middle of the run and back, checked at ``--instants`` instants for every pair
closer than 2 r; then one instant with robots knocked off the affine map is checked by a
KD-tree of the positions. Prints the seconds of the first instant (the KD-tree of the
start), of the affine instants (mean and largest), of the KD-tree instant, the candidate
pairs and those measured, and the load average.

Run: PYTHONPATH=. python benchmarks/bench_report.py [--count 1000000] [--radius 0.002]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from planner.pair_monitor import PairMonitor
from planner.start_sampler import sample_hard_core

MEAN = np.array([-5.0, 12.0])
COV = np.array([[16.0, 4.0], [4.0, 9.0]])


def affine_map(t: float, squeeze: float) -> np.ndarray:
    """A(t): a turn by t pi / 3 and a squeeze across to ``squeeze`` at t = 1/2, A(0) = I."""
    s = 1.0 - (1.0 - squeeze) * np.sin(np.pi * t)
    c, n = np.cos(np.pi * t / 3.0), np.sin(np.pi * t / 3.0)
    turn = np.array([[c, -n], [n, c]])
    return turn @ np.diag([1.0, s])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--radius", type=float, default=0.002)
    parser.add_argument("--spacing", type=float, default=2.5, help="start spacing in radii")
    parser.add_argument("--squeeze", type=float, default=0.2, help="smallest sigma_min(A)")
    parser.add_argument("--instants", type=int, default=25)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    for n in args.count:
        rng = np.random.default_rng(0)
        q0, _ = sample_hard_core(
            lambda k, rng=rng: rng.multivariate_normal(MEAN, COV, size=k),
            n,
            args.spacing * args.radius,
            MEAN,
            COV,
        )
        ids = np.arange(n)
        monitor = PairMonitor(args.radius)
        cpu, start = time.process_time(), time.perf_counter()
        monitor(0.0, q0, ids)
        first = time.perf_counter() - start
        per_instant = []
        for t in np.linspace(0.0, 1.0, args.instants)[1:]:
            A = affine_map(float(t), args.squeeze)
            q = q0 @ A.T + [10.0 * t, 0.0]
            start = time.perf_counter()
            monitor(float(t), q, ids)
            per_instant.append(time.perf_counter() - start)
        q = q0 @ affine_map(0.5, args.squeeze).T
        q[:100] += rng.normal(scale=1.0, size=(100, 2))
        start = time.perf_counter()
        monitor(1.0, q, ids)
        tree = time.perf_counter() - start
        cpu = time.process_time() - cpu
        print(
            f"N = {n}: first instant {first:.3f} s, affine instants mean "
            f"{np.mean(per_instant):.3f} s, largest {np.max(per_instant):.3f} s, all "
            f"{np.sum(per_instant):.2f} s; KD-tree instant {tree:.3f} s; CPU {cpu:.2f} s; "
            f"{monitor.candidate_count} candidates, {monitor.scanned_pairs} scanned, "
            f"{monitor.measured_pairs} measured; {monitor.colliding_count} pairs < 2r ever, "
            f"{monitor.colliding_at_start} at t = 0, min distance {monitor.min_distance:.4g}; "
            f"{monitor.basis()}"
        )
    print(f"load average {os.getloadavg()[0]:.2f} (1 min)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
