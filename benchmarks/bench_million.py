"""``swarmplan run`` on the paper tunnel (ellipse, [BK04] Fig. 2) with N = 10^6 robot bodies.

Writes a copy of the bundled scenario (default paper-tunnel-bodies, with its top speed 8)
with robots.count, robots.radius and robots.spacing overridden (default r = 0.0005,
spacing 0.01), runs the CLI in a child process (so its peak memory is its own),
and prints the wall time, the CPU time and the peak resident memory (resource.getrusage
RUSAGE_CHILDREN ru_maxrss), with the split: sampling the start, planning, simulation
(of which the pair checks and the containment checks), the report and writing the
outputs (the child times those functions by wrapping them; the wrappers cost nothing
measurable), and the load average before and after. The report checks every robot
against free space and every pair of bodies against 2 r at the checked instants.
Target: <= 60 s and < 4 GB on a 2-core machine.

Why that spacing: among 10^6 sampled robots some pair is about ``spacing`` apart, so
the plan must keep sigma_min(A) >= 2 r / spacing (Remark 6); the 5-wide tunnel lets the
group keep at most sqrt(0.625 / min s(0)) ~ 0.29 of its start distances, so the default
spacing 2.5 r (sigma_min >= 0.8) cannot pass it with every pair guaranteed apart, while
20 r (0.1) can. (With paper-tunnel-ellipse and r = 0.002 at the default spacing the
plan fails: measured 2026-12-20, IPOPT locally infeasible.)

Run: PYTHONPATH=. python benchmarks/bench_million.py [--count 1000000] [--radius 0.0005]
[--spacing 0.01]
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

#: The child: times the stages by wrapping the functions that do them, then runs the CLI.
CHILD = """
import json, sys, time
import planner.scenario, planner.commands.run, planner.commands.simulate
from planner.cli import main
spent = {}
def timed(module, name, stage):
    inner = getattr(module, name)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            spent[stage] = spent.get(stage, 0.0) + time.perf_counter() - start
    setattr(module, name, wrapper)
timed(planner.scenario, "sample_hard_core", "sampling the start")
timed(planner.commands.run, "plan_into", "planning (with its sampling)")
timed(planner.commands.run, "simulate_into", "simulate, report and write")
timed(planner.commands.simulate, "_write_outputs", "writing outputs")
code = main(sys.argv[2:])
with open(sys.argv[1], "w") as f:
    json.dump(spent, f)
sys.exit(code)
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000)
    parser.add_argument("--scenario", default="paper-tunnel-bodies")
    parser.add_argument("--radius", type=float, default=0.0005)
    parser.add_argument("--spacing", type=float, default=0.01)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="another override, a dotted key and a YAML value (null deletes the key)",
    )
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-million-"))
    source = yaml.safe_load(bundled_scenarios()[args.scenario].read_text())
    source["robots"]["count"] = args.count
    source["robots"]["radius"] = args.radius
    source["robots"]["spacing"] = args.spacing
    for item in args.set:
        key, _, value = item.partition("=")
        *parents, leaf = key.split(".")
        node = source
        for part in parents:
            node = node.setdefault(part, {})
        if yaml.safe_load(value) is None:
            node.pop(leaf, None)
        else:
            node[leaf] = yaml.safe_load(value)
    source["name"] = f"{args.scenario}-N{args.count}"
    print(
        f"overrides: robots.count {args.count}, robots.radius {args.radius}, "
        f"robots.spacing {args.spacing}, {args.set}"
    )
    path = work / "scenario.yaml"
    path.write_text(yaml.safe_dump(source))
    out = args.out or work / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = (
        str(Path(__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    )
    stages = work / "stages.json"
    load_before = os.getloadavg()
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(stages), "run", str(path), "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - start
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak_kb = usage.ru_maxrss  # kilobytes on Linux
    cpu = usage.ru_utime + usage.ru_stime
    load_after = os.getloadavg()
    print(proc.stdout.strip())
    if proc.stderr.strip():
        print(proc.stderr.strip(), file=sys.stderr)
    print(f"exit code {proc.returncode}")
    print(
        f"N = {args.count}: wall time {wall:.1f} s (target <= 60 s), CPU {cpu:.1f} s, "
        f"peak memory {peak_kb / 2**20:.2f} GB (target < 4 GB); load average (1, 5, 15 min) "
        f"before {', '.join(f'{v:.2f}' for v in load_before)}, after "
        f"{', '.join(f'{v:.2f}' for v in load_after)} on {os.cpu_count()} cores"
    )
    if stages.is_file():
        print("; ".join(f"{k} {v:.1f} s" for k, v in json.loads(stages.read_text()).items()))
    report = out / "report.json"
    if report.is_file():
        data = json.loads(report.read_text())
        print(
            f"simulation {data['wall_time']['simulation']:.1f} s, report "
            f"{data['wall_time']['report']:.1f} s, containment checks "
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
