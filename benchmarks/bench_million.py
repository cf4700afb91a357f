"""``swarmplan run`` on the paper tunnel (ellipse, [BK04] Fig. 2) with N = 10^6 robot bodies.

Writes a copy of the bundled scenario with robots.count and robots.radius overridden
(default r = 0.002), runs the CLI in a child process (so its peak memory is its own),
and prints the wall time and the peak resident memory (resource.getrusage
RUSAGE_CHILDREN ru_maxrss). The report checks every robot against free space and every
pair of bodies against 2 r at the checked instants. Target: <= 60 s and < 4 GB on a
2-core machine.

Run: PYTHONPATH=. python benchmarks/bench_million.py [--count 1000000] [--radius 0.002]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from planner.scenario import bundled_scenarios


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000)
    parser.add_argument("--scenario", default="paper-tunnel-ellipse")
    parser.add_argument("--radius", type=float, default=0.002)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-million-"))
    source = yaml.safe_load(bundled_scenarios()[args.scenario].read_text())
    source["robots"]["count"] = args.count
    source["robots"]["radius"] = args.radius
    source["name"] = f"{args.scenario}-N{args.count}"
    path = work / "scenario.yaml"
    path.write_text(yaml.safe_dump(source))
    out = args.out or work / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = (
        str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    )
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "planner.cli", "run", str(path), "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - start
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # kilobytes on Linux
    print(proc.stdout.strip())
    if proc.stderr.strip():
        print(proc.stderr.strip(), file=sys.stderr)
    print(f"exit code {proc.returncode}")
    print(
        f"N = {args.count}: wall time {wall:.1f} s (target <= 60 s), "
        f"peak memory {peak_kb / 2**20:.2f} GB (target < 4 GB)"
    )
    report = out / "report.json"
    if report.is_file():
        data = json.loads(report.read_text())
        print(
            f"simulation {data['wall_time']['simulation']:.1f} s, checks "
            f"{data['wall_time']['checks']:.1f} s over {data['checked']['instants']} instants "
            f"of all robots; left free space {data['robots_left_free_space']} "
            f"({data['fraction_left_free_space']:.2e}, allowed {data['allowed_fraction']:.2e})"
        )
        print(
            f"pairs: {data['wall_time']['pair_checks']:.1f} s, {data['colliding_pairs']} "
            f"closer than 2r ({data['colliding_pairs_at_start']} at t = 0), min distance "
            f"{data['min_pairwise_distance']}; {data['pairwise_basis']}"
        )
    print(f"outputs in {out}")
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
