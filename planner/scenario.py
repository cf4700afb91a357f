"""Scenario files: the YAML schema, its validation, bundled scenarios, and the planning problem.

A scenario is a YAML file that says how many robots start where, which group region
of [BK04] Section IV-A abstracts them (the spanning rectangle (21) or the concentration
ellipse (22)), the world (bounds, obstacles, corridor cells), the goal and the cost.
:func:`load_scenario` reads it with ``yaml.safe_load`` and validates everything that can
be seen without solving; any problem is a :class:`ScenarioError` with one line naming
the key path, what was expected and what came::

    robots.count: expected an integer >= 3, got -5
    world.corridor[1]: cell is not convex
    robots.cuont: unknown key (did you mean 'count'?)

:meth:`Scenario.to_problem` turns a valid scenario into the
:class:`planner.problem.PlanningProblem` that the collocation planner solves.

``swarmplan schema`` prints the JSON Schema of the format; ``swarmplan schema --write``
regenerates ``planner/scenario.schema.json``, the copy shipped with the package.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import shapely
import yaml
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    model_validator,
)

from controller import DegenerateShapeError, abstract_state
from controller.tracking import TrackingOptions
from planner.options import PlannerOptions
from planner.problem import Cell, GoalSpec, PlanningProblem

__all__ = [
    "MAX_ROBOTS",
    "Scenario",
    "ScenarioError",
    "bundled_scenarios",
    "load_scenario",
    "scenario_schema",
    "validate_scenario",
]

#: The largest robot count accepted: N x 2 float64 positions take 16 N bytes, and the
#: tracking simulation keeps a few such arrays; 5e7 robots is already ~0.8 GB each.
MAX_ROBOTS = 50_000_000

_REPO_SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line ``key.path: expected ..., got``."""


class _At(ValueError):
    """A validation failure below the key being validated, at ``subpath`` (e.g. ``"[2]"``)."""

    def __init__(self, subpath: str, message: str) -> None:
        super().__init__(message)
        self.subpath = subpath
        self.message = message


# --------------------------------------------------------------------------- display


def _show(value: Any) -> str:
    """Render a YAML value the way the user wrote it: lists in brackets, true/false, null."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:g}" if value == int(value) and abs(value) < 1e15 else repr(value)
    if isinstance(value, list | tuple):
        text = "[" + ", ".join(_show(v) for v in value) + "]"
        return text if len(text) <= 120 else text[:117] + "..."
    if isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {_show(v)}" for k, v in value.items()) + "}"
        return text if len(text) <= 120 else text[:117] + "..."
    if isinstance(value, str):
        return repr(value)
    return repr(value)


def _kind(value: Any) -> str:
    """A short name of what came, for messages about the wrong kind of value."""
    if isinstance(value, bool):
        return f"a boolean ({_show(value)})"
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return f"a string ({_show(value)})"
    if isinstance(value, list):
        return f"a list ({_show(value)})"
    if isinstance(value, dict):
        return f"a mapping ({_show(value)})"
    return _show(value)


# --------------------------------------------------------------------------- leaf checks


def _number(value: Any, what: str = "a finite number") -> float:
    """A finite real number; YAML booleans and strings are refused, not converted."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected {what}, got {_kind(value)}")
    if not math.isfinite(value):
        raise ValueError(f"expected {what}, got {_show(value)}")
    return float(value)


def _real(value: Any) -> float:
    return _number(value)


def _nonnegative(value: Any) -> float:
    x = _number(value, "a finite number >= 0")
    if x < 0.0:
        raise ValueError(f"expected a finite number >= 0, got {_show(value)}")
    return x


def _positive(value: Any) -> float:
    x = _number(value, "a finite number > 0")
    if x <= 0.0:
        raise ValueError(f"expected a finite number > 0, got {_show(value)}")
    return x


def _open_unit(value: Any) -> float:
    x = _number(value, "a probability 0 < p < 1")
    if not 0.0 < x < 1.0:
        raise ValueError(f"expected a probability 0 < p < 1, got {_show(value)}")
    return x


def _integer(value: Any, minimum: int, maximum: int | None = None) -> int:
    what = f"an integer >= {minimum}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected {what}, got {_kind(value)}")
    if isinstance(value, float) and not (math.isfinite(value) and value == int(value)):
        raise ValueError(f"expected {what}, got {_show(value)}")
    n = int(value)
    if n < minimum:
        raise ValueError(f"expected {what}, got {_show(value)}")
    if maximum is not None and n > maximum:
        raise ValueError(
            f"expected at most {maximum:.0e} robots (their positions alone would take "
            f"{16 * n / 1e9:.1f} GB, beyond what this machine can simulate), got {n}"
        )
    return n


def _robot_count(value: Any) -> int:
    return _integer(value, 3, MAX_ROBOTS)


def _seed(value: Any) -> int:
    return _integer(value, 0)


def _sequence(value: Any, what: str) -> list:
    if not isinstance(value, list | tuple):
        raise ValueError(f"expected {what}, got {_kind(value)}")
    return list(value)


def _number_pair(value: Any, what: str, *, positive: bool = False) -> tuple[float, float]:
    """Two finite numbers (both > 0 if ``positive``), or a ValueError saying ``what``."""
    items = _sequence(value, what)
    if len(items) != 2:
        raise ValueError(f"expected {what}, got {_show(value)}")
    for item in items:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ValueError(f"expected {what}, got {_show(value)}")
        if positive and item <= 0:
            raise ValueError(f"expected {what}, got {_show(value)}")
    return float(items[0]), float(items[1])


def _point(value: Any) -> tuple[float, float]:
    return _number_pair(value, "a point [x, y] of two finite numbers")


def _positive_pair(value: Any) -> tuple[float, float]:
    return _number_pair(value, "two variances [s1, s2], both finite and > 0", positive=True)


def _spd_matrix(value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    what = "a symmetric positive definite 2 x 2 matrix"
    rows = _sequence(value, what)
    if len(rows) != 2 or not all(isinstance(r, list | tuple) and len(r) == 2 for r in rows):
        raise ValueError(f"expected {what}, got {_show(value)}")
    flat = [x for r in rows for x in r]
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in flat) or not all(
        math.isfinite(x) for x in flat
    ):
        raise ValueError(f"expected {what}, got {_show(value)}")
    M = np.array(rows, dtype=float)
    scale = max(float(np.max(np.abs(M))), np.finfo(float).tiny)
    if abs(M[0, 1] - M[1, 0]) > 1e-12 * scale or np.min(np.linalg.eigvalsh(M)) <= 0.0:
        raise ValueError(f"expected {what}, got {_show(value)}")
    return (float(M[0, 0]), float(M[0, 1])), (float(M[1, 0]), float(M[1, 1]))


def _bounds(value: Any) -> tuple[float, float, float, float]:
    what = "[xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax"
    items = _sequence(value, what)
    if len(items) != 4 or any(
        isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) for x in items
    ):
        raise ValueError(f"expected {what}, got {_show(value)}")
    xmin, ymin, xmax, ymax = (float(x) for x in items)
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"expected {what}, got {_show(value)}")
    return xmin, ymin, xmax, ymax


def _polygon_vertices(value: Any, subpath: str, *, convex: bool) -> tuple[tuple[float, float], ...]:
    """Vertices of a simple polygon with positive area (convex if asked), validated."""
    what = "a polygon [[x, y], ...] with at least 3 vertices"
    if not isinstance(value, list | tuple):
        raise _At(subpath, f"expected {what}, got {_kind(value)}")
    if len(value) < 3:
        raise _At(subpath, f"expected {what}, got {len(value)} vertices")
    vertices = []
    for j, v in enumerate(value):
        try:
            vertices.append(_point(v))
        except ValueError as err:
            raise _At(f"{subpath}[{j}]", str(err)) from None
    if len(vertices) > 3 and vertices[0] == vertices[-1]:
        vertices.pop()  # a closed ring: drop the repeated first vertex
    poly = shapely.Polygon(vertices)
    spread = np.asarray(vertices) - np.mean(vertices, axis=0)
    if np.linalg.matrix_rank(spread, tol=1e-12 * max(float(np.max(np.abs(spread))), 1e-300)) < 2:
        raise _At(subpath, f"polygon has zero area (all vertices on one line): {_show(value)}")
    if not poly.is_valid or not poly.exterior.is_simple:
        raise _At(subpath, f"polygon is not simple (its edges cross or touch): {_show(value)}")
    if poly.area <= 1e-12 * max(poly.length**2, np.finfo(float).tiny):
        raise _At(subpath, f"polygon has zero area: {_show(value)}")
    if convex:
        hull = poly.convex_hull.area
        if poly.area < hull * (1.0 - 1e-9):
            raise _At(
                subpath,
                f"cell is not convex (area {poly.area:.4g}, convex hull {hull:.4g})",
            )
    return tuple(vertices)


def _obstacles(value: Any) -> tuple[tuple[tuple[float, float], ...], ...]:
    if value is None:
        return ()
    items = _sequence(value, "a list of polygons [[[x, y], ...], ...]")
    return tuple(_polygon_vertices(p, f"[{i}]", convex=False) for i, p in enumerate(items))


def _corridor(value: Any) -> tuple[tuple[tuple[float, float], ...], ...] | Literal["auto"] | None:
    if value is None or value == "auto":
        return value
    what = "'auto' or a list of convex cells [[[x, y], ...], ...]"
    if not isinstance(value, list | tuple):
        raise ValueError(f"expected {what}, got {_kind(value)}")
    if len(value) == 0:
        raise ValueError(f"expected {what}, got an empty list")
    return tuple(_polygon_vertices(p, f"[{i}]", convex=True) for i, p in enumerate(value))


def _positions(value: Any) -> tuple[tuple[float, float], ...]:
    items = _sequence(value, "a list of robot positions [[x, y], ...]")
    out = []
    for i, v in enumerate(items):
        try:
            out.append(_point(v))
        except ValueError as err:
            raise _At(f"[{i}]", str(err)) from None
    return tuple(out)


def _horizon(value: Any) -> float | Literal["free"]:
    if value == "free":
        return "free"
    what = "a duration > 0 (seconds) or 'free'"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected {what}, got {_kind(value)}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"expected {what}, got {_show(value)}")
    return float(value)


def _region_kind(value: Any) -> str:
    if value not in ("ellipse", "rectangle"):
        raise ValueError(f"expected 'ellipse' or 'rectangle', got {_kind(value)}")
    return value


def _name(value: Any) -> str:
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", value):
        raise ValueError(
            "expected a name of letters, digits, '.', '_' or '-' (it names the output "
            f"folder), got {_kind(value)}"
        )
    return value


Real = Annotated[float, BeforeValidator(_real)]
NonNegative = Annotated[float, BeforeValidator(_nonnegative)]
Positive = Annotated[float, BeforeValidator(_positive)]
Point = Annotated[tuple[float, float], BeforeValidator(_point)]
Vertices = tuple[tuple[float, float], ...]


# --------------------------------------------------------------------------- models


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class NormalInitial(_Model):
    """Robots sampled from a normal distribution N(mean, cov), the setting of [BK04] (22)."""

    mean: Point = Field(description="Mean [x, y], length units.")
    cov: Annotated[
        tuple[tuple[float, float], tuple[float, float]], BeforeValidator(_spd_matrix)
    ] = Field(description="Covariance 2 x 2, symmetric positive definite, length units squared.")


class UniformInitial(_Model):
    """Robots sampled uniformly in the box [low, high]."""

    low: Point = Field(description="Lower corner [x, y].")
    high: Point = Field(description="Upper corner [x, y], > low in both coordinates.")

    @model_validator(mode="after")
    def _ordered(self) -> UniformInitial:
        if not (self.low[0] < self.high[0] and self.low[1] < self.high[1]):
            raise _At(
                ".high",
                f"expected a corner above and right of low {_show(list(self.low))}, "
                f"got {_show(list(self.high))}",
            )
        return self


class InitialPositions(_Model):
    """Where the robots start: exactly one of ``normal``, ``uniform``, ``positions``."""

    normal: NormalInitial | None = None
    uniform: UniformInitial | None = None
    positions: Annotated[Vertices, BeforeValidator(_positions)] | None = Field(
        default=None, description="Explicit positions [[x, y], ...], exactly robots.count rows."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> InitialPositions:
        given = [k for k in ("normal", "uniform", "positions") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "expected exactly one of 'normal', 'uniform', 'positions', got "
                + (", ".join(repr(k) for k in given) if given else "none")
            )
        return self


class Robots(_Model):
    """The robots: how many, their body radius, where they start."""

    count: Annotated[int, BeforeValidator(_robot_count)] = Field(
        description=f"N, the number of robots, 3 <= N <= {MAX_ROBOTS}."
    )
    seed: Annotated[int, BeforeValidator(_seed)] = Field(
        default=0, description="Seed of the sampled initial positions."
    )
    radius: NonNegative = Field(
        default=0.0, description="Robot body radius r >= 0, length units; regions grow by r."
    )
    initial: InitialPositions

    @model_validator(mode="after")
    def _positions_fit(self) -> Robots:
        rows = self.initial.positions
        if rows is None:
            return self
        if len(rows) != self.count:
            raise _At(
                ".initial.positions",
                f"expected exactly robots.count = {self.count} rows, got {len(rows)}",
            )
        try:
            abstract_state(np.asarray(rows))
        except DegenerateShapeError:
            raise _At(
                ".initial.positions",
                f"expected robots not all on one line (s2 > 0, [BK04] Remark 4), got all "
                f"{len(rows)} on a line",
            ) from None
        return self


class Abstraction(_Model):
    """Which group region of [BK04] Section IV-A abstracts the robots."""

    region: Annotated[Literal["ellipse", "rectangle"], BeforeValidator(_region_kind)] = Field(
        default="ellipse",
        description="'ellipse': concentration ellipse (22); 'rectangle': spanning rectangle (21).",
    )
    probability: Annotated[float, BeforeValidator(_open_unit)] = Field(
        default=0.99,
        description="p of the concentration ellipse (22), 0 < p < 1; unused for the rectangle.",
    )


class World(_Model):
    """The planar world: bounds, obstacles, and the corridor of convex cells."""

    bounds: Annotated[tuple[float, float, float, float], BeforeValidator(_bounds)] = Field(
        description="[xmin, ymin, xmax, ymax], length units."
    )
    obstacles: Annotated[tuple[Vertices, ...], BeforeValidator(_obstacles)] = Field(
        default=(), description="Simple polygons [[[x, y], ...], ...] inside the bounds."
    )
    corridor: (
        Annotated[tuple[Vertices, ...] | Literal["auto"], BeforeValidator(_corridor)] | None
    ) = Field(
        default=None,
        description=(
            "Ordered convex cells, consecutive ones overlapping, inside the bounds and clear of "
            "the obstacles; or 'auto' (also when omitted) for an automatic corridor."
        ),
    )

    @model_validator(mode="after")
    def _geometry(self) -> World:
        box = shapely.box(*self.bounds)
        slack = 1e-9 * max(box.length, 1.0)
        inside = box.buffer(slack, join_style="mitre")
        obstacles = [shapely.Polygon(v) for v in self.obstacles]

        def check_inside(key: str, what: str, poly: shapely.Polygon) -> None:
            if not inside.contains(poly):
                raise _At(
                    key,
                    f"expected {what} inside world.bounds {_show(list(self.bounds))}, "
                    f"got one reaching outside (its bounds {_show(list(poly.bounds))})",
                )

        for i, poly in enumerate(obstacles):
            check_inside(f".obstacles[{i}]", "a polygon", poly)
        if not isinstance(self.corridor, tuple):
            return self
        cells = [shapely.Polygon(v) for v in self.corridor]
        for k, cell in enumerate(cells):
            check_inside(f".corridor[{k}]", "a cell", cell)
            for i, obstacle in enumerate(obstacles):
                overlap = cell.intersection(obstacle).area
                if overlap > 1e-9 * cell.area:
                    raise _At(
                        f".corridor[{k}]",
                        f"cell crosses world.obstacles[{i}] (overlap area {overlap:.4g})",
                    )
            if k > 0:
                overlap = cell.intersection(cells[k - 1]).area
                if overlap <= 1e-9 * min(cell.area, cells[k - 1].area):
                    raise _At(
                        f".corridor[{k}]",
                        f"expected a cell overlapping world.corridor[{k - 1}] (consecutive "
                        "cells must share an area to pass from one to the next), got no overlap",
                    )
        return self


class Goal(_Model):
    """The final abstract state; any component left out is free."""

    mu: Point | None = Field(default=None, description="Final centroid [x, y].")
    theta: Real | None = Field(default=None, description="Final orientation, radians.")
    s: Annotated[tuple[float, float], BeforeValidator(_positive_pair)] | None = Field(
        default=None, description="Final variances [s1, s2], both > 0, length units squared."
    )


class Time(_Model):
    """The duration of the motion."""

    horizon: Annotated[float | Literal["free"], BeforeValidator(_horizon)] = Field(
        description="Total duration in seconds, or 'free' (then objective.time must be > 0)."
    )


class Objective(_Model):
    """Weights of the cost: ensemble kinetic energy and duration."""

    energy: NonNegative = Field(default=1.0, description="Weight of the ensemble energy.")
    time: NonNegative = Field(default=0.0, description="Weight of the duration.")


def _dataclass_fields_input(cls: type, value: Any, subpath: str = "") -> None:
    """Refuse booleans and strings where a dataclass field wants a number.

    pydantic's lax mode would turn ``true`` into 1 and ``"3"`` into 3; a scenario file
    should say what it means.
    """
    if not isinstance(value, dict):
        return
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name not in value or not f.init:
            continue
        item = value[f.name]
        hint = hints.get(f.name)
        args = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
        if typing.get_origin(hint) is typing.Union:
            args = typing.get_args(hint)
        numeric = any(a in (int, float) for a in args)
        if numeric and bool not in args and isinstance(item, bool | str):
            raise _At(f".{subpath}{f.name}", f"expected a number, got {_kind(item)}")
        if bool in args and not isinstance(item, bool) and item is not None:
            raise _At(f".{subpath}{f.name}", f"expected true or false, got {_kind(item)}")
        nested = [a for a in args if dataclasses.is_dataclass(a)]
        if nested and isinstance(item, dict):
            _dataclass_fields_input(nested[0], item, f"{subpath}{f.name}.")


def _strict_planner(value: Any) -> Any:
    _dataclass_fields_input(PlannerOptions, value)
    return value


def _strict_simulation(value: Any) -> Any:
    _dataclass_fields_input(TrackingOptions, value)
    return value


class Scenario(_Model):
    """A validated scenario, mirroring the YAML file key by key.

    Build it with :func:`load_scenario` (a file or a bundled name) or
    :func:`validate_scenario` (a parsed mapping); both raise :class:`ScenarioError`.
    (``Scenario.model_validate`` itself raises pydantic's ``ValidationError``.)
    """

    name: Annotated[str, BeforeValidator(_name)] = Field(
        default="unnamed", description="Scenario name; names the output folder out/<name>."
    )
    robots: Robots
    abstraction: Abstraction = Abstraction()
    world: World
    goal: Goal = Goal()
    time: Time
    objective: Objective = Objective()
    planner: Annotated[PlannerOptions, BeforeValidator(_strict_planner)] = Field(
        default_factory=PlannerOptions,
        description="Settings of the collocation planner (planner.options.PlannerOptions).",
    )
    simulation: Annotated[TrackingOptions, BeforeValidator(_strict_simulation)] = Field(
        default_factory=TrackingOptions,
        description="Settings of the closed-loop simulation (controller.tracking.TrackingOptions).",
    )

    _positions: NDArray[np.float64] | None = PrivateAttr(default=None)
    _start: NDArray[np.float64] | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if self.time.horizon == "free" and self.objective.time <= 0.0:
            raise _At(
                "objective.time",
                "expected a weight > 0 when time.horizon is 'free' (else the duration is "
                f"unbounded), got {_show(self.objective.time)}",
            )
        if self.objective.energy <= 0.0 and self.objective.time <= 0.0:
            raise _At("objective", "expected energy or time weight > 0, got both 0")
        for i, failure in enumerate(self.simulation.failures):
            if not 0 <= failure.robot < self.robots.count:
                raise _At(
                    f"simulation.failures[{i}].robot",
                    f"expected a robot index in 0..{self.robots.count - 1} "
                    f"(robots.count = {self.robots.count}), got {failure.robot}",
                )
        if self.goal.mu is not None:
            xmin, ymin, xmax, ymax = self.world.bounds
            x, y = self.goal.mu
            if not (xmin < x < xmax and ymin < y < ymax):
                raise _At(
                    "goal.mu",
                    f"expected a point inside world.bounds {_show(list(self.world.bounds))}, "
                    f"got {_show([x, y])}",
                )
            point = shapely.Point(x, y)
            for i, vertices in enumerate(self.world.obstacles):
                if shapely.Polygon(vertices).intersects(point):
                    raise _At(
                        "goal.mu",
                        f"expected a point in free space, got {_show([x, y])} inside "
                        f"world.obstacles[{i}]",
                    )
        return self

    # ------------------------------------------------------------------ derived data

    def initial_positions(self) -> NDArray[np.float64]:
        """Initial robot positions, sampled once from ``robots.seed`` and cached.

        Returns
        -------
        ndarray, shape (N, 2)
            A read-only array; copy it before changing it.
        """
        if self._positions is None:
            init, n = self.robots.initial, self.robots.count
            rng = np.random.default_rng(self.robots.seed)
            if init.normal is not None:
                q = rng.multivariate_normal(init.normal.mean, init.normal.cov, size=n)
            elif init.uniform is not None:
                q = rng.uniform(init.uniform.low, init.uniform.high, size=(n, 2))
            else:
                q = np.array(init.positions, dtype=float)
            q.setflags(write=False)
            self._positions = q
        return self._positions

    def start_state(self) -> NDArray[np.float64]:
        """phi(q(0)) of the initial robots, [BK04] (15), (28), (29), shape (5,) (a copy)."""
        if self._start is None:
            self._start = abstract_state(self.initial_positions())
        return self._start.copy()

    def obstacle_polygons(self) -> tuple[shapely.Polygon, ...]:
        """The obstacles as shapely polygons, in the order of ``world.obstacles``."""
        return tuple(shapely.Polygon(v) for v in self.world.obstacles)

    def free_space(self) -> shapely.Geometry:
        """The bounds box minus the union of the obstacles."""
        box = shapely.box(*self.world.bounds)
        obstacles = self.obstacle_polygons()
        return box.difference(shapely.union_all(obstacles)) if obstacles else box

    def corridor_cells(self) -> tuple[Cell, ...] | None:
        """The hand-made corridor as :class:`planner.problem.Cell`s, or None when automatic."""
        if not isinstance(self.world.corridor, tuple):
            return None
        return tuple(
            Cell(shapely.Polygon(v), f"world.corridor[{k}]")
            for k, v in enumerate(self.world.corridor)
        )

    @property
    def automatic_corridor(self) -> bool:
        """True when ``world.corridor`` is 'auto' or omitted."""
        return not isinstance(self.world.corridor, tuple)

    def goal_spec(self) -> GoalSpec:
        """The goal as a :class:`planner.problem.GoalSpec`."""
        g = self.goal
        return GoalSpec(mu=g.mu, theta=g.theta, s=g.s)

    def to_problem(self, cells: tuple[Cell, ...] | None = None) -> PlanningProblem:
        """The :class:`planner.problem.PlanningProblem` of this scenario.

        Parameters
        ----------
        cells : tuple of Cell, optional
            The corridor; defaults to :meth:`corridor_cells`. Required when the
            corridor is automatic (pass the cells of a route of ``find_corridor``).

        Raises
        ------
        ValueError
            If the corridor is automatic and no cells are given.
        """
        if cells is None:
            cells = self.corridor_cells()
        if cells is None:
            raise ValueError(
                "world.corridor: the corridor is automatic; pass cells=... "
                "(a route of planner.corridor.find_corridor)"
            )
        horizon = self.time.horizon
        return PlanningProblem(
            start=self.start_state(),
            goal=self.goal_spec(),
            region=self.abstraction.region,
            n_robots=self.robots.count,
            probability=self.abstraction.probability,
            radius=self.robots.radius,
            cells=tuple(cells),
            bounds=self.world.bounds,
            obstacles=self.obstacle_polygons(),
            horizon=None if horizon == "free" else float(horizon),
            energy_weight=self.objective.energy,
            time_weight=self.objective.time,
            name=self.name,
        )


# --------------------------------------------------------------------------- errors


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif out:
            out += f".{part}"
        else:
            out = str(part)
    return out


def _join(path: str, subpath: str) -> str:
    if not subpath:
        return path
    if subpath.startswith(("[", ".")):
        return (path + subpath).lstrip(".")
    return f"{path}.{subpath}" if path else subpath


def _known_keys(loc: tuple) -> list[str]:
    """The field names of the model or dataclass that the key at ``loc[-1]`` was given to."""
    current: Any = Scenario
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if isinstance(current, type) and issubclass(current, BaseModel):
            field = current.model_fields.get(part)
            hint = field.annotation if field is not None else None
        elif dataclasses.is_dataclass(current):
            hint = typing.get_type_hints(current).get(part)
        else:
            return []
        current = None
        for arg in (hint, *typing.get_args(hint)):
            if isinstance(arg, type) and (
                issubclass(arg, BaseModel) or dataclasses.is_dataclass(arg)
            ):
                current = arg
                break
        if current is None:
            return []
    if isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    if dataclasses.is_dataclass(current):
        return [f.name for f in dataclasses.fields(current) if f.init]
    return []


def _message(error: dict) -> str:
    """One line ``key.path: expected ..., got ...`` from one pydantic error."""
    loc = tuple(error["loc"])
    path = _path(loc)
    kind = error["type"]
    cause = (error.get("ctx") or {}).get("error")
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        known = _known_keys(loc)
        close = difflib.get_close_matches(str(loc[-1]), known, n=1)
        hint = (
            f" (did you mean {close[0]!r}?)"
            if close
            else (f" (known keys: {', '.join(known)})" if known else "")
        )
        return f"{path}: unknown key{hint}"
    if kind in ("missing", "missing_argument"):
        return f"{path}: missing required key"
    if isinstance(cause, _At):
        return f"{_join(path, cause.subpath)}: {cause.message}"
    if isinstance(cause, Exception):
        text = str(cause)
        # A dataclass __post_init__ names its own field ("gains.k_theta: ..."): prefix the
        # scenario key above it so the path is complete.
        head, _, rest = text.partition(":")
        if rest and re.fullmatch(r"[A-Za-z_][\w.\[\]]*", head):
            # "planner.degree: ..." raised for the key planner, or "failures[].time: ..."
            # for simulation.failures[0]: do not say the key twice.
            names = [part for part in loc if isinstance(part, str)]
            first = re.match(r"[A-Za-z_]\w*(\[\d*\])?", head)
            if names and first and first.group(0).split("[")[0] == names[-1]:
                return f"{path}{'.' if head[first.end() :].strip('.') else ''}" + (
                    f"{head[first.end() :].lstrip('.')}:{rest}"
                )
            return f"{_join(path, head)}:{rest}"
        return f"{path}: {text}" if path else text
    if kind in ("model_type", "dataclass_type", "model_attributes_type"):
        return f"{path}: expected a mapping of keys, got {_kind(error['input'])}"
    msg = error["msg"]
    msg = re.sub(r"^Input should be ", "expected ", msg)
    return f"{path or 'scenario'}: {msg}, got {_kind(error['input'])}"


def validate_scenario(data: Any, *, name: str | None = None) -> Scenario:
    """Validate a mapping (a parsed YAML document) into a :class:`Scenario`.

    Parameters
    ----------
    data : dict
        The parsed document.
    name : str, optional
        Name used when the document has no ``name`` key (the file stem).

    Raises
    ------
    ScenarioError
        With one line naming the first problem found.
    """
    if not isinstance(data, dict):
        raise ScenarioError(
            f"scenario: expected a mapping of keys at the top level, got {_kind(data)}"
        )
    if name is not None and "name" not in data:
        data = {"name": name, **data}
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        errors = err.errors()
        line = _message(errors[0])
        if len(errors) > 1:
            line += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
        raise ScenarioError(line) from None


def bundled_scenarios() -> dict[str, Path]:
    """The bundled scenarios by name (file stem), from the wheel or from the checkout.

    Returns
    -------
    dict of str to Path
        Sorted by name.
    """
    folders = []
    try:
        import planner.scenarios as package  # in a wheel: ./scenarios ships as planner.scenarios

        folders.extend(Path(p) for p in package.__path__)
    except ImportError:
        pass
    folders.append(_REPO_SCENARIOS)
    found: dict[str, Path] = {}
    for folder in folders:
        if folder.is_dir():
            for path in sorted(folder.glob("*.yaml")):
                found.setdefault(path.stem, path)
    return dict(sorted(found.items()))


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Read and validate a scenario from a YAML file or a bundled name.

    Parameters
    ----------
    path_or_name : str or Path
        A path to a ``.yaml`` file, or the name of a bundled scenario such as
        ``"paper-tunnel-ellipse"`` (see :func:`bundled_scenarios`).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file is missing, empty, not YAML, not a mapping, or invalid; the message
        is one line naming the key path.
    """
    path = Path(path_or_name)
    if not path.is_file():
        bundled = bundled_scenarios()
        if str(path_or_name) in bundled:
            path = bundled[str(path_or_name)]
        elif path.exists():
            raise ScenarioError(f"{path}: expected a scenario file, got a directory")
        else:
            close = difflib.get_close_matches(str(path_or_name), list(bundled), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"{path_or_name}: no such file and no bundled scenario of that name{hint}"
            )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(
            f"{path}: cannot read the file ({err.__class__.__name__}: {err})"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ScenarioError(f"{path}: not valid YAML{where}: {problem}") from None
    if data is None:
        raise ScenarioError(f"{path}: expected a scenario mapping, got an empty file")
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{path}: expected a mapping of keys at the top level, got {_kind(data)}"
        )
    return validate_scenario(data, name=path.stem)


def scenario_schema() -> str:
    """The JSON Schema of the scenario format, as the text of ``planner/scenario.schema.json``."""
    return json.dumps(Scenario.model_json_schema(), indent=2, sort_keys=True) + "\n"
