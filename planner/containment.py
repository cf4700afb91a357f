"""Exact smooth containment of a group region in a half-plane, numeric and CasADi-symbolic.

The group region of a = (mu, theta, s1, s2) is the spanning rectangle (21) or the
concentration ellipse (22) of [BK04] with half-axes h_k = sqrt(kappa s_k) along the
axes e1, e2 of R(theta) (kappa = N - 1 for the rectangle, kappa = c = -2 ln(1 - p)
for the ellipse), grown by the robot radius r. It lies in the half-plane n . x <= b
exactly when its support function does not exceed b:

- ellipse (22): ``n.mu + sqrt(kappa (s1 (n.e1)^2 + s2 (n.e2)^2)) + r ||n|| <= b``;
  the argument of the square root is >= kappa min(s1, s2) ||n||^2 > 0, so the
  constraint is smooth wherever s1, s2 >= s_min > 0;
- rectangle (21): ``n . (mu + R(theta) [+-h1, +-h2]) + r ||n|| <= b`` for the four
  corners, four smooth constraints whose maximum is the support
  ``n.mu + h1 |n.e1| + h2 |n.e2| + r ||n||`` without the kink of the absolute value.

Both are regular at s1 = s2 (no orientation is needed to write them). One formula,
:func:`controller.region_geometry.support_margins`, serves numpy
(:func:`halfplane_margins`) and CasADi (:func:`symbolic_margins`): it only uses
elementwise arithmetic, ``sqrt``, ``cos`` and ``sin`` of the backend passed in.

A *margin* is b - (support), so the region is inside when every margin is >= 0. The
optional ``inflation`` epsilon grows spread and radius by (1 + epsilon) and ``margin``
subtracts a clearance from b; both default to 0 (the exact set).
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import INDEX, RegionKind
from controller.region_geometry import CORNER_SIGNS, support_margins

__all__ = ["CORNER_SIGNS", "constraints_per_halfplane", "halfplane_margins", "symbolic_margins"]


def constraints_per_halfplane(kind: RegionKind) -> int:
    """Number of smooth constraints per half-plane: 1 for the ellipse, 4 for the rectangle."""
    if kind == "ellipse":
        return 1
    if kind == "rectangle":
        return 4
    raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {kind!r}")


def halfplane_margins(
    a: ArrayLike,
    normals: ArrayLike,
    offsets: ArrayLike,
    *,
    kind: RegionKind,
    kappa: float,
    radius: float = 0.0,
    inflation: float = 0.0,
) -> NDArray[np.float64]:
    """Margins b_j - h(n_j) of the region of each state in each half-plane n_j . x <= b_j.

    Parameters
    ----------
    a : array_like, shape (5,) or (m, 5)
        Abstract states (mu_x, mu_y, theta, s1, s2), s1, s2 > 0.
    normals : array_like, shape (k, 2)
        Half-plane normals n_j (unit for the exact distance; any length is valid).
    offsets : array_like, shape (k,)
        Offsets b_j.
    kind : {"rectangle", "ellipse"}
    kappa : float
        N - 1 for the rectangle (21), c of (22) for the ellipse.
    radius : float
        Robot radius r >= 0.
    inflation : float
        Relative growth epsilon >= 0 of the spread and the radius.

    Returns
    -------
    ndarray, shape (k,) or (m, k) for the ellipse; (k, 4) or (m, k, 4) for the rectangle
        Non-negative exactly when the region lies in the half-plane (for the rectangle:
        one entry per corner of :data:`CORNER_SIGNS`; the minimum over corners is the
        margin of the whole rectangle).
    """
    a = np.asarray(a, dtype=float)
    single = a.ndim == 1
    a = np.atleast_2d(a)
    if a.shape[1] != 5:
        raise ValueError(f"a: expected abstract states of shape (5,) or (m, 5), got {a.shape}")
    n = np.atleast_2d(np.asarray(normals, dtype=float))
    b = np.atleast_1d(np.asarray(offsets, dtype=float))
    if n.shape[1] != 2 or b.shape != (n.shape[0],):
        raise ValueError(
            f"normals, offsets: expected shapes (k, 2) and (k,), got {n.shape} and {b.shape}"
        )
    cols = [a[:, INDEX[name], None] for name in ("mu_x", "mu_y", "theta", "s1", "s2")]
    parts = support_margins(
        *cols,
        n[None, :, 0],
        n[None, :, 1],
        b[None, :],
        kind=kind,
        kappa=kappa,
        radius=radius,
        inflation=inflation,
        xp=np,
    )
    out = parts[0] if kind == "ellipse" else np.stack(parts, axis=-1)
    return out[0] if single else out


def symbolic_margins(
    a: casadi.SX | casadi.MX,
    normals: casadi.SX | casadi.MX,
    offsets: casadi.SX | casadi.MX,
    *,
    kind: RegionKind,
    kappa: Any,
    radius: Any,
    inflation: Any = 0.0,
) -> casadi.SX | casadi.MX:
    """CasADi version of :func:`halfplane_margins` for one state and k half-planes.

    Parameters
    ----------
    a : casadi SX or MX, shape (5, 1)
        Abstract state (mu_x, mu_y, theta, s1, s2).
    normals : casadi SX or MX, shape (k, 2)
    offsets : casadi SX or MX, shape (k, 1)
    kind : {"rectangle", "ellipse"}
    kappa, radius, inflation : float or casadi scalar
        As in :func:`halfplane_margins`.

    Returns
    -------
    casadi SX or MX, shape (k, 1) for the ellipse, (4 k, 1) for the rectangle
        For the rectangle the rows are corner-major: the k margins of corner 0 of
        :data:`CORNER_SIGNS`, then corner 1, and so on.
    """
    parts = support_margins(
        a[INDEX["mu_x"]],
        a[INDEX["mu_y"]],
        a[INDEX["theta"]],
        a[INDEX["s1"]],
        a[INDEX["s2"]],
        normals[:, 0],
        normals[:, 1],
        offsets,
        kind=kind,
        kappa=kappa,
        radius=radius,
        inflation=inflation,
        xp=casadi,
    )
    return casadi.vertcat(*parts)
