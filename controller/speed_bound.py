"""The fastest robot of a group region under law (41), written once for numpy and CasADi.

Under law (41) of [BK04] a robot at q moves at u(q) = mu' + M (q - mu), with M the
symmetric matrix of Remark 6 (:func:`controller.affine_rate_components`). In the group
frame {M} (the columns of R(theta)), q - mu = R(theta) x and

    R^T M R = M_b = [[s1'/(2 s1), w theta'], [w theta', s2'/(2 s2)]],  w = (s1 - s2)/(s1 + s2),

since R^T H1 R = diag(2, 0), R^T H2 R = diag(0, 2) and R^T H3 R = E1 for the matrices
(24). ||u|| is convex in q, so its maximum over a convex region is on the boundary:

- spanning rectangle (21): the maximum is at one of the four corners x = (+-h1, +-h2),
  h_k = sqrt(kappa s_k): ``||R^T mu' + M_b x||`` there bounds *every* robot (they all
  lie in the rectangle); the constraint ``v_max^2 - ||R^T mu' + M_b x||^2 >= 0`` at the
  four corners is smooth and exact;
- concentration ellipse (22): x = diag(h1, h2) y with ||y|| <= 1. The circumscribed
  regular polygon of :data:`POLYGON_SIDES` sides (vertices at radius 1 / cos(pi / n) in
  y) contains the disk, so its vertices bound every robot *inside* the ellipse (robots
  outside are not covered); the margins ``v_max^2 - ||R^T mu' + M_b x||^2`` at the
  vertices are smooth quadratics like the rectangle's. They are conservative by at
  most the factor 1 / cos(pi / n) on the spread part M_b x only.

  The earlier form ||mu'|| + sigma_max(M_b diag(h1, h2)) <= v_max, written as three
  smooth margins in beta = v_max - ||mu'||, loses every gradient where it matters most:
  a group translating at the limit (M_b = 0, beta = 0) has all three active with two of
  them of zero gradient (no constraint qualification), and IPOPT did not converge on a
  minimum-time plan in 1000 iterations (paper-tunnel-bodies with point robots); with
  the polygon its first solve converges in 36. A vertex margin keeps the gradient -2 u
  of the vertex's velocity u, nonzero at the limit.

:func:`speed_margins` takes the array namespace ``xp`` (``numpy``, ``casadi`` or
``math``) and is what the NLP imposes; :func:`speed_bound` is the numeric peak the
verifier and the report check (exact for the rectangle; for the ellipse a rigorous
bound, above the exact peak by at most the sampling term of :func:`_disk_peak_squared`).
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.region_geometry import CORNER_SIGNS, RegionKind, half_axes
from controller.state import INDEX

__all__ = ["body_frame_rate", "speed_bound", "speed_margins"]

_MX, _MY, _TH, _S1, _S2 = (INDEX[k] for k in ("mu_x", "mu_y", "theta", "s1", "s2"))


def _check_kind(kind: str) -> None:
    if kind not in ("rectangle", "ellipse"):
        raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {kind!r}")


def body_frame_rate(a: Any, a_dot: Any) -> tuple[Any, Any, Any]:
    """Entries (b00, b01, b11) of M_b = R(theta)^T M R(theta), law (41) in the group frame.

    Parameters
    ----------
    a, a_dot : indexable, length 5
        Abstract state and velocity (entries floats, arrays or casadi expressions),
        s1, s2 > 0.

    Returns
    -------
    tuple
        (s1'/(2 s1), (s1 - s2)/(s1 + s2) theta', s2'/(2 s2)), per unit time.
    """
    s1, s2 = a[_S1], a[_S2]
    # [BK04] (41) in the frame {M}: the theta term carries (s1 - s2)/(s1 + s2), which
    # vanishes at s1 = s2 where theta is undefined (Remark 5).
    return a_dot[_S1] / (2.0 * s1), (s1 - s2) / (s1 + s2) * a_dot[_TH], a_dot[_S2] / (2.0 * s2)


def _body_velocity(a: Any, a_dot: Any, xp: ModuleType) -> tuple[Any, Any]:
    """R(theta)^T mu', the centroid velocity in the group frame."""
    c, s = xp.cos(a[_TH]), xp.sin(a[_TH])
    vx, vy = a_dot[_MX], a_dot[_MY]
    return c * vx + s * vy, -s * vx + c * vy


#: Sides of the polygon circumscribing the concentration ellipse in the NLP's margins:
#: the bound is conservative by at most 1 / cos(pi / 12) = 1.035 on the spread part.
POLYGON_SIDES = 12

_POLYGON = tuple(
    (math.cos(2.0 * math.pi * j / POLYGON_SIDES) / math.cos(math.pi / POLYGON_SIDES),
     math.sin(2.0 * math.pi * j / POLYGON_SIDES) / math.cos(math.pi / POLYGON_SIDES))
    for j in range(POLYGON_SIDES)
)  # fmt: skip


def _speeds_squared_at(
    a: Any, a_dot: Any, kappa: Any, points: tuple[tuple[float, float], ...], xp: ModuleType
) -> list[Any]:
    """||u||^2 of the robots at x = diag(h1, h2) y for each y of ``points`` (group frame)."""
    b00, b01, b11 = body_frame_rate(a, a_dot)
    h1, h2 = half_axes(a[_S1], a[_S2], kappa, xp)
    ux, uy = _body_velocity(a, a_dot, xp)
    out = []
    for y1, y2 in points:
        x1, x2 = y1 * h1, y2 * h2
        out.append((ux + b00 * x1 + b01 * x2) ** 2 + (uy + b01 * x1 + b11 * x2) ** 2)
    return out


def _disk_peak_squared(a: NDArray, a_dot: NDArray, kappa: float) -> NDArray[np.float64]:
    """An upper bound on max ||u||^2 over the concentration ellipse, tight to ~1e-4.

    On the boundary x = diag(h1, h2) (cos phi, sin phi) the squared speed
    f(phi) = ||v||^2 + 2 g . y + y^T B y (v = R^T mu', X = M_b diag(h1, h2), g = X^T v,
    B = X^T X) is a trigonometric polynomial of degree 2, so |f''| <= 2 ||g|| +
    4 rho with rho = sqrt(((B11 - B22) / 2)^2 + B12^2). Its maximum is within
    |f''|max delta^2 / 8 of the largest of samples delta apart: the sampled maximum plus
    that term is a rigorous bound ([BK04] (22): every robot inside the ellipse).
    """
    b00, b01, b11 = body_frame_rate(a, a_dot)
    h1, h2 = half_axes(a[_S1], a[_S2], kappa, np)
    ux, uy = _body_velocity(a, a_dot, np)
    x00, x01, x10, x11 = b00 * h1, b01 * h2, b01 * h1, b11 * h2  # X = M_b diag(h1, h2)
    phi = np.linspace(0.0, 2.0 * np.pi, _DISK_SAMPLES, endpoint=False)
    phi = phi.reshape((-1,) + (1,) * np.ndim(ux))  # samples first, then the states' shape
    c, s = np.cos(phi), np.sin(phi)
    f = (ux + x00 * c + x01 * s) ** 2 + (uy + x10 * c + x11 * s) ** 2  # (samples, m)
    g = np.hypot(x00 * ux + x10 * uy, x01 * ux + x11 * uy)
    B11, B12, B22 = x00**2 + x10**2, x00 * x01 + x10 * x11, x01**2 + x11**2
    rho = np.hypot(0.5 * (B11 - B22), B12)
    delta = 2.0 * np.pi / _DISK_SAMPLES
    return f.max(axis=0) + (2.0 * g + 4.0 * rho) * delta**2 / 8.0


#: Samples of the ellipse's boundary in :func:`speed_bound` (its bound is then above the
#: exact peak by at most (2 ||g|| + 4 rho) * 7.6e-5 in speed squared).
_DISK_SAMPLES = 256


def speed_margins(
    a: Any,
    a_dot: Any,
    *,
    kind: RegionKind,
    kappa: Any,
    max_speed: Any,
    xp: ModuleType = np,
) -> list[Any]:
    """Smooth margins that are all >= 0 only when the region's robots are no faster than
    ``max_speed`` (see the module docstring): exactly so for the rectangle, within the
    polygon's factor on the spread part for the ellipse.

    Parameters
    ----------
    a, a_dot : indexable, length 5
        Abstract state and velocity (any consistent units: the margins are in
        (length / time)^2 or length / time accordingly).
    kind : {"rectangle", "ellipse"}
    kappa : float or casadi scalar
        N - 1 for the rectangle (21), c for the ellipse (22) (see
        :func:`controller.region_geometry.region_scale`).
    max_speed : float or casadi scalar
        v_max > 0.
    xp : module
        ``numpy``, ``casadi`` or ``math``.

    Returns
    -------
    list
        v_max^2 - ||u||^2 at the rectangle's 4 corners, or at the
        :data:`POLYGON_SIDES` vertices of the polygon around the ellipse.
    """
    _check_kind(kind)
    points = CORNER_SIGNS if kind == "rectangle" else _POLYGON
    return [max_speed**2 - v2 for v2 in _speeds_squared_at(a, a_dot, kappa, points, xp)]


def speed_bound(
    a: ArrayLike, a_dot: ArrayLike, *, kind: RegionKind, kappa: float
) -> NDArray[np.float64]:
    """The largest robot speed the region allows under law (41), at each sample.

    Rectangle (21): the exact maximum over the rectangle (the fastest corner), which
    bounds every robot. Ellipse (22): the peak over the ellipse's boundary from 256
    samples plus the largest error a trigonometric polynomial of degree 2 can hide
    between them, which bounds every robot inside the ellipse (tighter than
    ||mu'|| + sigma_max(M_b diag(h1, h2)), equal to it only when the two align).

    Parameters
    ----------
    a, a_dot : array_like, shape (m, 5) or (5,)
        Abstract states and velocities, s1, s2 > 0.
    kind : {"rectangle", "ellipse"}
    kappa : float
        See :func:`speed_margins`.

    Returns
    -------
    ndarray, shape (m,) (or a 0-d array for one state)
        Speeds, length units per time unit.
    """
    _check_kind(kind)
    A = np.asarray(a, dtype=float).T
    V = np.asarray(a_dot, dtype=float).T
    if kind == "rectangle":
        v2 = np.max(np.stack(_speeds_squared_at(A, V, kappa, CORNER_SIGNS, np)), axis=0)
        return np.sqrt(v2)
    return np.sqrt(_disk_peak_squared(A, V, kappa))
