"""Scenario files: the public entry points, and what a valid scenario derives.

A scenario is a YAML file that says how many robots start where, which group region
of [BK04] Section IV-A abstracts them (the spanning rectangle (21) or the concentration
ellipse (22)), the world (bounds, obstacles, corridor cells), the goal and the cost.
:func:`load_scenario` reads it safely and validates everything that can be seen
without solving. A scenario built in Python is validated the same way:
:func:`load_scenario` takes a mapping as well as a path or a bundled name, and
:func:`scenario_from` takes a mapping and/or keyword sections that may hold numpy
arrays and scalars and shapely geometries (:mod:`planner.scenario_inputs`). Any
problem is a :class:`ScenarioError` with one line naming the key path, what was
expected and what came::

    robots.count: expected an integer >= 3, got -5
    world.corridor[1]: cell is not convex
    robots.cuont: unknown key (did you mean 'count'?)

:meth:`Scenario.to_problem` turns a valid scenario into the
:class:`planner.problem.PlanningProblem` that the collocation planner solves.

The work is split by job:

- :mod:`planner.scenario_inputs`: numpy and shapely objects as the plain data of a file;
- :mod:`planner.scenario_yaml`: reading the file (regular files only, size cap,
  duplicate keys, alias and nesting budgets);
- :mod:`planner.scenario_rules`: the rules for single values;
- :mod:`planner.scenario_models`: the pydantic models of the format;
- :mod:`planner.scenario_errors`: pydantic errors as one line naming the key;
- :mod:`planner.scenario_bundled`: the bundled scenarios;
- :mod:`planner.start_sampler`: the sampled start that keeps ``robots.spacing``;
- :mod:`planner.limits`: every cap on the work a scenario may ask for.

``swarmplan schema`` prints the JSON Schema of the format; in a checkout, ``swarmplan
schema --write planner/scenario.schema.json`` regenerates the copy shipped with the
package.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import PrivateAttr, ValidationError

from controller import abstract_state
from planner.limits import MAX_ROBOTS
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.scenario_bundled import bundled_scenarios
from planner.scenario_errors import ScenarioError, ScenarioWarning, one_line
from planner.scenario_inputs import plain_scenario
from planner.scenario_models import ScenarioDocument
from planner.scenario_overrides import Override, apply_overrides, explain_error
from planner.scenario_rules import kind
from planner.scenario_yaml import read_document
from planner.start_sampler import (
    SpacingNotReached,
    StartSample,
    min_pair_distance,
    packing_area,
    sample_hard_core,
)

__all__ = [
    "MAX_ROBOTS",
    "Scenario",
    "ScenarioError",
    "ScenarioWarning",
    "StartSample",
    "bundled_scenarios",
    "load_scenario",
    "scenario_from",
    "scenario_schema",
    "validate_scenario",
]


#: The seed sequence's second word for the unicycles' drawn headings (robots.seed first).
_HEADING_STREAM = 1


class Scenario(ScenarioDocument):
    """A validated scenario, mirroring the YAML file key by key.

    Build it with :func:`load_scenario` (a file or a bundled name) or
    :func:`validate_scenario` (a parsed mapping); both raise :class:`ScenarioError`.
    (``Scenario.model_validate`` itself raises pydantic's ``ValidationError``.)
    """

    _positions: NDArray[np.float64] | None = PrivateAttr(default=None)
    _start: NDArray[np.float64] | None = PrivateAttr(default=None)
    _sample: StartSample | None = PrivateAttr(default=None)
    _closest: float | None = PrivateAttr(default=None)

    # ------------------------------------------------------------------ derived data

    def initial_positions(self) -> NDArray[np.float64]:
        """Initial robot positions, sampled once from ``robots.seed`` and cached.

        A sampled start (``normal``, ``uniform``) keeps every pair at least
        ``robots.spacing`` apart (:func:`planner.start_sampler.sample_hard_core`; its
        first draw is the plain sample of the seed, so point robots start exactly where
        they always did). Explicit ``positions`` are taken as given (validated apart).

        Returns
        -------
        ndarray, shape (N, 2)
            A read-only array; copy it before changing it.

        Raises
        ------
        ScenarioError
            If the sampler cannot keep the spacing within its rounds.
        """
        if self._positions is None:
            init, n = self.robots.initial, self.robots.count
            rng = np.random.default_rng(self.robots.seed)
            if init.positions is not None:
                q = np.array(init.positions, dtype=float)
                q.setflags(write=False)
            else:
                if init.normal is not None:
                    mean = np.array(init.normal.mean, dtype=float)
                    cov = np.array(init.normal.cov, dtype=float)

                    def draw(k: int) -> NDArray[np.float64]:
                        return rng.multivariate_normal(mean, cov, size=k)

                else:
                    low = np.array(init.uniform.low, dtype=float)
                    high = np.array(init.uniform.high, dtype=float)
                    mean, cov = (low + high) / 2.0, np.diag((high - low) ** 2 / 12.0)

                    def draw(k: int) -> NDArray[np.float64]:
                        return rng.uniform(low, high, size=(k, 2))

                spacing = self.robots.start_spacing()
                if spacing > 0.0:
                    q, self._sample = self._sample_apart(draw, spacing, mean, cov)
                else:
                    q = draw(n)
                    q.setflags(write=False)
            self._positions = q
        return self._positions

    def initial_headings(self) -> NDArray[np.float64] | None:
        """Unicycles' initial headings phi, radians, shape (N,); None for single integrators.

        ``robots.initial.headings`` as given, else drawn uniformly in [-pi, pi) from
        ``robots.seed`` (a stream of its own: the positions do not change with it).
        """
        if self.robots.dynamics != "unicycle":
            return None
        given = self.robots.initial.headings
        if given is not None:
            return np.array(given, dtype=float)
        rng = np.random.default_rng([self.robots.seed, _HEADING_STREAM])
        return rng.uniform(-np.pi, np.pi, self.robots.count)

    def initial_poses(self) -> NDArray[np.float64]:
        """Unicycles' initial poses (x, y, phi) of the bodies, shape (N, 3).

        The positions of ``robots.initial`` are the controlled points p_i; each body
        starts ``robots.lookahead`` behind its point, x_i = p_i - l (cos phi_i, sin phi_i).

        Raises
        ------
        ValueError
            For single-integrator robots (they have no heading).
        """
        unicycle = self.robots.unicycle()
        if unicycle is None:
            raise ValueError("robots.dynamics: poses need unicycles, got single_integrator")
        headings = self.initial_headings()
        centres = unicycle.centres(self.initial_positions(), headings)
        return np.column_stack([centres, headings])

    def _sample_apart(self, draw, spacing: float, mean, cov) -> tuple[NDArray, StartSample]:
        n = self.robots.count
        try:
            return sample_hard_core(draw, n, spacing, mean, cov)
        except SpacingNotReached as err:
            _, what = self.robots.start_area()
            raise ScenarioError(
                f"robots.spacing: {n} robots {spacing:g} apart do not fit the sampled start: "
                f"{err}; hexagonal packing needs {packing_area(n, spacing):.4g} area units and "
                f"{what} (a random placement fills only about 60 % of the densest packing): "
                "widen robots.initial or lower robots.spacing"
            ) from None

    def start_sample_report(self) -> StartSample | None:
        """How close the sampled start came to the requested distribution.

        Returns
        -------
        StartSample or None
            None when nothing was redrawn for a spacing: explicit positions, or a
            spacing of 0 (point robots).
        """
        self.initial_positions()
        return self._sample

    def min_pair_distance(self) -> float:
        """d0, the start formation's smallest centre distance, length units (cached).

        Computed once with a KD-tree, O(N log N). It bounds every later pair distance
        under law (41), which moves the group by one affine map ([BK04] Remark 6).
        """
        if self._closest is None:
            sample = self.start_sample_report()
            if sample is not None:
                self._closest = sample.min_distance
            else:
                self._closest = min_pair_distance(self.initial_positions())
        return self._closest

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
        # The robots' limits ([BK04] Remark 6: separation needs the start spacing d0).
        # Unicycles: the planner moves the points l ahead, discs of r + l around them
        # hold the bodies, and their speed bound is min(v_max, omega_max l).
        body_limits: dict[str, Any] = {
            "max_speed": self.robots.point_speed_limit(),
            "max_acceleration": self.robots.max_acceleration,
        }
        radius = self.robots.planning_radius()
        if radius > 0.0:  # point robots need no separation
            body_limits["min_pair_distance"] = self.min_pair_distance()
        return PlanningProblem(
            start=self.start_state(),
            goal=self.goal_spec(),
            region=self.abstraction.region,
            n_robots=self.robots.count,
            probability=self.abstraction.probability,
            radius=radius,
            cells=tuple(cells),
            bounds=self.world.bounds,
            obstacles=self.obstacle_polygons(),
            horizon=None if horizon == "free" else float(horizon),
            energy_weight=self.objective.energy,
            time_weight=self.objective.time,
            name=self.name,
            **body_limits,
        )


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
            f"scenario: expected a mapping of keys at the top level, got {kind(data)}"
        )
    if name is not None and "name" not in data:
        data = {"name": name, **data}
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise one_line(err, Scenario) from None


def scenario_from(data: Mapping[str, Any] | None = None, /, **keys: Any) -> Scenario:
    """Build a :class:`Scenario` from Python objects, validated exactly like a file.

    The scenario is keyed like the YAML file (``robots``, ``world``, ``goal``, ``time``,
    ...), given as a mapping, as keyword arguments, or both (``dict(data, **keys)``: a
    keyword replaces the whole top-level key of ``data``). Besides plain lists and
    numbers it may hold:

    - numpy arrays: ``robots.initial.positions`` of shape (N, 2), ``world.bounds`` (4,),
      each polygon (m, 2), ``robots.initial.normal.cov`` (2, 2);
    - numpy scalars (``np.float64``, ``np.int64``) wherever a number goes;
    - shapely ``Polygon``s and ``MultiPolygon``s as the items of ``world.obstacles``
      (a ``MultiPolygon`` gives one obstacle per part, in the order of ``geoms``) and of
      ``world.corridor`` (convex cells); a polygon with holes is refused;
    - shapely ``Point``s (or tuples) for ``goal.mu`` and the other points.

    They are turned into plain lists and numbers (:mod:`planner.scenario_inputs`), then
    validated by :func:`validate_scenario`, so the errors are the one-line messages of a
    file.

    Parameters
    ----------
    data : mapping, optional
        The scenario, or its base when keyword sections are given too.
    **keys
        Top-level keys of the scenario, e.g. ``robots={...}, world={...}``.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        One line naming the key path, as for a file; a renumbered polygon is named as
        it was given (``world.obstacles[1].geoms[2]``).

    Examples
    --------
    >>> import numpy as np, shapely
    >>> s = scenario_from(
    ...     robots={"count": 20, "initial": {"normal": {"mean": np.zeros(2), "cov": np.eye(2)}}},
    ...     world={"bounds": np.array([-10, -10, 30, 10]),
    ...            "obstacles": [shapely.box(8, 3, 12, 10)]},
    ...     goal={"mu": shapely.Point(20, 0)},
    ...     time={"horizon": np.float64(10)},
    ... )
    >>> s.world.obstacles[0][0], s.goal.mu
    ((12.0, 3.0), (20.0, 0.0))
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario_from: expected a mapping of scenario keys, got {kind(data)}")
    plain = plain_scenario({**data, **keys})
    try:
        return validate_scenario(plain.data)
    except ScenarioError as err:
        raise plain.explain(err) from None


def load_scenario(
    source: str | Path | Mapping[str, Any], overrides: Iterable[Override] = ()
) -> Scenario:
    """Read and validate a scenario from a YAML file, a bundled name or a mapping.

    Parameters
    ----------
    source : str, Path or mapping
        A path to a ``.yaml`` file; the name of a bundled scenario such as
        ``"paper-tunnel-ellipse"`` (see :func:`bundled_scenarios`); or the scenario
        itself as a mapping keyed like the file, which may hold numpy arrays and shapely
        geometries (see :func:`scenario_from`). A :class:`Scenario` is returned as is
        (unless there are overrides).
    overrides : iterable of planner.scenario_overrides.Override, optional
        Keys replaced before validation (``--set``, :mod:`planner.scenario_overrides`):
        an overridden value is validated like the file's, and an error about it also
        names the ``--set`` it came from.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file is missing, empty, not YAML, not a mapping, or invalid; the message
        is one line naming the key path. A mapping gets the same messages.
    """
    overrides = tuple(overrides)
    if isinstance(source, Scenario):
        if not overrides:
            return source
        source = source.model_dump(mode="json", exclude_unset=True)
    if isinstance(source, Mapping):
        try:
            return scenario_from(apply_overrides(source, overrides))
        except ScenarioError as err:
            raise explain_error(err, overrides) from None
    if not isinstance(source, str | Path):
        raise ScenarioError(
            "load_scenario: expected a path, a bundled scenario name or a mapping of "
            f"scenario keys, got {kind(source)}"
        )
    path_or_name = source
    path = Path(path_or_name)
    if not path.is_file():
        bundled = bundled_scenarios()
        if str(path_or_name) in bundled:
            path = bundled[str(path_or_name)]
        elif not (path.exists() or path.is_symlink()):
            close = difflib.get_close_matches(str(path_or_name), list(bundled), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"{path_or_name}: no such file and no bundled scenario of that name{hint}"
            )
    data = read_document(path)  # refuses directories, FIFOs, devices, huge files, YAML tricks
    if data is None:
        raise ScenarioError(f"{path}: expected a scenario mapping, got an empty file")
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{path}: expected a mapping of keys at the top level, got {kind(data)}"
        )
    try:
        return validate_scenario(apply_overrides(data, overrides), name=path.stem)
    except ScenarioError as err:
        raise explain_error(err, overrides) from None


def scenario_schema() -> str:
    """The JSON Schema of the scenario format, as the text of ``planner/scenario.schema.json``."""
    from planner.scenario_models import describe_dataclass_fields

    schema = describe_dataclass_fields(Scenario.model_json_schema())
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"
