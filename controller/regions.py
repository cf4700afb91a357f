"""The group regions of [BK04] Section IV-A: spanning rectangle (21) and concentration ellipse (22).

A :class:`Region` is the planar set that an abstract state a = (mu, theta, s1, s2)
promises to hold the robots: every robot for the spanning rectangle (a hard bound,
any distribution), a fraction p of normally distributed robots for the concentration
ellipse. Both can be grown by a robot radius r (Minkowski sum with a disc of radius
r), so that whole robot bodies, not just their centres, are covered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller.region_geometry import (
    RegionKind,
    concentration_constant,
    half_axes,
    outer_polygons,
    region_scale,
    region_vertices,
    support,
    to_world,
)
from controller.state import INDEX

__all__ = [
    "Region",
    "RegionKind",
    "concentration_constant",
    "ellipse_semi_axes",
    "rectangle_half_sides",
    "region_of",
]


def rectangle_half_sides(s1: float, s2: float, n: int) -> tuple[float, float]:
    """Half sides h_k = sqrt((N - 1) s_k) of the spanning rectangle, [BK04] (21).

    Parameters
    ----------
    s1, s2 : float
        Variances, length units squared.
    n : int
        Number of robots N >= 2.

    Returns
    -------
    tuple of float
        (h1, h2), length units.
    """
    return half_axes(s1, s2, region_scale("rectangle", n=n), xp=math)


def ellipse_semi_axes(s1: float, s2: float, p: float) -> tuple[float, float]:
    """Semi-axes sqrt(c s_k) of the concentration ellipse, [BK04] (22).

    Parameters
    ----------
    s1, s2 : float
        Variances, length units squared.
    p : float
        Probability mass inside the ellipse, 0 < p < 1.

    Returns
    -------
    tuple of float
        (sqrt(c s1), sqrt(c s2)), length units, c = -2 ln(1 - p).
    """
    return half_axes(s1, s2, region_scale("ellipse", p=p), xp=math)


@dataclass(frozen=True)
class Region:
    """A rectangle or ellipse with centre mu, axis angle theta and half-axes (h1, h2), grown by r.

    Attributes
    ----------
    kind : {"rectangle", "ellipse"}
    center : tuple of float
        mu, world length units.
    theta : float
        Angle of the first axis, radians.
    half_axes : tuple of float
        (h1, h2): half sides of the rectangle or semi-axes of the ellipse, length units.
    radius : float
        Robot radius r >= 0 added around the region (Minkowski sum with a disc).
    """

    kind: RegionKind
    center: tuple[float, float]
    theta: float
    half_axes: tuple[float, float]
    radius: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("rectangle", "ellipse"):
            raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {self.kind!r}")
        if min(self.half_axes) < 0.0 or self.radius < 0.0:
            raise ValueError(
                f"region: half-axes and radius must be >= 0, got {self.half_axes}, {self.radius}"
            )

    @property
    def axes(self) -> NDArray[np.float64]:
        """Unit axis vectors e1, e2 as the columns of R(theta), shape (2, 2)."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s], [s, c]])

    def support(self, n: ArrayLike) -> NDArray[np.float64]:
        """Support function h(n) = max over the region of n . x, for directions n of shape (m, 2).

        The region lies in the half-plane n . x <= b exactly when h(n) <= b:

        - rectangle: n . mu + h1 |n . e1| + h2 |n . e2| + r ||n||,
        - ellipse: n . mu + sqrt(h1^2 (n . e1)^2 + h2^2 (n . e2)^2) + r ||n||,

        evaluated by :func:`controller.region_geometry.support` (kappa = 1, s_k = h_k^2).
        """
        n = np.atleast_2d(np.asarray(n, dtype=float))
        h1, h2 = self.half_axes
        return support(
            self.center[0], self.center[1], self.theta, h1 * h1, h2 * h2, n[:, 0], n[:, 1],
            kind=self.kind, kappa=1.0, radius=self.radius,
        )  # fmt: skip

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Which points lie in the region without the radius (closed set), shape (m,).

        Vectorised and exact: the rectangle by its box in the frame {M}, the ellipse
        by (x/h1)^2 + (y/h2)^2 <= 1 as in (22).
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        local = (points - np.asarray(self.center)) @ self.axes  # r_i = R^T (q_i - mu), (16)
        h1, h2 = self.half_axes
        tol = 1e-9 * max(h1, h2, 1.0)
        if self.kind == "rectangle":
            return (np.abs(local[:, 0]) <= h1 + tol) & (np.abs(local[:, 1]) <= h2 + tol)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = (local[:, 0] / h1) ** 2 + (local[:, 1] / h2) ** 2
        return value <= 1.0 + 1e-9

    def boundary(self, resolution: int = 64) -> NDArray[np.float64]:
        """Points on the boundary of the region without the radius, shape (m, 2).

        For the ellipse the polygon through these points is *circumscribed* (its
        vertices are pushed out by 1/cos(pi/m)), so it contains the true ellipse: a
        shapely check on it errs on the safe side (see
        :func:`controller.region_geometry.region_vertices`).
        """
        local_x, local_y = region_vertices(self.kind, *self.half_axes, resolution)
        x, y = to_world(*self.center, self.theta, local_x, local_y)
        return np.column_stack([x, y])

    def polygon(self, resolution: int = 64) -> shapely.Polygon:
        """The region grown by the radius as a shapely polygon that contains the exact set.

        The rectangle is exact without a radius; with one, and for the ellipse, the
        polygon is an outer approximation (circumscribed), so containment in free
        space checked on it implies containment of the exact region (see
        :func:`controller.region_geometry.outer_polygons`).
        """
        return outer_polygons(
            self.kind, self.center[0], self.center[1], self.theta, *self.half_axes,
            radius=self.radius, resolution=resolution,
        )[0]  # fmt: skip


def region_of(
    a: ArrayLike,
    kind: RegionKind,
    *,
    n: int | None = None,
    p: float | None = None,
    radius: float = 0.0,
) -> Region:
    """The group region of abstract state ``a``.

    Parameters
    ----------
    a : array_like, shape (5,)
        Abstract state (mu_x, mu_y, theta, s1, s2).
    kind : {"rectangle", "ellipse"}
        Spanning rectangle (21), which needs ``n``, or concentration ellipse (22),
        which needs ``p``.
    n : int, optional
        Number of robots N.
    p : float, optional
        Probability of the concentration ellipse.
    radius : float
        Robot radius added around the region.
    """
    a = np.asarray(a, dtype=float)
    s1, s2 = float(a[INDEX["s1"]]), float(a[INDEX["s2"]])
    half = half_axes(s1, s2, region_scale(kind, n=n, p=p), xp=math)
    return Region(
        kind=kind,
        center=(float(a[INDEX["mu_x"]]), float(a[INDEX["mu_y"]])),
        theta=float(a[INDEX["theta"]]),
        half_axes=half,
        radius=float(radius),
    )
