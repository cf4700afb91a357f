"""The pydantic models of the scenario format, one per YAML mapping.

Each field's value is checked by a rule of :mod:`planner.scenario_rules`; the model
validators check what involves several keys (positions against ``robots.count``,
cells against obstacles, the goal against the world). The JSON Schema of the format
(``planner/scenario.schema.json``) is generated from these models.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
import warnings
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
import shapely
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from controller import (
    INDEX,
    DegenerateShapeError,
    Unicycle,
    abstract_state,
    concentration_constant,
    validation,
)
from controller.tracking import TrackingOptions
from planner import limits
from planner import scenario_rules as rules
from planner.options import PlannerOptions
from planner.scenario_errors import ScenarioWarning
from planner.start_sampler import packing_area

__all__ = [
    "DEFAULT_SPACING_FACTOR",
    "START_ELLIPSE_PROBABILITY",
    "Abstraction",
    "Disturbance",
    "Goal",
    "InitialPositions",
    "NormalInitial",
    "Objective",
    "ReplanOptions",
    "Robots",
    "ScenarioDocument",
    "SimulationOptions",
    "Time",
    "UniformInitial",
    "World",
    "WorldEvent",
]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class NormalInitial(_Model):
    """Robots sampled from a normal distribution N(mean, cov), the setting of [BK04] (22)."""

    mean: rules.Point = Field(description="Mean [x, y], length units.")
    cov: Annotated[
        tuple[tuple[float, float], tuple[float, float]], BeforeValidator(rules.spd_matrix)
    ] = Field(description="Covariance 2 x 2, symmetric positive definite, length units squared.")


class UniformInitial(_Model):
    """Robots sampled uniformly in the box [low, high]."""

    low: rules.Point = Field(description="Lower corner [x, y].")
    high: rules.Point = Field(description="Upper corner [x, y], > low in both coordinates.")

    @model_validator(mode="after")
    def _ordered(self) -> UniformInitial:
        if not (self.low[0] < self.high[0] and self.low[1] < self.high[1]):
            raise rules.At(
                ".high",
                f"expected a corner above and right of low {rules.show(list(self.low))}, "
                f"got {rules.show(list(self.high))}",
            )
        return self


class InitialPositions(_Model):
    """Where the robots start: exactly one of ``normal``, ``uniform``, ``positions``."""

    normal: NormalInitial | None = None
    uniform: UniformInitial | None = None
    positions: Annotated[rules.Vertices, BeforeValidator(rules.positions)] | None = Field(
        default=None, description="Explicit positions [[x, y], ...], exactly robots.count rows."
    )
    headings: tuple[rules.Real, ...] | None = Field(
        default=None,
        description=(
            "Unicycles: the initial headings phi, radians, exactly robots.count of them. "
            "Default: drawn uniformly in [-pi, pi) from robots.seed."
        ),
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


#: Default robots.spacing in radii: 2.5 r leaves a gap of half a radius between the
#: bodies of the closest neighbours of the start.
DEFAULT_SPACING_FACTOR = 2.5

#: The normal start's area, for the packing check: its ellipse holding this fraction of
#: the distribution, pi c sqrt(det cov) with c = -2 ln(1 - p) ([BK04] (22)).
START_ELLIPSE_PROBABILITY = 0.99


class Robots(_Model):
    """The robots: how many, their body and speed limits, where they start."""

    count: Annotated[int, BeforeValidator(rules.robot_count)] = Field(
        description=f"N, the number of robots, 3 <= N <= {limits.MAX_ROBOTS}."
    )
    seed: Annotated[int, BeforeValidator(rules.seed)] = Field(
        default=0, description="Seed of the sampled initial positions."
    )
    radius: rules.NonNegative = Field(
        default=0.0, description="Robot body radius r >= 0, length units; regions grow by r."
    )
    spacing: rules.NonNegative | None = Field(
        default=None,
        description=(
            "Smallest centre distance of the sampled start formation, length units, "
            f">= 2 x radius (bodies apart). Default {DEFAULT_SPACING_FACTOR:g} x radius (a gap of "
            "half a radius between neighbours; 0 for point robots). With explicit positions "
            "it is checked, not imposed."
        ),
    )
    max_speed: rules.Positive | None = Field(
        default=None,
        description=(
            "Every robot's top speed, length units per second, > 0: a limit on the plan and "
            "the speed at which the simulator saturates (unicycles: the forward speed v). "
            "Default none (unbounded). Needed by a minimum-time plan (objective.energy 0)."
        ),
    )
    max_acceleration: rules.Positive | None = Field(
        default=None,
        description=(
            "Every robot's top acceleration, length units per second squared, > 0: a limit "
            "on the plan (every robot of the rectangle, every robot inside the ellipse, "
            "along the whole plan) that the run's report checks on the commanded "
            "velocities; the simulator does not saturate at it. Single integrators only. "
            "Default none."
        ),
    )
    dynamics: Literal["single_integrator", "unicycle"] = Field(
        default="single_integrator",
        description=(
            "The robots' model: single integrators q' = u, or unicycles (v, omega) driven "
            "through the point robots.lookahead ahead of each (the positions of "
            "robots.initial are those points; the bodies start lookahead behind them)."
        ),
    )
    lookahead: rules.Positive | None = Field(
        default=None,
        description=(
            "Unicycles: l > 0, length units, the distance of the controlled point ahead of "
            "each body; the planner grows the region by radius + lookahead."
        ),
    )
    max_turn_rate: rules.Positive | None = Field(
        default=None,
        description=(
            "Unicycles: top turn rate |omega|, radians per second, > 0; the plan keeps the "
            "points under max_turn_rate x lookahead. Default none."
        ),
    )
    initial: InitialPositions

    def start_spacing(self) -> float:
        """``spacing``, or its default ``DEFAULT_SPACING_FACTOR`` x :meth:`planning_radius`."""
        if self.spacing is not None:
            return float(self.spacing)
        return DEFAULT_SPACING_FACTOR * self.planning_radius()

    def planning_radius(self) -> float:
        """The radius of the discs the planner keeps in free space and apart: r, or r + l.

        A unicycle's body (radius r) stays within l of its controlled point, so discs of
        radius r + l around the points hold the bodies.
        """
        if self.dynamics == "unicycle":
            return float(self.radius) + float(self.lookahead)
        return float(self.radius)

    def point_speed_limit(self) -> float | None:
        """The plan's bound on every point's speed: max_speed, or for unicycles
        min(max_speed, max_turn_rate x lookahead) (``Unicycle.point_speed_limit``)."""
        if self.dynamics == "unicycle":
            return self.unicycle().point_speed_limit()
        return self.max_speed

    def unicycle(self) -> Unicycle | None:
        """The unicycles' model, or None for single integrators."""
        if self.dynamics != "unicycle":
            return None
        return Unicycle(float(self.lookahead), self.max_speed, self.max_turn_rate)

    def start_area(self) -> tuple[float, str]:
        """The area of the sampled start, and a phrase saying it, e.g. "the start's uniform
        box has 16"; (inf, "") for explicit positions.

        For a normal start, the area of its ellipse holding
        :data:`START_ELLIPSE_PROBABILITY` of the distribution, pi c sqrt(det cov).
        """
        init = self.initial
        if init.uniform is not None:
            w = init.uniform.high[0] - init.uniform.low[0]
            h = init.uniform.high[1] - init.uniform.low[1]
            return w * h, f"the start's uniform box has {w * h:.4g}"
        if init.normal is not None:
            c = concentration_constant(START_ELLIPSE_PROBABILITY)  # [BK04] (22)
            area = math.pi * c * math.sqrt(float(np.linalg.det(np.array(init.normal.cov))))
            percent = f"{100 * START_ELLIPSE_PROBABILITY:g} %"
            return area, f"the start's normal distribution has {area:.4g} in its {percent} ellipse"
        return math.inf, ""

    @model_validator(mode="after")
    def _positions_fit(self) -> Robots:
        self._check_dynamics()
        least, why = 2.0 * self.radius, f"2 x robots.radius = {2.0 * self.radius:g} (bodies"
        if self.dynamics == "unicycle":
            least = 2.0 * self.planning_radius()
            why = f"2 x (robots.radius + robots.lookahead) = {least:g} (the points' discs"
        # (Relative round-off: 2 x (0.1 + 0.2) is 0.6000000000000001, and 0.6 is meant.)
        if self.spacing is not None and self.spacing < least * (1.0 - 1e-12):
            raise rules.At(
                ".spacing",
                f"expected a centre distance >= {why} must not overlap), "
                f"got {rules.show(self.spacing)}",
            )
        rows = self.initial.positions
        if rows is None:
            self._check_packing()
            return self
        if len(rows) != self.count:
            raise rules.At(
                ".initial.positions",
                f"expected exactly robots.count = {self.count} rows, got {len(rows)}",
            )
        try:
            abstract_state(np.asarray(rows))
        except DegenerateShapeError:
            raise rules.At(
                ".initial.positions",
                f"expected robots not all on one line (s2 > 0, [BK04] Remark 4), got all "
                f"{len(rows)} on a line",
            ) from None
        self._check_apart(np.asarray(rows, dtype=float))
        return self

    def _check_dynamics(self) -> None:
        """The unicycle keys only with ``dynamics: unicycle``, and its lookahead with it."""
        if self.dynamics != "unicycle":
            for key in ("lookahead", "max_turn_rate"):
                if getattr(self, key) is not None:
                    raise rules.At(
                        f".{key}",
                        f"expected only with robots.dynamics: unicycle, got {key} "
                        f"{rules.show(getattr(self, key))} for {self.dynamics} robots",
                    )
            if self.initial.headings is not None:
                raise rules.At(
                    ".initial.headings",
                    f"expected only with robots.dynamics: unicycle, got headings for "
                    f"{self.dynamics} robots",
                )
            return
        if self.max_acceleration is not None:
            raise rules.At(
                ".max_acceleration",
                "expected only for single integrators (a unicycle's plan bounds its "
                "controlled point, not the body's v' and omega'), got "
                f"{rules.show(self.max_acceleration)} for unicycles",
            )
        if self.lookahead is None:
            raise rules.At(
                ".lookahead",
                "expected a distance > 0 for unicycles (the point ahead of each body that "
                "law (41) moves), got none",
            )
        headings = self.initial.headings
        if headings is not None and len(headings) != self.count:
            raise rules.At(
                ".initial.headings",
                f"expected exactly robots.count = {self.count} headings, got {len(headings)}",
            )

    def _check_packing(self) -> None:
        """Refuse a sampled start too small for N robots at the spacing (hexagonal packing)."""
        spacing = self.start_spacing()
        if spacing <= 0.0:
            return
        need = packing_area(self.count, spacing)
        area, what = self.start_area()
        if need > area:
            raise rules.At(
                ".spacing",
                f"{self.count} robots {spacing:g} apart need at least {need:.4g} area units "
                f"(hexagonal packing), {what}",
            )

    def _check_apart(self, q: np.ndarray) -> None:
        """Refuse explicit positions closer than 2 r (or the spacing, when given)."""
        if self.spacing is not None and self.spacing > 0.0:
            least, why = float(self.spacing), f"robots.spacing = {self.spacing:g}"
        elif self.dynamics == "unicycle":
            least = 2.0 * self.planning_radius() * (1.0 - 1e-12)  # round-off, as above
            why = f"2 x (robots.radius + robots.lookahead) = {2.0 * self.planning_radius():g}"
        elif self.radius > 0.0:
            least, why = 2.0 * float(self.radius), f"2 x robots.radius = {2 * self.radius:g}"
        else:
            return
        from scipy.spatial import cKDTree  # scipy.spatial loads only for explicit positions

        pairs = cKDTree(q).query_pairs(least, output_type="ndarray")
        if len(pairs) == 0:
            return
        d = np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1)
        if not np.any(d < least):
            return
        k = int(np.argmin(d))
        i, j = (int(v) for v in pairs[k])
        raise rules.At(
            ".initial.positions",
            f"robots {i} {rules.show(q[i].tolist())} and {j} {rules.show(q[j].tolist())} are "
            f"{d[k]:.4g} apart, closer than {why}",
        )


class Abstraction(_Model):
    """Which group region of [BK04] Section IV-A abstracts the robots."""

    region: Annotated[Literal["ellipse", "rectangle"], BeforeValidator(rules.region_kind)] = Field(
        default="ellipse",
        description="'ellipse': concentration ellipse (22); 'rectangle': spanning rectangle (21).",
    )
    probability: Annotated[float, BeforeValidator(rules.open_unit)] = Field(
        default=0.99,
        description="p of the concentration ellipse (22), 0 < p < 1; unused for the rectangle.",
    )


class WorldEvent(_Model):
    """A change of the map during the run (issue 14): an obstacle appears or goes.

    Obstacles are numbered as ``world.obstacles`` first, then the ``appears`` events of
    ``world.events`` in their order: ``goes: k`` removes obstacle k.
    """

    at: rules.NonNegative = Field(description="When, seconds from the start of the run, >= 0.")
    appears: Annotated[rules.Vertices, BeforeValidator(rules.event_polygon)] | None = Field(
        default=None, description="A simple polygon [[x, y], ...] that becomes an obstacle."
    )
    goes: Annotated[int, BeforeValidator(rules.obstacle_index)] | None = Field(
        default=None, description="The index of an obstacle that disappears (see above)."
    )

    @model_validator(mode="after")
    def _one_change(self) -> WorldEvent:
        given = [k for k in ("appears", "goes") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "expected exactly one of 'appears' (a polygon) or 'goes' (an obstacle index), "
                "got " + (", ".join(repr(k) for k in given) if given else "neither")
            )
        return self


class World(_Model):
    """The planar world: bounds, obstacles, and the corridor of convex cells."""

    bounds: Annotated[tuple[float, float, float, float], BeforeValidator(rules.bounds)] = Field(
        description="[xmin, ymin, xmax, ymax], length units."
    )
    obstacles: Annotated[tuple[rules.Vertices, ...], BeforeValidator(rules.obstacles)] = Field(
        default=(), description="Simple polygons [[[x, y], ...], ...] inside the bounds."
    )
    corridor: (
        Annotated[tuple[rules.Vertices, ...] | Literal["auto"], BeforeValidator(rules.corridor)]
        | None
    ) = Field(
        default=None,
        description=(
            "Ordered convex cells, consecutive ones overlapping, inside the bounds and clear of "
            "the obstacles; or 'auto' (also when omitted) for an automatic corridor."
        ),
    )
    events: tuple[WorldEvent, ...] = Field(
        default=(),
        description=(
            "Changes of the map during the run, in time order: an obstacle appears (a polygon) "
            "or goes (its index). The loop replans when the map changes (simulation.replan)."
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
                raise rules.At(
                    key,
                    f"expected {what} inside world.bounds {rules.show(list(self.bounds))}, "
                    f"got one reaching outside (its bounds {rules.show(list(poly.bounds))})",
                )

        for i, poly in enumerate(obstacles):
            check_inside(f".obstacles[{i}]", "a polygon", poly)
        self._check_events(check_inside)
        if not isinstance(self.corridor, tuple):
            return self
        cells = [shapely.Polygon(v) for v in self.corridor]
        for k, cell in enumerate(cells):
            check_inside(f".corridor[{k}]", "a cell", cell)
            for i, obstacle in enumerate(obstacles):
                overlap = cell.intersection(obstacle).area
                if overlap > 1e-9 * cell.area:
                    raise rules.At(
                        f".corridor[{k}]",
                        f"cell crosses world.obstacles[{i}] (overlap area {overlap:.4g})",
                    )
            if k > 0:
                overlap = cell.intersection(cells[k - 1]).area
                if overlap <= 1e-9 * min(cell.area, cells[k - 1].area):
                    raise rules.At(
                        f".corridor[{k}]",
                        f"expected a cell overlapping world.corridor[{k - 1}] (consecutive "
                        "cells must share an area to pass from one to the next), got no overlap",
                    )
        return self

    def _check_events(self, check_inside: Any) -> None:
        """Events in time order, polygons inside the bounds, ``goes`` naming a present obstacle."""
        present = set(range(len(self.obstacles)))
        count = len(self.obstacles)
        last = 0.0
        for j, event in enumerate(self.events):
            if event.at < last:
                raise rules.At(
                    f".events[{j}].at",
                    f"expected events in time order (at >= {last:g}, the event before), "
                    f"got {rules.show(event.at)}",
                )
            last = event.at
            if event.appears is not None:
                check_inside(f".events[{j}].appears", "a polygon", shapely.Polygon(event.appears))
                present.add(count)
                count += 1
                continue
            if event.goes not in present:
                raise rules.At(
                    f".events[{j}].goes",
                    f"expected the index of an obstacle present at t = {event.at:g} s "
                    f"(now {sorted(present)}: world.obstacles, then earlier 'appears' in "
                    f"order), got {event.goes}",
                )
            present.discard(event.goes)


class Goal(_Model):
    """The final abstract state; any component left out is free."""

    mu: rules.Point | None = Field(default=None, description="Final centroid [x, y].")
    theta: Annotated[float, BeforeValidator(rules.angle)] | None = Field(
        default=None, description=f"Final orientation, radians, |theta| <= {limits.MAX_THETA:g}."
    )
    s: Annotated[tuple[float, float], BeforeValidator(rules.positive_pair)] | None = Field(
        default=None, description="Final variances [s1, s2], both > 0, length units squared."
    )

    @model_validator(mode="after")
    def _degrees_by_mistake(self) -> Goal:
        """A :class:`ScenarioWarning` for |theta| > 2 pi: likely degrees given for radians."""
        if self.theta is not None and abs(self.theta) > 2.0 * math.pi:
            warnings.warn(
                f"goal.theta: {self.theta:g} is more than 2 pi, but theta is in radians (if "
                f"{self.theta:g} is degrees, write {math.radians(self.theta):.6g}); planned "
                f"as given: the region's orientation is {self.theta:g} mod pi = "
                f"{math.fmod(self.theta, math.pi) % math.pi:.4g} rad",
                ScenarioWarning,
                stacklevel=2,
            )
        return self


class Time(_Model):
    """The duration of the motion."""

    horizon: Annotated[float | Literal["free"], BeforeValidator(rules.horizon)] = Field(
        description="Total duration in seconds, or 'free' (then objective.time must be > 0)."
    )


class Objective(_Model):
    """Weights of the cost: ensemble kinetic energy and duration."""

    energy: rules.NonNegative = Field(default=1.0, description="Weight of the ensemble energy.")
    time: rules.NonNegative = Field(default=0.0, description="Weight of the duration.")


class Disturbance(_Model):
    """Something the world does to the robots that the plan did not expect (issue 14).

    Exactly one of ``push`` (every chosen robot displaced by a vector at ``at``),
    ``scatter`` (each chosen robot displaced by a normal draw of that standard
    deviation per axis at ``at``) or ``drift`` (every working robot carried at a
    constant velocity from ``at`` to ``until``).
    """

    at: rules.NonNegative = Field(description="When, seconds from the start of the run, >= 0.")
    push: rules.Point | None = Field(
        default=None, description="Displacement [dx, dy] of each chosen robot, length units."
    )
    scatter: rules.Positive | None = Field(
        default=None, description="Std of a normal displacement per axis, length units, > 0."
    )
    drift: rules.Point | None = Field(
        default=None,
        description="Velocity [vx, vy] added to every working robot, length units per second.",
    )
    until: rules.Positive | None = Field(
        default=None, description="End of the drift, seconds, > at (drift only)."
    )
    robots: Annotated[float | tuple[int, ...], BeforeValidator(rules.robot_choice)] = Field(
        default=1.0,
        description=(
            "Which robots a push or scatter moves: a fraction in (0, 1] of the working robots "
            "(drawn with seed) or a list of robot indices. Default all."
        ),
    )
    seed: Annotated[int, BeforeValidator(rules.seed)] = Field(
        default=0, description="Seed of the chosen fraction and of the scatter."
    )

    @model_validator(mode="after")
    def _one_kind(self) -> Disturbance:
        given = [k for k in ("push", "scatter", "drift") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "expected exactly one of 'push', 'scatter', 'drift', got "
                + (", ".join(repr(k) for k in given) if given else "none")
            )
        if self.drift is not None:
            if self.until is None or self.until <= self.at:
                raise rules.At(
                    ".until",
                    f"expected the drift's end > at = {self.at:g} s, got {rules.show(self.until)}",
                )
            if self.robots != 1.0:
                raise rules.At(".robots", "a drift carries every working robot; leave it out")
        elif self.until is not None:
            raise rules.At(".until", f"only a drift has an end, got one for a {given[0]}")
        return self

    @property
    def kind(self) -> str:
        """'push', 'scatter' or 'drift'."""
        return next(k for k in ("push", "scatter", "drift") if getattr(self, k) is not None)


@dataclass(frozen=True)
class ReplanOptions:
    """When the loop replans: the scenario key ``simulation.replan``.

    Attributes
    ----------
    every : float
        Period of the replanning ticks, seconds, > 0: at each tick the loop observes
        a = phi(q) and re-solves the plan from there (also right after a disturbance,
        a change of the map, or failures).
    """

    every: float

    __pydantic_config__ = {"extra": "forbid"}  # noqa: RUF012  (read by pydantic)

    def __post_init__(self) -> None:
        validation.positive(self.every, "replan.every", "a period > 0 s")
        object.__setattr__(self, "every", float(self.every))


@dataclass(frozen=True)
class SimulationOptions(TrackingOptions):
    """:class:`controller.TrackingOptions` and the replanning of the loop (``simulation:``).

    Attributes
    ----------
    replan : ReplanOptions or None
        Replan in the loop every ``replan.every`` seconds (package :mod:`replanning`);
        None (default): track the one plan made before the start.
    """

    replan: ReplanOptions | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.replan is not None and not isinstance(self.replan, ReplanOptions):
            raise ValueError(
                "simulation.replan: expected {every: seconds}, got a "
                f"{type(self.replan).__name__}"
            )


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
            raise rules.At(f".{subpath}{f.name}", f"expected a number, got {rules.kind(item)}")
        if bool in args and not isinstance(item, bool) and item is not None:
            raise rules.At(f".{subpath}{f.name}", f"expected true or false, got {rules.kind(item)}")
        nested = [a for a in args if dataclasses.is_dataclass(a)]
        if nested and isinstance(item, dict):
            _dataclass_fields_input(nested[0], item, f"{subpath}{f.name}.")


def _strict_planner(value: Any) -> Any:
    _dataclass_fields_input(PlannerOptions, value)
    return value


def _strict_simulation(value: Any) -> Any:
    _dataclass_fields_input(SimulationOptions, value)
    return value


class ScenarioDocument(_Model):
    """The keys of a scenario file and the checks that involve several of them.

    :class:`planner.scenario.Scenario` adds what is derived from them (the robots, the
    start state, the planning problem).
    """

    name: Annotated[str, BeforeValidator(rules.name)] = Field(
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
    simulation: Annotated[SimulationOptions, BeforeValidator(_strict_simulation)] = Field(
        default_factory=SimulationOptions,
        description=(
            "Settings of the closed-loop simulation (controller.tracking.TrackingOptions, "
            "and replan: {every: seconds})."
        ),
    )
    disturbances: tuple[Disturbance, ...] = Field(
        default=(),
        description=(
            "Pushes, scatters and drifts the world applies to the robots during the run "
            "(simulated by the replanning loop, package replanning)."
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _speed_alias(cls, data: Any) -> Any:
        """``simulation.max_speed`` is a deprecated alias of ``robots.max_speed``.

        The old key is mapped to the new one with a :class:`ScenarioWarning`; both given
        and different is an error. The simulator reads its saturation from
        ``simulation.max_speed``, so a valid ``robots.max_speed`` is copied there.
        """
        if not isinstance(data, dict):
            return data
        robots, simulation = data.get("robots"), data.get("simulation")
        if not isinstance(robots, dict):
            return data
        new = robots.get("max_speed")
        old = simulation.get("max_speed") if isinstance(simulation, dict) else None
        try:
            old_valid = old is not None and validation.positive(old) > 0.0
        except validation.InvalidValue:
            old_valid = False  # left to simulation.max_speed's own rule, under its own name
        if old_valid:
            if new is not None and new != old:
                raise rules.At(
                    "simulation.max_speed",
                    f"deprecated alias of robots.max_speed, got {rules.show(old)} there and "
                    f"robots.max_speed {rules.show(new)}; give robots.max_speed only",
                )
            warnings.warn(
                "simulation.max_speed is deprecated: write robots.max_speed (the robots' top "
                "speed, also a limit on the plan)",
                ScenarioWarning,
                stacklevel=2,
            )
            robots = {**robots, "max_speed": old}
            new = old
        try:
            speed = validation.positive(new) if new is not None else None
        except validation.InvalidValue:
            speed = None  # robots.max_speed's own rule says what is wrong with it
        simulation = dict(simulation) if isinstance(simulation, dict) else {}
        if speed is not None and (old is None or old_valid):
            simulation["max_speed"] = speed
        return {**data, "robots": robots, "simulation": simulation}

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioDocument:
        self._check_objective()
        for i, failure in enumerate(self.simulation.failures):
            if not 0 <= failure.robot < self.robots.count:
                raise rules.At(
                    f"simulation.failures[{i}].robot",
                    f"expected a robot index in 0..{self.robots.count - 1} "
                    f"(robots.count = {self.robots.count}), got {failure.robot}",
                )
        self._check_goal_point()
        self._check_variances()
        self._check_simulation_steps()
        self._check_disturbances()
        return self

    def _check_disturbances(self) -> None:
        """Robot indices of the pushes and scatters within robots.count; single integrators,
        without an acceleration limit."""
        asked = [
            key
            for key, given in (
                ("simulation.replan", self.simulation.replan is not None),
                ("disturbances", bool(self.disturbances)),
                ("world.events", bool(self.world.events)),
            )
            if given
        ]
        if asked and self.robots.max_acceleration is not None:
            raise rules.At(
                asked[0],
                "the replanning loop does not check robots.max_acceleration (the run's "
                "acceleration check follows one plan), got robots.max_acceleration "
                f"{rules.show(self.robots.max_acceleration)}",
            )
        if self.robots.dynamics == "unicycle":
            if asked:
                raise rules.At(
                    asked[0],
                    "the replanning loop simulates single-integrator robots only (robots."
                    "dynamics: single_integrator), got robots.dynamics: unicycle",
                )
        for i, disturbance in enumerate(self.disturbances):
            if not isinstance(disturbance.robots, tuple):
                continue
            for k, robot in enumerate(disturbance.robots):
                if not 0 <= robot < self.robots.count:
                    raise rules.At(
                        f"disturbances[{i}].robots[{k}]",
                        f"expected a robot index in 0..{self.robots.count - 1} "
                        f"(robots.count = {self.robots.count}), got {robot}",
                    )

    def world_size(self) -> float:
        """The larger side of ``world.bounds``, length units."""
        xmin, ymin, xmax, ymax = self.world.bounds
        return max(xmax - xmin, ymax - ymin)

    def _check_objective(self) -> None:
        if self.time.horizon == "free" and self.objective.time <= 0.0:
            raise rules.At(
                "objective.time",
                "expected a weight > 0 when time.horizon is 'free' (else the duration is "
                f"unbounded), got {rules.show(self.objective.time)}",
            )
        if self.objective.energy <= 0.0 and self.objective.time <= 0.0:
            raise rules.At("objective", "expected energy or time weight > 0, got both 0")
        if (
            self.time.horizon == "free"
            and self.objective.energy <= 0.0
            and self.robots.point_speed_limit() is None
        ):
            also = " or robots.max_turn_rate" if self.robots.dynamics == "unicycle" else ""
            raise rules.At(
                "objective",
                f"a minimum-time plan (energy 0) needs robots.max_speed{also} (without a top "
                "speed the duration has no lower bound)",
            )
        if self.time.horizon != "free" or self.objective.energy <= 0.0:
            return
        # The planner's reference duration with a free horizon balances the two weights,
        # T = sqrt(1.2 N energy D^2 / time) (planner.initial_guess), with D the length of
        # the route, at least 0.05 x the world size. Bound it over D from that floor to
        # the world's diagonal.
        xmin, ymin, xmax, ymax = self.world.bounds
        diagonal = math.hypot(xmax - xmin, ymax - ymin)
        ratio = 1.2 * self.robots.count * self.objective.energy / self.objective.time
        longest = math.sqrt(ratio) * diagonal
        shortest = math.sqrt(ratio) * 0.05 * self.world_size()
        if longest > limits.MAX_HORIZON or shortest < limits.MIN_HORIZON:
            raise rules.At(
                "objective.time",
                f"expected a weight that gives a free time.horizon from {limits.MIN_HORIZON:g} "
                f"to {limits.MAX_HORIZON:g} s (the caps in planner.limits), got "
                f"{rules.show(self.objective.time)}: the duration balancing it with "
                f"objective.energy, sqrt(1.2 N energy D^2 / time), is {shortest:.3g} to "
                f"{longest:.3g} s for a route D from 0.05 x the world size to its diagonal",
            )

    def _check_goal_point(self) -> None:
        if self.goal.mu is None:
            if not isinstance(self.world.corridor, tuple):
                # An automatic corridor is a route from the start to the goal centroid:
                # without one there is nothing to route to (refused here rather than
                # planned as 'infeasible', which would claim that no plan exists).
                raise rules.At(
                    "goal.mu",
                    "expected a goal centroid when world.corridor is automatic (the "
                    "corridor is a route to it), got none; give goal.mu or a hand-made "
                    "world.corridor",
                )
            return
        xmin, ymin, xmax, ymax = self.world.bounds
        x, y = self.goal.mu
        if not (xmin < x < xmax and ymin < y < ymax):
            raise rules.At(
                "goal.mu",
                f"expected a point inside world.bounds {rules.show(list(self.world.bounds))}, "
                f"got {rules.show([x, y])}",
            )
        point = shapely.Point(x, y)
        for i, vertices in enumerate(self.world.obstacles):
            if shapely.Polygon(vertices).intersects(point):
                raise rules.At(
                    "goal.mu",
                    f"expected a point in free space, got {rules.show([x, y])} inside "
                    f"world.obstacles[{i}]",
                )

    def _check_variances(self) -> None:
        """Variances between (1e-9 L)^2 and (1e3 L)^2 for a world of size L."""
        size = self.world_size()
        low = (limits.MIN_VARIANCE_FACTOR * size) ** 2
        high = (limits.MAX_VARIANCE_FACTOR * size) ** 2

        def check(key: str, what: str, values: tuple[float, ...], shown: Any) -> None:
            if min(values) < low or max(values) > high:
                raise rules.At(
                    key,
                    f"expected {what} from {low:.3g} to {high:.3g} (({limits.MIN_VARIANCE_FACTOR:g}"
                    f" to {limits.MAX_VARIANCE_FACTOR:g}) x the world size {size:g}, squared), "
                    f"got {rules.show(shown)}",
                )

        initial = self.robots.initial
        if initial.normal is not None:
            eigen = tuple(float(e) for e in np.linalg.eigvalsh(np.array(initial.normal.cov)))
            check(
                "robots.initial.normal.cov",
                "a covariance with eigenvalues",
                eigen,
                [list(row) for row in initial.normal.cov],
            )
        if initial.uniform is not None:
            sides = tuple(
                h - lo for lo, h in zip(initial.uniform.low, initial.uniform.high, strict=True)
            )
            check(
                "robots.initial.uniform",
                "a box whose variances side^2 / 12 are",
                tuple(side**2 / 12.0 for side in sides),
                {"low": list(initial.uniform.low), "high": list(initial.uniform.high)},
            )
        if initial.positions is not None:
            a = abstract_state(np.asarray(initial.positions))
            s = (float(a[INDEX["s1"]]), float(a[INDEX["s2"]]))
            check(
                "robots.initial.positions",
                "robots whose variances s1, s2 are",
                s,
                [float(f"{v:.4g}") for v in s],
            )
        if self.goal.s is not None:
            check("goal.s", "variances", self.goal.s, list(self.goal.s))

    def _check_simulation_steps(self) -> None:
        if self.time.horizon == "free":
            return  # the duration is known only once planned
        duration = float(self.time.horizon) + self.simulation.settle_time
        steps = duration / self.simulation.dt
        if steps > limits.MAX_SIMULATION_STEPS:
            raise rules.At(
                "simulation.dt",
                f"{rules.show(self.simulation.dt)} s gives {steps:.3g} steps over {duration:g} s "
                f"(time.horizon + simulation.settle_time), above the cap of "
                f"{limits.MAX_SIMULATION_STEPS:.0e} steps (planner.limits)",
            )


def _attribute_docs(cls: type) -> dict[str, str]:
    """The numpydoc ``Attributes`` section of a class docstring as {field: one paragraph}.

    ``k_s1, k_s2 : float`` documents both names; the type line is kept in front.
    """
    lines = (cls.__doc__ or "").expandtabs().splitlines()
    out: dict[str, str] = {}
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes") + 2
    except StopIteration:
        return out
    names: list[str] = []
    body: list[str] = []

    def flush() -> None:
        for name in names:
            out[name] = " ".join(body).strip()

    for line in lines[start:]:
        text = line.strip()
        if text and set(text) <= {"-"}:  # the next section's underline
            body = body[:-1]
            break
        indent = len(line) - len(line.lstrip())
        if text and indent <= 4 and " : " in text:
            flush()
            head, kind = text.split(" : ", 1)
            names = [n.strip() for n in head.split(",")]
            body = [f"({kind.strip()})"]
        elif text:
            body.append(text)
    flush()
    # Plain text for editors: no reStructuredText roles or literals.
    return {
        name: re.sub(r"``([^`]*)``", r"\1", re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text))
        for name, text in out.items()
    }


def describe_dataclass_fields(schema: dict[str, Any]) -> dict[str, Any]:
    """Fill the empty ``description`` of the fields of the dataclasses a scenario embeds
    (``planner:``, ``simulation:``, its gains and failures) from their docstrings, the one
    place they are written; returns ``schema``, changed in place."""
    from controller.laws import Gains
    from controller.tracking import Failure

    definitions = schema.get("$defs", {})
    for cls in (PlannerOptions, TrackingOptions, SimulationOptions, ReplanOptions, Gains, Failure):
        entry = definitions.get(cls.__name__)
        if entry is None:
            continue
        docs: dict[str, str] = {}
        for documented in reversed(cls.__mro__):  # a subclass's fields and its bases'
            if dataclasses.is_dataclass(documented):
                docs.update(_attribute_docs(documented))
        for name, prop in entry.get("properties", {}).items():
            if not prop.get("description") and docs.get(name):
                prop["description"] = docs[name]
    return schema
