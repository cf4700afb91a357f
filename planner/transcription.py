"""Multi-phase direct collocation of the corridor planning problem as a parametric CasADi NLP.

The state is x = (a, a_dot) in R^10 with a = (mu, theta, s1, s2) of [BK04] and the
control a_ddot. Phase k (one per corridor cell) lasts T_k, a decision variable, and is
cut into n_k collocation intervals of length h = T_k / n_k. On each interval the state
is a polynomial of degree d through the interval start (tau_0 = 0) and the d
collocation points tau_1..tau_d of ``casadi.collocation_points`` (Radau or Legendre).
The NLP imposes

- the kinematics a' = a_dot at every collocation point;
- continuity of (a, a_dot) from each interval's end to the next interval's start
  (across phases too, so robot velocities do not jump at a switch);
- containment of the group region in the phase's cell at every node, and at every
  switch in both cells (the switch node is the end of phase k and the start of k+1);
- a(0) = phi(q(0)), a_dot(0) = 0, a_dot(T) = 0 and the goal (see :func:`goal_kind`);
- s1, s2 >= s_min as variable bounds;
- optionally (``Structure.area_limit``) the density limit s1 s2 >= floor, the floor
  ratio^2 s1(0) s2(0) (a replan's: its first plan's), at every node and midway between
  nodes (see ``PlannerOptions.min_area_ratio``);
- optionally (``Structure.speed_limit``) the top speed of every robot of the region
  under law (41) (:func:`controller.speed_bound.speed_margins`), and
  (``Structure.separation``) the spacing of the robots' bodies by the variance bound
  min(s1, s2)(t) >= k max(s1, s2)(0) of :mod:`controller.affine_flow`, both at every
  collocation point and midway between the nodes (see :func:`_limit_points`);
- optionally (``Structure.acceleration_limit``) the top acceleration of every robot of
  the region at the collocation points (:func:`_acceleration_function`).

The control a_ddot is not a separate variable: on each interval it is the derivative
of the a_dot polynomial, a_ddot(tau_j) = sum_r C_rj V_r / h, which is exactly what
collocating a_dot' = u with free u at the collocation points would give.

Cost: energy_weight * integral of sum_i ||u_i||^2 (the closed form of
:mod:`planner.energy`) + time_weight * T, plus the acceleration regulariser.

Scaling: lengths by L, time by T_ref, variances by L^2 / kappa (so the scaled
half-axes are sqrt(s1), sqrt(s2) for any N, and the rectangle with N = 10^6 is as
well conditioned as with N = 10), and the objective by
J_ref = energy_weight N L^2 / T_ref + time_weight T_ref. In scaled variables the
kinematics and containment take no scale at all, and the energy rate divided by
N L^2 / T_ref^2 is ||mu'||^2 + (N - 1)/(N kappa) [ ... ]: N enters only as a weight.

All problem data (half-planes padded per phase, scaled radius, inflation, weights,
goal shape) are NLP *parameters*, and the start state and goal centroid are variable
bounds, so a built solver depends only on the :class:`Structure` and is cached.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import tempfile
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import casadi
import numpy as np
from numpy.typing import NDArray

from controller import INDEX, STATE_DIM
from controller.affine_flow import separation_margins
from controller.laws import affine_rate_components
from controller.speed_bound import acceleration_margins, speed_margins
from planner.collocation import Collocation, collocation, lagrange_basis
from planner.containment import symbolic_margins
from planner.energy import symbolic_energy_rate
from planner.nlp_layout import Layout
from planner.options import PlannerOptions
from planner.problem import GoalSpec, PlanningProblem
from planner.separation import required_stretch, variance_floor

__all__ = [
    "Scaling",
    "ShapeGoal",
    "Structure",
    "Transcription",
    "cache_dir",
    "clear_cache",
    "get_transcription",
    "goal_kind",
    "multipliers_carry_over",
    "parameter_layout",
    "replan_multipliers",
    "scaling_for",
    "variable_layout",
]

NX = 2 * STATE_DIM
#: Entries of the affine map A (row-major 2 x 2) carried by the ``"flow"`` separation.
NA = 4
#: A(0) = I, row-major.
_IDENTITY = np.array([1.0, 0.0, 0.0, 1.0])
ShapeGoal = Literal["free", "covariance", "circle", "variances", "orientation"]
#: Relative gap |s1 - s2| / (s1 + s2) below which a goal shape counts as a circle.
_CIRCLE_TOL = 1e-6


def goal_kind(goal: GoalSpec) -> tuple[bool, ShapeGoal]:
    """(mu given, kind of shape goal) of a goal.

    - ``"covariance"``: theta and s given, s1 != s2: the final covariance (19)
      R diag(s1, s2) R^T equals the goal's, stated invariantly so that any description
      (theta + k pi/2, s swapped for odd k) meets it;
    - ``"circle"``: s given with s1 = s2: s1 = s2 = s_d, theta free;
    - ``"variances"``: s without theta: {s1, s2} equal to the goal's as a set;
    - ``"orientation"``: theta without s: the major axis lies along theta_d (see
      :meth:`Transcription` for the constraint);
    - ``"free"``: no shape goal.
    """
    if goal.s is not None:
        s1, s2 = goal.s
        if abs(s1 - s2) <= _CIRCLE_TOL * (s1 + s2):
            return goal.mu is not None, "circle"
        return goal.mu is not None, ("covariance" if goal.theta is not None else "variances")
    if goal.theta is not None:
        return goal.mu is not None, "orientation"
    return goal.mu is not None, "free"


@dataclass(frozen=True)
class Structure:
    """What a built NLP depends on (the cache key); everything else is a parameter.

    Attributes
    ----------
    scheme : str
    degree : int
    intervals : tuple of int
        Collocation intervals per phase; its length is the number of phases.
    halfplanes : int
        Half-planes per phase after padding (cells with fewer repeat their first,
        moved far outwards so that it is never active).
    region : {"rectangle", "ellipse"}
    mu_goal : bool
        Whether the final centroid is fixed (by bounds).
    shape_goal : str
        One of :data:`ShapeGoal`.
    area_limit : bool
        Whether the density limit s1 s2 >= floor is imposed at every node.
    speed_limit : bool
        Whether every robot of the region stays under ``problem.max_speed``.
    acceleration_limit : bool
        Whether every robot of the region accelerates by at most
        ``problem.max_acceleration`` (at the collocation points and each interval's
        start: :func:`_acceleration_function`).
    rate_continuous : bool
        Whether the kinematics a' = a_dot are imposed at each interval's start too, so
        that the robots' velocities, which follow the derivative of a(t), are
        continuous and start from rest (with ``problem.max_acceleration``, which bounds
        nothing otherwise). Without it the derivative of a(t) jumps where an interval
        starts; the continuity cost 0.17-0.20 % of the energy on the bundled tunnels.
    separation : {"none", "variance", "flow"}
        How the spacing of the bodies is kept: not at all, by the variance bound, or
        exactly by the affine map A of [BK04] Remark 6 carried as NLP states
        (:func:`_flow_function`).
    """

    scheme: str
    degree: int
    intervals: tuple[int, ...]
    halfplanes: int
    region: str
    mu_goal: bool
    shape_goal: str
    area_limit: bool = False
    speed_limit: bool = False
    separation: str = "none"
    acceleration_limit: bool = False
    rate_continuous: bool = False

    @property
    def n_phases(self) -> int:
        """Number of phases P."""
        return len(self.intervals)

    @property
    def n_intervals(self) -> int:
        """Total number of intervals K."""
        return int(sum(self.intervals))

    @property
    def interval_phase(self) -> NDArray[np.int64]:
        """Phase index of each interval, shape (K,)."""
        return np.repeat(np.arange(self.n_phases), self.intervals)


def variable_layout(structure: Structure) -> Layout:
    """The NLP variables z, all scaled.

    - ``durations`` (P,): the phase durations T_k / T_ref;
    - ``boundary_states`` (10, K + 1): x = (a, a_dot) at each interval start, then at
      the final node (column k is node 0 of interval k);
    - ``collocation_states`` (10, d K): x at the d collocation points of each interval,
      interval-major;
    - with ``structure.separation == "flow"``, ``flow_boundary`` (4, K + 1) and
      ``flow_collocation`` (4, d K): the affine map A of [BK04] Remark 6 (row-major
      a00, a01, a10, a11, dimensionless) at the same nodes.
    """
    K, d = structure.n_intervals, structure.degree
    entries: list[tuple[str, int | tuple[int, int]]] = [
        ("durations", structure.n_phases),
        ("boundary_states", (NX, K + 1)),
        ("collocation_states", (NX, d * K)),
    ]
    if structure.separation == "flow":
        entries += [("flow_boundary", (NA, K + 1)), ("flow_collocation", (NA, d * K))]
    return Layout.of(*entries)


def parameter_layout(structure: Structure) -> Layout:
    """The NLP parameters p (see :meth:`Transcription.parameters` for their values).

    - ``normal_x``, ``normal_y``, ``offset`` (M, P): the half-planes n . x <= b of each
      phase's cell, padded to M per phase, b scaled by L;
    - ``radius``, ``inflation``: r / L and the region inflation epsilon;
    - ``shape_weight``, ``energy_weight``, ``time_weight``, ``regularization_weight``:
      the weights of the scaled objective;
    - ``goal_shape`` (3,): (theta_d, s1_d, s2_d), scaled;
    - ``area_scale``: 1 / (scaled floor of s1 s2) of the density limit;
    - ``max_speed``: v_max / (1 + epsilon), scaled by L / T_ref;
    - ``separation_floor``: the scaled floor of s1, s2 of the variance bound;
    - ``separation_ratio``: k = ((1 + epsilon) (2 r + clearance) / d0)^2, the floor of
      sigma_min(A)^2 of the exact (``"flow"``) separation;
    - ``max_acceleration``: a_max / (1 + epsilon), scaled by L / T_ref^2.
    """
    M, P = structure.halfplanes, structure.n_phases
    return Layout.of(
        ("normal_x", (M, P)),
        ("normal_y", (M, P)),
        ("offset", (M, P)),
        ("radius", 1),
        ("inflation", 1),
        ("shape_weight", 1),
        ("energy_weight", 1),
        ("time_weight", 1),
        ("regularization_weight", 1),
        ("goal_shape", 3),
        ("area_scale", 1),
        ("max_speed", 1),
        ("separation_floor", 1),
        ("separation_ratio", 1),
        ("max_acceleration", 1),
    )


@dataclass(frozen=True)
class Scaling:
    """Reference units of the scaled NLP.

    Attributes
    ----------
    length : float
        L, length units.
    time : float
        T_ref, seconds: the horizon, or the guessed duration when time is free.
    kappa : float
        N - 1 (rectangle) or c (ellipse): variances are scaled by L^2 / kappa.
    cost : float
        J_ref = energy_weight N L^2 / T_ref + time_weight T_ref.
    """

    length: float
    time: float
    kappa: float
    cost: float

    @property
    def state(self) -> NDArray[np.float64]:
        """Physical value of one scaled unit of each of the 10 state components, shape (10,)."""
        L, T, k = self.length, self.time, self.kappa
        a = np.array([L, L, 1.0, L * L / k, L * L / k])
        return np.concatenate([a, a / T])


def scaling_for(problem: PlanningProblem, t_ref: float) -> Scaling:
    """The scaling of a problem: L the size of the cells' bounding box, T_ref given."""
    xmin, ymin, xmax, ymax = np.array([c.polygon.bounds for c in problem.cells]).T
    length = float(max(xmax.max() - xmin.min(), ymax.max() - ymin.min()))
    n = problem.n_robots
    cost = problem.energy_weight * n * length**2 / t_ref + problem.time_weight * t_ref
    return Scaling(length=length, time=float(t_ref), kappa=float(problem.scale), cost=float(cost))


@dataclass
class Transcription:
    """A built, parametric collocation NLP and its IPOPT solvers, for one :class:`Structure`.

    Build with :func:`get_transcription` (cached). ``solve`` runs IPOPT from a packed
    initial point; ``pack``/``unpack`` convert between the NLP vector and the node
    states.
    """

    structure: Structure
    options_key: tuple
    colloc: Collocation
    n_z: int
    n_g: int
    n_p: int
    nlp: dict[str, casadi.MX]
    g_blocks: dict[str, slice]
    t_build: float
    disk_cache: bool = False
    hess_lag: Any = None
    _solvers: dict[tuple[bool, float], Any] = field(default_factory=dict)
    _ipopt: dict[str, Any] = field(default_factory=dict)
    _helpers: dict[str, casadi.Function] = field(default_factory=dict)

    # ---- layout -------------------------------------------------------------------
    @property
    def variable_layout(self) -> Layout:
        """Named blocks of the NLP variables z (:func:`variable_layout`)."""
        return variable_layout(self.structure)

    @property
    def parameter_layout(self) -> Layout:
        """Named blocks of the NLP parameters p (:func:`parameter_layout`)."""
        return parameter_layout(self.structure)

    def pack(self, durations_scaled: NDArray, node_states_scaled: NDArray) -> NDArray[np.float64]:
        """NLP vector from scaled phase durations (P,) and scaled node states (K, d+1, 10).

        The start of interval i is node 0 of interval i; the final node is the end of
        the last interval, taken as ``node_states_scaled[-1, -1]`` for Radau (whose last
        collocation point is tau = 1) and from the polynomial otherwise.
        """
        K, d = self.structure.n_intervals, self.colloc.degree
        starts = node_states_scaled[:, 0, :]  # (K, 10)
        final = self.colloc.D @ node_states_scaled[-1]  # (10,)
        xs = np.vstack([starts, final[None, :]])  # (K + 1, 10)
        xc = node_states_scaled[:, 1:, :].reshape(K * d, NX)
        parts = {"durations": durations_scaled, "boundary_states": xs.T, "collocation_states": xc.T}
        if self.structure.separation == "flow":
            parts.update(self._flow_guess(durations_scaled, node_states_scaled, final))
        return self.variable_layout.pack(**parts)

    def _flow_guess(self, durations: NDArray, nodes: NDArray, final: NDArray) -> dict[str, NDArray]:
        """An initial A at the nodes, consistent with the states' shapes.

        A = R(theta) diag(s / s(0))^(1/2) R(theta(0))^T maps the start's principal axes
        onto the current ones, so that A Sigma(0) A^T = Sigma(t) as under law (41)
        ([BK04] Remark 6); it is bounded wherever the shapes are, whereas integrating
        A' = M A along a rough guess (whose s'/s peaks where the guess shrinks fast)
        reached entries of 10^6 on the paper tunnel. The NLP then corrects the rotation.
        """
        K, d = self.structure.n_intervals, self.colloc.degree
        x = np.vstack([nodes.reshape(K * (d + 1), NX), final[None, :]])
        th, s1, s2 = (x[:, INDEX[k]] for k in ("theta", "s1", "s2"))
        th0, s10, s20 = (float(x[0, INDEX[k]]) for k in ("theta", "s1", "s2"))
        with np.errstate(invalid="ignore", divide="ignore"):
            g1 = np.sqrt(np.maximum(s1, 0.0) / s10)
            g2 = np.sqrt(np.maximum(s2, 0.0) / s20)
        c, s = np.cos(th), np.sin(th)
        c0, s0 = math.cos(th0), math.sin(th0)
        # R(theta) diag(g1, g2) R(theta0)^T, row-major.
        A = np.column_stack([
            c * g1 * c0 + s * g2 * s0, c * g1 * s0 - s * g2 * c0,
            s * g1 * c0 - c * g2 * s0, s * g1 * s0 + c * g2 * c0,
        ])  # fmt: skip
        A[~np.all(np.isfinite(A), axis=1)] = _IDENTITY
        A_nodes = A[:-1].reshape(K, d + 1, NA)
        boundary = np.vstack([A_nodes[:, 0, :], A[-1:]])
        return {
            "flow_boundary": boundary.T,
            "flow_collocation": A_nodes[:, 1:, :].reshape(K * d, NA).T,
        }

    def unpack(self, z: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """(scaled durations (P,), scaled node states (K, d+1, 10), final state (10,))."""
        K, d = self.structure.n_intervals, self.colloc.degree
        parts = self.variable_layout.unpack(z)
        xs = parts["boundary_states"].T  # (K + 1, 10)
        xc = parts["collocation_states"].T.reshape(K, d, NX)
        nodes = np.concatenate([xs[:K, None, :], xc], axis=1)
        return parts["durations"], nodes, xs[K].copy()

    # ---- data ---------------------------------------------------------------------
    def parameters(
        self,
        problem: PlanningProblem,
        scaling: Scaling,
        options: PlannerOptions,
        margin: float,
        goal_shape: NDArray[np.float64],
        speed_margin: float = 0.0,
        acceleration_margin: float = 0.0,
        area_floor: float | None = None,
    ) -> NDArray[np.float64]:
        """The parameter vector: padded half-planes, radius, inflation, weights, goal shape,
        the scale of the density limit.

        Parameters
        ----------
        margin : float
            Length the cells' edges are moved in by (containment).
        goal_shape : ndarray, shape (3,)
            (theta_d, s1_d, s2_d) in physical units (zeros when no shape goal).
        speed_margin : float
            Fraction of ``max_speed`` kept free at the nodes, in [0, 1): the room a
            refinement gives where a plan broke the limit between its nodes.
        acceleration_margin : float
            The same for ``max_acceleration``.
        area_floor : float or None
            The floor of s1 s2 of the density limit, length units to the fourth (as
            for :meth:`bounds`); None without one.
        """
        M, P = self.structure.halfplanes, self.structure.n_phases
        nx = np.empty((M, P))
        ny = np.empty((M, P))
        b = np.empty((M, P))
        L = scaling.length
        for k, cell in enumerate(problem.cells):
            n, off = cell.halfplanes
            m = n.shape[0]
            pad = np.concatenate([np.arange(m), np.zeros(M - m, dtype=int)])
            nx[:, k], ny[:, k] = n[pad, 0], n[pad, 1]
            b[:, k] = (off[pad] - margin) / L
            # Padding: the first half-plane moved 10 L outwards, never active. Repeating
            # it unmoved would duplicate an active constraint (no LICQ for IPOPT).
            b[m:, k] += 10.0
        n = problem.n_robots
        w_shape = (n - 1) / (n * scaling.kappa)
        w_energy = problem.energy_weight * n * L**2 / (scaling.time * scaling.cost)
        w_time = problem.time_weight * scaling.time / scaling.cost
        s_scale = scaling.kappa / L**2
        goal = [goal_shape[0], goal_shape[1] * s_scale, goal_shape[2] * s_scale]
        # The density limit reads (s1 s2 / floor) >= 1 in scaled variables, so that
        # IPOPT's absolute tolerance is relative to the floor (scaled s1 s2 ~ 1e-5).
        if self.structure.area_limit and area_floor is None:
            raise ValueError("area_floor: expected a number for a density-limited structure")
        area_scale = 1.0 if area_floor is None else 1.0 / (area_floor * s_scale * s_scale)
        speed_unit = L / scaling.time
        v_max = 1.0 if problem.max_speed is None else problem.max_speed / speed_unit
        accel_unit = L / scaling.time**2
        a_max = 1.0 if problem.max_acceleration is None else problem.max_acceleration / accel_unit
        s_floor = variance_floor(problem, options.region_inflation)
        stretch, inflation = required_stretch(problem), options.region_inflation
        return self.parameter_layout.pack(
            normal_x=nx,
            normal_y=ny,
            offset=b,
            radius=problem.radius / L,
            inflation=options.region_inflation,
            shape_weight=w_shape,
            energy_weight=w_energy,
            time_weight=w_time,
            regularization_weight=options.regularization,
            goal_shape=goal,
            area_scale=area_scale,
            # The NLP keeps (1 + epsilon) v <= v_max, the slack the dense verification
            # needs where the limit is active (as for the containment inflation).
            max_speed=v_max * (1.0 - speed_margin) / (1.0 + options.region_inflation),
            separation_floor=0.0 if s_floor is None else s_floor * s_scale,
            separation_ratio=0.0 if stretch is None else ((1.0 + inflation) * stretch) ** 2,
            max_acceleration=a_max * (1.0 - acceleration_margin) / (1.0 + options.region_inflation),
        )

    def bounds(
        self,
        problem: PlanningProblem,
        scaling: Scaling,
        options: PlannerOptions,
        s_min: float,
        area_floor: float | None = None,
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """(lbx, ubx, lbg, ubg) for a problem.

        ``area_floor`` is the floor of s1 s2 (length units to the fourth) when the
        structure has the density limit.
        """
        st = self.structure
        K = st.n_intervals
        scale = scaling.state
        layout = self.variable_layout
        lo = layout.unpack(np.full(layout.size, -np.inf))
        hi = layout.unpack(np.full(layout.size, np.inf))
        fixed = problem.horizon is not None
        lo["durations"][:] = options.min_phase_fraction
        hi["durations"][:] = 1.0 if fixed else options.max_duration_factor
        s_floor = s_min / scale[INDEX["s1"]]
        for name in ("boundary_states", "collocation_states"):
            lo[name][[INDEX["s1"], INDEX["s2"]], :] = s_floor
        # a(0) = phi(q(0)) and a_dot(0) = 0 (node 0), or the group's rate when a replan
        # starts in motion (problem.start_rate); a_dot(T) = 0 (the final node).
        start = np.concatenate([problem.start, problem.initial_rate]) / scale
        lo["boundary_states"][:, 0] = start
        hi["boundary_states"][:, 0] = start
        lo["boundary_states"][STATE_DIM:, K] = 0.0
        hi["boundary_states"][STATE_DIM:, K] = 0.0
        if st.mu_goal:
            mu = np.asarray(problem.goal.mu, dtype=float) / scaling.length
            lo["boundary_states"][[INDEX["mu_x"], INDEX["mu_y"]], K] = mu
            hi["boundary_states"][[INDEX["mu_x"], INDEX["mu_y"]], K] = mu
        if st.separation == "flow":
            # A(0) = I: the map starts as the identity ([BK04] Remark 6).
            lo["flow_boundary"][:, 0] = _IDENTITY
            hi["flow_boundary"][:, 0] = _IDENTITY
        lbx, ubx = layout.pack(**lo), layout.pack(**hi)
        lbg = np.zeros(self.n_g)
        ubg = np.zeros(self.n_g)
        cont = self.g_blocks["containment"]
        ubg[cont] = np.inf
        if "goal_inequality" in self.g_blocks:
            ubg[self.g_blocks["goal_inequality"]] = np.inf
        for name in ("limits", "separation", "acceleration"):
            if name in self.g_blocks:
                ubg[self.g_blocks[name]] = np.inf
        if "area" in self.g_blocks:
            if area_floor is None:
                raise ValueError("area_floor: expected a number for a density-limited structure")
            lbg[self.g_blocks["area"]] = 1.0  # s1 s2 / floor >= 1 (see parameters)
            ubg[self.g_blocks["area"]] = np.inf
        if not fixed:
            duration = self.g_blocks["duration"]
            lbg[duration] = -np.inf
            ubg[duration] = np.inf
        else:
            lbg[self.g_blocks["duration"]] = 1.0
            ubg[self.g_blocks["duration"]] = 1.0
        return lbx, ubx, lbg, ubg

    # ---- solving ------------------------------------------------------------------
    def solver(self, warm: bool, tolerance: float | None = None) -> tuple[Any, float]:
        """The IPOPT solver (cold or warm-start variant) and the seconds spent creating it.

        ``tolerance`` replaces the IPOPT ``tol`` of the options the transcription was
        built with (a variant of its own, e.g. for :func:`planner.solve.replan`).
        """
        ipopt = dict(self._ipopt)
        if tolerance is not None:
            ipopt["tol"] = float(tolerance)
        key = (warm, ipopt["tol"])  # the effective tol: None and the options' are one
        if key in self._solvers:
            return self._solvers[key], 0.0
        t0 = time.perf_counter()
        if warm:
            ipopt.update(
                warm_start_init_point="yes",
                warm_start_bound_push=1e-9,
                warm_start_bound_frac=1e-9,
                warm_start_slack_bound_push=1e-9,
                warm_start_slack_bound_frac=1e-9,
                warm_start_mult_bound_push=1e-9,
                mu_init=1e-6,  # start near the earlier solution
                # adaptive: 13 instead of 21 iterations (44 vs 57 ms) on the paper tunnel
                # re-planned with its start and goal moved (benchmarks/bench_planner.py)
                mu_strategy="adaptive",
            )
        # No lam_p and so no nlp_grad function (nothing reads the parameters'
        # multipliers): creating it was 0.35 of 0.65 s of nlpsol at 16 intervals a phase.
        opts = {"expand": True, "print_time": False, "ipopt": ipopt,
                "calc_lam_p": False, "no_nlp_grad": True}  # fmt: skip
        if self.hess_lag is not None:
            opts["hess_lag"] = self.hess_lag
        path = _disk_path(self, warm, ipopt["tol"]) if self.disk_cache else None
        solver = _load_solver(path, self.n_z, self.n_g, self.n_p)
        if solver is None:
            # Most of a cold build: CasADi expands the NLP to SX and generates the
            # Hessian of the Lagrangian; loading a saved solver takes about a third.
            solver = casadi.nlpsol("swarmplan_nlp", "ipopt", self.nlp, opts)
            _save_solver(solver, path)
        self._solvers[key] = solver
        return solver, time.perf_counter() - t0

    def objective_parts(self, z: NDArray, p: NDArray) -> dict[str, float]:
        """Scaled objective parts (energy, time, regularization) at z."""
        f = self._helpers["parts"](z, p)
        return {"energy": float(f[0]), "time": float(f[1]), "regularization": float(f[2])}


def _interval_function(colloc: Collocation, rate_continuous: bool = False) -> casadi.Function:
    """Per-interval function (SX): collocation residuals, end state, cost quadrature.

    With ``rate_continuous`` the kinematics a' = a_dot are imposed at the interval's start
    as well (see :attr:`Structure.rate_continuous`).
    """
    d = colloc.degree
    x0 = casadi.SX.sym("x0", NX)
    xc = casadi.SX.sym("xc", NX, d)
    h = casadi.SX.sym("h")
    w_shape = casadi.SX.sym("w_shape")
    X = casadi.horzcat(x0, xc)  # (10, d + 1)
    A, V = X[:STATE_DIM, :], X[STATE_DIM:, :]
    C = casadi.DM(colloc.C)
    # Kinematics a' = a_dot at the collocation points, in scaled time on [0, 1] of length h.
    residual = casadi.vec(casadi.mtimes(A, C) - h * V[:, 1:])
    if rate_continuous:
        # ... and at the interval's start, which is no collocation point: without it the
        # derivative of a, which the robots follow, jumps where an interval starts (4.8
        # at the paper tunnel's first phase switch for a top speed of 6.1) and is not 0
        # at t = 0, so the robots' accelerations are unbounded there.
        _, start_slope = lagrange_basis(colloc.tau, [0.0])  # l_r'(0), (1, d + 1)
        start_rate = casadi.mtimes(A, casadi.DM(start_slope.T)) - h * V[:, 0]
        residual = casadi.vertcat(residual, start_rate)
    x_end = casadi.mtimes(X, casadi.DM(colloc.D))
    energy = 0
    regularization = 0
    dV = casadi.mtimes(V, C)  # h * a_ddot at the collocation points
    for j in range(d):
        # [BK04] (40): closed-form sum_i ||u_i||^2, scaled (see planner.energy).
        rate = symbolic_energy_rate(A[:, j + 1], V[:, j + 1], 1.0, w_shape)
        energy += colloc.B[j] * h * rate
        # Departs from [BK04]: + w integral ||a_ddot||^2 (scaled), because rest-to-rest
        # minimum energy has no attained minimum (unbounded accelerations).
        regularization += colloc.B[j] * casadi.sumsqr(dV[:, j]) / h
    # s1 s2 midway between consecutive nodes, for the density limit between the nodes.
    mids = 0.5 * (colloc.tau[:-1] + colloc.tau[1:])
    mid_values, _ = lagrange_basis(colloc.tau, mids)  # (d, d + 1)
    X_mid = casadi.mtimes(X, casadi.DM(mid_values.T))  # (10, d)
    area_mid = X_mid[INDEX["s1"], :] * X_mid[INDEX["s2"], :]
    return casadi.Function(
        "interval",
        [x0, xc, h, w_shape],
        [residual, x_end, energy, regularization, casadi.vec(area_mid)],
    )


def _limit_function(structure: Structure) -> casadi.Function:
    """Per-node limits of the robots (SX): top speed, body separation."""
    x_lim = casadi.SX.sym("x", NX)
    limit_sym = [casadi.SX.sym(name) for name in ("v_max", "s_floor")]
    return casadi.Function(
        "limits", [x_lim, *limit_sym], [_limit_margins(structure, x_lim, *limit_sym)]
    )


def _acceleration_function(structure: Structure, colloc: Collocation) -> casadi.Function:
    """Per-interval function (SX) of the top acceleration at every node of an interval:
    its start and its d collocation points.

    The acceleration a'' is the second derivative of the state polynomial of a (what
    the plan's :meth:`~planner.plan_result.Plan.sample_acceleration` and the
    verification evaluate), with a' the velocity state there (equal to the polynomial's
    derivative at the collocation points and, with the limit, at the interval's start:
    :attr:`Structure.rate_continuous`). a'' jumps between intervals (a and a' are
    continuous), so each interval's start is a point of its own (t = 0, where a group
    at rest sets off, among them). Every robot's acceleration under law (41),
    mu'' + (M' + M^2)(q - mu), is bounded by
    :func:`controller.speed_bound.acceleration_margins`; in scaled variables (kappa = 1,
    accelerations in L / T_ref^2) it applies unchanged. Each margin is divided by a_max^2,
    so it is O(1) where the limit binds.
    """
    d = colloc.degree
    x0 = casadi.SX.sym("x0", NX)
    xc = casadi.SX.sym("xc", NX, d)
    h = casadi.SX.sym("h")
    a_max = casadi.SX.sym("a_max")
    X = casadi.horzcat(x0, xc)
    second = casadi.mtimes(X[:STATE_DIM, :], casadi.DM(colloc.C2)) / h**2  # a'' at the nodes
    rows: list[casadi.SX] = []
    for j in range(d + 1):
        margins = acceleration_margins(
            X[:STATE_DIM, j], X[STATE_DIM:, j], second[:, j],
            kind=structure.region, kappa=1.0, max_acceleration=a_max, xp=casadi,
        )  # fmt: skip
        rows += [m / a_max**2 for m in margins]
    return casadi.Function("acceleration", [x0, xc, h, a_max], [casadi.vertcat(*rows)])


def _flow_points(colloc: Collocation) -> NDArray[np.float64]:
    """Where in an interval the exact separation is imposed: the collocation points, and
    midway between consecutive nodes (and the interval end for Legendre, whose last
    collocation point is inside the interval)."""
    tau = colloc.tau
    points = [tau[1:], 0.5 * (tau[:-1] + tau[1:])]
    if colloc.scheme != "radau":
        points.append(np.array([1.0]))
    return np.concatenate(points)


def _flow_function(colloc: Collocation) -> casadi.Function:
    """Per-interval function (SX) of the exact separation: the affine map A as states.

    [BK04] Remark 6: under law (41) q_i - q_j = A (q_i(0) - q_j(0)) with A' = M(a, a_dot) A
    and A(0) = I (M of :func:`controller.affine_rate_components`). A is a polynomial of
    degree d through its nodes like the state, collocated as A' = M A at the collocation
    points (in scaled time M is T_ref times the physical rate, so A is the physical
    map). Every pair keeps sigma_min(A) d0 >= 2 r + clearance when
    lambda_min(A^T A) >= k (:func:`controller.affine_flow.separation_margins`):
    tr B - 2 k >= 0 and det B - k tr B + k^2 >= 0, divided by 2 k and by k tr B
    (tr B >= 2 k > 0 wherever the first holds) so that both read relative to the
    floor: the second is then about (lambda_min - k) / k where A is elongated.

    Outputs: the collocation residuals (4 d), A at the interval end (4), and the two
    margins at each point of :func:`_flow_points`.
    """
    d = colloc.degree
    x0, xc = casadi.SX.sym("x0", NX), casadi.SX.sym("xc", NX, d)
    A0, Ac = casadi.SX.sym("A0", NA), casadi.SX.sym("Ac", NA, d)
    h, k = casadi.SX.sym("h"), casadi.SX.sym("k")
    X = casadi.horzcat(x0, xc)
    F = casadi.horzcat(A0, Ac)  # (4, d + 1)
    dF = casadi.mtimes(F, casadi.DM(colloc.C))  # h A' at the collocation points
    residual = []
    for j in range(d):
        a, a_dot = X[:STATE_DIM, j + 1], X[STATE_DIM:, j + 1]
        m00, m01, m11 = affine_rate_components(a, a_dot, xp=casadi)
        a00, a01, a10, a11 = (F[i, j + 1] for i in range(NA))
        rate = casadi.vertcat(
            m00 * a00 + m01 * a10, m00 * a01 + m01 * a11,
            m01 * a00 + m11 * a10, m01 * a01 + m11 * a11,
        )  # fmt: skip
        residual.append(dF[:, j] - h * rate)
    values, _ = lagrange_basis(colloc.tau, _flow_points(colloc))
    F_pts = casadi.mtimes(F, casadi.DM(values.T))  # (4, n_points)
    margins = []
    for j in range(F_pts.size2()):
        trace_gap, product = separation_margins([F_pts[i, j] for i in range(NA)], k)
        margins += [trace_gap / (2.0 * k), product / (k * (trace_gap + 2.0 * k))]
    return casadi.Function(
        "flow",
        [x0, xc, A0, Ac, h, k],
        [
            casadi.vertcat(*residual),
            casadi.mtimes(F, casadi.DM(colloc.D)),
            casadi.vertcat(*margins, casadi.SX(0, 1)),
        ],
    )


def _containment_function(structure: Structure) -> casadi.Function:
    """Per-node containment margins (SX) of the region in the node's phase."""
    M = structure.halfplanes
    xn = casadi.SX.sym("x", NX)
    nxs, nys, bs = casadi.SX.sym("nx", M), casadi.SX.sym("ny", M), casadi.SX.sym("b", M)
    r_s, eps = casadi.SX.sym("r"), casadi.SX.sym("eps")
    margins = symbolic_margins(
        xn[:STATE_DIM], casadi.horzcat(nxs, nys), bs, kind=structure.region, kappa=1.0,
        radius=r_s, inflation=eps,
    )  # fmt: skip
    return casadi.Function("contain", [xn, nxs, nys, bs, r_s, eps], [margins])


def _containment_nodes(
    structure: Structure, d: int, Xs: casadi.MX, Xc: casadi.MX
) -> tuple[casadi.MX, list[int], list[int]]:
    """The containment nodes' states, their phases and the switch nodes' columns in Xs.

    Interval starts and the final node (their phase), collocation points (their
    interval's phase), and each switch node again with the earlier phase.
    """
    P, phase = structure.n_phases, structure.interval_phase
    coll_phase = [int(k) for k in np.repeat(phase, d)]
    switch_cols = [int(np.searchsorted(phase, k)) for k in range(1, P)]
    if structure.scheme == "radau":
        # Radau's last collocation point is the interval end, equal (by continuity) to the
        # next interval start: the collocation points already hold every interval end in
        # its own phase, so add only the start node and each switch node in the later phase.
        X_nodes = casadi.horzcat(Xs[:, 0], Xc, *(Xs[:, c] for c in switch_cols))
        ph = [0, *coll_phase, *range(1, P)]
    else:
        node_phase = [*phase.tolist(), P - 1]
        X_nodes = casadi.horzcat(Xs, Xc, *(Xs[:, c] for c in switch_cols))
        ph = [int(k) for k in node_phase] + coll_phase + list(range(P - 1))
    return X_nodes, ph, switch_cols


def _goal_constraints(
    shape_goal: str, xT: casadi.MX, goal_p: casadi.MX
) -> tuple[list[casadi.MX], list[casadi.MX]]:
    """Equalities and inequalities (>= 0) on the final shape, by kind of shape goal."""
    th, s1, s2 = xT[INDEX["theta"]], xT[INDEX["s1"]], xT[INDEX["s2"]]
    thd, s1d, s2d = goal_p[0], goal_p[1], goal_p[2]
    goal_eq: list[casadi.MX] = []
    goal_ineq: list[casadi.MX] = []
    if shape_goal == "covariance":
        # Sigma = R diag(s1, s2) R^T of (19) equal to the goal's: trace and the two
        # components of the deviatoric part, invariant under theta + k pi/2 with s swapped.
        goal_eq += [
            s1 + s2 - (s1d + s2d),
            (s1 - s2) * casadi.cos(2 * th) - (s1d - s2d) * casadi.cos(2 * thd),
            (s1 - s2) * casadi.sin(2 * th) - (s1d - s2d) * casadi.sin(2 * thd),
        ]
    elif shape_goal == "circle":
        # s1d = s2d: the covariance equations lose constraint qualification; a circle
        # has no orientation ([BK04] Remark 5), so theta is left free.
        goal_eq += [s1 - s1d, s2 - s2d]
    elif shape_goal == "variances":
        # {s1, s2} = {s1d, s2d} as a set; s1d != s2d here, so the gradient of the
        # squared difference does not vanish at a solution.
        goal_eq += [s1 + s2 - (s1d + s2d), (s1 - s2) ** 2 - (s1d - s2d) ** 2]
    elif shape_goal == "orientation":
        # The major axis along theta_d: theta = theta_d + k pi/2 (sin 2(theta - theta_d)
        # = 0) and, for odd k, s2 >= s1, i.e. (s1 - s2) cos 2(theta - theta_d) >= 0.
        # sin 2(theta - theta_d) = 0 alone would also admit the minor axis along theta_d.
        goal_eq += [casadi.sin(2 * (th - thd))]
        goal_ineq += [(s1 - s2) * casadi.cos(2 * (th - thd))]
    return goal_eq, goal_ineq


def _node_limit_parts(
    structure: Structure,
    Xs: casadi.MX,
    Xc: casadi.MX,
    area_mid_int: casadi.MX,
    ps: dict[str, casadi.MX],
    limit_fn: casadi.Function,
) -> list[tuple[str, casadi.MX]]:
    """The optional constraint blocks at every node but the start: density, limits."""
    parts: list[tuple[str, casadi.MX]] = []
    if structure.area_limit:
        # Departs from [BK04]: a density limit. The region's area, pi c sqrt(s1 s2) for
        # (22) or 4 (N - 1) sqrt(s1 s2) for (21), stays >= ratio times the start's, as
        # s1 s2 >= floor = ratio^2 s1(0) s2(0) (smooth and regular at s1 = s2; a
        # replan's floor is its first plan's: the parameter area_scale), at every node
        # except the fixed start (the interval starts and the collocation points) and
        # midway between consecutive nodes, where the product of the two polynomials
        # would otherwise dip (by ~1 % where the limit is active over an interval).
        X_area = Xc if structure.scheme == "radau" else casadi.horzcat(Xs[:, 1:], Xc)
        s1_row, s2_row = X_area[INDEX["s1"], :], X_area[INDEX["s2"], :]
        area = casadi.vertcat(casadi.vec(s1_row * s2_row), casadi.vec(area_mid_int))
        parts.append(("area", area * ps["area_scale"]))
    if limit_fn.size1_out(0):
        # Every node but the fixed start, once (the switch nodes are not repeated: a
        # duplicated active constraint would break IPOPT's constraint qualification).
        X_lim = Xc if structure.scheme == "radau" else casadi.horzcat(Xs[:, 1:], Xc)
        limit_p = (ps["max_speed"], ps["separation_floor"])
        lim = limit_fn.map(X_lim.size2())(X_lim, *limit_p)
        parts.append(("limits", casadi.vec(lim)))
    return parts


def _stack_blocks(g_parts: list[tuple[str, casadi.MX]]) -> tuple[casadi.MX, dict[str, slice]]:
    """The constraint vector g and the rows of each named block in it."""
    blocks: dict[str, slice] = {}
    offset = 0
    for name, expr in g_parts:
        blocks[name] = slice(offset, offset + expr.numel())
        offset += expr.numel()
    return casadi.vertcat(*(expr for _, expr in g_parts)), blocks


def _ipopt_options(options: PlannerOptions) -> dict[str, Any]:
    ipopt = {
        "print_level": options.print_level,
        "sb": "yes",
        "max_iter": options.max_iterations,
        "tol": options.tolerance,
        "linear_solver": options.linear_solver,
        "mu_strategy": options.mu_strategy,
    }
    if options.linear_solver == "mumps":
        # MUMPS's approximate minimum fill ordering (2) instead of its automatic choice:
        # the same iterates, and the KKT factorizations cheaper. Measured 2026-12-22 on
        # the 2-core machine (load about 1, medians of 3 paired runs): cold solves 0-28 %
        # faster on 8 bundled scenarios, with the same iterations and energies; 100
        # replans of paper-tunnel-ellipse from perturbed starts, p50 51 against 60 ms and
        # p99 65 against 81 ms.
        ipopt["mumps_pivot_order"] = 2
    if options.time_limit is not None:  # IPOPT >= 3.14: status Maximum_WallTime_Exceeded
        ipopt["max_wall_time"] = float(options.time_limit)
    return ipopt


def _build(structure: Structure, options: PlannerOptions) -> Transcription:
    t0 = time.perf_counter()
    colloc = collocation(structure.degree, structure.scheme)
    d = colloc.degree
    P, K = structure.n_phases, structure.n_intervals
    interval = _interval_function(colloc, structure.rate_continuous)
    limit_fn = _limit_function(structure)
    contain = _containment_function(structure)

    # --- NLP (MX) over the mapped functions
    z_layout, p_layout = variable_layout(structure), parameter_layout(structure)
    n_z, n_p = z_layout.size, p_layout.size
    z = casadi.MX.sym("z", n_z)
    zs = z_layout.symbols(z)
    taus, Xs, Xc = zs["durations"], zs["boundary_states"], zs["collocation_states"]
    p = casadi.MX.sym("p", n_p)
    ps = p_layout.symbols(p)
    NXp, NYp, Bp = ps["normal_x"], ps["normal_y"], ps["offset"]
    r_p, eps_p, w_shape_p = ps["radius"], ps["inflation"], ps["shape_weight"]
    w_energy, w_time, w_reg = ps["energy_weight"], ps["time_weight"], ps["regularization_weight"]

    phase = structure.interval_phase
    hmap = np.zeros((K, P))
    hmap[np.arange(K), phase] = 1.0 / np.asarray(structure.intervals)[phase]
    hs = casadi.mtimes(casadi.DM(hmap), taus)  # (K, 1) scaled interval lengths

    mapped = interval.map(K)
    res, x_ends, e_int, r_int, area_mid_int = mapped(Xs[:, :K], Xc, hs.T, w_shape_p)
    g_colloc = casadi.vec(res)
    g_cont = casadi.vec(Xs[:, 1:] - x_ends)

    X_nodes, ph, switch_cols = _containment_nodes(structure, d, Xs, Xc)
    cont = contain.map(len(ph))(
        X_nodes, NXp[:, ph], NYp[:, ph], Bp[:, ph], r_p, eps_p
    )  # (n_con * M, n_nodes)
    g_contain = casadi.vec(cont)
    goal_eq, goal_ineq = _goal_constraints(structure.shape_goal, Xs[:, K], ps["goal_shape"])

    g_parts = [("collocation", g_colloc), ("continuity", g_cont), ("containment", g_contain),
               ("duration", casadi.sum1(taus))]  # fmt: skip
    g_parts += _node_limit_parts(structure, Xs, Xc, area_mid_int, ps, limit_fn)
    flow_fn = _flow_function(colloc) if structure.separation == "flow" else None
    if flow_fn is not None:
        Fs, Fc = zs["flow_boundary"], zs["flow_collocation"]
        f_res, f_ends, f_sep = flow_fn.map(K)(
            Xs[:, :K], Xc, Fs[:, :K], Fc, hs.T, ps["separation_ratio"]
        )
        g_parts += [("flow_collocation", casadi.vec(f_res)),
                    ("flow_continuity", casadi.vec(Fs[:, 1:] - f_ends)),
                    ("separation", casadi.vec(f_sep))]  # fmt: skip
    accel_fn = _acceleration_function(structure, colloc) if structure.acceleration_limit else None
    if accel_fn is not None:
        push = accel_fn.map(K)(Xs[:, :K], Xc, hs.T, ps["max_acceleration"])
        g_parts.append(("acceleration", casadi.vec(push)))
    if goal_eq:
        g_parts.append(("goal", casadi.vertcat(*goal_eq)))
    if goal_ineq:
        g_parts.append(("goal_inequality", casadi.vertcat(*goal_ineq)))
    g, blocks = _stack_blocks(g_parts)

    e_total = casadi.sum2(e_int)
    r_total = casadi.sum2(r_int)
    t_total = casadi.sum1(taus)
    f = w_energy * e_total + w_time * t_total + w_reg * r_total
    parts = casadi.Function("parts", [z, p], [casadi.vertcat(w_energy * e_total, w_time * t_total,
                                                              w_reg * r_total)])  # fmt: skip
    goal_fn = casadi.Function(
        "goal", [z, p], [casadi.vertcat(*goal_eq, *goal_ineq, casadi.MX(0, 1))]
    ).expand()
    hess_lag = _lagrangian_hessian(
        structure, colloc, blocks, interval, symbolic_margins_fn=contain,
        goal_fn=goal_fn, nodes_z=_node_columns(structure, d, switch_cols), node_phase=ph,
        limit_fn=limit_fn, flow_fn=flow_fn, accel_fn=accel_fn,
        n_z=n_z, n_p=n_p, n_g=int(g.numel()),
    )  # fmt: skip
    tr = Transcription(
        structure=structure,
        options_key=_options_key(options),
        colloc=colloc,
        n_z=n_z,
        n_g=int(g.numel()),
        n_p=n_p,
        nlp={"x": z, "p": p, "f": f, "g": g},
        g_blocks=blocks,
        t_build=0.0,
        disk_cache=options.disk_cache,
        hess_lag=hess_lag,
        _ipopt=_ipopt_options(options),
        _helpers={"parts": parts.expand()},
    )
    tr.t_build = time.perf_counter() - t0
    return tr


def multipliers_carry_over(old: Structure, new: Structure, dropped: int) -> bool:
    """Whether :func:`replan_multipliers` can carry ``old``'s multipliers to ``new``:
    the same NLP but for the first ``dropped`` phases (its intervals are the rest of
    ``old``'s)."""
    return (
        0 <= dropped < old.n_phases
        and old.intervals[dropped:] == new.intervals
        and replace(old, intervals=new.intervals) == new
    )


def replan_multipliers(
    old: Structure,
    old_blocks: dict[str, slice],
    new: Transcription,
    dropped: int,
    source: NDArray,
    lam_x: NDArray,
    lam_g: NDArray,
) -> tuple[NDArray, NDArray] | None:
    """The multipliers of ``old``'s NLP carried to ``new``'s, a re-timed copy of it
    without its first ``dropped`` phases (:func:`planner.solve.replan`): a warm start.

    ``source[k]`` is the old interval whose rows and variables new interval k takes:
    the old interval at the same time (the one holding the new interval's midpoint).
    Each row comes from the same kind of row of its source: the collocation,
    continuity, flow and acceleration rows of the interval, the containment, area and
    limit rows of the same node of it (collocation point j of the source for point j);
    the new start takes the old node at the source's start (the switch node into its
    phase, when it starts one); the switch nodes, duration and goal rows keep theirs.
    None when the layouts do not correspond (another scheme, degree, kind of region or
    goal, set of constraints, or number of half-planes per cell), or a size disagrees.
    """
    kept = new.structure
    source = np.asarray(source, dtype=int)
    if not multipliers_carry_over(old, kept, dropped) or source.shape != (kept.n_intervals,):
        return None
    d, K, P = old.degree, old.n_intervals, old.n_phases
    if np.any(source < 0) or np.any(source >= K):
        return None
    starts = np.concatenate([[0], np.cumsum(old.intervals)])  # first interval of each phase
    colloc = (d * source[:, None] + np.arange(d)).ravel()  # old collocation point of each new one
    boundary = np.concatenate([source, [K]])  # old interval start of each new one, then the end
    first = int(source[0])
    switches = np.arange(dropped, P - 1)  # the switch nodes kept (into phases dropped + 1 ...)
    if old.scheme == "radau":  # nodes: start, collocation points, switch nodes (later phase)
        if first == 0:
            start = 0
        elif first in starts[1:-1]:  # it starts a phase: the switch node into it
            start = 1 + d * K + int(np.searchsorted(starts, first)) - 1
        else:  # the end of the interval before: its last collocation point (tau = 1)
            start = 1 + d * first - 1
        nodes = np.concatenate([[start], 1 + colloc, 1 + d * K + switches])
        units = {"containment": (1 + d * K + P - 1, nodes), "limits": (d * K, colloc),
                 "area": (2 * d * K, np.concatenate([colloc, d * K + colloc]))}  # fmt: skip
    else:  # nodes: interval starts and the end, collocation points, switch nodes (earlier phase)
        nodes = np.concatenate([boundary, K + 1 + colloc, K + 1 + d * K + switches])
        # Every node but the start: the interval ends Xs[:, 1:] (new end k is old column
        # boundary[k + 1], as for the containment rows, at index column - 1 here), then
        # the collocation points.
        later = np.concatenate([boundary[1:] - 1, K + colloc])
        units = {"containment": (K + 1 + d * K + P - 1, nodes), "limits": (K + d * K, later),
                 "area": (K + 2 * d * K, np.concatenate([later, K + d * K + colloc]))}  # fmt: skip
    for name in ("collocation", "continuity", "flow_collocation", "flow_continuity",
                 "separation", "acceleration"):  # fmt: skip
        units[name] = (K, source)
    rows = []
    for name, sl in new.g_blocks.items():
        if name not in old_blocks:
            return None
        old_rows = np.arange(old_blocks[name].start, old_blocks[name].stop)
        if name in units:
            count, keep = units[name]
            if old_rows.size % count:
                return None
            old_rows = old_rows.reshape(count, -1)[keep].ravel()
        if old_rows.size != sl.stop - sl.start:
            return None
        rows.append(old_rows)
    old_layout, new_layout = variable_layout(old), new.variable_layout
    columns = {"durations": np.arange(dropped, P), "boundary_states": boundary,
               "collocation_states": colloc, "flow_boundary": boundary,
               "flow_collocation": colloc}  # fmt: skip
    old_x = old_layout.unpack(lam_x)
    parts = {}
    for name in new_layout.names:
        block = old_x[name]
        parts[name] = block[columns[name]] if block.ndim == 1 else block[:, columns[name]]
    return new_layout.pack(**parts), np.asarray(lam_g, dtype=float)[np.concatenate(rows)]


def _limit_margins(
    structure: Structure, x: casadi.SX, v_max: casadi.SX, s_floor: casadi.SX
) -> casadi.SX:
    """The robots' limits at the state x = (a, a_dot), all >= 0 when kept.

    In scaled variables the half-axes are sqrt(s) (kappa = 1) and speeds are in
    L / T_ref; the rate M of law (41) is per unit of scaled time, so
    :func:`controller.speed_bound.speed_margins` applies unchanged. The variance bound
    of the separation is min(s1, s2) >= floor, linear in the variables.
    """
    rows: list[casadi.SX] = []
    a, a_dot = x[:STATE_DIM], x[STATE_DIM:]
    if structure.speed_limit:
        margins = speed_margins(
            a, a_dot, kind=structure.region, kappa=1.0, max_speed=v_max, xp=casadi
        )
        # Divided by v_max^2 (they are speeds squared at the rectangle's corners or the
        # ellipse's polygon), so that each is O(1) where the limit binds whatever the
        # units: IPOPT's tolerances and scaling then see a margin relative to the limit.
        rows += [m / v_max**2 for m in margins]
    if structure.separation == "variance":
        rows += [a[INDEX["s1"]] - s_floor, a[INDEX["s2"]] - s_floor]
    return casadi.vertcat(*rows) if rows else casadi.SX(0, 1)


def _node_columns(structure: Structure, d: int, switch_cols: list[int]) -> list[int]:
    """Offset in z of the state of each containment node, in the order of ``X_nodes``."""
    K = structure.n_intervals
    layout = variable_layout(structure)
    xs0, xc0 = layout.slice("boundary_states").start, layout.slice("collocation_states").start
    xs = [xs0 + NX * k for k in range(K + 1)]
    xc = [xc0 + NX * j for j in range(d * K)]
    switch = [xs[c] for c in switch_cols]
    if structure.scheme == "radau":
        return [xs[0], *xc, *switch]
    return [*xs, *xc, *switch]


#: Entries of the Hessian of the Lagrangian: rows, columns, weights and values in z.
_Entries = tuple[NDArray, NDArray, NDArray, casadi.SX]


def _scatter(H: casadi.SX, local: casadi.Sparsity, index: NDArray, scale: NDArray) -> _Entries:
    """Upper-triangle entries of a horizontal stack of m local Hessians (pattern
    ``local``), block j on variables index[j] (shape (m, n_local)) with scales scale[j]."""
    lr, lc = (np.asarray(t, dtype=int) for t in local.get_triplet())
    m = index.shape[0]
    gr, gc = index[:, lr], index[:, lc]  # (m, nnz)
    w = scale[:, lr] * scale[:, lc]
    keep = (gr <= gc).ravel()
    nz = H.nz[:] if H.nnz() == m * lr.size else None
    if nz is None:  # pragma: no cover - a mapped output keeps the local pattern
        raise RuntimeError("mapped Hessian lost its sparsity pattern")
    return gr.ravel()[keep], gc.ravel()[keep], w.ravel()[keep], nz[np.flatnonzero(keep).tolist()]


def _later_node_starts(structure: Structure, d: int) -> NDArray:
    """Offsets in z of the states of every node but the fixed start (the limits' order)."""
    K = structure.n_intervals
    z_layout = variable_layout(structure)
    xs0, xc0 = z_layout.slice("boundary_states").start, z_layout.slice("collocation_states").start
    starts = xc0 + NX * np.arange(d * K)
    if structure.scheme != "radau":
        starts = np.concatenate([xs0 + NX * np.arange(1, K + 1), starts])
    return starts


def _interval_variables(
    structure: Structure, d: int, z: casadi.SX, *, flow: bool = False
) -> tuple[NDArray, NDArray, casadi.SX]:
    """Each interval's variables v = (x0, vec(xc)[, A0, vec(Ac)], h), for its Hessian block.

    Returns (index, scale, V): index (K, nv), the position in z of each entry of v;
    scale (K, nv), its factor (1, and 1 / the phase's intervals for h, the interval's
    share of its phase's scaled duration); V (nv, K), the columns v of the K intervals.
    With ``flow`` the flow map's states A of the exact separation follow the states.
    """
    K = structure.n_intervals
    z_layout = variable_layout(structure)
    tau0 = z_layout.slice("durations").start
    xs0, xc0 = z_layout.slice("boundary_states").start, z_layout.slice("collocation_states").start
    phase = structure.interval_phase
    k = np.arange(K)[:, None]
    parts = [xs0 + NX * k + np.arange(NX), xc0 + NX * d * k + np.arange(NX * d)]
    if flow:
        fs0, fc0 = z_layout.slice("flow_boundary").start, z_layout.slice("flow_collocation").start
        parts += [fs0 + NA * k + np.arange(NA), fc0 + NA * d * k + np.arange(NA * d)]
    index = np.hstack([*parts, tau0 + phase[:, None]])
    nv = index.shape[1]
    scale = np.ones((K, nv))
    scale[:, -1] = 1.0 / np.asarray(structure.intervals)[phase]
    V = casadi.vertcat(
        casadi.reshape(z[index[:, :-1].ravel().tolist()], nv - 1, K),
        casadi.transpose(z[(tau0 + phase).tolist()] * casadi.DM(scale[:, -1])),
    )
    return index, scale, V


def _interval_hessian(
    structure: Structure,
    d: int,
    blocks: dict[str, slice],
    interval: casadi.Function,
    z: casadi.SX,
    ps: dict[str, casadi.SX],
    lam_f: casadi.SX,
    lam_g: casadi.SX,
) -> _Entries:
    """Interval terms (energy, regulariser, residuals, midway density), on v = (x0, vec(xc), h)."""
    K = structure.n_intervals
    w_shape = ps["shape_weight"]
    w_energy, w_reg, area_scale = ps["energy_weight"], ps["regularization_weight"], ps["area_scale"]
    nv = NX * (d + 1) + 1
    v = casadi.SX.sym("v", nv)
    w_sym, sig_e, sig_r = casadi.SX.sym("w_shape"), casadi.SX.sym("sig_e"), casadi.SX.sym("sig_r")
    n_res = interval.size1_out(0)  # at the collocation points (and the interval's start)
    lam_res, lam_mid = casadi.SX.sym("lam_res", n_res), casadi.SX.sym("lam_mid", d)
    res, _, e, r, a_mid = interval(v[:NX], casadi.reshape(v[NX:-1], NX, d), v[-1], w_sym)
    lag = sig_e * e + sig_r * r + casadi.dot(lam_res, res)
    if structure.area_limit:
        lag += casadi.dot(lam_mid, a_mid)
    h_interval = casadi.Function(
        "h_interval", [v, w_sym, sig_e, sig_r, lam_res, lam_mid], [casadi.hessian(lag, v)[0]]
    )
    index, scale, V = _interval_variables(structure, d, z)
    start = blocks["collocation"].start
    lam_r = casadi.reshape(lam_g[start : start + n_res * K], n_res, K)
    area = blocks.get("area")
    if area is not None:
        first = area.stop - d * K
        lam_m = casadi.reshape(lam_g[first : area.stop], d, K) * area_scale
    else:
        lam_m = casadi.SX.zeros(d, K)
    H_int = h_interval.map(K)(V, w_shape, lam_f * w_energy, lam_f * w_reg, lam_r, lam_m)
    return _scatter(H_int, h_interval.sparsity_out(0), index, scale)


def _containment_hessian(
    structure: Structure,
    blocks: dict[str, slice],
    margins_fn: casadi.Function,
    nodes_z: list[int],
    node_phase: list[int],
    z: casadi.SX,
    ps: dict[str, casadi.SX],
    lam_g: casadi.SX,
) -> _Entries:
    """Containment nodes, on the node's state."""
    M = structure.halfplanes
    x_node = casadi.SX.sym("x_node", NX)
    nxs, nys, bs = casadi.SX.sym("nx", M), casadi.SX.sym("ny", M), casadi.SX.sym("b", M)
    n_con = margins_fn.size1_out(0)
    lam_c = casadi.SX.sym("lam_c", n_con)
    r_sym, eps_sym = casadi.SX.sym("r"), casadi.SX.sym("eps")
    lag_c = casadi.dot(lam_c, margins_fn(x_node, nxs, nys, bs, r_sym, eps_sym))
    h_node = casadi.Function(
        "h_node", [x_node, nxs, nys, bs, lam_c, r_sym, eps_sym],
        [casadi.hessian(lag_c, x_node)[0]],
    )  # fmt: skip
    n_nodes = len(nodes_z)
    node_index = np.asarray(nodes_z)[:, None] + np.arange(NX)[None, :]
    X_nodes = casadi.reshape(z[node_index.ravel().tolist()], NX, n_nodes)
    NXp, NYp, Bp = ps["normal_x"], ps["normal_y"], ps["offset"]
    cont = blocks["containment"].start
    lam_nodes = casadi.reshape(lam_g[cont : cont + n_con * n_nodes], n_con, n_nodes)
    H_nodes = h_node.map(n_nodes)(
        X_nodes, NXp[:, node_phase], NYp[:, node_phase], Bp[:, node_phase], lam_nodes,
        ps["radius"], ps["inflation"],
    )  # fmt: skip
    return _scatter(H_nodes, h_node.sparsity_out(0), node_index, np.ones(node_index.shape))


def _limits_hessian(
    structure: Structure,
    d: int,
    limits: slice,
    limit_fn: casadi.Function,
    z: casadi.SX,
    ps: dict[str, casadi.SX],
    lam_g: casadi.SX,
) -> _Entries:
    """Robot limits at every node but the start (the order of the "limits" block)."""
    x_node = casadi.SX.sym("x_node", NX)
    n_lim = limit_fn.size1_out(0)
    lim_sym = [casadi.SX.sym(name) for name in ("v_max", "s_floor")]
    lam_lim = casadi.SX.sym("lam_lim", n_lim)
    lag_l = casadi.dot(lam_lim, limit_fn(x_node, *lim_sym))
    h_lim = casadi.Function(
        "h_limits", [x_node, lam_lim, *lim_sym], [casadi.hessian(lag_l, x_node)[0]]
    )
    starts = _later_node_starts(structure, d)
    lim_index = starts[:, None] + np.arange(NX)[None, :]
    X_lim = casadi.reshape(z[lim_index.ravel().tolist()], NX, starts.size)
    lam_l = casadi.reshape(lam_g[limits], n_lim, starts.size)
    limit_p = (ps["max_speed"], ps["separation_floor"])
    H_lim = h_lim.map(starts.size)(X_lim, lam_l, *limit_p)
    return _scatter(H_lim, h_lim.sparsity_out(0), lim_index, np.ones(lim_index.shape))


def _flow_hessian(
    structure: Structure,
    d: int,
    blocks: dict[str, slice],
    flow_fn: casadi.Function,
    z: casadi.SX,
    ps: dict[str, casadi.SX],
    lam_g: casadi.SX,
) -> _Entries:
    """The exact separation's interval terms (flow residuals, margins) on
    v = (x0, vec(xc), A0, vec(Ac), h)."""
    K = structure.n_intervals
    nv = (NX + NA) * (d + 1) + 1
    v = casadi.SX.sym("v", nv)
    k_sym = casadi.SX.sym("k")
    n_res, n_sep = flow_fn.size1_out(0), flow_fn.size1_out(2)
    lam_res, lam_sep = casadi.SX.sym("lam_res", n_res), casadi.SX.sym("lam_sep", n_sep)
    nx_all = NX * (d + 1)
    res, _, sep = flow_fn(
        v[:NX], casadi.reshape(v[NX:nx_all], NX, d), v[nx_all : nx_all + NA],
        casadi.reshape(v[nx_all + NA : -1], NA, d), v[-1], k_sym,
    )  # fmt: skip
    lag = casadi.dot(lam_res, res) + casadi.dot(lam_sep, sep)
    h_flow = casadi.Function("h_flow", [v, k_sym, lam_res, lam_sep], [casadi.hessian(lag, v)[0]])
    index, scale, V = _interval_variables(structure, d, z, flow=True)
    lam_r = casadi.reshape(lam_g[blocks["flow_collocation"]], n_res, K)
    lam_s = casadi.reshape(lam_g[blocks["separation"]], n_sep, K)
    H = h_flow.map(K)(V, ps["separation_ratio"], lam_r, lam_s)
    return _scatter(H, h_flow.sparsity_out(0), index, scale)


def _acceleration_hessian(
    structure: Structure,
    d: int,
    blocks: dict[str, slice],
    accel_fn: casadi.Function,
    z: casadi.SX,
    ps: dict[str, casadi.SX],
    lam_g: casadi.SX,
) -> _Entries:
    """The acceleration margins of each interval, on v = (x0, vec(xc), h)."""
    K = structure.n_intervals
    nv = NX * (d + 1) + 1
    v = casadi.SX.sym("v", nv)
    a_sym = casadi.SX.sym("a_max")
    n_acc = accel_fn.size1_out(0)
    lam_acc = casadi.SX.sym("lam_acc", n_acc)
    push = accel_fn(v[:NX], casadi.reshape(v[NX:-1], NX, d), v[-1], a_sym)
    h_acc = casadi.Function(
        "h_acceleration", [v, a_sym, lam_acc], [casadi.hessian(casadi.dot(lam_acc, push), v)[0]]
    )
    index, scale, V = _interval_variables(structure, d, z)
    lam = casadi.reshape(lam_g[blocks["acceleration"]], n_acc, K)
    H = h_acc.map(K)(V, ps["max_acceleration"], lam)
    return _scatter(H, h_acc.sparsity_out(0), index, scale)


def _assemble_triu(entries: list[_Entries], n_z: int) -> casadi.SX:
    """The upper triangle from its entries, duplicates summed by one sparse product."""
    rows, cols, weights, values = zip(*entries, strict=True)
    # Sum the duplicates: CasADi orders nonzeros by column, then row.
    row, col, weight = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    keys, inverse = np.unique(col * n_z + row, return_inverse=True)
    agg = casadi.DM.triplet(inverse.tolist(), list(range(row.size)), casadi.DM(weight),
                            keys.size, row.size)  # fmt: skip
    nz = casadi.mtimes(agg, casadi.vertcat(*values))
    pattern = casadi.Sparsity.triplet(n_z, n_z, (keys % n_z).tolist(), (keys // n_z).tolist())
    return casadi.SX(pattern, nz)


def _lagrangian_hessian(
    structure: Structure,
    colloc: Collocation,
    blocks: dict[str, slice],
    interval: casadi.Function,
    *,
    symbolic_margins_fn: casadi.Function,
    goal_fn: casadi.Function,
    limit_fn: casadi.Function,
    flow_fn: casadi.Function | None,
    accel_fn: casadi.Function | None,
    nodes_z: list[int],
    node_phase: list[int],
    n_z: int,
    n_p: int,
    n_g: int,
) -> casadi.Function:
    """The upper triangle of the Hessian of the Lagrangian, assembled block by block.

    Letting ``nlpsol`` differentiate the whole expanded NLP twice is most of a cold
    build. The Lagrangian sigma f + lam^T g is a sum of small terms -- one per
    collocation interval (energy, regulariser, collocation residuals, midway density
    products), one per containment node, the density products at the nodes and the
    goal; continuity, duration and time are linear -- so the Hessian of each kind of
    term is taken once on its few variables (SX), mapped over the intervals or nodes,
    and its entries scattered into z (h = tau_phase / n_phase scales the h entries),
    duplicates summed by one sparse product.
    """
    d = colloc.degree
    z = casadi.SX.sym("x", n_z)
    p = casadi.SX.sym("p", n_p)
    lam_f = casadi.SX.sym("lam_f")
    lam_g = casadi.SX.sym("lam_g", n_g)
    ps = parameter_layout(structure).symbols(p)
    entries = [
        _interval_hessian(structure, d, blocks, interval, z, ps, lam_f, lam_g),
        _containment_hessian(
            structure, blocks, symbolic_margins_fn, nodes_z, node_phase, z, ps, lam_g
        ),
    ]
    limits = blocks.get("limits")
    if limits is not None:
        entries.append(_limits_hessian(structure, d, limits, limit_fn, z, ps, lam_g))
    if flow_fn is not None:
        entries.append(_flow_hessian(structure, d, blocks, flow_fn, z, ps, lam_g))
    if accel_fn is not None:
        entries.append(_acceleration_hessian(structure, d, blocks, accel_fn, z, ps, lam_g))
    # Density products at the nodes: d^2 (s1 s2) / ds1 ds2 = 1.
    area = blocks.get("area")
    if area is not None:
        starts = _later_node_starts(structure, d)
        values = lam_g[area.start : area.start + starts.size] * ps["area_scale"]
        entries.append((starts + INDEX["s1"], starts + INDEX["s2"], np.ones(starts.size), values))
    # Goal (a few entries of the final node).
    goal_rows = [blocks[name] for name in ("goal", "goal_inequality") if name in blocks]
    if goal_rows:
        lam_goal = casadi.vertcat(*(lam_g[b] for b in goal_rows))
        Hg = casadi.triu(casadi.hessian(casadi.dot(lam_goal, goal_fn(z, p)), z)[0])
        gr, gc = (np.asarray(t, dtype=int) for t in Hg.sparsity().get_triplet())
        entries.append((gr, gc, np.ones(gr.size), Hg.nz[:]))
    return casadi.Function(
        "nlp_hess_l", [z, p, lam_f, lam_g], [_assemble_triu(entries, n_z)],
        ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
    )  # fmt: skip


#: The modules whose source defines the NLP (paths from the folder holding both packages):
#: a saved solver is keyed by their text.
_NLP_SOURCES = (
    "planner/transcription.py",
    "planner/nlp_layout.py",
    "planner/collocation.py",
    "planner/containment.py",
    "planner/energy.py",
    "controller/region_geometry.py",
    "controller/speed_bound.py",
    "controller/laws.py",
    "planner/separation.py",
    "controller/affine_flow.py",
)


def cache_dir() -> Path:
    """Folder of saved solvers: ``$SWARMPLAN_CACHE_DIR``, else ``$XDG_CACHE_HOME/swarmplan``
    (``~/.cache/swarmplan`` when XDG_CACHE_HOME is unset)."""
    explicit = os.environ.get("SWARMPLAN_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "swarmplan"


def _disk_path(tr: Transcription, warm: bool, tolerance: float) -> Path:
    """Where the solver of this structure, IPOPT settings and code version is saved."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent
    for name in _NLP_SOURCES:
        digest.update((root / name).read_bytes())
    key = (tr.structure, tr.options_key, warm, tolerance, casadi.__version__)
    digest.update(repr(key).encode())
    return cache_dir() / f"nlp-{casadi.__version__}-{digest.hexdigest()[:24]}.casadi"


def _load_solver(path: Path | None, n_z: int, n_g: int, n_p: int) -> Any:
    """A saved solver of the right shape, or None (missing, stale or corrupt file)."""
    if path is None or not path.is_file():
        return None
    try:
        solver = casadi.Function.load(str(path))
        shapes = (solver.size1_in("x0"), solver.size1_in("p"), solver.size1_out("g"))
    except Exception:  # a corrupt or foreign file is never fatal: rebuild
        return None
    return solver if shapes == (n_z, n_p, n_g) else None


def _save_solver(solver: Any, path: Path | None) -> None:
    """Save atomically (temporary file + os.replace), so concurrent runs never read a
    half-written file; failing to save (read-only cache) is not an error."""
    if path is None:
        return
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".tmp", dir=path.parent)
        os.close(fd)
        solver.save(tmp)
        os.replace(tmp, path)
        tmp = None
    except Exception:
        pass
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _options_key(options: PlannerOptions) -> tuple:
    return (
        options.max_iterations,
        options.tolerance,
        options.print_level,
        options.linear_solver,
        options.mu_strategy,
        options.time_limit,
    )


_CACHE: OrderedDict[tuple, Transcription] = OrderedDict()
_CACHE_SIZE = 16


def get_transcription(structure: Structure, options: PlannerOptions) -> tuple[Transcription, bool]:
    """A built transcription for the structure, from the cache when possible.

    Returns
    -------
    transcription : Transcription
    cache_hit : bool
        True when it was reused (``options.cache`` and built before).
    """
    key = (structure, _options_key(options))
    if options.cache and key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key], True
    tr = _build(structure, options)
    if options.cache:
        _CACHE[key] = tr
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return tr, False


def clear_cache() -> None:
    """Forget every cached solver (for tests and benchmarks)."""
    _CACHE.clear()
