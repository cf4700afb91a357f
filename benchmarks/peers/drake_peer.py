"""The swarmplan corridor problem transcribed with Drake's ``DirectCollocation``.

Same optimal control problem as :mod:`planner.transcription`, written independently:

- state x = (a, a_dot) in R^10, a = (mu, theta, s1, s2) of [BK04], control a_ddot,
  dynamics a'' = u (a ``LinearSystem`` double integrator);
- one ``DirectCollocation`` (Hermite-Simpson, Drake's own) per corridor cell, all in one
  ``MathematicalProgram``; each phase has ``nodes`` knots, equal time steps inside a
  phase, phase durations free and summing to the horizon (each >= 1e-3 of it);
- state continuity at every switch (the last knot of phase k is the first of k + 1);
- cost: the closed-form ensemble kinetic energy (``planner.energy``, from [BK04] (40))
  plus the same acceleration regulariser w integral ||a_ddot||^2 in the same scaled
  units (w = ``PlannerOptions.regularization``), Drake's trapezoidal running cost;
- containment of the region (22) or (21) grown by the radius and by the planner's
  ``region_inflation`` in the phase's cell at every knot (a switch knot belongs to both
  cells), ``planner.containment.symbolic_margins`` written with Drake symbolics;
- s1, s2 >= s_min as bounds, the density limit s1 s2 >= ratio^2 s1(0) s2(0) at every
  knot, start at phi(q(0)) at rest, end at rest at the goal centroid with the goal
  shape (s1 = s2 = s_d for a circle goal, else the covariance (19) in invariants);
- the scaling of :mod:`planner.transcription` (lengths by L, time by the horizon,
  variances by L^2 / kappa) and the same initial guess
  (``planner.initial_guess.geometric_guess``).

Differences from swarmplan, stated: Hermite-Simpson (cubic states, piecewise-linear
control) instead of Radau degree 3; containment and the density limit at the knots
only (swarmplan also checks the collocation points and the midpoints); no theta window.

Run as a module by :mod:`compare` in a child process (``python drake_peer.py ...``)
so that a wall-time cap can stop it; it prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from common import load_with_count, robot_energy

from controller import STATE_DIM
from planner.energy import energy_rate
from planner.initial_guess import geometric_guess
from planner.transcription import goal_kind, scaling_for

__all__ = ["solve_drake"]


def _margins(a, normals, offsets, *, kind, radius, grow, sym):
    """b - support of the region (kappa = 1 in scaled variances), as Drake expressions."""
    mx, my, th, s1, s2 = a
    c, s = sym.cos(th), sym.sin(th)
    out = []
    for (nx, ny), b in zip(normals, offsets, strict=True):
        p1 = nx * c + ny * s
        p2 = -nx * s + ny * c
        base = b - (nx * mx + ny * my) - grow * radius * math.hypot(nx, ny)
        if kind == "ellipse":
            out.append(base - grow * sym.sqrt(s1 * p1 * p1 + s2 * p2 * p2))
        else:
            h1, h2 = sym.sqrt(s1), sym.sqrt(s2)
            for g1, g2 in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
                out.append(base - grow * (g1 * h1 * p1 + g2 * h2 * p2))
    return out


def solve_drake(scenario_name: str, solver_name: str, nodes: int) -> dict:
    """Build and solve the problem with Drake; a JSON-ready dict of times and energies."""
    import pydrake.symbolic as sym
    from pydrake.planning import DirectCollocation
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions
    from pydrake.systems.primitives import LinearSystem

    t0 = time.perf_counter()
    scenario = load_with_count(scenario_name, None)
    problem = scenario.to_problem()
    options = scenario.planner
    if problem.horizon is None:
        raise ValueError("time.horizon: the Drake peer needs a fixed horizon")
    scaling = scaling_for(problem, problem.horizon)
    L, kappa = scaling.length, scaling.kappa
    n = problem.n_robots
    sscale = kappa / L**2  # scaled variance per physical one
    w_shape = (n - 1) / (n * kappa)
    w_energy = problem.energy_weight * n * L**2 / (scaling.time * scaling.cost)
    w_reg = options.regularization
    start_s = (float(problem.start[3]), float(problem.start[4]))
    s_min = options.resolve_s_min(start_s, problem.goal.s) * sscale
    floor = options.area_floor(start_s)
    grow = 1.0 + options.region_inflation
    radius = problem.radius / L
    P = len(problem.cells)

    dim = STATE_DIM
    zero = np.zeros((dim, dim))
    A = np.block([[zero, np.eye(dim)], [zero, zero]])
    B = np.vstack([np.zeros((dim, dim)), np.eye(dim)])
    system = LinearSystem(A, B, np.eye(2 * dim), np.zeros((2 * dim, dim)))
    context = system.CreateDefaultContext()

    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    min_step = options.min_phase_fraction / (nodes - 1)
    phases = []
    for _ in range(P):
        dc = DirectCollocation(system, context, nodes, min_step, 1.0, prog=prog)
        dc.AddEqualTimeIntervalsConstraints()
        phases.append(dc)
    # Phase durations sum to the horizon (1 in scaled time).
    prog.AddLinearEqualityConstraint(sum((nodes - 1) * dc.time_step(0)[0] for dc in phases) == 1.0)
    for k in range(P - 1):
        eye = np.eye(2 * dim)
        prog.AddLinearEqualityConstraint(
            np.hstack([eye, -eye]),
            np.zeros(2 * dim),
            np.concatenate([phases[k].state(nodes - 1), phases[k + 1].state(0)]),
        )

    for dc, cell in zip(phases, problem.cells, strict=True):
        x, u = dc.state(), dc.input()
        a, v = x[:dim], x[dim:]
        ds = a[3] - a[4]
        rate = (v[0] ** 2 + v[1] ** 2) + w_shape * (
            ds * ds / (a[3] + a[4]) * v[2] ** 2 + v[3] ** 2 / (4 * a[3]) + v[4] ** 2 / (4 * a[4])
        )
        dc.AddRunningCost(w_energy * rate + w_reg * u.dot(u))
        normals, offsets = cell.halfplanes
        margins = _margins(a, normals, offsets / L, kind=problem.region, radius=radius,
                           grow=grow, sym=sym)  # fmt: skip
        for i in range(nodes):
            xi = dc.state(i)
            env = {x[j]: xi[j] for j in range(2 * dim)}
            for m in margins:
                prog.AddConstraint(m.Substitute(env) >= 0.0)
            prog.AddBoundingBoxConstraint(s_min, np.inf, xi[3])
            prog.AddBoundingBoxConstraint(s_min, np.inf, xi[4])
            if floor is not None:
                area = xi[3] * xi[4] / (floor * sscale * sscale)
                prog.AddConstraint(area >= 1.0)

    start = np.concatenate([problem.start, np.zeros(dim)]) / scaling.state
    prog.AddBoundingBoxConstraint(start, start, phases[0].state(0))
    xT = phases[-1].state(nodes - 1)
    prog.AddBoundingBoxConstraint(np.zeros(dim), np.zeros(dim), xT[dim:])
    mu_goal, shape_goal = goal_kind(problem.goal)
    if mu_goal:
        mu = np.asarray(problem.goal.mu) / L
        prog.AddBoundingBoxConstraint(mu, mu, xT[:2])
    if shape_goal == "circle":
        prog.AddBoundingBoxConstraint(problem.goal.s[0] * sscale, problem.goal.s[0] * sscale, xT[3])
        prog.AddBoundingBoxConstraint(problem.goal.s[1] * sscale, problem.goal.s[1] * sscale, xT[4])
    elif shape_goal == "covariance":
        th, s1, s2 = xT[2], xT[3], xT[4]
        thd, (s1d, s2d) = problem.goal.theta, (x * sscale for x in problem.goal.s)
        prog.AddConstraint(s1 + s2 == s1d + s2d)
        prog.AddConstraint((s1 - s2) * sym.cos(2 * th) == (s1d - s2d) * math.cos(2 * thd))
        prog.AddConstraint((s1 - s2) * sym.sin(2 * th) == (s1d - s2d) * math.sin(2 * thd))
    elif shape_goal != "free":
        raise ValueError(f"goal: expected a circle or covariance goal, got {shape_goal}")

    # The same initial guess as swarmplan's cold solve, at Drake's knot times.
    area_floor = options.area_floor(start_s)
    guess = geometric_guess(problem, s_min / sscale, inflation=options.region_inflation,
                            area_floor=area_floor)  # fmt: skip
    durations = guess.durations * (problem.horizon / guess.duration)
    t_start = np.concatenate([[0.0], np.cumsum(durations)])
    for k, dc in enumerate(phases):
        h = durations[k] / problem.horizon / (nodes - 1)
        for i in range(nodes - 1):
            prog.SetInitialGuess(dc.time_step(i), [h])
        times = t_start[k] + np.linspace(0.0, durations[k], nodes)
        states = guess.at(times * guess.duration / durations.sum())
        if k == 0:
            states[0] = np.concatenate([problem.start, np.zeros(dim)])
        for i in range(nodes):
            prog.SetInitialGuess(dc.state(i), states[i] / scaling.state)
            prog.SetInitialGuess(dc.input(i), np.zeros(dim))

    solver_options = SolverOptions()
    workdir = tempfile.TemporaryDirectory(prefix="drake-peer-")
    log = Path(workdir.name) / "solver.log"
    if solver_name == "ipopt":
        solver = IpoptSolver()
        sid = IpoptSolver.id()
        for key, value in (("tol", options.tolerance), ("max_iter", options.max_iterations),
                           ("mu_strategy", options.mu_strategy), ("print_level", 0),
                           ("output_file", str(log)), ("file_print_level", 3)):  # fmt: skip
            solver_options.SetOption(sid, key, value)
    elif solver_name == "snopt":
        solver = SnoptSolver()
        sid = SnoptSolver.id()
        # Drake's defaults stop SNOPT at 10^4 minor iterations, before 40 knots per phase
        # converge; raise the limits so that only the wall-time cap stops it.
        solver_options.SetOption(sid, "Major iterations limit", 100000)
        solver_options.SetOption(sid, "Iterations limit", 10000000)
    else:
        raise ValueError(f"--solver: expected 'ipopt' or 'snopt', got {solver_name!r}")
    t1 = time.perf_counter()
    result = solver.Solve(prog, None, solver_options)
    t2 = time.perf_counter()
    print(f"solved in {t2 - t1:.2f} s: {result.get_solution_result()}", file=sys.stderr)

    # Rebuild a(t) (cubic Hermite) and a_dot(t) (its derivative) on [0, T] in physical units.
    trajs, offsets_t = [], [0.0]
    for dc in phases:
        traj = dc.ReconstructStateTrajectory(result)
        trajs.append((traj, traj.derivative(1)))
        offsets_t.append(offsets_t[-1] + traj.end_time() * problem.horizon)
    bounds_t = np.asarray(offsets_t)

    def sample(t: float):
        k = int(min(np.searchsorted(bounds_t, t, side="right") - 1, P - 1))
        tau = (t - bounds_t[k]) / problem.horizon
        traj, deriv = trajs[k]
        tau = min(max(tau, traj.start_time()), traj.end_time())
        x = traj.value(tau).ravel() * scaling.state
        dx = deriv.value(tau).ravel()[:dim] * scaling.state[:dim] / problem.horizon
        return x[:dim], dx[:dim]

    breaks = np.concatenate(
        [bounds_t[k] + (bounds_t[k + 1] - bounds_t[k]) * np.linspace(0, 1, nodes)[:-1]
         for k in range(P)] + [bounds_t[-1:]]
    )  # fmt: skip
    meter = robot_energy(sample, breaks, scenario.initial_positions(), substeps=8)
    # The closed form (40) on the Hermite states, by the trapezoid rule of the running cost.
    closed = 0.0
    for dc in phases:
        ts = dc.GetSampleTimes(result) * problem.horizon
        xs = dc.GetStateSamples(result).T * scaling.state
        closed += float(np.trapezoid(energy_rate(xs[:, :dim], xs[:, dim:], n), ts))
    iterations = None
    if log.is_file():
        text = log.read_text(errors="replace")
        for line in text.splitlines():
            if line.startswith("Number of Iterations"):
                iterations = int(line.split(":")[-1])
    workdir.cleanup()
    status = str(result.get_solution_result()).replace("SolutionResult.", "")
    if solver_name == "snopt":
        status += f" (SNOPT info {result.get_solver_details().info})"
    return {
        "method": f"Drake DirectCollocation + {solver_name}",
        "solver": solver_name,
        "nodes": nodes,
        "n_robots": n,
        "success": bool(result.is_success()),
        "status": status,
        "t_build": t1 - t0,
        "t_solve": t2 - t1,
        "wall": t2 - t0,
        "iterations": iterations,
        "energy_meter": meter.energy,
        "energy_closed_form": closed,
        "duration": float(bounds_t[-1]),
        "n_variables": int(prog.num_vars()),
    }


def main(argv: list[str] | None = None) -> int:
    """``python drake_peer.py SCENARIO SOLVER NODES``: print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("solver", choices=["ipopt", "snopt"])
    parser.add_argument("nodes", type=int)
    args = parser.parse_args(argv)
    print(json.dumps(solve_drake(args.scenario, args.solver, args.nodes)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
