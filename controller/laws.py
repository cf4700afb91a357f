"""Robot-level laws (41), (53) and abstract controllers (42), (43) of [BK04].

The robot law turns a desired abstract velocity a_dot into one velocity per robot;
each robot needs only its own position and the broadcast abstract state (14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import validation
from controller._deprecation import deprecated_names
from controller.abstraction import as_positions
from controller.state import (
    INDEX,
    MU,
    S_3D,
    SHAPE,
    STATE_DIM,
    DegenerateShapeError,
    nearest_description,
)

__all__ = [
    "Gains",
    "affine_rate",
    "affine_rate_centroid_spread",
    "affine_rate_components",
    "robot_velocities",
    "robot_velocities_centroid_spread",
    "stabilizing_control",
    "tracking_control",
]

# The names of the (mu, s) abstraction before it was renamed (issue 12): deprecated
# aliases for one release, each warning when looked up.
__getattr__ = deprecated_names(__name__, "affine_rate_3d", "robot_velocities_3d")


def _as_state(a: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(a, dtype=float)
    if a.shape != (STATE_DIM,):
        raise ValueError(f"{name}: expected an abstract state of shape (5,), got {a.shape}")
    return a


def affine_rate(a: ArrayLike, a_dot: ArrayLike) -> NDArray[np.float64]:
    """The matrix A' A^-1 of [BK04] Remark 6 that law (41) applies to every robot.

    Law (41) is u_i = mu' + M (q_i - mu) with

        M = (s1 - s2)/(s1 + s2) theta' H3 + s1'/(4 s1) H1 + s2'/(4 s2) H2,

    a symmetric 2 x 2 matrix plus nothing skew: the group moves by an affine map.

    Parameters
    ----------
    a : array_like, shape (5,)
        Current abstract state (any description of it, see
        :func:`controller.nearest_description`).
    a_dot : array_like, shape (5,)
        Desired abstract velocity, in the same description as ``a``.

    Returns
    -------
    ndarray, shape (2, 2)

    Raises
    ------
    DegenerateShapeError
        If s1 or s2 is not positive ([BK04] Remark 4).
    """
    a = _as_state(a, "a")
    a_dot = _as_state(a_dot, "a_dot")
    s1, s2 = a[INDEX["s1"]], a[INDEX["s2"]]
    if not (s1 > 0.0 and s2 > 0.0):
        raise DegenerateShapeError(
            f"law (41): needs s1 > 0 and s2 > 0 ([BK04] Remark 4), got s1 = {s1:.3g}, s2 = {s2:.3g}"
        )
    m00, m01, m11 = affine_rate_components(a, a_dot)
    return np.array([[m00, m01], [m01, m11]])


_THETA, _S1, _S2 = INDEX["theta"], INDEX["s1"], INDEX["s2"]


def affine_rate_components(a: Any, a_dot: Any, xp: ModuleType = math) -> tuple[Any, Any, Any]:
    """Entries (m00, m01, m11) of the symmetric matrix M of :func:`affine_rate`, unchecked.

    [BK04] (41), Remark 6: M = (s1 - s2)/(s1 + s2) theta' H3 + s1'/(4 s1) H1 +
    s2'/(4 s2) H2 with H1 = I + R(2 theta) E2, H2 = I - R(2 theta) E2,
    H3 = R(2 theta) E1 of (24), written out in scalar arithmetic so that the flow
    integrator of :func:`controller.group_step`, which evaluates it many times per
    step, pays microseconds. The caller ensures s1, s2 > 0.

    Parameters
    ----------
    a, a_dot : ndarray, shape (5,), or indexable of casadi expressions
        Abstract state and abstract velocity, in the same description; with ``xp =
        numpy`` their entries may be arrays (elementwise over samples).
    xp : module
        ``math`` (default, scalars), ``numpy`` or ``casadi``: supplies ``cos``, ``sin``.

    Returns
    -------
    tuple of float
        (m00, m01, m11); M = [[m00, m01], [m01, m11]].
    """
    s1, s2 = a[_S1], a[_S2]
    c2, s2t = xp.cos(2.0 * a[_THETA]), xp.sin(2.0 * a[_THETA])
    # At s1 = s2 the orientation is undefined ([BK04] Remark 5); the theta term of (41)
    # carries the factor (s1 - s2)/(s1 + s2), which vanishes there: no NaN, no blow-up.
    rot = (s1 - s2) / (s1 + s2) * a_dot[_THETA]
    g1, g2 = a_dot[_S1] / (4.0 * s1), a_dot[_S2] / (4.0 * s2)
    # H1 = I + [[c, s], [s, -c]], H2 = I - [[c, s], [s, -c]], H3 = [[-s, c], [c, s]].
    return (
        g1 * (1.0 + c2) + g2 * (1.0 - c2) - rot * s2t,
        (g1 - g2) * s2t + rot * c2,
        g1 * (1.0 - c2) + g2 * (1.0 + c2) + rot * s2t,
    )


def robot_velocities(q: ArrayLike, a: ArrayLike, a_dot: ArrayLike) -> NDArray[np.float64]:
    """Velocity of every robot under law (41) of [BK04].

    (41): u_i = mu' + (s1-s2)/(s1+s2) H3 (q_i - mu) theta' + H1 (q_i - mu) s1'/(4 s1)
    + H2 (q_i - mu) s2'/(4 s2). It equals the minimum-norm solution (12) of
    d(phi) q' = a', so that d/dt phi(q) = a_dot.

    Parameters
    ----------
    q : array_like, shape (N, 2)
        Robot positions.
    a : array_like, shape (5,)
        Current abstract state phi(q), or an equivalent description of it.
    a_dot : array_like, shape (5,)
        Desired abstract velocity, in the description of ``a``.

    Returns
    -------
    ndarray, shape (N, 2)
        Robot velocities u_i.
    """
    q = as_positions(q, minimum=1)
    a = _as_state(a, "a")
    M = affine_rate(a, a_dot)
    a_dot = np.asarray(a_dot, dtype=float)
    mu, mu_dot = a[MU], a_dot[MU]
    u = (q - mu) @ M  # M symmetric: (M d_i)^T = d_i^T M
    u += mu_dot
    return u


def affine_rate_centroid_spread(a: ArrayLike, a_dot: ArrayLike) -> NDArray[np.float64]:
    """The matrix of law (53) of [BK04]: u_i = mu' + M (q_i - mu) with M = s'/(2 s) I.

    For the centroid-and-spread abstraction (mu, s) of (50); formerly ``affine_rate_3d``,
    a deprecated alias for one release.

    Parameters
    ----------
    a, a_dot : array_like, shape (3,)
        (mu_x, mu_y, s) and its rate, s > 0.

    Returns
    -------
    ndarray, shape (2, 2)

    Raises
    ------
    DegenerateShapeError
        If s is not positive.
    """
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    if a.shape != (3,) or a_dot.shape != (3,):
        raise ValueError(
            f"law (53): expected a and a_dot of shape (3,), got {a.shape} and {a_dot.shape}"
        )
    if not a[S_3D] > 0.0:
        raise DegenerateShapeError(f"law (53): needs s > 0, got s = {a[S_3D]:.3g}")
    # [BK04] (53): u_i = mu' + (q_i - mu) s' / (2 s)
    return np.eye(2) * (a_dot[S_3D] / (2.0 * a[S_3D]))


def robot_velocities_centroid_spread(
    q: ArrayLike, a: ArrayLike, a_dot: ArrayLike
) -> NDArray[np.float64]:
    """Velocity of every robot under law (53) of [BK04], for the abstraction (mu, s) (50).

    The centroid-and-spread abstraction of Section VI (the paper's "3-D abstraction": three
    numbers, planar robots). Formerly ``robot_velocities_3d``, a deprecated alias for one
    release.

    (53): u_i = mu' + (q_i - mu) s' / (2 s).

    Parameters
    ----------
    q : array_like, shape (N, 2)
    a : array_like, shape (3,)
        (mu_x, mu_y, s), s > 0.
    a_dot : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (N, 2)
    """
    q = as_positions(q, minimum=1)
    scale = affine_rate_centroid_spread(a, a_dot)[0, 0]
    a = np.asarray(a, dtype=float)
    return np.asarray(a_dot, dtype=float)[MU] + (q - a[MU]) * scale


@dataclass(frozen=True)
class Gains:
    """Gains of the abstract controllers (42), (43) of [BK04].

    Attributes
    ----------
    K_mu : tuple of tuple of float
        2 x 2 positive definite gain on the centroid error, in 1/s.
    k_theta : float
        Gain on the orientation error, in 1/s, > 0.
    k_s1, k_s2 : float
        Gains on the variance errors, in 1/s, > 0.
    """

    K_mu: tuple[tuple[float, float], tuple[float, float]] = ((2.0, 0.0), (0.0, 2.0))
    k_theta: float = 2.0
    k_s1: float = 2.0
    k_s2: float = 2.0
    _K: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    __pydantic_config__ = {"extra": "forbid"}  # noqa: RUF012  (read by pydantic when a schema embeds Gains)

    def __post_init__(self) -> None:
        K = np.asarray(self.K_mu, dtype=float)
        if K.shape != (2, 2) or not np.all(np.isfinite(K)):
            raise ValueError(f"gains.K_mu: expected a finite 2 x 2 matrix, got {self.K_mu!r}")
        # Positive definite in the sense of (42): the symmetric part has positive eigenvalues.
        if np.min(np.linalg.eigvalsh(0.5 * (K + K.T))) <= 0.0:
            raise ValueError(f"gains.K_mu: expected a positive definite matrix, got {self.K_mu!r}")
        for name in ("k_theta", "k_s1", "k_s2"):
            validation.positive(getattr(self, name), f"gains.{name}", "a number > 0")
        object.__setattr__(self, "_K", K)

    @property
    def K(self) -> NDArray[np.float64]:
        """K_mu as an array of shape (2, 2)."""
        return self._K

    def diagonal(self) -> NDArray[np.float64]:
        """(k_theta, k_s1, k_s2) as an array of shape (3,)."""
        return np.array([self.k_theta, self.k_s1, self.k_s2])


def stabilizing_control(a: ArrayLike, a_goal: ArrayLike, gains: Gains) -> NDArray[np.float64]:
    """Abstract velocity of the stabilising controller (42) of [BK04].

    (42): mu' = K_mu (mu^d - mu), theta' = k_theta (theta^d - theta),
    s_k' = k_sk (s_k^d - s_k).

    This is (43) with a constant reference; see :func:`tracking_control` for how
    the two states are compared.

    Parameters
    ----------
    a : array_like, shape (5,)
        Measured abstract state phi(q).
    a_goal : array_like, shape (5,)
        a^d, the state to stabilise.
    gains : Gains

    Returns
    -------
    ndarray, shape (5,)
        a_dot, in the description of ``a`` nearest ``a_goal``
        (:func:`controller.nearest_description`).
    """
    return tracking_control(a, a_goal, np.zeros(STATE_DIM), gains)[1]


def tracking_control(
    a: ArrayLike,
    a_ref: ArrayLike,
    a_ref_dot: ArrayLike,
    gains: Gains,
    *,
    previous: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Abstract velocity of the tracking controller (43) of [BK04].

    (43): mu' = K_mu (mu^d(t) - mu) + mu^d'(t), theta' = k_theta (theta^d - theta) + theta^d',
    s_k' = k_sk (s_k^d - s_k) + s_k^d'.

    Departs from [BK04] (43): the measured state is first redescribed by
    :func:`controller.nearest_description` (theta + k pi/2, s1 and s2 swapped for odd k),
    so a reference with an unwrapped theta or with s1 < s2 is tracked without chasing a
    jump of pi/2 or pi. The returned pair must be used together in law (41).

    Parameters
    ----------
    a : array_like, shape (5,)
        Measured abstract state phi(q).
    a_ref, a_ref_dot : array_like, shape (5,)
        Reference a^d(t) and its time derivative.
    gains : Gains
    previous : array_like, shape (5,), optional
        The description used at the previous observation of a run. It is kept unless
        another is clearly closer to the reference (:func:`controller.nearest_description`),
        so a state a quarter turn off the reference, where two descriptions tie,
        cannot flip between theta^d + pi/2 and theta^d - pi/2 from one step to the next.

    Returns
    -------
    a_described : ndarray, shape (5,)
        The measured state in the description nearest the reference (or ``previous``).
    a_dot : ndarray, shape (5,)
        Commanded abstract velocity in that description.
    """
    a = _as_state(a, "a")
    a_ref = _as_state(a_ref, "a_ref")
    a_ref_dot = _as_state(a_ref_dot, "a_ref_dot")
    if previous is not None:
        previous = _as_state(previous, "previous")
    described = nearest_description(a, a_ref, previous)
    error = a_ref - described
    a_dot = a_ref_dot.copy()
    a_dot[MU] += gains.K @ error[MU]
    a_dot[SHAPE] += gains.diagonal() * error[SHAPE]
    return described, a_dot
