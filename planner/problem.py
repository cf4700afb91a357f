"""The planning problem: what the collocation planner is asked to solve, apart from how.

A :class:`PlanningProblem` is the contract between the scenario layer (which reads
YAML and samples the robots), the corridor layer (which chooses the convex cells)
and the transcription (which builds and solves the NLP). It holds no YAML and no
CasADi: only the start state, the goal, the region kind, the cells and the weights.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controller import STATE_DIM, STATE_NAMES, RegionKind, concentration_constant, validation
from controller.region_geometry import region_scale
from controller.validation import InvalidValue
from planner import limits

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


def _check_goal(goal: GoalSpec, name: str) -> None:
    """Each given component of the goal, with the rules of the scenario file."""
    if goal.mu is not None:
        _check_pair(goal.mu, f"{name}.mu", "a point (x, y) of two finite numbers", positive=False)
    if goal.theta is not None:
        theta = validation.finite_number(goal.theta, f"{name}.theta")
        if abs(theta) > limits.MAX_THETA:
            raise InvalidValue(
                f"{name}.theta", f"an angle with |theta| <= {limits.MAX_THETA:g} rad", goal.theta
            )
    if goal.s is not None:
        _check_pair(
            goal.s, f"{name}.s", "two variances (s1, s2), both finite and > 0", positive=True
        )
    if goal.mu is not None:
        _check_coordinates(goal.mu, f"{name}.mu", "a point (x, y)")


def _check_coordinates(value: Any, name: str, what: str) -> None:
    """Coordinates within :data:`planner.limits.MAX_COORDINATE`, as in the scenario file."""
    if max(abs(float(v)) for v in value) > limits.MAX_COORDINATE:
        raise InvalidValue(name, f"{what} with |x|, |y| <= {limits.MAX_COORDINATE:g}", tuple(value))


def _check_pair(value: Any, name: str, expected: str, *, positive: bool) -> None:
    rule = validation.positive if positive else validation.finite_number
    if not isinstance(value, tuple | list | np.ndarray) or len(value) != 2:
        raise InvalidValue(name, expected, value)
    try:
        for item in value:
            rule(item, name, expected)
    except InvalidValue:
        raise InvalidValue(name, expected, value) from None


def _check_bounds(value: Any, name: str) -> tuple[float, float, float, float]:
    expected = "(xmin, ymin, xmax, ymax) with xmin < xmax and ymin < ymax"
    if not isinstance(value, tuple | list | np.ndarray) or len(value) != 4:
        raise InvalidValue(name, expected, value)
    try:
        xmin, ymin, xmax, ymax = (validation.finite_number(v, name, expected) for v in value)
    except InvalidValue:
        raise InvalidValue(name, expected, value) from None
    if not (xmin < xmax and ymin < ymax):
        raise InvalidValue(name, expected, value)
    _check_coordinates(value, name, "coordinates")
    return xmin, ymin, xmax, ymax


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
    max_acceleration : float or None
        Every robot's top acceleration, length units per second squared, > 0; the plan
        keeps every robot of the region under it (as ``max_speed``). None: no limit.
    start_rate : ndarray, shape (5,), or None
        a_dot at t = 0, in the units of each rate: the abstract velocity the group
        already has when a plan starts in motion (a replan in the loop, so the
        tracker's command does not jump at the switch). None: at rest (a_dot(0) = 0).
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
    start_rate: NDArray[np.float64] | None = None
    max_acceleration: float | None = None

    def __post_init__(self) -> None:
        # The same rules (controller.validation) and wording as the scenario file, so a
        # value passed through the Python API is refused here, naming its field, rather
        # than deep in the region maths.
        name = "PlanningProblem"
        try:
            start = np.asarray(self.start, dtype=float)
        except (TypeError, ValueError):
            start = np.full(0, np.nan)
        if start.shape != (STATE_DIM,) or not np.all(np.isfinite(start)):
            raise InvalidValue(
                f"{name}.start",
                f"a finite abstract state of shape ({STATE_DIM},) ({', '.join(STATE_NAMES)})",
                self.start,
            )
        # A degenerate start (s1 or s2 <= 0) is not refused here: the planner's pre-checks
        # diagnose it as such ([BK04] Remark 4) and the plan says why it cannot start.
        object.__setattr__(self, "start", start)
        if self.start_rate is not None:
            rate = np.asarray(self.start_rate, dtype=float)
            if rate.shape != (STATE_DIM,) or not np.all(np.isfinite(rate)):
                raise InvalidValue(
                    f"{name}.start_rate", f"a finite abstract velocity of shape ({STATE_DIM},)",
                    self.start_rate,
                )  # fmt: skip
            object.__setattr__(self, "start_rate", rate)
        if not isinstance(self.goal, GoalSpec):
            raise InvalidValue(f"{name}.goal", "a GoalSpec", self.goal)
        _check_goal(self.goal, f"{name}.goal")
        if self.region not in ("rectangle", "ellipse"):
            raise InvalidValue(f"{name}.region", "'rectangle' or 'ellipse'", self.region)
        validation.integer(self.n_robots, f"{name}.n_robots", 3)
        validation.probability(self.probability, f"{name}.probability")
        validation.nonnegative(self.radius, f"{name}.radius")
        if not isinstance(self.cells, tuple | list) or not self.cells:
            raise InvalidValue(f"{name}.cells", "a non-empty tuple of Cell", self.cells)
        object.__setattr__(self, "cells", tuple(self.cells))
        for k, cell in enumerate(self.cells):
            if not isinstance(cell, Cell):
                raise InvalidValue(f"{name}.cells[{k}]", "a Cell", cell)
        object.__setattr__(self, "bounds", _check_bounds(self.bounds, f"{name}.bounds"))
        if not isinstance(self.obstacles, tuple | list) or not all(
            isinstance(o, shapely.Polygon) for o in self.obstacles
        ):
            raise InvalidValue(f"{name}.obstacles", "a tuple of shapely.Polygon", self.obstacles)
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        validation.nonnegative(self.energy_weight, f"{name}.energy_weight")
        validation.nonnegative(self.time_weight, f"{name}.time_weight")
        if self.horizon is None and self.time_weight <= 0.0:
            raise InvalidValue(
                f"{name}.time_weight",
                "a weight > 0 when the horizon is free (None)",
                self.time_weight,
            )
        if self.horizon is not None:
            validation.positive(self.horizon, f"{name}.horizon", "a duration > 0 s or None")
            validation.number_in(
                self.horizon, f"{name}.horizon", limits.MIN_HORIZON, limits.MAX_HORIZON,
                open_low=False, open_high=False,
                expected=f"a duration from {limits.MIN_HORIZON:g} to {limits.MAX_HORIZON:g} s "
                "(the caps in planner.limits) or None",
            )  # fmt: skip
        if self.energy_weight <= 0.0 and self.time_weight <= 0.0:
            raise InvalidValue(
                f"{name}.energy_weight", "energy or time weight > 0, with time_weight 0", 0.0
            )
        if not isinstance(self.name, str):
            raise InvalidValue(f"{name}.name", "a string", self.name)
        for field_name in ("min_pair_distance", "max_speed", "max_acceleration"):
            value = getattr(self, field_name)
            if value is not None:
                validation.positive(value, f"{name}.{field_name}", "a number > 0")
        validation.nonnegative(
            self.separation_clearance, f"{name}.separation_clearance", "a number >= 0"
        )
        if self.horizon is None and self.energy_weight == 0.0 and self.max_speed is None:
            # Without a top speed a minimum-time plan has no lower bound on its duration.
            raise InvalidValue(
                f"{name}.max_speed",
                "a robot speed limit for a minimum-time objective (free horizon, energy_weight 0)",
                None,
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
        return region_scale(self.region, n=self.n_robots, p=self.probability)

    @property
    def free_space(self) -> shapely.Geometry:
        """Bounds box minus the union of the obstacles."""
        box = shapely.box(*self.bounds)
        if not self.obstacles:
            return box
        return box.difference(shapely.union_all(self.obstacles))

    @property
    def initial_rate(self) -> NDArray[np.float64]:
        """a_dot at t = 0: ``start_rate``, or zeros (at rest)."""
        return np.zeros(STATE_DIM) if self.start_rate is None else self.start_rate
