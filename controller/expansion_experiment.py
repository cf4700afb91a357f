"""The expansion experiment of [BK04] Section VII-B (Fig. 4) under law (53).

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5):865-875, 2004.

N = 30 robots on three concentric circles expand under law (53) with
s' = k_s (s^d - s), k_s = 2, s^d = 400, the centroid fixed (:func:`fig4_experiment`).
The result, an :class:`ExpansionExperiment`, carries the robots at every step and the
measured deviations from the shape-preserving promise of Section VI; the planner's
``paper_figures`` module draws it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller._shapes import require_shape
from controller.abstraction import abstract_state_centroid_spread
from controller.laws import robot_velocities_centroid_spread
from controller.simulator import simulate
from controller.state import MU, S_3D
from controller.tunnel_experiment import snapshot_indices

__all__ = ["ExpansionExperiment", "fig4_experiment"]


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
        require_shape("ExpansionExperiment", "states", self.states, (m, 3))
        require_shape("ExpansionExperiment", "positions", self.positions, (m, None, 2))

    def summary(self) -> str:
        """One line with the key numbers of the run."""
        n = self.positions.shape[1]
        return (
            f"N = {n}, law (53): s {self.states[0, S_3D]:.2f} -> {self.states[-1, S_3D]:.2f} "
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
        return a, np.array([0.0, 0.0, k_s * (s_goal - a[S_3D])])

    run = simulate(
        q0,
        policy,
        duration,
        dt=dt,
        observe=abstract_state_centroid_spread,
        law=robot_velocities_centroid_spread,
    )
    positions = run.positions
    states = run.exact
    d0 = q0 - states[0, MU]
    dt_ = positions - states[:, None, MU]
    direction_error = float(_angle_between(dt_, d0[None]).max())
    i, j = np.triu_indices(q0.shape[0], k=1)
    pair0 = q0[i] - q0[j]
    pair = positions[:, i] - positions[:, j]
    parallel_error = float(_angle_between(pair, pair0[None]).max())
    factor = np.sqrt(states[:, S_3D] / states[0, S_3D])[:, None]
    ratio = np.linalg.norm(pair, axis=-1) / np.linalg.norm(pair0, axis=-1)[None]
    ratio_error = float(np.abs(ratio / factor - 1.0).max())
    drift = float(np.linalg.norm(states[:, MU] - states[0, MU], axis=1).max())
    snaps = snapshot_indices(run.times, np.asarray(snapshot_fractions) * duration)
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
