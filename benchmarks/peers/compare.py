"""swarmplan against its peers on one corridor problem, in one run: time and energy.

Usage (from the checkout; Drake is the optional extra ``pip install '.[peers]'``)::

    PYTHONPATH=. python benchmarks/peers/compare.py [--scenario paper-tunnel-ellipse]
        [--cap 300] [--repeats 5] [--counts 10 30 100 300] [--no-drake]

Methods, all on the scenario's corridor, phases, start, goal and horizon:

- swarmplan: ``planner.plan(planner.load_scenario(...))``, cold (the in-memory solver
  cache cleared before every call, no disk cache);
- Drake: the same abstract optimal control problem with ``DirectCollocation``
  (:mod:`drake_peer`), IPOPT and SNOPT, 20 and 40 knots per phase, each in a child
  process killed at ``--cap`` seconds ("did not finish");
- per robot: every robot planned individually in CasADi + IPOPT (:mod:`per_robot`),
  with the robots' discs and the concentration ellipse of their own mean and
  covariance in the cells ("ellipse", the same region constraint as swarmplan) for
  every N of ``--counts``, and with the discs alone ("discs") at the scenario's N.

Energy is measured the same way for all (:mod:`common`): the integral of
sum_i ||u_i||^2 over the robots' actual motion (law (41) of [BK04] on the sampled
robots for the abstract plans). Ratios are against swarmplan at the same N.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import load_with_count, machine_line, median_time, robot_energy  # noqa: E402
from per_robot import solve_per_robot  # noqa: E402

import planner  # noqa: E402
import planner.transcription  # noqa: E402


def _swarmplan(name: str, count: int | None, repeats: int, converged: bool = False) -> dict:
    scenario = load_with_count(name, count)
    options = scenario.planner
    if converged:
        # Near the converged optimum of the same problem: regulariser 1e-6, 4x the mesh.
        options = dataclasses.replace(
            options, regularization=1e-6, intervals_per_phase=4 * options.intervals_per_phase
        )

    def run():
        planner.transcription.clear_cache()
        return planner.plan(scenario, options)

    wall, plan = median_time(run, repeats)
    meter = robot_energy(plan.sample, plan.breakpoints, scenario.initial_positions())
    return {
        "method": "swarmplan, reg 1e-6, 4x mesh" if converged else "swarmplan (default)",
        "nodes": plan.solver["intervals"][0] * plan.degree,
        "n_robots": scenario.robots.count,
        "wall": wall,
        "iterations": plan.solver["iterations_total"],
        "energy": meter.energy,
        "energy_closed_form": plan.cost["kinetic_energy"],
        "status": plan.status,
        "repeats": repeats,
    }


def _drake(name: str, solver: str, nodes: int, cap: float) -> dict:
    row = {"method": f"Drake DirectCollocation + {solver.upper()}", "nodes": nodes}
    cmd = [sys.executable, str(HERE / "drake_peer.py"), name, solver, str(nodes)]
    env = dict(os.environ, PYTHONPATH=str(HERE.parents[1]))
    t0 = time.perf_counter()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=cap, env=env)
    except subprocess.TimeoutExpired:
        return {**row, "wall": time.perf_counter() - t0, "status": f"did not finish in {cap:g} s"}
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {**row, "wall": time.perf_counter() - t0, "status": f"failed: {last}"}
    out = json.loads(done.stdout.strip().splitlines()[-1])
    return {
        **row,
        "n_robots": out["n_robots"],
        "wall": out["wall"],
        "iterations": out["iterations"],
        "energy": out["energy_meter"] if out["success"] else None,
        "status": out["status"],
        "repeats": 1,
    }


def _per_robot(name: str, count: int, region: str, cap: float, repeats: int) -> dict:
    scenario = load_with_count(name, count)
    t0 = time.perf_counter()
    walls, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = solve_per_robot(scenario, region, max_wall_time=cap)
        walls.append(time.perf_counter() - t)
        if time.perf_counter() - t0 > cap:
            break
    status = result.status
    if status == "Maximum_WallTime_Exceeded":
        status = f"did not finish in {cap:g} s"
    return {
        "method": f"per robot, CasADi ({region})",
        "nodes": scenario.planner.intervals_per_phase * scenario.planner.degree,
        "n_robots": count,
        "wall": float(np.median(walls)),
        "iterations": result.iterations,
        "energy": result.energy if result.success else None,
        "status": status,
        "repeats": len(walls),
    }


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _table(rows: list[dict], reference: dict[int, dict]) -> str:
    head = ("method", "nodes/phase", "N", "wall s", "runs", "iters", "energy", "time x", "energy x",
            "status")  # fmt: skip
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in rows:
        ref = reference.get(r.get("n_robots"))
        t_ratio = r["wall"] / ref["wall"] if ref and r.get("energy") is not None else None
        e_ratio = r["energy"] / ref["energy"] if ref and r.get("energy") is not None else None
        lines.append(" | ".join([
            r["method"], str(r["nodes"]), str(r.get("n_robots", "-")), f"{r['wall']:.3f}",
            str(r.get("repeats", 1)), _fmt(r.get("iterations"), "d"), _fmt(r.get("energy"), ".1f"),
            _fmt(t_ratio, ".1f"), _fmt(e_ratio, ".4f"), r["status"],
        ]))  # fmt: skip
    return "\n".join("| " + line + " |" for line in lines)


def _exponent(rows: list[dict]) -> float | None:
    ok = [(r["n_robots"], r["wall"]) for r in rows if r.get("energy") is not None]
    if len(ok) < 2:
        return None
    n, t = np.array(ok, dtype=float).T
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def main(argv: list[str] | None = None) -> int:
    """Run every method and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-tunnel-ellipse")
    parser.add_argument("--cap", type=float, default=300.0, help="seconds per peer solve")
    parser.add_argument("--repeats", type=int, default=5, help="runs of the fast methods")
    parser.add_argument("--counts", type=int, nargs="+", default=[10, 30, 100, 300])
    parser.add_argument("--drake-nodes", type=int, nargs="+", default=[20, 40])
    parser.add_argument("--drake-solvers", nargs="+", default=["ipopt", "snopt"])
    parser.add_argument("--no-drake", action="store_true")
    args = parser.parse_args(argv)

    print(f"date: {datetime.date.today().isoformat()}")
    print(machine_line(), flush=True)
    base = load_with_count(args.scenario, None)
    n0 = base.robots.count
    rows: list[dict] = []
    reference: dict[int, dict] = {}
    sp_rows = []
    for n in sorted({n0, *args.counts}):
        row = _swarmplan(args.scenario, n, args.repeats)
        reference[n] = row
        sp_rows.append(row)
        print(f"swarmplan N={n}: {row['wall']:.3f} s", flush=True)
    rows += sp_rows
    rows.append(_swarmplan(args.scenario, n0, 1, converged=True))
    if not args.no_drake:
        for solver in args.drake_solvers:
            for nodes in args.drake_nodes:
                row = _drake(args.scenario, solver, nodes, args.cap)
                rows.append(row)
                print(f"{row['method']} {nodes}: {row['wall']:.1f} s {row['status']}", flush=True)
    pr_rows = []
    for n in args.counts:
        row = _per_robot(args.scenario, n, "ellipse", args.cap, 3 if n <= 30 else 1)
        pr_rows.append(row)
        print(f"per robot (ellipse) N={n}: {row['wall']:.2f} s {row['status']}", flush=True)
    row = _per_robot(args.scenario, n0, "discs", args.cap, 1)
    print(f"per robot (discs) N={n0}: {row['wall']:.2f} s {row['status']}", flush=True)
    rows += [*pr_rows, row]

    print()
    print(f"scenario: {args.scenario}; time x and energy x: ratio to swarmplan at the same N")
    print(_table(rows, reference))
    sp = _exponent(sp_rows)
    pr = _exponent(pr_rows)
    print(f"growth of wall time in N (log-log fit): swarmplan N^{_fmt(sp, '.2f')}, "
          f"per robot (ellipse) N^{_fmt(pr, '.2f')}")  # fmt: skip
    print(machine_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
