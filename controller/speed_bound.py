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
- concentration ellipse (22): x = diag(h1, h2) y with ||y|| <= 1, so
  ``||u|| <= ||mu'|| + sigma_max(X)``, X = M_b diag(h1, h2), for every robot *inside*
  the ellipse (robots outside are not covered). With beta = v_max - ||mu'||_eps (the
  smoothed norm sqrt(||mu'||^2 + eps^2) >= ||mu'||), sigma_max(X)^2 <= beta^2 holds
  exactly when beta >= 0, 2 beta^2 - ||X||_F^2 >= 0 and
  beta^4 - beta^2 ||X||_F^2 + det(X)^2 >= 0 (both eigenvalues of X^T X at most beta^2:
  their sum is ||X||_F^2 and their product det(X)^2).

:func:`speed_margins` takes the array namespace ``xp`` (``numpy``, ``casadi`` or
``math``), so the NLP and the verifier evaluate the same formula; :func:`speed_bound`
is the numeric peak (for verification and the report).
"""

from __future__ import annotations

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


def _corner_speeds_squared(a: Any, a_dot: Any, kappa: Any, xp: ModuleType) -> list[Any]:
    """||u||^2 at the four corners of the spanning rectangle (21)."""
    b00, b01, b11 = body_frame_rate(a, a_dot)
    h1, h2 = half_axes(a[_S1], a[_S2], kappa, xp)
    ux, uy = _body_velocity(a, a_dot, xp)
    out = []
    for sg1, sg2 in CORNER_SIGNS:
        x1, x2 = sg1 * h1, sg2 * h2
        out.append((ux + b00 * x1 + b01 * x2) ** 2 + (uy + b01 * x1 + b11 * x2) ** 2)
    return out


def _spread_invariants(a: Any, a_dot: Any, kappa: Any, xp: ModuleType) -> tuple[Any, Any]:
    """(||X||_F^2, det(X)^2) of X = M_b diag(h1, h2) for the concentration ellipse (22)."""
    b00, b01, b11 = body_frame_rate(a, a_dot)
    q1, q2 = kappa * a[_S1], kappa * a[_S2]  # h1^2, h2^2
    frob = b00**2 * q1 + b01**2 * (q1 + q2) + b11**2 * q2
    det2 = (b00 * b11 - b01**2) ** 2 * q1 * q2
    return frob, det2


def speed_margins(
    a: Any,
    a_dot: Any,
    *,
    kind: RegionKind,
    kappa: Any,
    max_speed: Any,
    smoothing: Any = 0.0,
    xp: ModuleType = np,
) -> list[Any]:
    """Smooth margins that are all >= 0 exactly when the region's robots are no faster
    than ``max_speed`` (see the module docstring).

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
    smoothing : float or casadi scalar
        eps of the smoothed centroid speed sqrt(||mu'||^2 + eps^2) of the ellipse bound
        (makes it differentiable at mu' = 0; the bound only gets safer). Ignored for the
        rectangle.
    xp : module
        ``numpy``, ``casadi`` or ``math``.

    Returns
    -------
    list
        Rectangle: 4 margins v_max^2 - ||u(corner)||^2. Ellipse: 3 margins beta,
        2 beta^2 - ||X||_F^2 and beta^4 - beta^2 ||X||_F^2 + det(X)^2.
    """
    _check_kind(kind)
    if kind == "rectangle":
        return [max_speed**2 - v2 for v2 in _corner_speeds_squared(a, a_dot, kappa, xp)]
    frob, det2 = _spread_invariants(a, a_dot, kappa, xp)
    centroid = xp.sqrt(a_dot[_MX] ** 2 + a_dot[_MY] ** 2 + smoothing**2)
    beta = max_speed - centroid
    beta2 = beta**2
    return [beta, 2.0 * beta2 - frob, beta2 * beta2 - beta2 * frob + det2]


def speed_bound(
    a: ArrayLike, a_dot: ArrayLike, *, kind: RegionKind, kappa: float
) -> NDArray[np.float64]:
    """The largest robot speed the region allows under law (41), at each sample.

    Rectangle (21): the exact maximum over the rectangle (the fastest corner), which
    bounds every robot. Ellipse (22): ||mu'|| + sigma_max(M_b diag(h1, h2)), which
    bounds every robot inside the ellipse.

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
        v2 = np.max(np.stack(_corner_speeds_squared(A, V, kappa, np)), axis=0)
        return np.sqrt(v2)
    frob, det2 = _spread_invariants(A, V, kappa, np)
    # sigma_max^2 = (F + sqrt(F^2 - 4 det^2)) / 2, the larger eigenvalue of X^T X.
    sigma_max = np.sqrt(0.5 * (frob + np.sqrt(np.maximum(frob**2 - 4.0 * det2, 0.0))))
    return np.hypot(V[_MX], V[_MY]) + sigma_max
