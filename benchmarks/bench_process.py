"""Time the ``swarmplan`` CLI as whole processes, the way a user starts it (issue 11).

Times ``python -m planner.cli --version``, ``plan paper-tunnel-ellipse --out TMP`` and
the same with ``--no-plots``, each as a fresh process (several runs: median and min of
the wall time, and the median CPU time, user + sys, of the child from
``resource.getrusage(RUSAGE_CHILDREN)``), and the import time of ``planner`` and
``controller`` alone. On a shared machine wall times follow the load; the CPU time is
the steadier number. Prints the load average before and after. Asserts nothing.
Targets: ``--version`` <= 0.15 s, ``plan`` <= 0.6 s with its plot.

Run: PYTHONPATH=. python benchmarks/bench_process.py [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _time(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s user + sys) of one child process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, env=env, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per command (default 5)")
    parser.add_argument("--scenario", default="paper-tunnel-ellipse")
    args = parser.parse_args()
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    python = [sys.executable]
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "out")
        cases = {
            "python -c pass (the interpreter alone)": [*python, "-c", "pass"],
            "import planner": [*python, "-c", "import planner"],
            "import controller": [*python, "-c", "import controller"],
            "swarmplan --version": [*python, "-m", "planner.cli", "--version"],
            f"swarmplan plan {args.scenario}": [
                *python, "-m", "planner.cli", "plan", args.scenario, "--out", out, "-q"
            ],
            f"swarmplan plan {args.scenario} --no-plots": [
                *python, "-m", "planner.cli", "plan", args.scenario, "--out", out, "-q",
                "--no-plots",
            ],
        }  # fmt: skip
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        print(f"{'command':52s} {'wall median':>12s} {'wall min':>9s} {'CPU median':>11s}")
        for label, argv in cases.items():
            _time(argv, env)  # warm the file cache and the .pyc files
            runs = [_time(argv, env) for _ in range(args.runs)]
            walls = [w for w, _ in runs]
            cpus = [c for _, c in runs]
            print(
                f"{label:52s} {statistics.median(walls):10.3f} s {min(walls):7.3f} s "
                f"{statistics.median(cpus):9.3f} s"
            )
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
