"""The simulation experiments of [BK04] Section VII, reproduced with :func:`controller.simulate`.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5):865-875, 2004.

- Fig. 2 (:func:`fig2_experiment`): N = 100 normally distributed robots pass a tunnel
  controlled through the 0.99 concentration ellipse (22): gather with (42), pass with
  (43) along mu_x^d(t) = (1 - t) 3 + 50 t, spread with (42) to s1^d = s2^d = 20.
- Fig. 3 (:func:`fig3_experiment`): the same task for N = 10 robots through the
  spanning rectangle (21), with s^d = (11.1111, 0.36) (sides 20 and 3.6).
- Fig. 4 (:func:`fig4_experiment`): N = 30 robots on three concentric circles expand
  under law (53) with s' = k_s (s^d - s), k_s = 2, s^d = 400, the centroid fixed.

Each function returns a frozen dataclass with the data (times, abstract states, every
robot at every step, the counts the paper talks about); ``plot_*`` draw the figures in
the style of the paper (snapshots of robots and region, one row per sub-task).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.abstraction import abstract_state, abstract_state_3d
from controller.laws import Gains, robot_velocities_3d
from controller.regions import Region, RegionKind, region_of
from controller.simulator import Simulation, simulate, stabilizing_policy
from controller.state import INDEX, STATE_DIM, nearest_description

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = [
    "PAPER_TUNNEL",
    "ExpansionExperiment",
    "Tunnel",
    "TunnelExperiment",
    "fig2_experiment",
    "fig3_experiment",
    "fig4_experiment",
    "plot_expansion_experiment",
    "plot_tunnel_experiment",
    "run_tunnel_experiment",
]

#: Names of the three sub-tasks of [BK04] Section VII-A, in order.
PHASES: tuple[str, ...] = ("gather", "pass", "spread")


@dataclass(frozen=True)
class Tunnel:
    """A straight horizontal tunnel between two walls, as drawn in [BK04] Figs. 2, 3.

    The free channel is x_min <= x <= x_max, |y - y_center| < half_width; the walls are
    the rest of the strip x_min <= x <= x_max (drawn ``wall_thickness`` thick).

    Attributes
    ----------
    x_min, x_max : float
        Entrance and exit of the tunnel, length units.
    y_center : float
        Axis of the tunnel, length units.
    half_width : float
        Half of the free width, length units, > 0.
    wall_thickness : float
        Thickness of each wall as drawn, length units, > 0.
    """

    x_min: float = 14.0
    x_max: float = 34.0
    y_center: float = 23.0
    half_width: float = 2.5
    wall_thickness: float = 6.0

    def __post_init__(self) -> None:
        values = (self.x_min, self.x_max, self.y_center, self.half_width, self.wall_thickness)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"tunnel: expected finite numbers, got {values}")
        if not self.x_max > self.x_min:
            raise ValueError(f"tunnel.x_max: expected > x_min = {self.x_min}, got {self.x_max}")
        for name in ("half_width", "wall_thickness"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"tunnel.{name}: expected a length > 0, got {getattr(self, name)}")

    def walls(self) -> tuple[tuple[float, float, float, float], ...]:
        """The two walls as boxes (xmin, ymin, xmax, ymax): lower, then upper."""
        low = self.y_center - self.half_width
        high = self.y_center + self.half_width
        return (
            (self.x_min, low - self.wall_thickness, self.x_max, low),
            (self.x_min, high, self.x_max, high + self.wall_thickness),
        )

    def in_walls(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Which points are in a wall (the strip of the tunnel outside its free channel).

        Parameters
        ----------
        points : array_like, shape (..., 2)
            Positions, length units.

        Returns
        -------
        ndarray of bool, shape (...)
            True where x_min <= x <= x_max and |y - y_center| >= half_width. Walls
            count as unbounded in y, so a robot beyond the drawn thickness is caught too.
        """
        p = np.asarray(points, dtype=float)
        x, y = p[..., 0], p[..., 1]
        in_strip = (x >= self.x_min) & (x <= self.x_max)
        return in_strip & (np.abs(y - self.y_center) >= self.half_width)


#: The tunnel of [BK04] Section VII-A: walls above and below y = 23 +- 2.5 for x in [14, 34].
#: The paper gives mu^d = [3, 23] with semi-axis 10 along x (so the gathered group ends
#: at x = 13, in front of the entrance) and the exit at mu_x = 50.
PAPER_TUNNEL = Tunnel()


@dataclass(frozen=True)
class TunnelExperiment:
    """The data of a tunnel-passing run, [BK04] Section VII-A (Figs. 2, 3).

    Attributes
    ----------
    name : str
        ``"fig2"`` or ``"fig3"``.
    region : {"ellipse", "rectangle"}
        The region controlled: concentration ellipse (22) or spanning rectangle (21).
    n_robots : int
        N.
    probability : float
        p of the concentration ellipse (reported also for the rectangle, unused there).
    seed : int
        Seed of the initial positions.
    tunnel : Tunnel
    gains : Gains
        K_mu, k_theta, k_s1, k_s2 of (42), (43).
    dt : float
        Observer period and integration step, seconds.
    phase_bounds : ndarray, shape (4,)
        Start of gather, pass, spread and the end time, seconds.
    goals : ndarray, shape (3, 5)
        The abstract state each sub-task drives the group to (pass: its end point).
    times : ndarray, shape (m,)
        Observation times, seconds, over the whole run.
    states : ndarray, shape (m, 5)
        phi(q(t)) measured by the observer, (15), (28), (29) (theta in (-pi/2, pi/2]).
    phase_of : ndarray of int, shape (m,)
        Sub-task of each observation (0 gather, 1 pass, 2 spread); a boundary time
        belongs to the sub-task that ends there.
    positions : ndarray, shape (m, N, 2)
        Every robot at every observation.
    snapshots : ndarray of int, shape (3, 4)
        Indices into ``times`` of the four snapshots of each sub-task (row of the figure).
    outside_end : tuple of int
        Robots outside the region of the measured state at the end of each sub-task.
    outside_max : int
        Largest number of robots outside the region of the measured state, over all
        observations (0 is the promise (21) for the rectangle).
    wall_hits_pass : int
        (robot, observation) pairs inside a wall during the pass.
    wall_hits_total : int
        The same over the whole run.
    pass_shape_drift : float
        Largest change of (theta, s1, s2) during the pass from their value at its start
        (the decoupling of Section IV-B: only mu is commanded).
    final_errors : ndarray, shape (3, 5)
        Measured state minus goal at the end of each sub-task (theta modulo the symmetry).
    max_speed : float
        Largest robot speed commanded, length units per second.
    wall_time : float
        Seconds spent simulating.
    """

    name: str
    region: RegionKind
    n_robots: int
    probability: float
    seed: int
    tunnel: Tunnel
    gains: Gains
    dt: float
    phase_bounds: NDArray[np.float64]
    goals: NDArray[np.float64]
    times: NDArray[np.float64]
    states: NDArray[np.float64]
    phase_of: NDArray[np.int64]
    positions: NDArray[np.float64]
    snapshots: NDArray[np.int64]
    outside_end: tuple[int, int, int]
    outside_max: int
    wall_hits_pass: int
    wall_hits_total: int
    pass_shape_drift: float
    final_errors: NDArray[np.float64]
    max_speed: float
    wall_time: float

    def __post_init__(self) -> None:
        m = self.times.shape[0]
        if self.states.shape != (m, STATE_DIM):
            raise ValueError(f"states: expected shape ({m}, 5), got {self.states.shape}")
        if self.positions.shape != (m, self.n_robots, 2):
            raise ValueError(
                f"positions: expected shape ({m}, {self.n_robots}, 2), got {self.positions.shape}"
            )
        if self.snapshots.shape != (len(PHASES), 4):
            raise ValueError(f"snapshots: expected shape (3, 4), got {self.snapshots.shape}")

    def region_at(self, index: int) -> Region:
        """The group region of the measured state at observation ``index`` (a Region).

        Parameters
        ----------
        index : int
            Row of ``times``.

        Returns
        -------
        Region
        """
        return region_of(self.states[index], self.region, n=self.n_robots, p=self.probability)

    def summary(self) -> str:
        """One line with the key numbers of the run."""
        kind = (
            f"ellipse p = {self.probability:g}"
            if self.region == "ellipse"
            else "spanning rectangle"
        )
        h = self.region_at(int(self.snapshots[0, -1])).half_axes
        size = (
            f"semi-axes {h[0]:.3f} x {h[1]:.3f}"
            if self.region == "ellipse"
            else (f"sides {2 * h[0]:.3f} x {2 * h[1]:.3f}")
        )
        err = float(np.abs(self.final_errors).max())
        return (
            f"N = {self.n_robots}, {kind}: gathered {size}; robots outside the region at the "
            f"end of gather/pass/spread {'/'.join(map(str, self.outside_end))} (max "
            f"{self.outside_max}); wall hits {self.wall_hits_total}; shape drift in the pass "
            f"{self.pass_shape_drift:.1e}; largest final error {err:.1e}"
        )


def _outside_count(region: RegionKind, a: NDArray, q: NDArray, p: float) -> int:
    return int(np.count_nonzero(~region_of(a, region, n=q.shape[0], p=p).contains(q)))


def _step_indices(times: NDArray, instants: ArrayLike) -> NDArray[np.int64]:
    return np.array([int(np.argmin(np.abs(times - t))) for t in np.atleast_1d(instants)])


def run_tunnel_experiment(
    q0: ArrayLike,
    region: RegionKind,
    *,
    name: str,
    gather_s: tuple[float, float],
    probability: float = 0.99,
    seed: int = 0,
    gather_mu: tuple[float, float] = (3.0, 23.0),
    exit_mu_x: float = 50.0,
    spread_s: float = 20.0,
    gains: Gains | None = None,
    durations: tuple[float, float, float] = (6.0, 1.0, 6.0),
    dt: float = 0.01,
    tunnel: Tunnel = PAPER_TUNNEL,
    snapshot_fractions: tuple[tuple[float, ...], ...] = (
        (0.0, 0.08, 0.25, 1.0),
        (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0),
        (0.0, 0.05, 0.15, 1.0),
    ),
) -> TunnelExperiment:
    """Drive a group through the tunnel in the three sub-tasks of [BK04] Section VII-A.

    1. gather: the stabilising controller (42) to mu^d = ``gather_mu``, theta^d = 0,
       s^d = ``gather_s``;
    2. pass: (43) with mu_x^d(t) = (1 - t) mu_x(start) + t ``exit_mu_x`` over the
       pass duration (the paper: 3 -> 50 in 1 s), and mu_y' = theta' = s1' = s2' = 0 as
       in the paper ("we only have to control mu_x");
    3. spread: (42) on the shape only, s1^d = s2^d = ``spread_s``, with mu' = theta' = 0.

    Law (41) moves every robot; :func:`controller.simulate` moves the group by one
    affine map per observer step of ``dt`` (Remark 6), the command held over the step.

    Parameters
    ----------
    q0 : array_like, shape (N, 2)
        Initial robot positions.
    region : {"ellipse", "rectangle"}
        The region whose counts are reported: concentration ellipse (22) with
        ``probability``, or spanning rectangle (21).
    name : str
        Label of the experiment (``"fig2"``, ``"fig3"``).
    gather_s : tuple of float
        (s1^d, s2^d) of the gathered shape, length units squared.
    probability : float
        p of the concentration ellipse.
    seed : int
        Seed that produced ``q0``, recorded for the report.
    gather_mu : tuple of float
        Centroid in front of the tunnel, length units.
    exit_mu_x : float
        mu_x at the end of the pass, length units.
    spread_s : float
        s1^d = s2^d of the spread, length units squared.
    gains : Gains, optional
        Gains of (42), (43); the paper's K_mu = 2 I, k_theta = k_s1 = k_s2 = 2 by default.
    durations : tuple of float
        Seconds of gather, pass and spread. The paper gives 1 s for the pass and says
        "until converged" for the others: 6 s with k = 2 leaves errors of e^-12.
    dt : float
        Observer period and step, seconds.
    tunnel : Tunnel
        Walls for the wall-hit counts and the drawing.
    snapshot_fractions : tuple of tuple of float
        For each sub-task, four instants as fractions of its duration.

    Returns
    -------
    TunnelExperiment
    """
    q0 = np.asarray(q0, dtype=float)
    n = q0.shape[0]
    gains = Gains() if gains is None else gains
    if len(durations) != 3 or not all(math.isfinite(d) and d > 0 for d in durations):
        raise ValueError(f"durations: expected three durations > 0 s, got {durations!r}")
    if len(snapshot_fractions) != 3 or any(len(f) != 4 for f in snapshot_fractions):
        raise ValueError(
            f"snapshot_fractions: expected three rows of four fractions, got {snapshot_fractions!r}"
        )
    t_gather, t_pass, t_spread = (float(d) for d in durations)

    # 1) gather: (42) toward the shape that fits the tunnel ([BK04] Section VII-A1).
    goal_gather = np.array([gather_mu[0], gather_mu[1], 0.0, gather_s[0], gather_s[1]])
    runs: list[Simulation] = [simulate(q0, stabilizing_policy(goal_gather, gains), t_gather, dt=dt)]

    # 2) pass: (43) on mu_x only, mu_x^d(t) = (1 - t/T) x0 + (t/T) x1.
    start = runs[0].final_positions
    a_start = nearest_description(abstract_state(start), goal_gather)
    x0, x1 = float(a_start[0]), float(exit_mu_x)
    k_x = float(gains.K[0, 0])

    def pass_policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
        described = nearest_description(a, a_start)
        mu_x_d = (1.0 - t / t_pass) * x0 + (t / t_pass) * x1
        a_dot = np.zeros(STATE_DIM)
        # [BK04] (43): mu_x' = k (mu_x^d(t) - mu_x) + mu_x^d'(t); mu_y' = theta' = s' = 0.
        a_dot[INDEX["mu_x"]] = k_x * (mu_x_d - described[INDEX["mu_x"]]) + (x1 - x0) / t_pass
        return described, a_dot

    runs.append(simulate(start, pass_policy, t_pass, dt=dt))

    # 3) spread: (42) on the shape with the pose held, s1^d = s2^d.
    start = runs[1].final_positions
    a_end_pass = nearest_description(abstract_state(start), a_start)
    goal_spread = a_end_pass.copy()
    goal_spread[3:] = spread_s
    k_s = np.array([gains.k_s1, gains.k_s2])

    def spread_policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
        # A circle has no orientation (Remark 5): describe a nearest the held pose.
        described = nearest_description(a, goal_spread)
        a_dot = np.zeros(STATE_DIM)
        # [BK04] (42) with mu' = 0, theta' = 0: s_k' = k_sk (s_k^d - s_k).
        a_dot[3:] = k_s * (spread_s - described[3:])
        return described, a_dot

    runs.append(simulate(start, spread_policy, t_spread, dt=dt))

    # Stitch the runs: each starts where the previous ended (drop the repeated row).
    offsets = np.cumsum([0.0, t_gather, t_pass])
    times, states, positions, phase_of = [], [], [], []
    for k, run in enumerate(runs):
        first = 0 if k == 0 else 1
        times.append(run.times[first:] + offsets[k])
        states.append(run.exact[first:])
        positions.append(run.positions[first:])
        phase_of.append(np.full(run.times.size - first, k))
    times_a = np.concatenate(times)
    states_a = np.concatenate(states)
    positions_a = np.concatenate(positions)
    phase_a = np.concatenate(phase_of)
    bounds = np.array([0.0, t_gather, t_gather + t_pass, t_gather + t_pass + t_spread])
    goal_pass = a_start.copy()
    goal_pass[0] = x1
    goals = np.vstack([goal_gather, goal_pass, goal_spread])

    ends = _step_indices(times_a, bounds[1:])
    outside_end = tuple(
        _outside_count(region, states_a[i], positions_a[i], probability) for i in ends
    )
    outside_max = max(
        _outside_count(region, a, q, probability)
        for a, q in zip(states_a, positions_a, strict=True)
    )
    hits = tunnel.in_walls(positions_a)  # (m, N)
    in_pass = phase_a == 1
    i_pass0 = int(ends[0])
    reference = nearest_description(states_a[i_pass0], goal_gather)
    drift = max(
        float(np.abs(nearest_description(a, reference)[2:] - reference[2:]).max())
        for a in states_a[i_pass0 : int(ends[1]) + 1]
    )
    errors = np.vstack(
        [nearest_description(states_a[i], goals[k]) - goals[k] for k, i in enumerate(ends)]
    )
    # Remark 5: at s1 = s2 the orientation is meaningless; report no theta error there.
    if abs(goals[2, 3] - goals[2, 4]) <= 1e-12 * (goals[2, 3] + goals[2, 4]):
        errors[2, INDEX["theta"]] = 0.0
    snaps = np.vstack(
        [
            _step_indices(times_a, bounds[k] + np.asarray(f) * (bounds[k + 1] - bounds[k]))
            for k, f in enumerate(snapshot_fractions)
        ]
    )
    return TunnelExperiment(
        name=name,
        region=region,
        n_robots=n,
        probability=float(probability),
        seed=int(seed),
        tunnel=tunnel,
        gains=gains,
        dt=float(dt),
        phase_bounds=bounds,
        goals=goals,
        times=times_a,
        states=states_a,
        phase_of=phase_a,
        positions=positions_a,
        snapshots=snaps,
        outside_end=outside_end,  # type: ignore[arg-type]
        outside_max=int(outside_max),
        wall_hits_pass=int(np.count_nonzero(hits[in_pass])),
        wall_hits_total=int(np.count_nonzero(hits)),
        pass_shape_drift=drift,
        final_errors=errors,
        max_speed=max(run.max_speed for run in runs),
        wall_time=sum(run.wall_time for run in runs),
    )


def _normal_robots(n: int, seed: int) -> NDArray[np.float64]:
    # Initial distribution of [BK04] Fig. 2 (our choice: the paper gives no numbers).
    rng = np.random.default_rng(seed)
    return rng.multivariate_normal([-5.0, 12.0], [[16.0, 4.0], [4.0, 9.0]], size=n)


def fig2_experiment(seed: int = 2004, *, n: int = 100, dt: float = 0.01) -> TunnelExperiment:
    """[BK04] Fig. 2: N = 100 normal robots through the tunnel with the 0.99 ellipse (22).

    The gathered shape s^d = (10.8574, 0.3518) has semi-axes sqrt(c s^d) = 10 and 1.8
    with c(0.99) = 9.2103; gains K_mu = 2 I, k_theta = k_s = 2 ([BK04] Section VII-A1).

    Parameters
    ----------
    seed : int
        Seed of the initial positions, normal with mean [-5, 12] and covariance
        [[16, 4], [4, 9]].
    n : int
        Number of robots.
    dt : float
        Step, seconds.

    Returns
    -------
    TunnelExperiment
    """
    return run_tunnel_experiment(
        _normal_robots(n, seed),
        "ellipse",
        name="fig2",
        gather_s=(10.8574, 0.3518),
        probability=0.99,
        seed=seed,
        dt=dt,
    )


def fig3_experiment(seed: int = 2004, *, n: int = 10, dt: float = 0.01) -> TunnelExperiment:
    """[BK04] Fig. 3: N = 10 robots through the tunnel with the spanning rectangle (21).

    s^d = (11.1111, 0.36) gives sides 2 sqrt((N - 1) s^d) = 20 and 3.6 ([BK04] Section
    VII-A2); the other parameters are those of Fig. 2.

    Parameters
    ----------
    seed : int
        Seed of the initial positions (the distribution of Fig. 2; any would do).
    n : int
        Number of robots.
    dt : float
        Step, seconds.

    Returns
    -------
    TunnelExperiment
    """
    return run_tunnel_experiment(
        _normal_robots(n, seed),
        "rectangle",
        name="fig3",
        gather_s=(11.1111, 0.36),
        seed=seed,
        dt=dt,
    )


@dataclass(frozen=True)
class ExpansionExperiment:
    """The data of the expansion of [BK04] Fig. 4 under law (53).

    Attributes
    ----------
    radii : tuple of float
        Radii of the three initial circles, length units.
    per_circle : int
        Robots on each circle.
    s_goal : float
        s^d of (53), length units squared.
    k_s : float
        Gain of s' = k_s (s^d - s), 1/s.
    times : ndarray, shape (m,)
        Observation times, seconds.
    states : ndarray, shape (m, 3)
        (mu_x, mu_y, s) of (50) at each observation.
    positions : ndarray, shape (m, N, 2)
        Every robot at every observation.
    snapshots : ndarray of int, shape (4,)
        Indices into ``times`` of the four snapshots.
    direction_error : float
        Largest angle, radians, between q_i(t) - mu(t) and q_i(0) - mu(0) (orientation).
    parallel_error : float
        Largest angle, radians, between q_i(t) - q_j(t) and q_i(0) - q_j(0) (parallelism).
    ratio_error : float
        Largest relative deviation of |q_i(t) - q_j(t)| / |q_i(0) - q_j(0)| from
        sqrt(s(t)/s(0)) (ratios of lengths, scale factor of Section VI).
    centroid_drift : float
        Largest |mu(t) - mu(0)|, length units.
    wall_time : float
        Seconds spent simulating.
    """

    radii: tuple[float, float, float]
    per_circle: int
    s_goal: float
    k_s: float
    times: NDArray[np.float64]
    states: NDArray[np.float64]
    positions: NDArray[np.float64]
    snapshots: NDArray[np.int64]
    direction_error: float
    parallel_error: float
    ratio_error: float
    centroid_drift: float
    wall_time: float

    def __post_init__(self) -> None:
        m = self.times.shape[0]
        if self.states.shape != (m, 3):
            raise ValueError(f"states: expected shape ({m}, 3), got {self.states.shape}")
        if self.positions.shape[:1] != (m,) or self.positions.shape[2:] != (2,):
            raise ValueError(f"positions: expected shape ({m}, N, 2), got {self.positions.shape}")

    def summary(self) -> str:
        """One line with the key numbers of the run."""
        n = self.positions.shape[1]
        return (
            f"N = {n}, law (53): s {self.states[0, 2]:.2f} -> {self.states[-1, 2]:.2f} "
            f"(s^d = {self.s_goal:g}); orientation error {self.direction_error:.1e} rad, "
            f"parallelism {self.parallel_error:.1e} rad, length ratios {self.ratio_error:.1e}, "
            f"centroid drift {self.centroid_drift:.1e}"
        )


def _angle_between(u: NDArray, v: NDArray) -> NDArray:
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = np.einsum("...i,...i->...", u, v)
    return np.abs(np.arctan2(cross, dot))


def fig4_experiment(
    *,
    radii: tuple[float, float, float] = (1.0, 2.0, 3.0),
    per_circle: int = 10,
    center: tuple[float, float] = (0.0, 0.0),
    s_goal: float = 400.0,
    k_s: float = 2.0,
    duration: float = 4.0,
    dt: float = 0.001,
    snapshot_fractions: tuple[float, float, float, float] = (0.0, 0.05, 0.15, 1.0),
) -> ExpansionExperiment:
    """[BK04] Fig. 4: robots on three concentric circles expand under law (53).

    mu' = 0 and s' = k_s (s^d - s) with k_s = 2, s^d = 400 ([BK04] Section VII-B);
    (53) u_i = mu' + (q_i - mu) s'/(2 s) keeps orientation, parallelism, angles and
    ratios of lengths, and scales distances by sqrt(s(t)/s(0)) (Section VI).

    Parameters
    ----------
    radii : tuple of float
        Radii of the three circles, length units (a circle k is turned by k pi/20 so
        that a rotation of the figure would show).
    per_circle : int
        Robots per circle (N = 3 per_circle = 30 in the paper).
    center : tuple of float
        Common centre, length units.
    s_goal : float
        s^d, length units squared.
    k_s : float
        Gain, 1/s.
    duration : float
        Seconds simulated.
    dt : float
        Step, seconds. At s(0) = 4.8 the relative rate s'/s is 160 per second and the
        observer holds the command over each step: 1 ms keeps s within about 1 of the
        continuous solution 400 - (400 - s(0)) e^(-2 t).
    snapshot_fractions : tuple of float
        Four instants as fractions of ``duration``.

    Returns
    -------
    ExpansionExperiment
    """
    angles = 2.0 * np.pi * np.arange(per_circle) / per_circle
    q0 = np.vstack(
        [
            np.asarray(center)
            + r
            * np.column_stack([np.cos(angles + k * np.pi / 20), np.sin(angles + k * np.pi / 20)])
            for k, r in enumerate(radii)
        ]
    )

    def policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
        # [BK04] Section VII-B: mu' = 0, s' = k_s (s^d - s).
        return a, np.array([0.0, 0.0, k_s * (s_goal - a[2])])

    run = simulate(q0, policy, duration, dt=dt, observe=abstract_state_3d, law=robot_velocities_3d)
    positions = run.positions
    states = run.exact
    d0 = q0 - states[0, :2]
    dt_ = positions - states[:, None, :2]
    direction_error = float(_angle_between(dt_, d0[None]).max())
    i, j = np.triu_indices(q0.shape[0], k=1)
    pair0 = q0[i] - q0[j]
    pair = positions[:, i] - positions[:, j]
    parallel_error = float(_angle_between(pair, pair0[None]).max())
    factor = np.sqrt(states[:, 2] / states[0, 2])[:, None]
    ratio = np.linalg.norm(pair, axis=-1) / np.linalg.norm(pair0, axis=-1)[None]
    ratio_error = float(np.abs(ratio / factor - 1.0).max())
    drift = float(np.linalg.norm(states[:, :2] - states[0, :2], axis=1).max())
    snaps = _step_indices(run.times, np.asarray(snapshot_fractions) * duration)
    return ExpansionExperiment(
        radii=tuple(float(r) for r in radii),  # type: ignore[arg-type]
        per_circle=int(per_circle),
        s_goal=float(s_goal),
        k_s=float(k_s),
        times=run.times,
        states=states,
        positions=positions,
        snapshots=snaps,
        direction_error=direction_error,
        parallel_error=parallel_error,
        ratio_error=ratio_error,
        centroid_drift=drift,
        wall_time=run.wall_time,
    )


# ----------------------------------------------------------------------------- figures


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _draw_tunnel(ax: Axes, tunnel: Tunnel) -> None:
    from matplotlib.patches import Rectangle

    for x0, y0, x1, y1 in tunnel.walls():
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.55", edgecolor="0.2", lw=0.6)
        )


def plot_tunnel_experiment(experiment: TunnelExperiment, path: str | Path) -> Path:
    """Draw Fig. 2 or 3 of [BK04]: three rows (gather, pass, spread) of four snapshots.

    Each panel shows the tunnel walls, the robots and the region of the measured
    state (solid), with the goal region of the sub-task dashed in the last panel.

    Parameters
    ----------
    experiment : TunnelExperiment
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
        The file written.
    """
    e = experiment
    # One window for all panels: every robot, every drawn region, the tunnel.
    rings = [e.region_at(int(k)).boundary(128) for k in e.snapshots.ravel()]
    rings += [region_of(g, e.region, n=e.n_robots, p=e.probability).boundary(128) for g in e.goals]
    walls = np.array(e.tunnel.walls())
    points = np.vstack([e.positions[e.snapshots.ravel()].reshape(-1, 2), *rings])
    pad = 2.0
    xlim = (
        min(points[:, 0].min(), walls[:, 0].min()) - pad,
        max(points[:, 0].max(), walls[:, 2].max()) + pad,
    )
    ylim = (
        min(points[:, 1].min(), walls[:, 1].min()) - pad,
        max(points[:, 1].max(), walls[:, 3].max()) + pad,
    )
    panel_w = 3.4
    panel_h = panel_w * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    fig = _new_figure(4 * panel_w + 0.8, 3 * (panel_h + 0.45) + 0.6)
    axes = fig.subplots(3, 4, sharex=True, sharey=True)
    color = "tab:blue"
    for row, phase in enumerate(PHASES):
        for col in range(4):
            ax = axes[row, col]
            k = int(e.snapshots[row, col])
            _draw_tunnel(ax, e.tunnel)
            region = e.region_at(k)
            ring = np.vstack([region.boundary(128), region.boundary(128)[:1]])
            ax.plot(ring[:, 0], ring[:, 1], color=color, lw=1.2)
            q = e.positions[k]
            outside = ~region.contains(q)
            ax.plot(q[~outside, 0], q[~outside, 1], ".", color="k", ms=3.0)
            if outside.any():
                ax.plot(q[outside, 0], q[outside, 1], "x", color="tab:red", ms=4.0, mew=1.0)
            if col == 3:
                goal = region_of(e.goals[row], e.region, n=e.n_robots, p=e.probability)
                gring = np.vstack([goal.boundary(128), goal.boundary(128)[:1]])
                ax.plot(gring[:, 0], gring[:, 1], "--", color="tab:orange", lw=0.9)
            ax.set_title(f"{phase}: t = {e.times[k]:.2f} s", fontsize=8)
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
    kind = (
        f"{e.probability:g} concentration ellipse (22)"
        if e.region == "ellipse"
        else "spanning rectangle (21)"
    )
    fig.suptitle(
        f"[BK04] Fig. {e.name[-1]} reproduced: N = {e.n_robots} robots, {kind}; "
        f"robots outside at the end of each row: {', '.join(map(str, e.outside_end))} (red x)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = Path(path)
    fig.savefig(path)
    return path


def plot_expansion_experiment(experiment: ExpansionExperiment, path: str | Path) -> Path:
    """Draw Fig. 4 of [BK04]: four snapshots of the expansion under law (53).

    The robots of each circle are joined by a polygon, so that the preserved
    orientation and parallelism can be seen; all panels share one window.

    Parameters
    ----------
    experiment : ExpansionExperiment
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
        The file written.
    """
    e = experiment
    n = e.positions.shape[1]
    fig = _new_figure(14.0, 4.0)
    axes = fig.subplots(1, 4, sharex=True, sharey=True)
    colors = ("tab:blue", "tab:orange", "tab:green")
    # One window for all panels, as in the paper: the expansion shows as growth.
    mu0 = e.states[0, :2]
    reach = 1.1 * float(np.abs(e.positions[e.snapshots] - mu0).max())
    for col, ax in enumerate(axes):
        k = int(e.snapshots[col])
        q = e.positions[k]
        mu, s = e.states[k, :2], e.states[k, 2]
        for c in range(len(e.radii)):
            ring = q[c * e.per_circle : (c + 1) * e.per_circle]
            ring = np.vstack([ring, ring[:1]])
            ax.plot(ring[:, 0], ring[:, 1], "-", color=colors[c % 3], lw=0.8)
            ax.plot(ring[:-1, 0], ring[:-1, 1], "o", color=colors[c % 3], ms=3.0)
        ax.plot(*mu, "+", color="k", ms=8)
        ax.set_xlim(mu0[0] - reach, mu0[0] + reach)
        ax.set_ylim(mu0[1] - reach, mu0[1] + reach)
        ax.set_aspect("equal")
        ax.set_title(f"t = {e.times[k]:.2f} s, s = {s:.1f}", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(
        f"[BK04] Fig. 4 reproduced: N = {n} robots on three circles, law (53), "
        f"s' = k_s (s^d - s) with s^d = {e.s_goal:g}, k_s = {e.k_s:g}, centroid fixed (+)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path = Path(path)
    fig.savefig(path)
    return path
