"""The exact ensemble export at N = 10^6: writing ensemble.npz and reconstructing one robot.

Tracks an analytic reference (it turns, stretches and translates the group) with N
robots under law (41) and (43) (:func:`controller.track`, the exact affine step), then
times, median of ``--repeat`` (wall and CPU):

- the export: :meth:`controller.Ensemble.from_simulation` (composing the T step maps and
  checking the reconstruction against every robot at t_final and the 1000 recorded ones
  at every step) plus :meth:`~controller.Ensemble.save` of ``ensemble.npz``
  (target <= 2 s at 10^6);
- reconstructing one robot's trajectory at every simulator step,
  ``ensemble.position(robot, ensemble.times)`` after ``Ensemble.load`` (target <= 1 ms),
  and at ``--instants`` times between steps (each needs the step's flow);
- ``planner.export_run`` as csv for 1000 robots at every step.

Prints the load average before and after; asserts nothing.

Run: PYTHONPATH=. python benchmarks/bench_export.py [--count 1000000] [--duration 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from controller import Ensemble, TrackingOptions, track


class Curve:
    """a^d(t): the group translates, turns and stretches."""

    def __init__(self, duration: float) -> None:
        self.duration = duration

    def sample(self, t):
        a = np.array([t, 0.5 * np.sin(t), 0.3 * t, 2.0 + np.cos(t), 1.0 + 0.2 * t])
        a_dot = np.array([1.0, 0.5 * np.cos(t), 0.3, -np.sin(t), 0.2])
        return a, a_dot


def _timed(fn, repeat: int) -> tuple[float, float, object]:
    walls, cpus, value = [], [], None
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        value = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), value


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000)
    parser.add_argument("--duration", type=float, default=5.0, help="seconds simulated")
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--instants", type=int, default=1000)
    args = parser.parse_args()

    print(f"load average before: {os.getloadavg()}")
    rng = np.random.default_rng(0)
    start = rng.normal(size=(args.count, 2)) * [1.5, 1.0]
    t0 = time.perf_counter()
    rollout = track(Curve(args.duration), start, TrackingOptions(dt=args.dt))
    steps = rollout.times.size - 1
    print(
        f"simulated N = {args.count}, {steps} steps ({rollout.integrator}) in "
        f"{time.perf_counter() - t0:.1f} s"
    )
    folder = Path(tempfile.mkdtemp())
    path = folder / "ensemble.npz"

    def export() -> Ensemble:
        ensemble = Ensemble.from_simulation(rollout, start)
        ensemble.save(path)
        return ensemble

    wall, cpu, ensemble = _timed(export, args.repeat)
    compose, _, _ = _timed(lambda: Ensemble.from_simulation(rollout, start), args.repeat)
    size = path.stat().st_size
    print(
        f"export (compose + check + save): {wall:.3f} s wall, {cpu:.3f} s CPU "
        f"(of which compose + check {compose:.3f} s); ensemble.npz {size / 1e6:.1f} MB; "
        f"reconstruction error {ensemble.reconstruction_error:.2e} (target <= 2 s)"
    )
    wall, _, loaded = _timed(lambda: Ensemble.load(path), args.repeat)
    print(f"load: {wall * 1e3:.1f} ms")

    robots = rng.integers(0, args.count, size=200)
    per_robot = []
    for r in robots:
        w = time.perf_counter()
        loaded.position(int(r), loaded.times)
        per_robot.append(time.perf_counter() - w)
    print(
        f"one robot at every step ({loaded.times.size} instants): median "
        f"{statistics.median(per_robot) * 1e3:.3f} ms, max {max(per_robot) * 1e3:.3f} ms "
        "over 200 robots (target <= 1 ms)"
    )
    between = np.sort(rng.uniform(0.0, loaded.duration, args.instants))
    wall, _, _ = _timed(lambda: loaded.position(int(robots[0]), between), args.repeat)
    print(f"one robot at {args.instants} instants between steps: {wall * 1e3:.1f} ms")
    run = folder / "run"
    run.mkdir()
    os.replace(path, run / "ensemble.npz")  # a folder without a manifest is accepted

    from planner import export_run

    out = folder / "robots.csv"
    wall, cpu, _ = _timed(lambda: export_run(run, "csv", robots=1000, out=out), 1)
    print(
        f"csv of 1000 robots x {loaded.times.size} instants: {wall:.2f} s wall, {cpu:.2f} s "
        f"CPU, {out.stat().st_size / 1e6:.0f} MB"
    )
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
