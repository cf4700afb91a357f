"""Unicycle robots (v, omega) driven by law (41) of [BK04] through a point ahead of each.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

A unicycle at x_i = (x, y) with heading phi_i moves by x' = v (cos phi, sin phi),
phi' = omega: it cannot move sideways, so law (41) cannot command it directly. The
point p_i = x_i + l (cos phi_i, sin phi_i) at a distance l (the *lookahead*) ahead of
it can move in any direction: with

    [v, omega]^T = [[cos phi, sin phi], [-sin phi / l, cos phi / l]] u_p        (*)

its velocity is p_i' = u_p exactly (the near-identity diffeomorphism, also the map of
the Robotarium's single-integrator-to-unicycle conversion). So the abstraction and
law (41) act on the points p_i, and each body stays within l of its point: a region
grown by r + l holds the bodies of radius r whenever it holds the points.

The limits follow from ||u_p||: |v| <= ||u_p|| and |omega| <= ||u_p|| / l, so a bound
||u_p|| <= min(v_max, omega_max l) (:meth:`Unicycle.point_speed_limit`) guarantees both.

Between two observations the commands (v, omega) are held (zero-order hold, as a robot
receives them); each unicycle then moves along an arc in closed form
(:func:`advance_poses`), exact for any step (no integration error; the commands are
piecewise constant, as on a real robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import validation

__all__ = [
    "SingleIntegrator",
    "Unicycle",
    "advance_poses",
    "unicycle_commands",
]


@dataclass(frozen=True)
class SingleIntegrator:
    """Robots that move as commanded, q_i' = u_i, up to a top speed ([BK04] Section II).

    Attributes
    ----------
    max_speed : float or None
        Saturation of each robot's speed ||u_i||, length units per second, > 0; None
        for none. A faster command keeps its direction and is scaled down to it.
    """

    max_speed: float | None = None

    def __post_init__(self) -> None:
        if self.max_speed is not None:
            validation.positive(self.max_speed, "dynamics.max_speed", "a speed > 0 or None")


@dataclass(frozen=True)
class Unicycle:
    """Unicycle robots controlled through the point ``lookahead`` ahead of each.

    Attributes
    ----------
    lookahead : float
        l > 0, length units: the controlled point is p = x + l (cos phi, sin phi).
    max_speed : float or None
        Top forward speed |v|, length units per second, > 0; None for none. A faster
        command is clipped to it (the wheels saturate).
    max_turn_rate : float or None
        Top turn rate |omega|, radians per second, > 0; None for none; clipped likewise.
    """

    lookahead: float
    max_speed: float | None = None
    max_turn_rate: float | None = None

    def __post_init__(self) -> None:
        validation.positive(self.lookahead, "dynamics.lookahead", "a distance > 0")
        if self.max_speed is not None:
            validation.positive(self.max_speed, "dynamics.max_speed", "a speed > 0 or None")
        if self.max_turn_rate is not None:
            validation.positive(
                self.max_turn_rate, "dynamics.max_turn_rate", "a turn rate > 0 rad/s or None"
            )

    def point_speed_limit(self) -> float | None:
        """The bound on ||u_p|| that keeps |v| <= max_speed and |omega| <= max_turn_rate.

        From (*): |v| <= ||u_p|| and |omega| <= ||u_p|| / l, so ||u_p|| <=
        min(max_speed, max_turn_rate l) guarantees both (None when neither is set).
        """
        bounds = []
        if self.max_speed is not None:
            bounds.append(float(self.max_speed))
        if self.max_turn_rate is not None:
            bounds.append(float(self.max_turn_rate) * float(self.lookahead))
        return min(bounds) if bounds else None

    def control_points(self, poses: ArrayLike) -> NDArray[np.float64]:
        """p_i = x_i + l (cos phi_i, sin phi_i) of poses (x, y, phi), shape (N, 3) -> (N, 2)."""
        poses = np.asarray(poses, dtype=float)
        phi = poses[:, 2]
        out = poses[:, :2].copy()
        out[:, 0] += self.lookahead * np.cos(phi)
        out[:, 1] += self.lookahead * np.sin(phi)
        return out

    def centres(self, points: ArrayLike, headings: ArrayLike) -> NDArray[np.float64]:
        """Body centres x_i = p_i - l (cos phi_i, sin phi_i), shape (N, 2)."""
        points = np.asarray(points, dtype=float)
        headings = np.asarray(headings, dtype=float)
        out = points.copy()
        out[:, 0] -= self.lookahead * np.cos(headings)
        out[:, 1] -= self.lookahead * np.sin(headings)
        return out


def unicycle_commands(
    headings: ArrayLike, ux: ArrayLike, uy: ArrayLike, lookahead: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(v, omega) that move each point p_i = x_i + l (cos phi_i, sin phi_i) at u_p = (ux, uy).

    (*): v = cos phi ux + sin phi uy, omega = (-sin phi ux + cos phi uy) / l; then
    p_i' = v (cos phi, sin phi) + l omega (-sin phi, cos phi) = u_p.

    Parameters
    ----------
    headings, ux, uy : array_like, shape (n,)
        phi_i (radians) and the point velocities, length units per second.
    lookahead : float
        l > 0.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        Forward speed (length units / s) and turn rate (rad / s), unsaturated.
    """
    headings = np.asarray(headings, dtype=float)
    return _commands(np.cos(headings), np.sin(headings), ux, uy, lookahead)


def _commands(c: NDArray, s: NDArray, ux: ArrayLike, uy: ArrayLike, lookahead: float):
    """(*) with c = cos phi and s = sin phi given: (v, omega)."""
    ux, uy = np.asarray(ux, dtype=float), np.asarray(uy, dtype=float)
    v = c * ux + s * uy
    omega = (c * uy - s * ux) / lookahead
    return v, omega


def advance_poses(
    poses: ArrayLike, v: ArrayLike, omega: ArrayLike, h: float | ArrayLike
) -> NDArray:
    """Poses (x, y, phi) after h seconds at constant (v, omega): each unicycle's exact arc.

    The simulator's step (:func:`controller.simulate`) and the reconstruction between
    steps (:class:`controller.UnicycleEnsemble`) both move along these arcs.

    Parameters
    ----------
    poses : array_like, shape (N, 3)
        Centres and headings (radians).
    v, omega : array_like, shape (N,)
        Forward speed and turn rate held over the step.
    h : float or array_like, shape (N,)
        Step, seconds: one for all, or each unicycle's own.

    Returns
    -------
    ndarray, shape (N, 3)
        The new poses (headings not wrapped).
    """
    poses = np.array(poses, dtype=float)
    x, y, phi = (np.ascontiguousarray(poses[:, k]) for k in range(3))
    v, omega = np.asarray(v, dtype=float), np.asarray(omega, dtype=float)
    h = h if isinstance(h, float | int) else np.asarray(h, dtype=float)
    _move_points(x, y, phi, v, omega, h, 0.0, np.cos(phi), np.sin(phi))
    return np.column_stack([x, y, phi])


def _move_points(
    px: NDArray,
    py: NDArray,
    phi: NDArray,
    v: NDArray,
    omega: NDArray,
    h: float,
    lookahead: float,
    c: NDArray,
    s: NDArray,
) -> None:
    """Move the points p_i (rows px, py) and headings phi along the unicycles' arcs, in place.

    At constant (v, omega) over h the body moves along an arc in closed form,
    x(h) - x(0) = v h sinc(omega h / 2) (cos, sin)(phi + omega h / 2) with
    sinc(z) = sin(z) / z (1 at z = 0: a straight segment), and phi(h) = phi + omega h;
    the point follows, p(h) = x(h) + l (cos, sin) phi(h). ``c``, ``s`` are cos phi and
    sin phi, updated in place to those of phi(h): the angles phi + omega h / 2 and
    phi + omega h come from them by the addition formulas, so a step costs one sine
    and one cosine per robot (of omega h / 2), not four.
    """
    half = 0.5 * h * omega
    ch, sh = np.cos(half), np.sin(half)
    sinc = np.divide(sh, half, out=np.ones_like(half), where=half != 0.0)
    chord = v * h * sinc
    cm, sm = c * ch - s * sh, s * ch + c * sh  # cos, sin of phi + half
    cn, sn = cm * ch - sm * sh, sm * ch + cm * sh  # cos, sin of phi + 2 half
    px += chord * cm
    py += chord * sm
    if lookahead:
        px += lookahead * (cn - c)
        py += lookahead * (sn - s)
    c[...] = cn
    s[...] = sn
    phi += 2.0 * half
