"""Python objects in a scenario: numpy arrays and scalars, shapely geometries, as plain data.

:func:`planner.scenario.scenario_from` (and :func:`planner.scenario.load_scenario` given a
mapping) takes a scenario built in Python. Before anything is validated, the objects
that a YAML file cannot hold are turned into the plain lists, floats and ints that it
does hold, so that the one validation of :mod:`planner.scenario_models` sees exactly
what it sees for a file, and says the same one-line errors:

- a numpy array becomes nested lists (``ndarray.tolist()``): positions (N, 2), bounds
  (4,), a polygon (m, 2), a covariance (2, 2);
- a numpy scalar (``np.float64``, ``np.int64``, ``np.bool_``...) becomes the Python
  number it holds (a ``np.bool_`` stays a boolean, which a number key refuses, as
  YAML's ``true``);
- a shapely ``Point`` becomes ``[x, y]`` (``goal.mu``, a corner, a robot), a
  ``MultiPoint`` the list of its points (``robots.initial.positions``);
- in ``world.obstacles`` and ``world.corridor`` a shapely ``Polygon`` becomes the list
  of its exterior vertices, and a ``MultiPolygon`` becomes one polygon per part, in the
  order of ``geoms``. A polygon with holes is refused, naming the key: an obstacle is a
  filled polygon and a cell is convex, and filling the hole silently would change
  the user's world.

After a ``MultiPolygon`` is split, the scenario's obstacles (or cells) are numbered one
per part; error messages name the place in what the user gave
(``world.obstacles[1].geoms[2]``) rather than the number after splitting.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely

from planner.scenario_errors import ScenarioError

__all__ = ["PlainScenario", "plain_scenario"]

#: The keys whose items are polygons, where shapely polygons are taken.
_POLYGON_KEYS = ("world.obstacles", "world.corridor")

#: The shape a numpy array must have at a key (``[]`` stands for any index), and what it
#: holds; None stands for any length. Arrays elsewhere are taken as their nested lists.
_ARRAY_SHAPES: dict[str, tuple[tuple[int | None, ...], str]] = {
    "robots.initial.positions": ((None, 2), "(N, 2), one row [x, y] per robot"),
    "robots.initial.normal.mean": ((2,), "(2,), the point [x, y]"),
    "robots.initial.normal.cov": ((2, 2), "(2, 2)"),
    "robots.initial.uniform.low": ((2,), "(2,), the point [x, y]"),
    "robots.initial.uniform.high": ((2,), "(2,), the point [x, y]"),
    "world.bounds": ((4,), "(4,), [xmin, ymin, xmax, ymax]"),
    "world.obstacles": ((None, None, 2), "(k, m, 2), k polygons of m vertices [x, y]"),
    "world.obstacles[]": ((None, 2), "(m, 2), one row [x, y] per vertex"),
    "world.corridor": ((None, None, 2), "(k, m, 2), k cells of m vertices [x, y]"),
    "world.corridor[]": ((None, 2), "(m, 2), one row [x, y] per vertex"),
    "goal.mu": ((2,), "(2,), the point [x, y]"),
    "goal.s": ((2,), "(2,), the variances [s1, s2]"),
}
_PLAIN_SCALARS = (int, float, str, bool, type(None))


class PlainScenario:
    """A scenario mapping made of plain data, and how its polygon keys were renumbered.

    Attributes
    ----------
    data : dict
        The mapping, with only dicts, lists, numbers, strings, booleans and None.
    renamed : dict of str to str
        Key paths in ``data`` (``world.obstacles[3]``) to the place in the user's input
        that they came from (``world.obstacles[1].geoms[2]``), where they differ.
    """

    __slots__ = ("data", "renamed")

    def __init__(self, data: dict, renamed: dict[str, str]) -> None:
        self.data = data
        self.renamed = renamed

    def explain(self, err: ScenarioError) -> ScenarioError:
        """``err`` with the renumbered key paths put back as the user gave them."""
        if not self.renamed:
            return err
        pattern = r"world\.(?:obstacles|corridor)\[\d+\]"
        text = re.sub(pattern, lambda m: self.renamed.get(m.group(0), m.group(0)), str(err))
        return ScenarioError(text)


def plain_scenario(data: Mapping) -> PlainScenario:
    """Turn numpy and shapely objects in a scenario mapping into plain data.

    Parameters
    ----------
    data : mapping
        The scenario, keyed like the YAML file; values may be numpy arrays or scalars
        and shapely geometries (see the module notes for which, where).

    Returns
    -------
    PlainScenario

    Raises
    ------
    ScenarioError
        One line naming the key, for a geometry that a scenario cannot hold: a polygon
        with holes, an empty geometry, z coordinates, a polygon where no polygon goes.
    """
    renamed: dict[str, str] = {}
    return PlainScenario(_plain(data, "", renamed), renamed)


def _plain(value: Any, path: str, renamed: dict[str, str]) -> Any:
    if type(value) in _PLAIN_SCALARS:
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        _check_shape(value, path)
        if value.dtype == object:
            return _plain(value.tolist(), path, renamed)
        return value.tolist()
    if path in _POLYGON_KEYS and isinstance(value, shapely.Polygon | shapely.MultiPolygon):
        return _whole(value, path, renamed)
    if isinstance(value, shapely.Geometry):
        return _geometry(value, path)
    if isinstance(value, Mapping):
        return {
            (str(k) if isinstance(k, str) else k): _plain(v, _key(path, k), renamed)
            for k, v in value.items()
        }
    if path in _POLYGON_KEYS and isinstance(value, list | tuple):
        return _polygon_list(value, path, renamed)
    if isinstance(value, list | tuple):
        if all(type(v) in _PLAIN_SCALARS for v in value):
            return list(value)
        return [_plain(v, f"{path}[{i}]", renamed) for i, v in enumerate(value)]
    if isinstance(value, float | int):  # subclasses of the builtins (np.float64 is caught above)
        return float(value) if isinstance(value, float) else int(value)
    return value  # left to the validation, which names what came


def _check_shape(array: np.ndarray, path: str) -> None:
    """Refuse an array of the wrong shape at a key that says its shape, in one line."""
    spec = _ARRAY_SHAPES.get(re.sub(r"\[\d+\]", "[]", path))
    if spec is None:
        return
    want, what = spec
    ok = array.ndim == len(want) and all(
        w is None or w == n for w, n in zip(want, array.shape, strict=True)
    )
    if not ok:
        raise ScenarioError(
            f"{path}: expected an array of shape {what}, got shape {tuple(array.shape)}"
        )


def _key(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _polygon_list(items: list | tuple, path: str, renamed: dict[str, str]) -> list:
    """The items of world.obstacles or world.corridor, a MultiPolygon split into its parts."""
    out: list = []
    for i, item in enumerate(items):
        here = f"{path}[{i}]"
        if isinstance(item, shapely.MultiPolygon):
            parts = _parts(item, here)
            for j, part in enumerate(parts):
                renamed[f"{path}[{len(out)}]"] = f"{here}.geoms[{j}]"
                out.append(_polygon(part, f"{here}.geoms[{j}]"))
            continue
        if len(out) != i:
            renamed[f"{path}[{len(out)}]"] = here
        if isinstance(item, shapely.Polygon):
            out.append(_polygon(item, here))
        else:
            out.append(_plain(item, here, renamed))
    return out


def _whole(geom: shapely.Polygon | shapely.MultiPolygon, path: str, renamed: dict) -> list:
    """A whole world.obstacles (or world.corridor) given as one Polygon or MultiPolygon."""
    if isinstance(geom, shapely.Polygon):
        renamed[f"{path}[0]"] = path
        return [_polygon(geom, path)]
    out = []
    for j, part in enumerate(_parts(geom, path)):
        renamed[f"{path}[{j}]"] = f"{path}.geoms[{j}]"
        out.append(_polygon(part, f"{path}.geoms[{j}]"))
    return out


def _parts(multi: shapely.MultiPolygon, path: str) -> list[shapely.Polygon]:
    if multi.is_empty:
        raise ScenarioError(
            f"{path}: expected a polygon with at least 3 vertices, got an empty MultiPolygon"
        )
    return list(multi.geoms)


def _polygon(poly: shapely.Polygon, path: str) -> list[list[float]]:
    """The exterior vertices of a filled planar polygon, without the closing repeat."""
    if poly.is_empty:
        raise ScenarioError(
            f"{path}: expected a polygon with at least 3 vertices, got an empty shapely Polygon"
        )
    if poly.has_z:
        raise ScenarioError(
            f"{path}: expected a planar polygon of (x, y) vertices, got a shapely Polygon with "
            "z coordinates"
        )
    holes = len(poly.interiors)
    if holes:
        raise ScenarioError(
            f"{path}: expected a filled polygon (an obstacle is solid, a corridor cell convex), "
            f"got a shapely Polygon with {holes} hole{'s' if holes > 1 else ''} (area "
            f"{poly.area:.4g}, {shapely.Polygon(poly.exterior).area:.4g} filled); pass "
            "shapely.Polygon(p.exterior) to fill it, or split it into parts without holes"
        )
    return [list(xy) for xy in poly.exterior.coords[:-1]]


def _geometry(geom: shapely.Geometry, path: str) -> Any:
    """A shapely geometry outside the polygon keys: a point or points, or an error."""
    name = geom.geom_type
    if isinstance(geom, shapely.Point | shapely.MultiPoint):
        if geom.is_empty:
            raise ScenarioError(f"{path}: expected a point [x, y], got an empty shapely {name}")
        if geom.has_z:
            raise ScenarioError(
                f"{path}: expected a planar point [x, y], got a shapely {name} with z coordinates"
            )
        if isinstance(geom, shapely.Point):
            return [geom.x, geom.y]
        return [[p.x, p.y] for p in geom.geoms]
    if isinstance(geom, shapely.Polygon | shapely.MultiPolygon):
        where = ", ".join(_POLYGON_KEYS)
        raise ScenarioError(
            f"{path}: expected plain numbers or points here (shapely polygons are taken as the "
            f"items of {where}), got a shapely {name}"
        )
    raise ScenarioError(
        f"{path}: expected numbers, points or (in {', '.join(_POLYGON_KEYS)}) polygons, got a "
        f"shapely {name}"
    )
