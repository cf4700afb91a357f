"""The geometry of the group regions of [BK04] Section IV-A, written once for numpy and CasADi.

The group region of a = (mu, theta, s1, s2) is the spanning rectangle (21) or the
concentration ellipse (22), with half-axes

    h_k = sqrt(kappa s_k),  kappa = N - 1 for the rectangle (21),  kappa = c = -2 ln(1 - p)
    for the ellipse (22),

along the axes e1, e2 of the group frame {M}, the columns of R(theta), grown by the
robot radius r (a Minkowski sum with a disc). Its support function h(n) = max over the
region of n . x (the standard support function of a convex set; the Minkowski sum adds
the disc's r ||n||) is

- ellipse (22): ``h(n) = n.mu + sqrt(kappa (s1 (n.e1)^2 + s2 (n.e2)^2)) + r ||n||``,
  the support function of the image of the unit disc under R diag(h1, h2);
- rectangle (21): ``h(n) = max over the four corners mu + R(theta) [+-h1, +-h2] of n .
  corner + r ||n||`` = ``n.mu + h1 |n.e1| + h2 |n.e2| + r ||n||``; the corner form is
  four smooth terms without the kink of the absolute value.

The region lies in the half-plane n . x <= b exactly when h(n) <= b. Every function
here that a solver differentiates takes the array namespace ``xp`` (``numpy``,
``casadi`` or ``math``) and uses only its elementwise arithmetic, ``sqrt``, ``cos`` and
``sin``, so the NLP (symbolic), the verifier (vectorised numpy) and
:class:`controller.Region` (one region) evaluate the same formula. The outer polygons
for shapely are numeric only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = [
    "BOUND_SIDES",
    "CORNER_SIGNS",
    "FreeSpaceFit",
    "axis_projections",
    "concentration_constant",
    "fit_in_free_space",
    "half_axes",
    "outer_polygons",
    "region_scale",
    "region_vertices",
    "support",
    "support_margins",
    "to_world",
]

RegionKind = Literal["rectangle", "ellipse"]

#: (sigma1, sigma2) of the four rectangle corners mu + R(theta) [sigma1 h1, sigma2 h2], (21),
#: counter-clockwise.
CORNER_SIGNS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))


def _check_kind(kind: str) -> None:
    if kind not in ("rectangle", "ellipse"):
        raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {kind!r}")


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


def region_scale(kind: RegionKind, *, n: int | None = None, p: float | None = None) -> float:
    """kappa of h_k = sqrt(kappa s_k): N - 1 for the rectangle (21), c(p) for the ellipse (22).

    Parameters
    ----------
    kind : {"rectangle", "ellipse"}
    n : int, optional
        Number of robots N >= 2 (the rectangle needs it).
    p : float, optional
        Probability of the concentration ellipse, 0 < p < 1 (the ellipse needs it).
    """
    _check_kind(kind)
    if kind == "rectangle":
        if n is None:
            raise ValueError("region_of: the spanning rectangle needs the robot count n")
        if n < 2:
            raise ValueError(f"robot count: expected N >= 2, got {n}")
        return float(n - 1)
    if p is None:
        raise ValueError("region_of: the concentration ellipse needs the probability p")
    return concentration_constant(p)


def half_axes(s1: Any, s2: Any, kappa: Any, xp: ModuleType = np) -> tuple[Any, Any]:
    """Half sides (21) or semi-axes (22) h_k = sqrt(kappa s_k), elementwise.

    Parameters
    ----------
    s1, s2 : float, ndarray or casadi expression
        Variances, length units squared, >= 0.
    kappa : float or casadi scalar
        See :func:`region_scale`.
    xp : module
        ``numpy``, ``casadi`` or ``math``.

    Returns
    -------
    tuple
        (h1, h2), length units.
    """
    return xp.sqrt(kappa * s1), xp.sqrt(kappa * s2)


def axis_projections(theta: Any, nx: Any, ny: Any, xp: ModuleType = np) -> tuple[Any, Any]:
    """(n . e1, n . e2) with e1, e2 the columns of R(theta), elementwise."""
    c, s = xp.cos(theta), xp.sin(theta)
    return nx * c + ny * s, -nx * s + ny * c


def support_margins(
    mu_x: Any,
    mu_y: Any,
    theta: Any,
    s1: Any,
    s2: Any,
    nx: Any,
    ny: Any,
    b: Any,
    *,
    kind: RegionKind,
    kappa: Any,
    radius: Any = 0.0,
    inflation: Any = 0.0,
    xp: ModuleType = np,
) -> list[Any]:
    """Margins b - (term) whose minimum is b - h(n), one per smooth term of the support.

    One term for the ellipse (22), four for the rectangle (21), one per corner of
    :data:`CORNER_SIGNS` (see the module docstring). The optional ``inflation``
    epsilon grows spread and radius by (1 + epsilon). All arguments broadcast
    elementwise.

    Parameters
    ----------
    mu_x, mu_y, theta, s1, s2 : float, ndarray or casadi expression
        Components of the abstract state, s1, s2 >= 0.
    nx, ny : float, ndarray or casadi expression
        Half-plane normal n (any length; unit for the exact distance).
    b : float, ndarray or casadi expression
        Half-plane offset: the half-plane is n . x <= b.
    kind : {"rectangle", "ellipse"}
    kappa, radius, inflation : float or casadi scalar
        kappa of :func:`region_scale`, robot radius r >= 0, relative growth >= 0.
    xp : module
        ``numpy``, ``casadi`` or ``math``.

    Returns
    -------
    list
        One margin (ellipse) or four (rectangle); the region lies in the half-plane
        exactly when every margin is >= 0.
    """
    _check_kind(kind)
    p1, p2 = axis_projections(theta, nx, ny, xp)
    grow = 1.0 + inflation
    base = b - (nx * mu_x + ny * mu_y) - grow * radius * xp.sqrt(nx * nx + ny * ny)
    if kind == "ellipse":
        # [BK04] (22): semi-axes sqrt(c s_k); support n.mu + sqrt(c (s1 (n.e1)^2 + s2 (n.e2)^2)).
        return [base - grow * xp.sqrt(kappa * (s1 * p1 * p1 + s2 * p2 * p2))]
    # [BK04] (21): |x_i| <= sqrt((N - 1) s1), |y_i| <= sqrt((N - 1) s2) in the frame {M}.
    h1, h2 = half_axes(s1, s2, kappa, xp)
    return [base - grow * (g1 * h1 * p1 + g2 * h2 * p2) for g1, g2 in CORNER_SIGNS]


def support(
    mu_x: Any,
    mu_y: Any,
    theta: Any,
    s1: Any,
    s2: Any,
    nx: Any,
    ny: Any,
    *,
    kind: RegionKind,
    kappa: Any,
    radius: Any = 0.0,
    xp: ModuleType = np,
) -> Any:
    """The support function h(n) = max over the grown region of n . x, elementwise.

    The maximum of the terms of :func:`support_margins` (``xp.fmin`` of the margins at
    b = 0): for the rectangle it has the kink of n.mu + h1 |n.e1| + h2 |n.e2| + r ||n||,
    so an NLP should use the smooth :func:`support_margins` instead.
    """
    terms = support_margins(
        mu_x, mu_y, theta, s1, s2, nx, ny, 0.0, kind=kind, kappa=kappa, radius=radius, xp=xp
    )
    margin = terms[0]
    for term in terms[1:]:
        margin = xp.fmin(margin, term)
    return -margin


def region_vertices(
    kind: RegionKind, h1: Any, h2: Any, resolution: int = 64
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Vertices (x, y) in the frame {M} of the outer polygon of the region without radius.

    The rectangle's four corners (21) in the order of :data:`CORNER_SIGNS`; for the
    ellipse (22) a k-gon (k = ``resolution``) *circumscribed* about it: vertices at
    angles 2 pi j / k + pi / k pushed out by 1/cos(pi/k), so that the polygon contains
    the ellipse and a shapely check on it errs on the safe side.

    Parameters
    ----------
    kind : {"rectangle", "ellipse"}
    h1, h2 : float or ndarray, shape (m, 1)
        Half-axes; broadcast against the vertex axis.
    resolution : int
        Number k of ellipse vertices.

    Returns
    -------
    x, y : ndarray, shape (4,) or (k,), or (m, 4) or (m, k)
    """
    _check_kind(kind)
    if kind == "rectangle":
        g1 = np.array([g for g, _ in CORNER_SIGNS])
        g2 = np.array([g for _, g in CORNER_SIGNS])
        return h1 * g1, h2 * g2
    t = np.linspace(0.0, 2.0 * np.pi, resolution, endpoint=False) + np.pi / resolution
    grow = 1.0 / math.cos(math.pi / resolution)
    return grow * h1 * np.cos(t), grow * h2 * np.sin(t)


def to_world(
    mu_x: Any, mu_y: Any, theta: Any, x: Any, y: Any, xp: ModuleType = np
) -> tuple[Any, Any]:
    """World coordinates mu + R(theta) (x, y) of points given in the frame {M}, elementwise."""
    c, s = xp.cos(theta), xp.sin(theta)
    return mu_x + c * x - s * y, mu_y + s * x + c * y


def outer_polygons(
    kind: RegionKind,
    mu_x: NDArray[np.float64],
    mu_y: NDArray[np.float64],
    theta: NDArray[np.float64],
    h1: NDArray[np.float64],
    h2: NDArray[np.float64],
    *,
    radius: float,
    resolution: int = 64,
) -> NDArray[np.object_]:
    """Shapely polygons that contain the regions of m states grown by the radius, shape (m,).

    The polygon of :func:`region_vertices` placed at mu, theta, then buffered by the
    radius so that the result contains the Minkowski sum with the disc.

    Parameters
    ----------
    kind : {"rectangle", "ellipse"}
    mu_x, mu_y, theta, h1, h2 : ndarray, shape (m,)
        Pose and half-axes of each region.
    radius : float
        Robot radius r >= 0.
    resolution : int
        Number of ellipse vertices k; the buffer uses 3 k / 8 segments per quarter circle.
    """
    mu_x, mu_y, theta, h1, h2 = (
        np.atleast_1d(np.asarray(v, dtype=float)) for v in (mu_x, mu_y, theta, h1, h2)
    )
    local_x, local_y = region_vertices(kind, h1[:, None], h2[:, None], resolution)
    x, y = to_world(mu_x[:, None], mu_y[:, None], theta[:, None], local_x, local_y)
    polys = shapely.polygons(np.stack([x, y], axis=-1))
    # A radius below the rounding of the coordinates makes GEOS build corners from
    # points 1e-16 apart, which shapely's predicates misjudge: treat it as 0.
    size = max(
        1.0,
        float(np.abs(mu_x).max(initial=0.0)),
        float(np.abs(mu_y).max(initial=0.0)),
        float(h1.max(initial=0.0)),
        float(h2.max(initial=0.0)),
    )
    if radius <= 1e-12 * size:
        return polys
    # buffer() places its vertices on the circle of radius r: inscribed. GEOS splits a
    # join of angle alpha into round(alpha / quantum) chords, quantum = pi/(2 q), so a
    # chord spans up to 1.5 quantum (a join of 1.49 quantum gets one chord). Grow the
    # radius by 1/cos(0.75 quantum) = 1/cos(3 pi/(8 q)) to circumscribe it; with
    # q = 3 k/8 that is 1/cos(pi/k), the same excess as the core polygon's.
    quad_segs = max(6, (3 * resolution) // 8)
    grow = 1.0 / math.cos(3.0 * math.pi / (8 * quad_segs))
    return shapely.buffer(polys, radius * grow, quad_segs=quad_segs)


# ------------------------------------------------------------------ fitting free space

#: The four sides of world bounds (xmin, ymin, xmax, ymax), in the order of the box.
BOUND_SIDES: tuple[str, ...] = ("left", "bottom", "right", "top")


@dataclass(frozen=True)
class FreeSpaceFit:
    """How a region (grown by the robot radius) sits in free space, and what would fit.

    Measured on the outer polygons of :func:`outer_polygons` (so a region reported to
    fit does fit) with shapely distances; see :func:`fit_in_free_space`.

    Attributes
    ----------
    sides : tuple of (str, float, float)
        The sides of the bounds the region crosses: (side, coordinate of the side, how
        far the region reaches past it), length units; side is one of
        :data:`BOUND_SIDES`.
    obstacles : tuple of (int, float)
        The obstacles the region crosses: (index in the list given, the shortest move of
        the region's centre that clears that obstacle alone), length units.
    largest_scale : float
        The largest factor k in [0, 1] such that the region with half-axes k h (radius
        unchanged) about the same centre lies in free space; 1 when it fits, 0 when not
        even the centre's disc of the robot radius does.
    nearest_center : tuple of float or None
        The centre nearest to the given one at which the region (same shape) lies in
        free space; None when it fits nowhere.
    center : tuple of float
        The region's centre, length units.
    """

    sides: tuple[tuple[str, float, float], ...]
    obstacles: tuple[tuple[int, float], ...]
    largest_scale: float
    nearest_center: tuple[float, float] | None
    center: tuple[float, float]

    @property
    def fits(self) -> bool:
        """True when the region lies in free space."""
        return not self.sides and not self.obstacles

    @property
    def move(self) -> tuple[float, float] | None:
        """The shortest move (dx, dy) of the centre that makes the region fit, or None."""
        if self.nearest_center is None:
            return None
        return (
            self.nearest_center[0] - self.center[0],
            self.nearest_center[1] - self.center[1],
        )

    def crossings(self, fmt=lambda x: f"{x:.3g}") -> str:
        """'crosses obstacle 2 by 1.3 and the left side of the bounds (x = -25) by 0.4'."""
        parts = [f"obstacle {k} by {fmt(depth)}" for k, depth in self.obstacles]
        axis = {"left": "x", "right": "x", "bottom": "y", "top": "y"}
        parts += [
            f"the {side} side of the bounds ({axis[side]} = {fmt(at)}) by {fmt(past)}"
            for side, at, past in self.sides
        ]
        return "crosses " + " and ".join(parts) if parts else "lies in free space"

    def remedy(self, fmt=lambda x: f"{x:.3g}") -> str:
        """'it fits moved by (1.6, -0.2) to (3.1, 4.2)' or 'it fits nowhere at this size'."""
        move = self.move
        if move is None or self.nearest_center is None:
            return "at this size it fits nowhere in free space"
        return (
            f"it fits moved by ({fmt(move[0])}, {fmt(move[1])}) to "
            f"({fmt(self.nearest_center[0])}, {fmt(self.nearest_center[1])})"
        )


def _minkowski_with(obstacle: shapely.Polygon, local: NDArray[np.float64]) -> shapely.Geometry:
    """obstacle (+) (-P): the centres at which a convex region P (vertices ``local``
    about its centre) meets the obstacle; the obstacle split into triangles when it is not
    convex (the sum of two convex polygons is the convex hull of their vertex sums)."""
    if obstacle.convex_hull.area <= obstacle.area * (1.0 + 1e-9):
        pieces = [obstacle]
    else:
        pieces = list(shapely.get_parts(shapely.constrained_delaunay_triangles(obstacle)))
    hulls = [
        shapely.MultiPoint(
            (np.asarray(piece.exterior.coords)[:-1, None, :] - local[None, :, :]).reshape(-1, 2)
        ).convex_hull
        for piece in pieces
    ]
    return shapely.union_all(hulls)


def fit_in_free_space(
    kind: RegionKind,
    center: tuple[float, float],
    theta: float,
    half: tuple[float, float],
    *,
    radius: float,
    bounds: tuple[float, float, float, float],
    obstacles: tuple[shapely.Polygon, ...] | list[shapely.Polygon],
    resolution: int = 64,
) -> FreeSpaceFit:
    """Where a region crosses the bounds or the obstacles, by how much, and what would fit.

    Parameters
    ----------
    kind : {"rectangle", "ellipse"}
    center : (float, float)
        mu, length units.
    theta : float
        Orientation of the first axis, radians.
    half : (float, float)
        Half sides (21) or semi-axes (22) h1, h2, length units.
    radius : float
        Robot radius r >= 0 (the region is grown by it).
    bounds : (xmin, ymin, xmax, ymax)
        The world bounds.
    obstacles : sequence of shapely.Polygon
        The obstacles, indexed as the caller names them.
    resolution : int
        Vertices of the ellipse's outer polygon.

    Returns
    -------
    FreeSpaceFit
        The crossings, the largest shrink factor that fits about the same centre, and
        the nearest centre at which the same region fits (the region's centres that fit
        are the bounds shrunk by the region minus each obstacle (+) (-region), a
        Minkowski sum; the nearest of them is found with shapely).
    """
    cx, cy = float(center[0]), float(center[1])

    def polygon(scale: float, x: float = cx, y: float = cy) -> shapely.Polygon:
        return outer_polygons(
            kind, np.array([x]), np.array([y]), np.array([theta]),
            np.array([scale * half[0]]), np.array([scale * half[1]]),
            radius=radius, resolution=resolution,
        )[0]  # fmt: skip

    region = polygon(1.0)
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    rx0, ry0, rx1, ry1 = region.bounds
    past = (xmin - rx0, ymin - ry0, rx1 - xmax, ry1 - ymax)
    at = (xmin, ymin, xmax, ymax)
    scale_tol = 1e-9 * max(1.0, abs(xmin), abs(ymin), abs(xmax), abs(ymax))
    sides = tuple((BOUND_SIDES[k], at[k], float(past[k])) for k in range(4) if past[k] > scale_tol)
    local = np.asarray(region.exterior.coords)[:-1] - np.array([cx, cy])
    mu = shapely.Point(cx, cy)
    hit = [
        k
        for k, obstacle in enumerate(obstacles)
        if region.intersects(obstacle) and not region.touches(obstacle)
    ]
    if not sides and not hit:  # the common case, cheap: no Minkowski sums
        return FreeSpaceFit((), (), 1.0, (cx, cy), (cx, cy))
    forbidden = [_minkowski_with(obstacle, local) for obstacle in obstacles]
    # The shortest move clearing an obstacle: mu to the boundary of O (+) (-P).
    crossed = [(k, float(forbidden[k].boundary.distance(mu))) for k in hit]
    free = shapely.box(xmin, ymin, xmax, ymax)
    if obstacles:
        free = free.difference(shapely.union_all(list(obstacles)))
    shapely.prepare(free)
    low, high = 0.0, 1.0
    if not free.covers(polygon(0.0)):
        high = 0.0
    else:
        for _ in range(40):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if free.covers(polygon(mid)) else (low, mid)
    # Centres at which the region lies inside the bounds: the box shrunk by the region.
    box = (xmin - (rx0 - cx), ymin - (ry0 - cy), xmax - (rx1 - cx), ymax - (ry1 - cy))
    nearest = None
    if box[0] <= box[2] and box[1] <= box[3]:
        centres = shapely.box(*box) if box[0] < box[2] and box[1] < box[3] else None
        if centres is None:  # a segment or a point: the region just spans the bounds
            centres = shapely.LineString([(box[0], box[1]), (box[2], box[3])])
        if forbidden:
            centres = centres.difference(shapely.union_all(forbidden))
        if not centres.is_empty:
            point = shapely.get_coordinates(shapely.shortest_line(centres, mu))[0]
            nearest = (float(point[0]), float(point[1]))
    return FreeSpaceFit(sides, tuple(crossed), float(low), nearest, (cx, cy))
