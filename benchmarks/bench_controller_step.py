"""Time one observer + control step of controller.simulate, N = 10^3 .. 10^6 robots.

One step = drop failed robots, record, observe a = phi(q) ([BK04] (15), (28), (29)),
the stabilising controller (42), law (41) as the affine rate of Remark 6, the top
speed, and the move. Six cases: the exact affine step, the same with observer
noise, per-robot Euler with speed saturation (every step saturates), the same with a
limit that fewer robots exceed as the group slows (98 % in the first step, a third
on average over the first 26 steps, which are Euler; the rest are exact: ``--steps
25`` times the Euler steps alone), and a speed
limit that is never reached (exact unless saturating: every step exact), and
unicycles (law (41) at the point 0.1 ahead, (v, omega) clipped, every robot along its
exact arc, :mod:`controller.unicycle`). Each step
is timed on its own (the interval between two consecutive calls of the policy, which
simulate makes once per step), as wall time and as this thread's CPU time, over ``--steps`` steps;
the median and the 99th percentile are printed.

For scale, the same run times three references on the same array of N positions:
numpy's ``q @ A.T + b`` on (N, 2) (a BLAS product, possibly multithreaded), the same
map column by column on contiguous (2, N) rows (with temporaries), and a memcpy.

Targets (issue 11): exact step at N = 10^6 <= 6 ms median and <= 10 ms p99 under
load; observer noise and Euler <= 2x that. Asserts nothing.

Run: PYTHONPATH=. python benchmarks/bench_controller_step.py [--steps 200] [--sizes ...]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from controller import Gains, Unicycle, simulate, stabilizing_policy

CASES = (
    ("exact", {}),
    ("observer noise", {"observer_noise": 0.05}),
    ("euler + saturation", {"max_speed": 5.0}),
    ("some saturate", {"max_speed": 40.0}),
    ("limit never reached", {"max_speed": 1e3}),
    ("unicycle arcs", {"dynamics": Unicycle(lookahead=0.1, max_speed=5.0, max_turn_rate=50.0)}),
)


def _threads() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        env = {k: os.environ.get(k, "unset") for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
        return f"threadpoolctl not installed; {env}; {os.cpu_count()} CPUs"
    return "; ".join(f"{i['internal_api']}: {i['num_threads']} threads" for i in threadpool_info())


def _stats(samples: list[float]) -> str:
    ms = 1e3 * np.asarray(samples)
    return f"{np.median(ms):7.2f} {np.percentile(ms, 99):7.2f}"


def _timed_policy(policy, wall: list[float], cpu: list[float]):
    """The policy, noting wall and CPU time at each call: consecutive calls bound one step."""
    marks: list[tuple[float, float]] = []

    def timed(t, a):
        now = (time.perf_counter(), time.thread_time())
        if marks:
            wall.append(now[0] - marks[-1][0])
            cpu.append(now[1] - marks[-1][1])
        marks[:] = [now]
        return policy(t, a)

    return timed


def _repeat(f, reps: int) -> tuple[list[float], list[float]]:
    wall, cpu = [], []
    for _ in range(reps):
        w, c = time.perf_counter(), time.thread_time()
        f()
        wall.append(time.perf_counter() - w)
        cpu.append(time.thread_time() - c)
    return wall, cpu


def _references(q: np.ndarray, reps: int) -> list[tuple[str, list[float], list[float]]]:
    A = np.array([[0.999, 0.01], [-0.01, 1.001]])
    b = np.array([0.1, -0.2])
    rows = np.ascontiguousarray(q.T)
    x, y = rows
    copy = np.empty_like(rows)
    return [
        ("numpy q @ A.T + b", *_repeat(lambda: q @ A.T + b, reps)),
        (
            "column by column",
            *_repeat(
                lambda: (A[0, 0] * x + A[0, 1] * y + b[0], A[1, 0] * x + A[1, 1] * y + b[1]), reps
            ),
        ),
        ("memcpy (2, N)", *_repeat(lambda: np.copyto(copy, rows), reps)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--sizes", type=int, nargs="*", default=[1_000, 10_000, 100_000, 1_000_000])
    parser.add_argument("--cases", nargs="*", default=[label for label, _ in CASES])
    args = parser.parse_args()
    print(f"threads: {_threads()}")
    print(f"OPENBLAS_CORETYPE = {os.environ.get('OPENBLAS_CORETYPE', 'unset')}")
    print(f"load average at start: {os.getloadavg()}")
    print(f"{'N':>9s}  {'case':<20s} {'wall ms: median   p99':>22s} {'cpu ms: median   p99':>22s}")
    goal = np.array([3.0, 23.0, 0.0, 10.8574, 0.3518])
    for n in args.sizes:
        rng = np.random.default_rng(0)
        q0 = rng.normal(size=(n, 2)) * [4.0, 3.0]
        headings = rng.uniform(-np.pi, np.pi, n)
        for label, kwargs in CASES:
            if label not in args.cases:
                continue
            wall: list[float] = []
            cpu: list[float] = []
            policy = _timed_policy(stabilizing_policy(goal, Gains()), wall, cpu)
            # Unicycles start from poses: the same points as centres, random headings.
            start = q0 if "dynamics" not in kwargs else np.column_stack([q0, headings])
            sim = simulate(
                start,
                policy,
                (args.steps + 1) * 0.01,
                dt=0.01,
                record_robots=100,
                record_every=10**9,
                rng=0,
                progress=False,
                **kwargs,
            )
            first, wall, cpu = wall[0], wall[1:], cpu[1:]  # the first step pays set-up
            print(
                f"{n:>9d}  {label:<20s} {_stats(wall):>22s} {_stats(cpu):>22s}"
                f"   ({sim.integrator}, {len(wall)} steps; first step {1e3 * first:.1f} ms)",
                flush=True,
            )
        for label, wall, cpu in _references(q0, min(args.steps, 50)):
            print(f"{n:>9d}  {label:<20s} {_stats(wall):>22s} {_stats(cpu):>22s}", flush=True)
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
