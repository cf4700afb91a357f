"""How close the default plan is to the converged optimum, and what it costs (issue 11).

Run with ``PYTHONPATH=. python benchmarks/bench_optimality.py [--repeat 5] [--base DIR]``.
For each bundled tunnel (``paper-tunnel-ellipse``, ``paper-tunnel-rectangle``,
``tunnel-angled``, ``l-corridor``, and the paper tunnel with N = 10) it prints

- the default plan's kinetic energy, the share of the regulariser in it
  (``cost["regularization"] / cost["energy"]``, target <= 0.1 %), its intervals and
  the discrepancy between the reported energy and a dense evaluation;
- the energy of plan.csv as a user would integrate it (trapezoid on the written
  rows, default ``rows_per_interval``), relative to the reported one (target 0.1 %);
- the converged optimum: a 4x finer mesh (4x the default intervals per phase at the
  default degree: 36 intervals of degree 5), regulariser 1e-8,
  IPOPT tolerance 1e-10, variance floor 1e-5 of the smallest variance, no continuation
  or refinement; and the ratio default / converged (target within 0.2 %);
- the cold time (load the scenario + build + solve + verify, solver cache cleared) in a
  fresh process per run, wall and CPU (``time.process_time``: the steadier number on a
  shared machine), median over ``--repeat`` runs, alternating with the checkout given
  by ``--base`` (e.g. a worktree of the base revision) when given, and the ratios of
  the medians (target <= 2).

It checks nothing and never fails: it reports. Times depend on the machine's load (the
load average is printed); the energies do not.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from planner.energy import energy_rate
from planner.scenario import load_scenario
from planner.solve import dense_energy, plan
from planner.transcription import clear_cache

__all__ = ["CASES", "converged_options", "csv_energy", "main", "scenario_for"]

#: (label, bundled scenario, robots.count override or None).
CASES: tuple[tuple[str, str, int | None], ...] = (
    ("paper-tunnel-ellipse", "paper-tunnel-ellipse", None),
    ("paper-tunnel-rectangle", "paper-tunnel-rectangle", None),
    ("tunnel-angled", "tunnel-angled", None),
    ("l-corridor", "l-corridor", None),
    ("paper-tunnel N = 10", "paper-tunnel-ellipse", 10),
)

_COLD = """
import json, sys, time
from planner.scenario import load_scenario
from planner.solve import plan
from planner.transcription import clear_cache
name, count = sys.argv[1], int(sys.argv[2])
def scenario():
    sc = load_scenario(name)
    if count:
        data = sc.model_dump(); data["robots"]["count"] = count
        sc = type(sc).model_validate(data)
    return sc
plan(scenario())  # imports and first IPOPT call, untimed
clear_cache()
t0, c0 = time.perf_counter(), time.process_time()
result = plan(scenario())
t1, c1 = time.perf_counter(), time.process_time()
print(json.dumps({"seconds": t1 - t0, "cpu": c1 - c0, "status": result.status}))
"""


def scenario_for(name: str, count: int | None) -> Any:
    """The bundled scenario, with ``robots.count`` replaced when given."""
    scenario = load_scenario(name)
    if count:
        data = scenario.model_dump()
        data["robots"]["count"] = count
        scenario = type(scenario).model_validate(data)
    return scenario


def converged_options(options: Any) -> Any:
    """The options of the reference 'converged' solve (see the module docstring)."""
    return dataclasses.replace(
        options,
        intervals_per_phase=4 * options.intervals_per_phase,
        regularization=1e-8,
        final_regularization=None,
        max_mesh_refinements=0,
        tolerance=1e-10,
        s_min_fraction=1e-5,
    )


def csv_energy(result: Any) -> float:
    """Kinetic energy of the plan's plan.csv, trapezoid on its rows (what a user does)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plan.csv"
        result.write_csv(path)
        rows = np.loadtxt(path, delimiter=",", skiprows=1)
    t, a, a_dot = rows[:, 0], rows[:, 1:6], rows[:, 6:11]
    return float(np.trapezoid(energy_rate(a, a_dot, result.problem.n_robots), t))


def _cold(cwd: str, name: str, count: int | None) -> tuple[float, float]:
    """(wall s, CPU s) of one cold plan in a fresh process run from ``cwd``."""
    env = dict(os.environ, PYTHONPATH=cwd, OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", _COLD, name, str(count or 0)],
        cwd=cwd, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    row = json.loads(out.stdout.strip().splitlines()[-1])
    return float(row["seconds"]), float(row["cpu"])


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="cold runs per case (default 5)")
    parser.add_argument("--base", help="a checkout of the base revision to time against")
    parser.add_argument("--no-converged", action="store_true", help="skip the slow fine solves")
    args = parser.parse_args(argv)
    here = str(Path(__file__).resolve().parent.parent)
    print(f"load average before: {os.getloadavg()}")
    header = (
        f"{'case':<24} {'default E':>11} {'reg share':>9} {'E vs dense':>10} {'csv vs E':>9} "
        f"{'converged E':>11} {'ratio-1':>8} {'intervals':<14} {'cold s':>7} {'base s':>7} "
        f"{'x base':>6} {'cold cpu':>8} {'base cpu':>8} {'x base':>6}"
    )
    print(header)
    for label, name, count in CASES:
        scenario = scenario_for(name, count)
        clear_cache()
        result = plan(scenario)
        kinetic = result.cost["kinetic_energy"]
        share = result.cost["regularization"] / result.cost["energy"]
        dense = float(dense_energy(result).sum()) / kinetic - 1.0
        csv_rel = csv_energy(result) / kinetic - 1.0
        if args.no_converged:
            converged = float("nan")
        else:
            clear_cache()
            fine = plan(scenario, converged_options(scenario.planner))
            converged = fine.cost["kinetic_energy"] if fine.success else float("nan")
        ours, base = [], []
        for _ in range(max(1, args.repeat)):
            ours.append(_cold(here, name, count))
            if args.base:
                base.append(_cold(args.base, name, count))
        t_ours = statistics.median(w for w, _ in ours)
        t_base = statistics.median(w for w, _ in base) if base else float("nan")
        c_ours = statistics.median(c for _, c in ours)
        c_base = statistics.median(c for _, c in base) if base else float("nan")
        print(
            f"{label:<24} {kinetic:>11.6g} {share:>9.2e} {dense:>+10.1e} {csv_rel:>+9.1e} "
            f"{converged:>11.6g} {kinetic / converged - 1.0:>+8.3%} "
            f"{result.solver['intervals']!s:<14} {t_ours:>7.3f} {t_base:>7.3f} "
            f"{t_ours / t_base:>6.2f} {c_ours:>8.3f} {c_base:>8.3f} {c_ours / c_base:>6.2f}",
            flush=True,
        )
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
