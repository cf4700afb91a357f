"""The planning problem: what the collocation planner is asked to solve, apart from how.

A :class:`PlanningProblem` is the contract between the scenario layer (which reads
YAML and samples the robots), the corridor layer (which chooses the convex cells)
and the transcription (which builds and solves the NLP). It holds no YAML and no
CasADi: only the start state, the goal, the region kind, the cells and the weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import STATE_DIM, RegionKind, concentration_constant

__all__ = ["Cell", "GoalSpec", "PlanningProblem"]


@dataclass(frozen=True)
class GoalSpec:
    """What the final abstract state must be; a component left as None is free.

    Attributes
    ----------
    mu : tuple of float or None
        Final centroid, length units.
    theta : float or None
        Final orientation, radians. Met modulo the symmetry of [BK04] (29): any
        theta + k pi/2 with (s1, s2) swapped for odd k describes the same region.
        Ignored when s is given with s1 = s2 (a circle or square has no orientation).
    s : tuple of float or None
        Final variances (s1, s2), length units squared, both > 0.
    """

    mu: tuple[float, float] | None = None
    theta: float | None = None
    s: tuple[float, float] | None = None


@dataclass(frozen=True)
class Cell:
    """A convex cell of free space that the group region must stay inside during one phase.

    Attributes
    ----------
    polygon : shapely.Polygon
        Convex polygon, counter-clockwise exterior.
    label : str
        Human name used in diagnostics, e.g. ``"world.corridor[1]"`` or ``"auto cell 4"``.
    """

    polygon: shapely.Polygon
    label: str
    normals: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    offsets: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        poly = shapely.orient_polygons(self.polygon)  # counter-clockwise exterior
        coords = np.asarray(poly.exterior.coords)[:-1]
        edges = np.roll(coords, -1, axis=0) - coords
        lengths = np.linalg.norm(edges, axis=1)
        keep = lengths > 1e-12
        coords, edges, lengths = coords[keep], edges[keep], lengths[keep]
        # Outward unit normal of a counter-clockwise edge (dx, dy) is (dy, -dx) / length.
        normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / lengths[:, None]
        object.__setattr__(self, "polygon", poly)
        object.__setattr__(self, "normals", normals)
        object.__setattr__(self, "offsets", np.einsum("ij,ij->i", normals, coords))

    @property
    def halfplanes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n, b) with unit outward normals n, shape (m, 2), and offsets b, shape (m,).

        The cell is {x : n_j . x <= b_j for all j}; half-plane j is the edge from
        vertex j to vertex j + 1 of the counter-clockwise exterior.
        """
        return self.normals, self.offsets


def _finite(value: object, *, positive: bool) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return False
    return value > 0.0 if positive else value >= 0.0


@dataclass(frozen=True)
class PlanningProblem:
    """A corridor planning problem on the abstract manifold of [BK04].

    Attributes
    ----------
    start : ndarray, shape (5,)
        phi(q(0)) of the initial robots, [BK04] (15), (28), (29).
    goal : GoalSpec
        Final state; unspecified components are free.
    region : {"rectangle", "ellipse"}
        Spanning rectangle (21) or concentration ellipse (22).
    n_robots : int
        N, >= 3.
    probability : float
        p of the concentration ellipse (ignored for the rectangle).
    radius : float
        Robot body radius r >= 0, length units: the region is grown by r.
    cells : tuple of Cell
        The route: phase k keeps the region inside cells[k]; consecutive cells overlap.
    bounds : tuple of float
        (xmin, ymin, xmax, ymax) of the world.
    obstacles : tuple of shapely.Polygon
        Obstacles; free space is the bounds box minus their union.
    horizon : float or None
        Total duration in seconds, or None for a free final time.
    energy_weight, time_weight : float
        Weights of the ensemble kinetic energy and of the duration in the cost.
    name : str
        Scenario name, for reports.
    min_pair_distance : float or None
        d0, the start formation's smallest centre distance, length units, > 0
        (computed once by the caller, e.g. with scipy's cKDTree). None: unknown (point
        robots); then no separation is imposed, only reported.
    separation_clearance : float
        Gap kept between robot bodies on top of 2 r, length units, >= 0: the plan keeps
        every pair at least 2 r + clearance apart ([BK04] Remark 6).
    max_speed : float or None
        Every robot's top speed, length units per second, > 0; the plan keeps every
        robot of the region (all of the rectangle (21), those inside the ellipse (22))
        under it. None: no speed limit.
    """

    start: NDArray[np.float64]
    goal: GoalSpec
    region: RegionKind
    n_robots: int
    probability: float
    radius: float
    cells: tuple[Cell, ...]
    bounds: tuple[float, float, float, float]
    obstacles: tuple[shapely.Polygon, ...] = ()
    horizon: float | None = None
    energy_weight: float = 1.0
    time_weight: float = 0.0
    name: str = "unnamed"
    min_pair_distance: float | None = None
    separation_clearance: float = 0.0
    max_speed: float | None = None

    def __post_init__(self) -> None:
        start = np.asarray(self.start, dtype=float)
        if start.shape != (STATE_DIM,) or not np.all(np.isfinite(start)):
            raise ValueError(f"start: expected a finite abstract state of shape (5,), got {start}")
        object.__setattr__(self, "start", start)
        if self.region not in ("rectangle", "ellipse"):
            raise ValueError(f"region: expected 'rectangle' or 'ellipse', got {self.region!r}")
        if self.n_robots < 3:
            raise ValueError(f"n_robots: expected N >= 3, got {self.n_robots}")
        if not self.cells:
            raise ValueError("cells: expected at least one corridor cell, got none")
        if self.horizon is None and self.time_weight <= 0.0:
            raise ValueError("time_weight: a free horizon needs a time weight > 0")
        if self.horizon is not None and not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon: expected a duration > 0, got {self.horizon!r}")
        for name in ("min_pair_distance", "max_speed"):
            value = getattr(self, name)
            if value is not None and not _finite(value, positive=True):
                raise ValueError(f"PlanningProblem.{name}: expected a number > 0, got {value!r}")
        if not _finite(self.separation_clearance, positive=False):
            raise ValueError(
                "PlanningProblem.separation_clearance: expected a number >= 0, "
                f"got {self.separation_clearance!r}"
            )
        if self.horizon is None and self.energy_weight == 0.0 and self.max_speed is None:
            raise ValueError(
                "max_speed: a minimum-time objective (free horizon, energy_weight 0) needs "
                "a robot speed limit, got none"
            )

    @property
    def c(self) -> float:
        """c = -2 ln(1 - p) of [BK04] (22)."""
        return concentration_constant(self.probability)

    @property
    def scale(self) -> float:
        """kappa with half-axes h_k = sqrt(kappa s_k).

        N - 1 for the spanning rectangle (21), c for the concentration ellipse (22).
        """
        return float(self.n_robots - 1) if self.region == "rectangle" else self.c

    @property
    def free_space(self) -> shapely.Geometry:
        """Bounds box minus the union of the obstacles."""
        box = shapely.box(*self.bounds)
        if not self.obstacles:
            return box
        return box.difference(shapely.union_all(self.obstacles))
