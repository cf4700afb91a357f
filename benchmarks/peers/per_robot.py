"""The swarmplan corridor task planned for every robot individually, in CasADi + IPOPT.

No abstraction: 2N states q_i with q_i' = u_i, cost integral sum_i ||u_i||^2, so the
robots may move non-affinely. The same corridor, phases and horizon as swarmplan:

- multi-phase Radau collocation, degree 3, ``intervals_per_phase`` intervals per phase
  (swarmplan's default mesh), phase durations free and summing to the horizon (each
  >= 1e-3 of it); q is a polynomial on each interval and u its derivative, so the
  Radau quadrature of ||u||^2 (degree 4) is exact;
- start: q(0) = the robots sampled from the scenario; goal: the robots' final mean
  equals the goal's mu and their final sample covariance (19) the goal's covariance;
- at every node (interval starts and collocation points; a switch node in both cells):
  ``region="discs"``: every robot's disc of the scenario's radius inside the phase
  cell's half-planes (the physical requirement); ``region="ellipse"``: that, and also
  the concentration ellipse (22) of the robots' own mean and covariance, grown by
  the radius and by ``region_inflation`` like swarmplan's, inside the cell (the same
  region constraint as swarmplan's, so only the non-affine freedom differs);
- the density limit det Sigma >= ratio^2 s1(0) s2(0) and the floor lambda_min(Sigma)
  >= s_min (as tr(Sigma) >= 2 s_min and det(Sigma - s_min I) >= 0) at every node.

The mean and covariance of each node are auxiliary variables tied to the robots by
equalities, which keeps the Hessian sparse (O(N) per node instead of O(N^2)). The
initial guess moves the robots affinely along swarmplan's geometric guess.

There is no rest-to-rest condition and no regulariser: q' = u with free u has an
attained minimum, which is the infimum of the rest-to-rest problem too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi
import numpy as np
from numpy.typing import NDArray

from controller import concentration_constant
from planner.collocation import lagrange_basis
from planner.initial_guess import geometric_guess
from planner.transcription import collocation, scaling_for

__all__ = ["PerRobotResult", "solve_per_robot"]


@dataclass
class PerRobotResult:
    """What one per-robot solve gave.

    Attributes
    ----------
    success : bool
    status : str
        IPOPT's return status.
    iterations : int
    t_build, t_solve : float
        Seconds (the NLP and solver construction; IPOPT).
    energy : float
        Integral of sum_i ||u_i||^2, length^2 / s, evaluated densely by
        :func:`common.robot_path_energy`.
    energy_quadrature : float
        The same by the Radau quadrature of the NLP.
    final_mean, final_cov : ndarray
        Of the robots at T.
    n_variables : int
    """

    success: bool
    status: str
    iterations: int
    t_build: float
    t_solve: float
    energy: float
    energy_quadrature: float
    final_mean: NDArray[np.float64]
    final_cov: NDArray[np.float64]
    n_variables: int


def solve_per_robot(
    scenario,
    region: str = "discs",
    *,
    max_wall_time: float = 300.0,
    intervals_per_phase: int | None = None,
) -> PerRobotResult:
    """Plan every robot of the scenario individually (see the module docstring).

    ``intervals_per_phase`` overrides the scenario's mesh (``planner.intervals_per_phase``).
    """
    from common import robot_path_energy

    if region not in ("discs", "ellipse"):
        raise ValueError(f"region: expected 'discs' or 'ellipse', got {region!r}")
    t0 = time.perf_counter()
    problem = scenario.to_problem()
    options = scenario.planner
    if problem.horizon is None:
        raise ValueError("time.horizon: the per-robot peer needs a fixed horizon")
    q0 = np.asarray(scenario.initial_positions(), dtype=float)
    n = q0.shape[0]
    L = scaling_for(problem, problem.horizon).length
    colloc = collocation(options.degree, options.scheme)
    if options.scheme != "radau":
        raise ValueError("planner.scheme: the per-robot peer uses Radau collocation")
    d = colloc.degree
    P = len(problem.cells)
    m = options.intervals_per_phase if intervals_per_phase is None else intervals_per_phase
    K = P * m
    n_nodes = K * d + 1
    phase_of_interval = np.repeat(np.arange(P), m)

    # Variables: scaled phase durations, then robot positions (2N x nodes, x rows then y).
    tau = casadi.SX.sym("tau", P)
    Q = casadi.SX.sym("q", 2 * n, n_nodes)
    Mu = casadi.SX.sym("mu", 2, n_nodes)
    S = casadi.SX.sym("S", 3, n_nodes)  # (sxx, sxy, syy) of the covariance (19), scaled
    z = casadi.veccat(tau, Q, Mu, S)
    g, lbg, ubg = [], [], []

    def add(expr, lo, hi):
        g.append(expr)
        size = expr.numel()
        lbg.append(np.full(size, lo))
        ubg.append(np.full(size, hi))

    C = casadi.DM(colloc.C)  # (d + 1, d)
    energy = 0
    for k in range(K):
        h = tau[int(phase_of_interval[k])] / m
        cols = Q[:, k * d : k * d + d + 1]  # (2N, d + 1)
        dQ = casadi.mtimes(cols, C)  # h * u at the collocation points
        for j in range(d):
            energy += colloc.B[j] * casadi.sumsqr(dQ[:, j]) / h
    add(casadi.sum1(tau), 1.0, 1.0)

    # Node phases: node 0 phase 0, collocation nodes their interval's phase; switch
    # nodes (the end of a phase's last interval) also in the next phase.
    node_phase = [0] + [int(phase_of_interval[k]) for k in range(K) for _ in range(d)]
    checks = [(i, node_phase[i]) for i in range(n_nodes)]
    checks += [((k + 1) * m * d, k + 1) for k in range(P - 1)]
    c = concentration_constant(problem.probability)
    grow = 1.0 + options.region_inflation
    r = problem.radius / L
    X, Y = Q[:n, :], Q[n:, :]
    # Mean and covariance of every node (auxiliaries).
    add(casadi.vec(casadi.sum1(X) / n - Mu[0, :]), 0.0, 0.0)
    add(casadi.vec(casadi.sum1(Y) / n - Mu[1, :]), 0.0, 0.0)
    DX = X - casadi.repmat(Mu[0, :], n, 1)
    DY = Y - casadi.repmat(Mu[1, :], n, 1)
    add(casadi.vec(casadi.sum1(DX * DX) / (n - 1) - S[0, :]), 0.0, 0.0)
    add(casadi.vec(casadi.sum1(DX * DY) / (n - 1) - S[1, :]), 0.0, 0.0)
    add(casadi.vec(casadi.sum1(DY * DY) / (n - 1) - S[2, :]), 0.0, 0.0)
    for i, k in checks:
        normals, offsets = problem.cells[k].halfplanes
        for (nx, ny), b in zip(normals, offsets / L, strict=True):
            # Each robot's disc of radius r in n . x <= b.
            add(nx * Q[:n, i] + ny * Q[n:, i], -np.inf, b - r * math.hypot(nx, ny))
            if region == "ellipse":
                spread = c * (nx * nx * S[0, i] + 2 * nx * ny * S[1, i] + ny * ny * S[2, i])
                support = nx * Mu[0, i] + ny * Mu[1, i] + grow * casadi.sqrt(spread)
                add(support, -np.inf, b - grow * r * math.hypot(nx, ny))
    start_s = (float(problem.start[3]), float(problem.start[4]))
    s_min = options.resolve_s_min(start_s, problem.goal.s) / L**2
    floor = options.area_floor(start_s)
    for i in range(1, n_nodes):
        sxx, sxy, syy = S[0, i], S[1, i], S[2, i]
        add(sxx + syy, 2 * s_min, np.inf)
        add((sxx - s_min) * (syy - s_min) - sxy * sxy, 0.0, np.inf)
        if floor is not None:
            add((sxx * syy - sxy * sxy) / (floor / L**4), 1.0, np.inf)
    # Goal: final mean and covariance (19).
    goal = problem.goal
    if goal.mu is None or goal.s is None:
        raise ValueError("goal: the per-robot peer needs goal.mu and goal.s")
    th = 0.0 if goal.theta is None else goal.theta
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    cov = R @ np.diag(goal.s) @ R.T / L**2
    add(Mu[:, -1] - np.asarray(goal.mu) / L, 0.0, 0.0)
    add(S[:, -1] - casadi.DM([cov[0, 0], cov[0, 1], cov[1, 1]]), 0.0, 0.0)

    # Bounds: start fixed, durations >= min_phase_fraction.
    lbx = -np.inf * np.ones(z.numel())
    ubx = np.inf * np.ones(z.numel())
    lbx[:P] = options.min_phase_fraction
    ubx[:P] = 1.0
    q_start = np.concatenate([q0[:, 0], q0[:, 1]]) / L
    lbx[P : P + 2 * n] = q_start
    ubx[P : P + 2 * n] = q_start

    # Initial guess: robots moved affinely along swarmplan's geometric guess.
    guess = geometric_guess(problem, s_min * L**2, inflation=options.region_inflation,
                            area_floor=floor)  # fmt: skip
    durations = guess.durations * (problem.horizon / guess.duration)
    breaks = np.concatenate([[0.0], np.cumsum(np.repeat(durations / m, m))])
    node_t = np.concatenate(
        [[0.0], (breaks[:-1, None] + np.diff(breaks)[:, None] * colloc.tau[None, 1:]).ravel()]
    )
    states = guess.at(node_t * guess.duration / durations.sum())
    a0 = problem.start
    q_guess = np.empty((2 * n, n_nodes))
    mu_guess = np.empty((2, n_nodes))
    s_guess = np.empty((3, n_nodes))
    dev0 = q0 - a0[:2]
    for i, a in enumerate(states[:, :5]):
        A = _rotation(a[2]) @ np.diag(np.sqrt(a[3:5] / a0[3:5])) @ _rotation(a0[2]).T
        qi = a[:2] + dev0 @ A.T
        q_guess[:, i] = np.concatenate([qi[:, 0], qi[:, 1]]) / L
        mu_guess[:, i] = qi.mean(axis=0) / L
        cv = np.cov(qi.T) / L**2
        s_guess[:, i] = (cv[0, 0], cv[0, 1], cv[1, 1])
    z0 = np.concatenate([durations / problem.horizon, q_guess.ravel(order="F"),
                         mu_guess.ravel(order="F"), s_guess.ravel(order="F")])  # fmt: skip
    z0 = np.clip(z0, lbx, ubx)

    nlp = {"x": z, "f": energy / n, "g": casadi.vertcat(*g)}
    ipopt = {
        "print_level": 0,
        "sb": "yes",
        "tol": options.tolerance,
        "max_iter": options.max_iterations,
        "mu_strategy": options.mu_strategy,
        "linear_solver": options.linear_solver,
        "max_wall_time": float(max_wall_time),
    }
    solver = casadi.nlpsol("per_robot", "ipopt", nlp, {"print_time": False, "ipopt": ipopt})
    t1 = time.perf_counter()
    sol = solver(x0=z0, lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    t2 = time.perf_counter()
    stats = solver.stats()
    zs = np.asarray(sol["x"]).ravel()
    T = problem.horizon
    tau_s = zs[:P]
    qs = zs[P : P + 2 * n * n_nodes].reshape(n_nodes, 2 * n).T * L  # (2N, nodes)
    h = np.repeat(tau_s / m, m) * T  # (K,)
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    _, derivs = lagrange_basis(colloc.tau, colloc.tau)  # derivative basis at the nodes

    def velocities(t: NDArray) -> NDArray:
        """u(t) of every robot, shape (len(t), N, 2), from the interval polynomials."""
        out = np.empty((t.size, n, 2))
        for j, tj in enumerate(t):
            k = int(min(np.searchsorted(breaks, tj, side="right") - 1, K - 1))
            loc = (tj - breaks[k]) / h[k]
            _, dl = lagrange_basis(colloc.tau, [loc])
            u = qs[:, k * d : k * d + d + 1] @ dl[0] / h[k]
            out[j, :, 0], out[j, :, 1] = u[:n], u[n:]
        return out

    del derivs
    qT = np.column_stack([qs[:n, -1], qs[n:, -1]])
    return PerRobotResult(
        success=bool(stats.get("success", False)),
        status=str(stats.get("return_status")),
        iterations=int(stats.get("iter_count", -1)),
        t_build=t1 - t0,
        t_solve=t2 - t1,
        energy=robot_path_energy(velocities, breaks, substeps=12),
        energy_quadrature=float(sol["f"]) * n * L**2 / T,
        final_mean=qT.mean(axis=0),
        final_cov=np.cov(qT.T),
        n_variables=int(z.numel()),
    )


def _rotation(theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])
