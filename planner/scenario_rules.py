"""Leaf validation rules of the scenario format: one YAML value at a time.

Each rule takes the value as parsed from YAML and returns it converted, or raises a
``ValueError`` whose message is ``expected ..., got ...`` (the key path is put in front
by :mod:`planner.scenario_errors`), or :class:`At` when the problem lies below the key
(``[2]``, ``.high``). Numbers are checked by the shared rules of
:mod:`controller.validation`, so the Python API and the YAML path say the same thing;
here the value is shown the way YAML spells it (``true``, ``null``, ``[1, 2]``).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

import numpy as np
import shapely
from pydantic import BeforeValidator

from controller import validation
from planner import limits

__all__ = [
    "At",
    "NonNegative",
    "Point",
    "Positive",
    "Real",
    "Vertices",
    "angle",
    "bounds",
    "corridor",
    "horizon",
    "integer",
    "kind",
    "name",
    "nonnegative",
    "number",
    "number_pair",
    "obstacles",
    "open_unit",
    "point",
    "positions",
    "positive",
    "positive_pair",
    "real",
    "region_kind",
    "robot_count",
    "seed",
    "sequence",
    "show",
    "spd_matrix",
]


class At(ValueError):
    """A validation failure below the key being validated, at ``subpath`` (e.g. ``"[2]"``)."""

    def __init__(self, subpath: str, message: str) -> None:
        super().__init__(message)
        self.subpath = subpath
        self.message = message


# --------------------------------------------------------------------------- display


def show(value: Any) -> str:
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
        text = "[" + ", ".join(show(v) for v in value) + "]"
        return text if len(text) <= 120 else text[:117] + "..."
    if isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {show(v)}" for k, v in value.items()) + "}"
        return text if len(text) <= 120 else text[:117] + "..."
    if isinstance(value, str):
        return repr(value)
    return repr(value)


def kind(value: Any) -> str:
    """A short name of what came, for messages about the wrong kind of value."""
    if isinstance(value, bool):
        return f"a boolean ({show(value)})"
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return f"a string ({show(value)})"
    if isinstance(value, list):
        return f"a list ({show(value)})"
    if isinstance(value, dict):
        return f"a mapping ({show(value)})"
    return show(value)


# --------------------------------------------------------------------------- leaf checks


def _as_yaml(err: validation.InvalidValue) -> ValueError:
    """The shared rule's failure, with the value shown as YAML spells it."""
    return ValueError(f"expected {err.expected}, got {kind(err.value)}")


def number(value: Any, what: str = "a finite number") -> float:
    """A finite real number; YAML booleans and strings are refused, not converted."""
    try:
        return validation.finite_number(value, expected=what)
    except validation.InvalidValue as err:
        raise _as_yaml(err) from None


def real(value: Any) -> float:
    """A finite real number."""
    return number(value)


def angle(value: Any) -> float:
    """An angle in radians, |value| <= :data:`planner.limits.MAX_THETA`."""
    x = number(value)
    if abs(x) > limits.MAX_THETA:
        raise ValueError(
            f"expected an angle with |theta| <= {limits.MAX_THETA:g} rad, got {show(value)}"
        )
    return x


def nonnegative(value: Any) -> float:
    """A finite number >= 0."""
    try:
        return validation.nonnegative(value)
    except validation.InvalidValue as err:
        raise _as_yaml(err) from None


def positive(value: Any) -> float:
    """A finite number > 0."""
    try:
        return validation.positive(value)
    except validation.InvalidValue as err:
        raise _as_yaml(err) from None


def open_unit(value: Any) -> float:
    """A probability 0 < p < 1."""
    try:
        return validation.probability(value)
    except validation.InvalidValue as err:
        raise _as_yaml(err) from None


def integer(value: Any, minimum: int, maximum: int | None = None) -> int:
    """An integer >= ``minimum`` (a YAML float such as 3.0 counts as 3)."""
    try:
        return validation.integer(
            value, minimum=minimum, integral_floats=True, expected=f"an integer >= {minimum}"
        )
    except validation.InvalidValue as err:
        raise _as_yaml(err) from None


def robot_count(value: Any) -> int:
    """N, 3 <= N <= :data:`planner.limits.MAX_ROBOTS`."""
    n = integer(value, 3)
    if n > limits.MAX_ROBOTS:
        raise ValueError(
            f"expected at most {limits.MAX_ROBOTS:.0e} robots (their positions alone would take "
            f"{16 * n / 1e9:.1f} GB, beyond what this machine can simulate), got {n}"
        )
    return n


def seed(value: Any) -> int:
    """A random seed, an integer >= 0."""
    return integer(value, 0)


def sequence(value: Any, what: str) -> list:
    """A YAML list (or tuple), as a list."""
    if not isinstance(value, list | tuple):
        raise ValueError(f"expected {what}, got {kind(value)}")
    return list(value)


def number_pair(value: Any, what: str, *, positive: bool = False) -> tuple[float, float]:
    """Two finite numbers (both > 0 if ``positive``), or a ValueError saying ``what``."""
    items = sequence(value, what)
    if len(items) != 2:
        raise ValueError(f"expected {what}, got {show(value)}")
    for item in items:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ValueError(f"expected {what}, got {show(value)}")
        if positive and item <= 0:
            raise ValueError(f"expected {what}, got {show(value)}")
    return float(items[0]), float(items[1])


def point(value: Any) -> tuple[float, float]:
    """A point [x, y] of two finite numbers within :data:`planner.limits.MAX_COORDINATE`."""
    x, y = number_pair(value, "a point [x, y] of two finite numbers")
    if max(abs(x), abs(y)) > limits.MAX_COORDINATE:
        raise ValueError(
            f"expected a point [x, y] with |x|, |y| <= {limits.MAX_COORDINATE:g}, got {show(value)}"
        )
    return x, y


def positive_pair(value: Any) -> tuple[float, float]:
    """Two variances [s1, s2], both finite and > 0."""
    return number_pair(value, "two variances [s1, s2], both finite and > 0", positive=True)


def spd_matrix(value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """A symmetric positive definite 2 x 2 matrix."""
    what = "a symmetric positive definite 2 x 2 matrix"
    rows = sequence(value, what)
    if len(rows) != 2 or not all(isinstance(r, list | tuple) and len(r) == 2 for r in rows):
        raise ValueError(f"expected {what}, got {show(value)}")
    flat = [x for r in rows for x in r]
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in flat) or not all(
        math.isfinite(x) for x in flat
    ):
        raise ValueError(f"expected {what}, got {show(value)}")
    M = np.array(rows, dtype=float)
    scale = max(float(np.max(np.abs(M))), np.finfo(float).tiny)
    if abs(M[0, 1] - M[1, 0]) > 1e-12 * scale or np.min(np.linalg.eigvalsh(M)) <= 0.0:
        raise ValueError(f"expected {what}, got {show(value)}")
    return (float(M[0, 0]), float(M[0, 1])), (float(M[1, 0]), float(M[1, 1]))


def bounds(value: Any) -> tuple[float, float, float, float]:
    """world.bounds [xmin, ymin, xmax, ymax]."""
    what = "[xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax"
    items = sequence(value, what)
    if len(items) != 4 or any(
        isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) for x in items
    ):
        raise ValueError(f"expected {what}, got {show(value)}")
    xmin, ymin, xmax, ymax = (float(x) for x in items)
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"expected {what}, got {show(value)}")
    if max(abs(xmin), abs(ymin), abs(xmax), abs(ymax)) > limits.MAX_COORDINATE:
        raise ValueError(
            f"expected coordinates with |x|, |y| <= {limits.MAX_COORDINATE:g}, got {show(value)}"
        )
    return xmin, ymin, xmax, ymax


def polygon_vertices(
    value: Any, subpath: str, *, convex: bool, maximum: int
) -> tuple[tuple[float, float], ...]:
    """Vertices of a simple polygon with positive area (convex if asked), validated.

    At most ``maximum`` vertices, counted before any geometry is computed.
    """
    what = "a polygon [[x, y], ...] with at least 3 vertices"
    if not isinstance(value, list | tuple):
        raise At(subpath, f"expected {what}, got {kind(value)}")
    if len(value) < 3:
        raise At(subpath, f"expected {what}, got {len(value)} vertices")
    if len(value) > maximum:
        raise At(
            subpath,
            f"expected a {'cell' if convex else 'polygon'} of at most {maximum} vertices "
            f"(the cap in planner.limits), got {len(value)}",
        )
    vertices = []
    for j, v in enumerate(value):
        try:
            vertices.append(point(v))
        except ValueError as err:
            raise At(f"{subpath}[{j}]", str(err)) from None
    if len(vertices) > 3 and vertices[0] == vertices[-1]:
        vertices.pop()  # a closed ring: drop the repeated first vertex
    poly = shapely.Polygon(vertices)
    spread = np.asarray(vertices) - np.mean(vertices, axis=0)
    if np.linalg.matrix_rank(spread, tol=1e-12 * max(float(np.max(np.abs(spread))), 1e-300)) < 2:
        raise At(subpath, f"polygon has zero area (all vertices on one line): {show(value)}")
    if not poly.is_valid or not poly.exterior.is_simple:
        raise At(subpath, f"polygon is not simple (its edges cross or touch): {show(value)}")
    if poly.area <= 1e-12 * max(poly.length**2, np.finfo(float).tiny):
        raise At(subpath, f"polygon has zero area: {show(value)}")
    if convex:
        hull = poly.convex_hull.area
        if poly.area < hull * (1.0 - 1e-9):
            raise At(
                subpath,
                f"cell is not convex (area {poly.area:.4g}, convex hull {hull:.4g})",
            )
    return tuple(vertices)


def _within_cap(count: int, cap: int, what: str) -> None:
    """Refuse more than ``cap`` of ``what`` (a cap of planner.limits on the work asked for)."""
    if count > cap:
        raise ValueError(f"expected at most {cap} {what} (the cap in planner.limits), got {count}")


def obstacles(value: Any) -> tuple[tuple[tuple[float, float], ...], ...]:
    """Obstacle polygons, within the caps on their number and vertices."""
    if value is None:
        return ()
    items = sequence(value, "a list of polygons [[[x, y], ...], ...]")
    _within_cap(len(items), limits.MAX_OBSTACLES, "obstacles")
    total = sum(len(p) for p in items if isinstance(p, list | tuple))
    _within_cap(total, limits.MAX_TOTAL_VERTICES, "obstacle vertices in total")
    return tuple(
        polygon_vertices(p, f"[{i}]", convex=False, maximum=limits.MAX_POLYGON_VERTICES)
        for i, p in enumerate(items)
    )


def corridor(value: Any) -> tuple[tuple[tuple[float, float], ...], ...] | Literal["auto"] | None:
    """world.corridor: 'auto', null, or convex cells within the caps."""
    if value is None or value == "auto":
        return value
    what = "'auto' or a list of convex cells [[[x, y], ...], ...]"
    if not isinstance(value, list | tuple):
        raise ValueError(f"expected {what}, got {kind(value)}")
    if len(value) == 0:
        raise ValueError(f"expected {what}, got an empty list")
    _within_cap(len(value), limits.MAX_CORRIDOR_CELLS, "cells")
    return tuple(
        polygon_vertices(p, f"[{i}]", convex=True, maximum=limits.MAX_CELL_VERTICES)
        for i, p in enumerate(value)
    )


def positions(value: Any) -> tuple[tuple[float, float], ...]:
    """Explicit robot positions [[x, y], ...]."""
    items = sequence(value, "a list of robot positions [[x, y], ...]")
    out = []
    for i, v in enumerate(items):
        try:
            out.append(point(v))
        except ValueError as err:
            raise At(f"[{i}]", str(err)) from None
    return tuple(out)


def horizon(value: Any) -> float | Literal["free"]:
    """time.horizon: a duration in seconds or 'free'."""
    if value == "free":
        return "free"
    what = "a duration > 0 (seconds) or 'free'"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected {what}, got {kind(value)}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"expected {what}, got {show(value)}")
    if not limits.MIN_HORIZON <= value <= limits.MAX_HORIZON:
        raise ValueError(
            f"expected a duration from {limits.MIN_HORIZON:g} to {limits.MAX_HORIZON:g} s "
            f"(the caps in planner.limits) or 'free', got {show(value)}"
        )
    return float(value)


def region_kind(value: Any) -> str:
    """'ellipse' or 'rectangle'."""
    if value not in ("ellipse", "rectangle"):
        raise ValueError(f"expected 'ellipse' or 'rectangle', got {kind(value)}")
    return value


def name(value: Any) -> str:
    """A scenario name usable as a folder name."""
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", value):
        raise ValueError(
            "expected a name of letters, digits, '.', '_' or '-' (it names the output "
            f"folder), got {kind(value)}"
        )
    return value


def event_polygon(value: Any) -> tuple[tuple[float, float], ...]:
    """world.events[].appears: one simple polygon, within the obstacles' vertex cap."""
    return polygon_vertices(value, "", convex=False, maximum=limits.MAX_POLYGON_VERTICES)


def obstacle_index(value: Any) -> int:
    """world.events[].goes: an obstacle index, an integer >= 0."""
    return integer(value, 0)


def robot_choice(value: Any) -> float | tuple[int, ...]:
    """disturbances[].robots: a fraction in (0, 1] or a non-empty list of distinct indices."""
    if isinstance(value, list | tuple):
        if not value:
            raise ValueError("expected a fraction in (0, 1] or a list of robot indices, got []")
        indices = tuple(integer(v, 0) for v in value)
        if len(set(indices)) != len(indices):
            raise ValueError(f"expected distinct robot indices, got {show(list(value))}")
        return indices
    fraction = number(value, "a fraction in (0, 1] or a list of robot indices")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(
            f"expected a fraction in (0, 1] or a list of robot indices, got {show(value)}"
        )
    return fraction


Real = Annotated[float, BeforeValidator(real)]
NonNegative = Annotated[float, BeforeValidator(nonnegative)]
Positive = Annotated[float, BeforeValidator(positive)]
Point = Annotated[tuple[float, float], BeforeValidator(point)]
Vertices = tuple[tuple[float, float], ...]
