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
from typing import Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller.state import INDEX

__all__ = [
    "Region",
    "RegionKind",
    "concentration_constant",
    "ellipse_semi_axes",
    "rectangle_half_sides",
    "region_of",
]

RegionKind = Literal["rectangle", "ellipse"]


def concentration_constant(p: float) -> float:
    """c = -2 ln(1 - p) of [BK04] (22); c(0.99) = 9.2103.

    Parameters
    ----------
    p : float
        Probability mass inside the ellipse, 0 < p < 1.
    """
    if not (0.0 < p < 1.0):
        raise ValueError(f"probability: expected 0 < p < 1, got {p!r}")
    return -2.0 * math.log1p(-p)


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
    if n < 2:
        raise ValueError(f"robot count: expected N >= 2, got {n}")
    return math.sqrt((n - 1) * s1), math.sqrt((n - 1) * s2)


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
    c = concentration_constant(p)
    return math.sqrt(c * s1), math.sqrt(c * s2)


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
        - ellipse: n . mu + sqrt(h1^2 (n . e1)^2 + h2^2 (n . e2)^2) + r ||n||.
        """
        n = np.atleast_2d(np.asarray(n, dtype=float))
        proj = n @ self.axes  # columns n . e1, n . e2
        h1, h2 = self.half_axes
        if self.kind == "rectangle":
            spread = h1 * np.abs(proj[:, 0]) + h2 * np.abs(proj[:, 1])
        else:
            spread = np.sqrt((h1 * proj[:, 0]) ** 2 + (h2 * proj[:, 1]) ** 2)
        return n @ np.asarray(self.center) + spread + self.radius * np.linalg.norm(n, axis=1)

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
        shapely check on it errs on the safe side.
        """
        h1, h2 = self.half_axes
        if self.kind == "rectangle":
            local = np.array([[h1, h2], [-h1, h2], [-h1, -h2], [h1, -h2]])
        else:
            t = np.linspace(0.0, 2.0 * np.pi, resolution, endpoint=False) + np.pi / resolution
            grow = 1.0 / math.cos(math.pi / resolution)
            local = grow * np.column_stack([h1 * np.cos(t), h2 * np.sin(t)])
        return local @ self.axes.T + np.asarray(self.center)

    def polygon(self, resolution: int = 64) -> shapely.Polygon:
        """The region grown by the radius as a shapely polygon that contains the exact set.

        The rectangle is exact without a radius; with one, and for the ellipse, the
        polygon is an outer approximation (circumscribed), so containment in free
        space checked on it implies containment of the exact region.
        """
        core = shapely.Polygon(self.boundary(resolution))
        # A radius below the rounding of the coordinates builds corners from points
        # 1e-16 apart, which shapely's predicates misjudge: treat it as 0.
        size = max(1.0, abs(self.center[0]), abs(self.center[1]), *self.half_axes)
        if self.radius <= 1e-12 * size:
            return core
        # buffer() places vertices on the circle of radius r: inscribed. GEOS splits a
        # join of angle alpha into round(alpha / quantum) chords, quantum = pi/(2 q), so
        # a chord spans up to 1.5 quantum (a join of 1.49 quantum gets one chord). Grow
        # the radius by 1/cos(0.75 quantum) = 1/cos(3 pi/(8 q)) to circumscribe it; with
        # q = 3 m/8 that is 1/cos(pi/m), the same excess as the core polygon's.
        quad_segs = max(6, (3 * resolution) // 8)
        grow = 1.0 / math.cos(3.0 * math.pi / (8 * quad_segs))
        return core.buffer(self.radius * grow, quad_segs=quad_segs)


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
    if kind == "rectangle":
        if n is None:
            raise ValueError("region_of: the spanning rectangle needs the robot count n")
        half = rectangle_half_sides(s1, s2, n)
    elif kind == "ellipse":
        if p is None:
            raise ValueError("region_of: the concentration ellipse needs the probability p")
        half = ellipse_semi_axes(s1, s2, p)
    else:
        raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {kind!r}")
    return Region(
        kind=kind,
        center=(float(a[0]), float(a[1])),
        theta=float(a[INDEX["theta"]]),
        half_axes=half,
        radius=float(radius),
    )
