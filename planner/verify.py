"""Independent verification of a sampled plan against the world with shapely.

The collocation NLP enforces containment of the group region in one convex cell per
phase, exactly but only at the collocation nodes. This module checks the plan
*between* the nodes and against the *world* (bounds minus obstacles), not the cells,
and shares no code with the transcription: every sampled state a(t) is turned into
the polygon of :meth:`controller.Region.polygon` (the spanning rectangle (21) or the
concentration ellipse (22) of [BK04], grown by the robot radius r, as an outer
approximation), and shapely decides whether free space contains it.

All shapely work is vectorised over samples: the polygons are built at once from a
vertex array of shape (m, k, 2) with :func:`shapely.polygons`, grown by
:func:`shapely.buffer` on the whole array, and checked with :func:`shapely.contains`
against a prepared free space.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller import INDEX, STATE_DIM
from controller.affine_flow import affine_flow, smallest_singular_value
from controller.region_geometry import half_axes, outer_polygons, support_margins
from controller.speed_bound import speed_bound
from planner.limits import required_stretch
from planner.problem import PlanningProblem

__all__ = [
    "COMPRESSION_WARNING",
    "LimitsCheck",
    "Verification",
    "containment_margins",
    "region_polygons",
    "verify_limits",
    "verify_plan",
    "verify_trajectory",
]

_REGION_NOUN = {"ellipse": "concentration ellipse", "rectangle": "spanning rectangle"}


@dataclass(frozen=True)
class Verification:
    """Outcome of checking sampled group regions against free space.

    Attributes
    ----------
    ok : bool
        True when every sampled region (grown by the robot radius) lies in free space.
    samples_checked : int
        Number of sampled states m.
    min_clearance : float
        Smallest distance, over the samples, from the sampled region to the complement
        of free space (obstacles and the outside of the bounds), length units. Negative
        when a region leaves free space: then minus the estimated penetration depth.
        NaN when a sample is degenerate (s1 or s2 <= 0, or not finite). The region is
        an outer polygonal approximation, so this errs on the safe side by at most the
        polygon's excess (about 1e-3 of the largest half-axis at the default resolution).
    worst_time : float
        Time of the sample with the smallest clearance, seconds.
    worst_phase : int
        Phase index of that sample.
    detail : str
        A human sentence saying where and by how much.
    cells_ok : bool
        Information, not a failure: whether every sampled region lies in its phase's
        cell, the constraint the NLP imposes at its nodes (exact support functions).
    min_cell_margin : float
        Smallest margin b - h(n) over samples and cell half-planes, length units
        (negative = the region pokes out of its cell by that much).
    """

    ok: bool
    samples_checked: int
    min_clearance: float
    worst_time: float
    worst_phase: int
    detail: str
    cells_ok: bool = True
    min_cell_margin: float = math.inf

    def __post_init__(self) -> None:
        if self.samples_checked < 0:
            raise ValueError(
                f"samples_checked: expected an integer >= 0, got {self.samples_checked!r}"
            )
        if not isinstance(self.detail, str):
            raise ValueError(f"detail: expected a str, got a {type(self.detail).__name__}")

    def to_json_dict(self) -> dict[str, Any]:
        """The fields as plain JSON types; non-finite floats become None."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        out["ok"] = bool(self.ok)
        out["cells_ok"] = bool(self.cells_ok)
        return out


def _check_samples(
    problem: PlanningProblem, times: ArrayLike, states: ArrayLike, phase_index: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    times = np.atleast_1d(np.asarray(times, dtype=float))
    states = np.atleast_2d(np.asarray(states, dtype=float))
    phases = np.atleast_1d(np.asarray(phase_index))
    if times.ndim != 1:
        raise ValueError(f"times: expected an array of shape (m,), got shape {times.shape}")
    m = times.shape[0]
    if states.shape != (m, STATE_DIM):
        raise ValueError(
            f"states: expected an array of shape ({m}, {STATE_DIM}) matching times, "
            f"got shape {states.shape}"
        )
    if phases.shape != (m,):
        raise ValueError(
            f"phase_index: expected an array of shape ({m},) matching times, "
            f"got shape {phases.shape}"
        )
    if phases.size and not np.issubdtype(phases.dtype, np.integer):
        if not np.all(phases == np.round(phases)):
            raise ValueError(f"phase_index: expected integers, got {phases.dtype} values")
    phases = phases.astype(np.int64)
    n_cells = len(problem.cells)
    if phases.size and (phases.min() < 0 or phases.max() >= n_cells):
        raise ValueError(
            f"phase_index: expected integers in [0, {n_cells - 1}] (one per cell), "
            f"got values in [{phases.min()}, {phases.max()}]"
        )
    return times, states, phases


def _valid_shape(states: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Samples whose state is finite with s1 > 0 and s2 > 0 ([BK04] Remark 4)."""
    s = states[:, [INDEX["s1"], INDEX["s2"]]]
    return np.all(np.isfinite(states), axis=1) & np.all(s > 0.0, axis=1)


def _half_axes(problem: PlanningProblem, states: NDArray[np.float64]) -> NDArray[np.float64]:
    """Half-axes sqrt(kappa s_k), shape (m, 2): (21) with kappa = N - 1, (22) with kappa = c."""
    s = np.clip(states[:, [INDEX["s1"], INDEX["s2"]]], 0.0, None)
    return np.column_stack(half_axes(s[:, 0], s[:, 1], problem.scale))


def region_polygons(
    problem: PlanningProblem, states: ArrayLike, *, resolution: int = 64
) -> NDArray[np.object_]:
    """Outer polygons of the group regions of many states, built at once, shape (m,).

    Vectorised equivalent of
    ``controller.region_of(a, problem.region, n=..., p=..., radius=...).polygon(resolution)``
    for each row ``a`` of ``states``: both are
    :func:`controller.region_geometry.outer_polygons` (the rectangle's corners, or the
    ellipse's circumscribed polygon with vertices pushed out by 1/cos(pi/k), and a
    circumscribing buffer by the radius).

    Parameters
    ----------
    problem : PlanningProblem
        Supplies the region kind, N, p and the radius r.
    states : array_like, shape (m, 5)
        Abstract states with s1, s2 > 0.
    resolution : int
        Number of ellipse vertices k.

    Returns
    -------
    ndarray of shapely.Polygon, shape (m,)
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    half = _half_axes(problem, states)
    return outer_polygons(
        problem.region, states[:, INDEX["mu_x"]], states[:, INDEX["mu_y"]],
        states[:, INDEX["theta"]], half[:, 0], half[:, 1], radius=problem.radius,
        resolution=resolution,
    )  # fmt: skip


def containment_margins(
    problem: PlanningProblem, states: ArrayLike, phase_index: ArrayLike
) -> NDArray[np.float64]:
    """Margins b_j - h(n_j) of each sampled region in each half-plane of its phase's cell.

    h is the exact support function of the region grown by r,
    :func:`controller.region_geometry.support_margins` (the formula of the NLP and of
    :meth:`controller.Region.support`), evaluated for all samples at once; the region
    lies in the cell exactly when every margin is >= 0.

    Parameters
    ----------
    problem : PlanningProblem
    states : array_like, shape (m, 5)
    phase_index : array_like of int, shape (m,)
        Cell index of each sample.

    Returns
    -------
    ndarray, shape (m, J)
        J = the largest number of edges of a cell; entries past a cell's own edges are
        +inf. Column j is the edge from vertex j to vertex j + 1 of the cell.
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    phases = np.atleast_1d(np.asarray(phase_index)).astype(np.int64)
    n_edges = max(len(cell.offsets) for cell in problem.cells)
    out = np.full((states.shape[0], n_edges), np.inf)
    # Columns (m, 1) of the state, s clipped at 0 as in the polygons.
    mu_x, mu_y, theta = (states[:, INDEX[name], None] for name in ("mu_x", "mu_y", "theta"))
    s1, s2 = (np.clip(states[:, INDEX[name], None], 0.0, None) for name in ("s1", "s2"))
    for k, cell in enumerate(problem.cells):
        rows = np.flatnonzero(phases == k)
        if rows.size == 0:
            continue
        normals, offsets = cell.halfplanes  # (J_k, 2), (J_k,)
        terms = support_margins(
            mu_x[rows], mu_y[rows], theta[rows], s1[rows], s2[rows], normals[None, :, 0],
            normals[None, :, 1], offsets[None, :], kind=problem.region, kappa=problem.scale,
            radius=problem.radius,
        )  # fmt: skip
        out[rows, : len(offsets)] = np.minimum.reduce(terms)
    return out


def _complement_parts(problem: PlanningProblem) -> tuple[list[shapely.Geometry], list[str]]:
    """The pieces of the complement of free space, each with a name for sentences."""
    xmin, ymin, xmax, ymax = problem.bounds
    span = 100.0 * max(xmax - xmin, ymax - ymin, 1.0)
    outer = shapely.box(xmin - span, ymin - span, xmax + span, ymax + span)
    parts = [outer.difference(shapely.box(*problem.bounds))]
    names = ["the world bounds"]
    for k, obstacle in enumerate(problem.obstacles):
        parts.append(obstacle)
        names.append(f"obstacle {k}")
    return parts, names


def _penetration(polys: NDArray[np.object_], avoid: shapely.Geometry) -> NDArray[np.float64]:
    """Estimated depth by which each polygon enters ``avoid``, shape (m,); 0 when it stays out.

    The larger of two estimates: the largest distance of a polygon vertex inside
    ``avoid`` to the boundary of ``avoid`` (the region reaching into an obstacle or out
    of the bounds), and the largest distance of a vertex of ``avoid`` inside the polygon
    to the polygon's boundary (an obstacle corner poking into the region).
    """
    depth = np.zeros(polys.shape[0])
    if polys.size == 0:
        return depth
    coords, index = shapely.get_coordinates(polys, return_index=True)
    points = shapely.points(coords)
    vertex_depth = np.where(
        shapely.intersects(avoid, points), shapely.distance(points, shapely.boundary(avoid)), 0.0
    )
    np.maximum.at(depth, index, vertex_depth)
    corners = shapely.points(shapely.get_coordinates(avoid))
    inside = shapely.contains(polys[:, None], corners[None, :])
    if np.any(inside):
        rows, cols = np.nonzero(inside)
        corner_depth = shapely.distance(shapely.boundary(polys[rows]), corners[cols])
        np.maximum.at(depth, rows, corner_depth)
    return depth


def verify_trajectory(
    problem: PlanningProblem,
    times: ArrayLike,
    states: ArrayLike,
    phase_index: ArrayLike,
    *,
    resolution: int = 64,
) -> Verification:
    """Check sampled abstract states against free space, independently of the NLP.

    Parameters
    ----------
    problem : PlanningProblem
        Region kind, N, p, radius, bounds, obstacles and cells.
    times : array_like, shape (m,)
        Sample times, seconds.
    states : array_like, shape (m, 5)
        Abstract states a(t) (theta may be unwrapped, s1 < s2 allowed).
    phase_index : array_like of int, shape (m,)
        Phase (cell index) of each sample, used for reporting and for the cell check.
    resolution : int
        Vertices of each ellipse polygon (see :meth:`controller.Region.polygon`).

    Returns
    -------
    Verification
        ``ok`` when every sampled region, grown by the radius, lies in
        ``problem.free_space``; ``cells_ok`` reports, as information, whether each lies
        in its phase's cell.
    """
    times, states, phases = _check_samples(problem, times, states, phase_index)
    m = times.shape[0]
    noun = _REGION_NOUN[problem.region]
    if m == 0:
        return Verification(False, 0, math.nan, math.nan, -1, "no samples to verify")

    valid = _valid_shape(states)
    if not np.all(valid):
        i = int(np.flatnonzero(~valid)[0])
        s1, s2 = states[i, INDEX["s1"]], states[i, INDEX["s2"]]
        return Verification(
            ok=False,
            samples_checked=m,
            min_clearance=math.nan,
            worst_time=float(times[i]),
            worst_phase=int(phases[i]),
            detail=(
                f"at t = {times[i]:.3f} s (phase {phases[i]}, {problem.cells[phases[i]].label}) "
                f"the {noun} is degenerate or not finite: s1 = {s1:.4g}, s2 = {s2:.4g} "
                "(expected both > 0, [BK04] Remark 4)"
            ),
            cells_ok=False,
            min_cell_margin=math.nan,
        )

    free = problem.free_space
    parts, names = _complement_parts(problem)
    complement = shapely.union_all(parts)
    shapely.prepare(free)
    shapely.prepare(complement)

    polys = region_polygons(problem, states, resolution=resolution)
    inside = shapely.contains(free, polys)
    clearance = np.empty(m)
    clearance[inside] = shapely.distance(polys[inside], complement)
    if not np.all(inside):
        clearance[~inside] = -_penetration(polys[~inside], complement)

    margins = containment_margins(problem, states, phases)
    cell_margin = margins.min(axis=1)
    cells_ok = bool(np.all(cell_margin >= -1e-9))
    min_cell_margin = float(cell_margin.min())

    ok = bool(np.all(inside))
    # Among failing samples the deepest one is the worst; otherwise the closest.
    score = clearance if ok else np.where(inside, np.inf, clearance)
    i = int(np.argmin(score))
    worst = polys[i]
    where = f"at t = {times[i]:.3f} s (phase {phases[i]}, {problem.cells[phases[i]].label})"
    # Name the piece of the complement responsible for the worst sample.
    if ok:
        gaps = [float(shapely.distance(worst, part)) for part in parts]
        j = int(np.argmin(gaps))
        detail = (
            f"all {m} sampled regions lie in free space; the closest, {where}, comes within "
            f"{clearance[i]:.4g} of {names[j]}"
        )
    else:
        depths = [
            float(_penetration(np.array([worst], dtype=object), part)[0])
            if shapely.intersects(worst, part)
            else -1.0
            for part in parts
        ]
        j = int(np.argmax(depths))
        verb = "leaves" if j == 0 else "crosses"
        n_bad = int(np.count_nonzero(~inside))
        detail = (
            f"{where} the {noun} {verb} {names[j]} by {-clearance[i]:.4g} "
            f"({n_bad} of {m} sampled regions leave free space)"
        )
    if not cells_ok:
        k = int(np.argmin(cell_margin))
        detail += (
            f"; note: at t = {times[k]:.3f} s the region pokes out of its phase's cell "
            f"{problem.cells[phases[k]].label} by {-cell_margin[k]:.4g}"
        )
    return Verification(
        ok=ok,
        samples_checked=m,
        min_clearance=float(clearance[i]),
        worst_time=float(times[i]),
        worst_phase=int(phases[i]),
        detail=detail,
        cells_ok=cells_ok,
        min_cell_margin=min_cell_margin,
    )


def verify_plan(plan: Any, samples_per_interval: int = 12, *, resolution: int = 64) -> Verification:
    """Verify a :class:`planner.plan.Plan` on a dense grid of its collocation intervals.

    Parameters
    ----------
    plan : Plan
        A plan with a trajectory: ``problem``, ``sample_times(per_interval)``,
        ``phase_of(t)`` and ``sample(t) -> (a, a_dot)``.
    samples_per_interval : int
        Uniform samples per collocation interval (the interval start included; the
        final time is added), >= 2.
    resolution : int
        Vertices of each ellipse polygon.

    Returns
    -------
    Verification
    """
    if (
        isinstance(samples_per_interval, bool)
        or not isinstance(samples_per_interval, int)
        or (samples_per_interval < 2)
    ):
        raise ValueError(
            f"samples_per_interval: expected an integer >= 2, got {samples_per_interval!r}"
        )
    if not getattr(plan, "has_trajectory", False):
        raise ValueError(
            f"plan: expected a plan with a trajectory, got status {getattr(plan, 'status', None)!r}"
        )
    times = plan.sample_times(samples_per_interval)
    states, _ = plan.sample(times)
    return verify_trajectory(
        plan.problem, times, states, plan.phase_of(times), resolution=resolution
    )


@dataclass(frozen=True)
class LimitsCheck:
    """Outcome of checking the robots' physical limits along a sampled plan.

    Attributes
    ----------
    ok : bool
        True when the separation (if the problem asks for one) and the speed limit (if
        any) hold at every sample.
    samples_checked : int
    min_area_ratio : float
        Smallest region area over the start's, min sqrt(s1 s2) / sqrt(s1(0) s2(0)).
    min_stretch : float
        Smallest sigma_min(A(t)) of the affine map of [BK04] Remark 6, integrated along
        the samples (:func:`controller.affine_flow.affine_flow`): every pair of robots
        keeps at least this fraction of its start distance.
    pair_distance_bound : float or None
        min_stretch * d0, a lower bound of every pair's centre distance, length units;
        None when d0 (``problem.min_pair_distance``) is unknown.
    required_pair_distance : float or None
        2 r + clearance when the problem asks for a separation (radius or clearance and
        d0 given), else None.
    peak_speed : float
        Largest speed bound over the samples (:func:`controller.speed_bound.speed_bound`:
        every robot of the rectangle, every robot inside the ellipse), length units / s.
    max_speed : float or None
        The problem's speed limit.
    worst_time : float
        Time of the worst failing sample (NaN when ok), seconds.
    worst_phase : int
        Phase of that sample (-1 when ok).
    detail : str
        A human sentence saying what failed, where and by how much ("" when ok).
    warnings : tuple of str
        Things a user should know though nothing failed (a group compressed below 1 %
        of its start area).
    """

    ok: bool
    samples_checked: int
    min_area_ratio: float
    min_stretch: float
    pair_distance_bound: float | None
    required_pair_distance: float | None
    peak_speed: float
    max_speed: float | None
    worst_time: float = math.nan
    worst_phase: int = -1
    detail: str = ""
    warnings: tuple[str, ...] = ()

    def to_json_dict(self) -> dict[str, Any]:
        """The fields as plain JSON types; non-finite floats become None."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        out["warnings"] = list(self.warnings)
        return out

    @classmethod
    def from_json_dict(cls, d: dict[str, Any]) -> LimitsCheck:
        """Inverse of :meth:`to_json_dict`."""
        v = dict(d)
        for key in ("min_area_ratio", "min_stretch", "peak_speed", "worst_time"):
            if v.get(key) is None:
                v[key] = math.nan
        v["warnings"] = tuple(v.get("warnings", ()))
        return cls(**v)


#: Area ratio below which a plan warns that the group is compressed.
COMPRESSION_WARNING = 0.01
#: Relative tolerance of the limit checks (floating point only: the NLP keeps a
#: relative slack of ``PlannerOptions.region_inflation``).
_LIMIT_TOL = 1e-9


def verify_limits(
    problem: PlanningProblem,
    times: ArrayLike,
    states: ArrayLike,
    rates: ArrayLike,
    phases: ArrayLike,
) -> LimitsCheck:
    """Check the body separation and the top speed of the robots along a sampled plan.

    Separation ([BK04] Remark 6): with the start's smallest pair distance d0, every
    pair stays at least sigma_min(A(t)) d0 apart, A integrated along the samples; it
    must be >= 2 r + clearance. Speed: the region's fastest robot under law (41)
    (:func:`controller.speed_bound.speed_bound`) must be <= ``problem.max_speed``.

    Parameters
    ----------
    problem : PlanningProblem
    times : array_like, shape (m,)
        Increasing sample times from 0, seconds.
    states, rates : array_like, shape (m, 5)
        a(t) and its time derivative at the times.
    phases : array_like of int, shape (m,)
        Phase index of each sample.

    Returns
    -------
    LimitsCheck
    """
    t = np.asarray(times, dtype=float)
    a = np.asarray(states, dtype=float)
    a_dot = np.asarray(rates, dtype=float)
    phase = np.asarray(phases, dtype=int)
    s = a[:, [INDEX["s1"], INDEX["s2"]]]
    if not np.all(np.isfinite(a)) or np.any(s <= 0.0):
        raise ValueError("verify_limits: expected finite states with s1, s2 > 0")
    start = problem.start
    area = np.sqrt(s[:, 0] * s[:, 1]) / math.sqrt(start[INDEX["s1"]] * start[INDEX["s2"]])
    stretch = smallest_singular_value(affine_flow(t, a, a_dot))
    d0 = problem.min_pair_distance
    bound = None if d0 is None else float(stretch.min() * d0)
    need = required_stretch(problem)
    required = None if need is None else float(need * d0)
    speeds = speed_bound(a, a_dot, kind=problem.region, kappa=problem.scale)
    failures: list[tuple[float, int, str]] = []
    if need is not None:
        short = stretch * d0 - required
        worst = int(np.argmin(short))
        if short[worst] < -_LIMIT_TOL * required:
            text = (
                f"two robots may come {_fmt(stretch[worst] * d0)} apart at t = "
                f"{_fmt(t[worst])} s (sigma_min(A) = {_fmt(stretch[worst])} times the start "
                f"spacing {_fmt(d0)}), closer than 2 r + clearance = {_fmt(required)}"
            )
            failures.append((float(short[worst] / required), worst, text))
    if problem.max_speed is not None:
        excess = speeds - problem.max_speed
        worst = int(np.argmax(excess))
        if excess[worst] > _LIMIT_TOL * problem.max_speed:
            text = (
                f"a robot may move at {_fmt(speeds[worst])} at t = {_fmt(t[worst])} s, "
                f"faster than max_speed = {_fmt(problem.max_speed)}"
            )
            failures.append((float(-excess[worst] / problem.max_speed), worst, text))
    warnings: list[str] = []
    k = int(np.argmin(area))
    if area[k] < COMPRESSION_WARNING:
        warnings.append(
            f"the group's region shrinks to {100.0 * area[k]:.3g} % of its start area at "
            f"t = {_fmt(t[k])} s (pairs as close as {_fmt(stretch.min())} times their start "
            "distance); give the robots a radius and the start spacing to keep them apart"
        )
    common = {
        "samples_checked": int(t.size),
        "min_area_ratio": float(area.min()),
        "min_stretch": float(stretch.min()),
        "pair_distance_bound": bound,
        "required_pair_distance": required,
        "peak_speed": float(speeds.max()),
        "max_speed": problem.max_speed,
        "warnings": tuple(warnings),
    }
    if not failures:
        return LimitsCheck(ok=True, **common)
    _, i, _ = min(failures)
    return LimitsCheck(
        ok=False,
        worst_time=float(t[i]),
        worst_phase=int(phase[i]),
        detail="; ".join(text for _, _, text in failures),
        **common,
    )


def _fmt(x: float) -> str:
    return f"{float(x):.4g}"
