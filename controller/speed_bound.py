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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.region_geometry import CORNER_SIGNS, RegionKind, half_axes
from controller.state import INDEX

if TYPE_CHECKING:
    from controller.regions import Region

__all__ = [
    "acceleration_bound",
    "acceleration_margins",
    "affine_peak_over_ellipse",
    "body_frame_rate",
    "speed_bound",
    "speed_margins",
]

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


def _field_squared_at(
    field: tuple[Any, Any, Any, Any, Any],
    h: tuple[Any, Any],
    points: tuple[tuple[float, float], ...],
) -> list[Any]:
    """||c + N x||^2 at x = diag(h1, h2) y for each y of ``points`` (group frame), for
    the affine field ``field`` = (cx, cy, n00, n01, n11) (N symmetric)."""
    cx, cy, n00, n01, n11 = field
    h1, h2 = h
    out = []
    for y1, y2 in points:
        x1, x2 = y1 * h1, y2 * h2
        out.append((cx + n00 * x1 + n01 * x2) ** 2 + (cy + n01 * x1 + n11 * x2) ** 2)
    return out


def _velocity_field(a: Any, a_dot: Any, xp: ModuleType) -> tuple[Any, Any, Any, Any, Any]:
    """Law (41) in the group frame: u = R^T mu' + M_b x, as (cx, cy, b00, b01, b11)."""
    return (*_body_velocity(a, a_dot, xp), *body_frame_rate(a, a_dot))


def _speeds_squared_at(
    a: Any, a_dot: Any, kappa: Any, points: tuple[tuple[float, float], ...], xp: ModuleType
) -> list[Any]:
    """||u||^2 of the robots at x = diag(h1, h2) y for each y of ``points`` (group frame)."""
    h = half_axes(a[_S1], a[_S2], kappa, xp)
    return _field_squared_at(_velocity_field(a, a_dot, xp), h, points)


def _disk_peak_squared(
    field: tuple[Any, Any, Any, Any, Any], h: tuple[Any, Any]
) -> NDArray[np.float64]:
    """An upper bound on max ||c + N x||^2 over the concentration ellipse, tight to ~1e-4:
    :func:`_unit_disk_peak_squared` with X = N diag(h1, h2) (N symmetric)."""
    ux, uy, n00, n01, n11 = field
    h1, h2 = h
    return _unit_disk_peak_squared(ux, uy, n00 * h1, n01 * h2, n01 * h1, n11 * h2)


def _unit_disk_peak_squared(
    ux: Any, uy: Any, x00: Any, x01: Any, x10: Any, x11: Any
) -> NDArray[np.float64]:
    """An upper bound on max ||c + X y||^2 over ||y|| <= 1, tight to ~1e-4.

    On the boundary y = (cos phi, sin phi) the squared norm f(phi) = ||c||^2 + 2 g . y +
    y^T B y (g = X^T c, B = X^T X) is a trigonometric polynomial of degree 2, so
    |f''| <= 2 ||g|| + 4 rho with rho = sqrt(((B11 - B22) / 2)^2 + B12^2). Its maximum is
    within |f''|max delta^2 / 8 of the largest of samples delta apart: the sampled maximum
    plus that term is a rigorous bound. The norm is convex in y, so the boundary's
    maximum is the disk's (for the ellipse, [BK04] (22): every robot inside it).
    """
    phi = np.linspace(0.0, 2.0 * np.pi, _DISK_SAMPLES, endpoint=False)
    phi = phi.reshape((-1,) + (1,) * np.ndim(ux))  # samples first, then the states' shape
    c, s = np.cos(phi), np.sin(phi)
    f = (ux + x00 * c + x01 * s) ** 2 + (uy + x10 * c + x11 * s) ** 2  # (samples, m)
    g = np.hypot(x00 * ux + x10 * uy, x01 * ux + x11 * uy)
    B11, B12, B22 = x00**2 + x10**2, x00 * x01 + x10 * x11, x01**2 + x11**2
    rho = np.hypot(0.5 * (B11 - B22), B12)
    delta = 2.0 * np.pi / _DISK_SAMPLES
    return f.max(axis=0) + (2.0 * g + 4.0 * rho) * delta**2 / 8.0


def affine_peak_over_ellipse(offset: ArrayLike, matrix: ArrayLike, ellipse: Region) -> float:
    """An upper bound (tight to ~1e-4) on max ||offset + matrix q|| over ``ellipse``
    (its radius not included): what an affine field, such as the change of law (41)'s
    command between two steps, reaches inside it.

    Parameters
    ----------
    offset : array_like, shape (2,)
    matrix : array_like, shape (2, 2)
    ellipse : controller.Region
        Its centre, axes and half-axes (q = centre + R diag(h) y, ||y|| <= 1).

    Returns
    -------
    float
    """
    G = np.asarray(matrix, dtype=float)
    c = np.asarray(offset, dtype=float) + G @ np.asarray(ellipse.center, dtype=float)
    X = G @ ellipse.axes @ np.diag(np.asarray(ellipse.half_axes, dtype=float))
    return float(np.sqrt(_unit_disk_peak_squared(c[0], c[1], X[0, 0], X[0, 1], X[1, 0], X[1, 1])))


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
    return _region_peak(_velocity_field(A, V, np), half_axes(A[_S1], A[_S2], kappa, np), kind)


def _region_peak(
    field: tuple[Any, Any, Any, Any, Any], h: tuple[Any, Any], kind: RegionKind
) -> NDArray[np.float64]:
    """max ||c + N x|| over the region (rectangle: exact, at a corner; ellipse: the
    rigorous bound of :func:`_disk_peak_squared`)."""
    if kind == "rectangle":
        return np.sqrt(np.max(np.stack(_field_squared_at(field, h, CORNER_SIGNS)), axis=0))
    return np.sqrt(_disk_peak_squared(field, h))


def _acceleration_field(
    a: Any, a_dot: Any, a_ddot: Any, xp: ModuleType
) -> tuple[Any, Any, Any, Any, Any]:
    """Every robot's acceleration under law (41) in the group frame: R^T mu'' + N_b x.

    With q' = mu' + M (q - mu), q'' = mu'' + (M' + M^2)(q - mu); in the frame {M},
    where R' = theta' R J (J the rotation by pi / 2) and M = R M_b R^T,

        N_b = R^T (M' + M^2) R = M_b' + theta' (J M_b - M_b J) + M_b^2,

    symmetric like M_b. Returned as (cx, cy, n00, n01, n11).
    """
    s1, s2 = a[_S1], a[_S2]
    d1, d2, w_dot = a_dot[_S1], a_dot[_S2], a_dot[_TH]
    b00, b01, b11 = body_frame_rate(a, a_dot)
    w = (s1 - s2) / (s1 + s2)
    w_rate = 2.0 * (d1 * s2 - s1 * d2) / (s1 + s2) ** 2
    # M_b' term by term: d/dt s_k'/(2 s_k) and d/dt (w theta')
    e00 = a_ddot[_S1] / (2.0 * s1) - d1**2 / (2.0 * s1**2)
    e11 = a_ddot[_S2] / (2.0 * s2) - d2**2 / (2.0 * s2**2)
    e01 = w_rate * w_dot + w * a_ddot[_TH]
    # + theta' (J M_b - M_b J) = theta' [[-2 b01, b00 - b11], [b00 - b11, 2 b01]] + M_b^2
    n00 = e00 - 2.0 * w_dot * b01 + b00**2 + b01**2
    n01 = e01 + w_dot * (b00 - b11) + b01 * (b00 + b11)
    n11 = e11 + 2.0 * w_dot * b01 + b11**2 + b01**2
    c, s = xp.cos(a[_TH]), xp.sin(a[_TH])
    ax, ay = a_ddot[_MX], a_ddot[_MY]
    return c * ax + s * ay, -s * ax + c * ay, n00, n01, n11


def acceleration_margins(
    a: Any,
    a_dot: Any,
    a_ddot: Any,
    *,
    kind: RegionKind,
    kappa: Any,
    max_acceleration: Any,
    xp: ModuleType = np,
) -> list[Any]:
    """Smooth margins that are all >= 0 only when the region's robots accelerate by at
    most ``max_acceleration`` under law (41): a robot at q accelerates by
    mu'' + (M' + M^2)(q - mu) (:func:`_acceleration_field`), affine in q like its
    velocity, so the margins are :func:`speed_margins`' with that field: exact at the
    rectangle's corners, within the polygon's factor on the spread part for the ellipse.

    Parameters
    ----------
    a, a_dot, a_ddot : indexable, length 5
        Abstract state, velocity and acceleration, s1, s2 > 0.
    kind, kappa, xp
        See :func:`speed_margins`.
    max_acceleration : float or casadi scalar
        a_max > 0, in the units of a_ddot.

    Returns
    -------
    list
        a_max^2 - ||q''||^2 at the rectangle's 4 corners, or at the polygon's vertices.
    """
    _check_kind(kind)
    points = CORNER_SIGNS if kind == "rectangle" else _POLYGON
    h = half_axes(a[_S1], a[_S2], kappa, xp)
    field = _acceleration_field(a, a_dot, a_ddot, xp)
    return [max_acceleration**2 - q2 for q2 in _field_squared_at(field, h, points)]


def acceleration_bound(
    a: ArrayLike, a_dot: ArrayLike, a_ddot: ArrayLike, *, kind: RegionKind, kappa: float
) -> NDArray[np.float64]:
    """The largest robot acceleration the region allows under law (41), at each sample:
    exact over the rectangle (21), a rigorous bound over the ellipse (22) (see
    :func:`speed_bound`).

    Parameters
    ----------
    a, a_dot, a_ddot : array_like, shape (m, 5) or (5,)
        Abstract states, velocities and accelerations, s1, s2 > 0.
    kind : {"rectangle", "ellipse"}
    kappa : float
        See :func:`speed_margins`.

    Returns
    -------
    ndarray, shape (m,) (or a 0-d array for one state)
        Accelerations, length units per time unit squared.
    """
    _check_kind(kind)
    A = np.asarray(a, dtype=float).T
    V = np.asarray(a_dot, dtype=float).T
    W = np.asarray(a_ddot, dtype=float).T
    field = _acceleration_field(A, V, W, np)
    return _region_peak(field, half_axes(A[_S1], A[_S2], kappa, np), kind)
