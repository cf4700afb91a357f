"""The tunnel-passing experiments of [BK04] Section VII-A (Figs. 2, 3).

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5):865-875, 2004.

- Fig. 2 (:func:`fig2_experiment`): N = 100 normally distributed robots pass a tunnel
  controlled through the 0.99 concentration ellipse (22): gather with (42), pass with
  (43) along mu_x^d(t) = (1 - t) 3 + 50 t, spread with (42) to s1^d = s2^d = 20.
- Fig. 3 (:func:`fig3_experiment`): the same task for N = 10 robots through the
  spanning rectangle (21), with s^d = (11.1111, 0.36) (sides 20 and 3.6).

Each run returns a :class:`TunnelExperiment` with the data (times, abstract states,
every robot at every step, the counts the paper talks about); the planner's
``paper_figures`` module draws it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller._shapes import require_shape
from controller.abstraction import abstract_state
from controller.laws import Gains
from controller.regions import Region, RegionKind, region_of
from controller.simulator import Simulation, simulate, stabilizing_policy
from controller.state import MU_X, SHAPE, STATE_DIM, THETA, AbstractState, S, nearest_description

__all__ = [
    "PAPER_TUNNEL",
    "PHASES",
    "Tunnel",
    "TunnelExperiment",
    "fig2_experiment",
    "fig3_experiment",
    "run_tunnel_experiment",
    "snapshot_indices",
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
        require_shape("TunnelExperiment", "states", self.states, (m, STATE_DIM))
        require_shape("TunnelExperiment", "positions", self.positions, (m, self.n_robots, 2))
        require_shape("TunnelExperiment", "snapshots", self.snapshots, (len(PHASES), 4))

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


def snapshot_indices(times: NDArray, instants: ArrayLike) -> NDArray[np.int64]:
    """Indices into ``times`` of the observations nearest each of ``instants``.

    Parameters
    ----------
    times : ndarray, shape (m,)
        Observation times, seconds.
    instants : array_like, shape (k,)
        Wanted times, seconds.

    Returns
    -------
    ndarray of int, shape (k,)
    """
    return np.array([int(np.argmin(np.abs(times - t))) for t in np.atleast_1d(instants)])


def _pass_policy(a_start: NDArray, exit_mu_x: float, t_pass: float, k_x: float):
    """(43) on mu_x only, mu_x^d(t) = (1 - t/T) x0 + (t/T) x1, from the gathered state."""
    x0, x1 = float(a_start[MU_X]), float(exit_mu_x)

    def policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
        described = nearest_description(a, a_start)
        mu_x_d = (1.0 - t / t_pass) * x0 + (t / t_pass) * x1
        a_dot = np.zeros(STATE_DIM)
        # [BK04] (43): mu_x' = k (mu_x^d(t) - mu_x) + mu_x^d'(t); mu_y' = theta' = s' = 0.
        a_dot[MU_X] = k_x * (mu_x_d - described[MU_X]) + (x1 - x0) / t_pass
        return described, a_dot

    return policy


def _spread_policy(goal_spread: NDArray, spread_s: float, k_s: NDArray):
    """(42) on the shape only, s1^d = s2^d = ``spread_s``, with the pose held."""

    def policy(t: float, a: NDArray) -> tuple[NDArray, NDArray]:
        # A circle has no orientation (Remark 5): describe a nearest the held pose.
        described = nearest_description(a, goal_spread)
        a_dot = np.zeros(STATE_DIM)
        # [BK04] (42) with mu' = 0, theta' = 0: s_k' = k_sk (s_k^d - s_k).
        a_dot[S] = k_s * (spread_s - described[S])
        return described, a_dot

    return policy


def _run_sub_tasks(
    q0: NDArray,
    goal_gather: NDArray,
    exit_mu_x: float,
    spread_s: float,
    gains: Gains,
    durations: tuple[float, float, float],
    dt: float,
) -> tuple[list[Simulation], NDArray[np.float64]]:
    """Simulate gather, pass and spread, each from where the last ended; (runs, goals)."""
    t_gather, t_pass, t_spread = durations
    # 1) gather: (42) toward the shape that fits the tunnel ([BK04] Section VII-A1).
    runs = [simulate(q0, stabilizing_policy(goal_gather, gains), t_gather, dt=dt)]
    # 2) pass: (43) on mu_x only.
    start = runs[0].final_positions
    a_start = nearest_description(abstract_state(start), goal_gather)
    pass_policy = _pass_policy(a_start, exit_mu_x, t_pass, float(gains.K[0, 0]))
    runs.append(simulate(start, pass_policy, t_pass, dt=dt))
    # 3) spread: (42) on the shape with the pose held, s1^d = s2^d.
    start = runs[1].final_positions
    a_end_pass = AbstractState.from_array(nearest_description(abstract_state(start), a_start))
    goal_spread = dataclasses.replace(a_end_pass, s1=spread_s, s2=spread_s).as_array()
    k_s = np.array([gains.k_s1, gains.k_s2])
    runs.append(simulate(start, _spread_policy(goal_spread, spread_s, k_s), t_spread, dt=dt))
    goal_pass = a_start.copy()
    goal_pass[MU_X] = float(exit_mu_x)
    return runs, np.vstack([goal_gather, goal_pass, goal_spread])


def _stitch(runs: list[Simulation], durations: tuple[float, float, float]):
    """(times, states, positions, phase_of) of the runs end to end (repeated rows dropped)."""
    offsets = np.cumsum([0.0, durations[0], durations[1]])
    times, states, positions, phase_of = [], [], [], []
    for k, run in enumerate(runs):
        first = 0 if k == 0 else 1
        times.append(run.times[first:] + offsets[k])
        states.append(run.exact[first:])
        positions.append(run.positions[first:])
        phase_of.append(np.full(run.times.size - first, k))
    return tuple(np.concatenate(x) for x in (times, states, positions, phase_of))


def _pass_shape_drift(states: NDArray, ends: NDArray, goal_gather: NDArray) -> float:
    """Largest change of (theta, s1, s2) during the pass from its value at the start."""
    i_pass0 = int(ends[0])
    reference = nearest_description(states[i_pass0], goal_gather)
    return max(
        float(np.abs(nearest_description(a, reference)[SHAPE] - reference[SHAPE]).max())
        for a in states[i_pass0 : int(ends[1]) + 1]
    )


def _final_errors(states: NDArray, ends: NDArray, goals: NDArray) -> NDArray[np.float64]:
    """Measured state minus goal at the end of each sub-task, modulo the symmetry of (29)."""
    errors = np.vstack(
        [nearest_description(states[i], goals[k]) - goals[k] for k, i in enumerate(ends)]
    )
    # Remark 5: at s1 = s2 the orientation is meaningless; report no theta error there.
    s1, s2 = goals[2, S]
    if abs(s1 - s2) <= 1e-12 * (s1 + s2):
        errors[2, THETA] = 0.0
    return errors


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
    durations = tuple(float(d) for d in durations)
    goal_gather = AbstractState(
        mu_x=gather_mu[0], mu_y=gather_mu[1], theta=0.0, s1=gather_s[0], s2=gather_s[1]
    ).as_array()
    runs, goals = _run_sub_tasks(q0, goal_gather, exit_mu_x, spread_s, gains, durations, dt)
    times, states, positions, phase_of = _stitch(runs, durations)
    bounds = np.concatenate([[0.0], np.cumsum(durations)])
    ends = snapshot_indices(times, bounds[1:])
    outside_end = tuple(_outside_count(region, states[i], positions[i], probability) for i in ends)
    outside_max = max(
        _outside_count(region, a, q, probability) for a, q in zip(states, positions, strict=True)
    )
    hits = tunnel.in_walls(positions)  # (m, N)
    snaps = np.vstack(
        [
            snapshot_indices(times, bounds[k] + np.asarray(f) * (bounds[k + 1] - bounds[k]))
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
        times=times,
        states=states,
        phase_of=phase_of,
        positions=positions,
        snapshots=snaps,
        outside_end=outside_end,  # type: ignore[arg-type]
        outside_max=int(outside_max),
        wall_hits_pass=int(np.count_nonzero(hits[phase_of == 1])),
        wall_hits_total=int(np.count_nonzero(hits)),
        pass_shape_drift=_pass_shape_drift(states, ends, goal_gather),
        final_errors=_final_errors(states, ends, goals),
        max_speed=max(run.max_speed for run in runs),
        wall_time=sum(run.wall_time for run in runs),
    )


def _normal_robots(n: int, seed: int) -> NDArray[np.float64]:
    # Initial distribution of [BK04] Fig. 2 (our choice: the paper gives no numbers).
    rng = np.random.default_rng(seed)
    return rng.multivariate_normal([-5.0, 12.0], [[16.0, 4.0], [4.0, 9.0]], size=n)


#: The two tunnel runs of [BK04] Section VII-A: region and gathered shape (s1^d, s2^d).
_PAPER_RUNS: dict[str, tuple[RegionKind, tuple[float, float]]] = {
    "fig2": ("ellipse", (10.8574, 0.3518)),
    "fig3": ("rectangle", (11.1111, 0.36)),
}


def _paper_run(name: str, seed: int, n: int, dt: float) -> TunnelExperiment:
    region, gather_s = _PAPER_RUNS[name]
    return run_tunnel_experiment(
        _normal_robots(n, seed), region, name=name, gather_s=gather_s, seed=seed, dt=dt
    )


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
    return _paper_run("fig2", seed, n, dt)


def fig3_experiment(seed: int = 2004, *, n: int = 10, dt: float = 0.01) -> TunnelExperiment:
    """[BK04] Fig. 3: N = 10 robots through the tunnel with the spanning rectangle (21).

    s^d = (11.1111, 0.36) gives sides 2 sqrt((N - 1) s^d) = 20 and 3.6 ([BK04] Section
    VII-A2); the initial distribution, gains and schedule are those of
    :func:`fig2_experiment` (``seed``, ``n`` and ``dt`` mean the same there).

    Returns
    -------
    TunnelExperiment
    """
    return _paper_run("fig3", seed, n, dt)
