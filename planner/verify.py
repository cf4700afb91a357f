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
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller import INDEX, STATE_DIM, STATE_NAMES
from controller.affine_flow import affine_flow, smallest_singular_value
from controller.region_geometry import half_axes, outer_polygons, support_margins
from controller.speed_bound import acceleration_bound, speed_bound
from planner.collocation import gauss_legendre, lagrange_basis
from planner.problem import PlanningProblem
from planner.separation import required_stretch

__all__ = [
    "CLAIM_TOLERANCES",
    "COMPRESSION_WARNING",
    "REQUIRED_CLAIMS",
    "ClaimCheck",
    "LimitsCheck",
    "Verification",
    "check_claims",
    "check_plan_against",
    "containment_margins",
    "region_polygons",
    "verify_limits",
    "verify_plan",
    "verify_plan_limits",
    "verify_trajectory",
]

_REGION_NOUN = {"ellipse": "concentration ellipse", "rectangle": "spanning rectangle"}


@dataclass(frozen=True)
class ClaimCheck:
    """One claim of a plan checked independently of the NLP, in the user's units.

    Attributes
    ----------
    name : str
        One of :data:`REQUIRED_CLAIMS` (e.g. ``"goal.mu"``, ``"continuity"``).
    ok : bool
        True when ``error <= tolerance`` (and the quantity is finite).
    error : float
        The measured error, in ``unit``; NaN when it cannot be measured.
    tolerance : float
        The largest error accepted, in ``unit``.
    unit : str
        Unit of ``error`` and ``tolerance`` in words.
    detail : str
        A human sentence with the numbers.
    """

    name: str
    ok: bool
    error: float
    tolerance: float
    unit: str
    detail: str

    def to_json_dict(self) -> dict[str, Any]:
        """The fields as plain JSON types; non-finite floats become None."""
        out = asdict(self)
        for key in ("error", "tolerance"):
            if not math.isfinite(out[key]):
                out[key] = None
        out["ok"] = bool(self.ok)
        return out

    @classmethod
    def from_json_dict(cls, d: dict[str, Any]) -> ClaimCheck:
        """Inverse of :meth:`to_json_dict`."""
        if not isinstance(d, dict):
            raise ValueError(f"verification.claims: expected objects, got a {type(d).__name__}")
        v = dict(d)
        for key in ("error", "tolerance"):
            if v.get(key) is None:
                v[key] = math.nan
        return cls(**v)


@dataclass(frozen=True)
class Verification:
    """Outcome of checking sampled group regions against free space.

    Attributes
    ----------
    ok : bool
        True when every sampled region (grown by the robot radius) lies in free space
        and every claim in ``claims`` holds.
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
    contained : bool
        True when every sampled region lies in free space (defaults to ``ok``).
    claims : tuple of ClaimCheck
        The plan's other claims checked by :func:`check_claims` (goal, start, rest,
        duration, phases, continuity, cost); empty for :func:`verify_trajectory` alone.
    """

    ok: bool
    samples_checked: int
    min_clearance: float
    worst_time: float
    worst_phase: int
    detail: str
    cells_ok: bool = True
    min_cell_margin: float = math.inf
    contained: bool | None = None
    claims: tuple[ClaimCheck, ...] = ()

    def __post_init__(self) -> None:
        if self.contained is None:
            object.__setattr__(self, "contained", bool(self.ok))
        claims = tuple(
            c if isinstance(c, ClaimCheck) else ClaimCheck.from_json_dict(c) for c in self.claims
        )
        object.__setattr__(self, "claims", claims)
        if self.ok and not (self.contained and all(c.ok for c in claims)):
            raise ValueError(
                "verification.ok: expected False when containment or a claim failed, got True"
            )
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
        out["contained"] = bool(self.contained)
        out["claims"] = [c.to_json_dict() for c in self.claims]
        return out

    @property
    def claims_checked(self) -> bool:
        """True when every claim of :data:`REQUIRED_CLAIMS` was checked and holds."""
        passed = {c.name for c in self.claims if c.ok}
        return all(name in passed for name in REQUIRED_CLAIMS)

    @property
    def passed(self) -> bool:
        """True when containment and every required claim were checked and hold.

        This is what a ``"verified"`` plan needs (see :class:`planner.plan_result.Plan`).
        """
        return bool(self.ok and self.contained and self.claims_checked)

    def with_claims(self, claims: tuple[ClaimCheck, ...]) -> Verification:
        """This containment result with ``claims`` attached and ``ok`` updated.

        The failed claims, if any, are prepended to ``detail``.

        Parameters
        ----------
        claims : tuple of ClaimCheck
            From :func:`check_claims`.

        Returns
        -------
        Verification
        """
        failed = [c for c in claims if not c.ok]
        detail = self.detail
        if failed:
            detail = "; ".join(c.detail for c in failed) + "; containment: " + detail
        return replace(
            self,
            ok=bool(self.contained and not failed),
            detail=detail,
            claims=tuple(claims),
        )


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
    """Verify a :class:`planner.plan_result.Plan`: containment on a dense grid, and its claims.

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
        Containment of the sampled regions in free space (:func:`verify_trajectory`)
        and every claim of :func:`check_claims`.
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
    contained = verify_trajectory(
        plan.problem, times, states, plan.phase_of(times), resolution=resolution
    )
    return contained.with_claims(check_claims(plan))


#: Claims :func:`check_claims` checks; a ``"verified"`` plan needs every one to hold.
REQUIRED_CLAIMS: tuple[str, ...] = (
    "goal.mu",
    "goal.shape",
    "start.state",
    "start.rest",
    "end.rest",
    "duration",
    "phases",
    "continuity",
    "cost",
    "energy",
)

#: Tolerances of :func:`check_claims`, dimensionless; each multiplies a reference
#: quantity in the user's units (see each comment). Measured on the ten bundled
#: scenarios that plan (``python -m planner.cli plan NAME`` for each of ``list``), the
#: largest errors are at rounding level (noted per entry); each tolerance sits a few
#: decades above, far below any error a user could see (a goal missed by 0.074 on a
#: world of 100 is 7.4e-4 of it).
CLAIM_TOLERANCES: dict[str, float] = {
    # The reported kinetic energy against a dense Gauss-Legendre integral of the plan's
    # polynomials, relative; measured <= 2e-5 on the bundled scenarios (the NLP's
    # Radau quadrature): 1e-3 is what "the reported energy is honest to 0.1 %" means.
    "energy": 1e-3,
    # |mu(T) - goal.mu| x the world size max(width, height); measured <= 7.1e-17 of it
    # (7.1e-15 absolute on tunnel-angled).
    "goal.mu": 1e-9,
    # Final covariance (19) against the goal's, Frobenius norm relative to the goal's;
    # measured <= 2.3e-16 (auto-notch-room).
    "goal.shape": 1e-9,
    # A theta-only goal: the off-diagonal covariance and the axis-order violation in the
    # goal's frame, relative to the trace. The optimum is often a circle, where the
    # inequality (s1 - s2) cos 2(theta - theta_d) >= 0 is active and IPOPT leaves it
    # violated by its own tolerance: measured 1.15e-6 (theta-only goal of
    # tests/test_transcription.py, s1 - s2 = 5e-6 on s = 2.25); no bundled scenario
    # has one.
    "goal.orientation": 1e-5,
    # a(0) against the problem's start, centroid x world size and covariance relative;
    # measured <= 1.7e-16 (l-corridor; the start is fixed by variable bounds).
    "start.state": 1e-12,
    # Velocity state at t = 0 and t = T, each component against its reference rate
    # (world size / T, 1 rad / T, variance scale / T); measured <= 1e-30 (bounds).
    "rest": 1e-12,
    # |T - horizon| and the phase ends against the breakpoints, relative to T;
    # measured <= 7.2e-16 (tunnel-angled).
    "duration": 1e-12,
    # Jump of (a, a_dot) at interval and phase boundaries, per component against its
    # reference (world size, 1 rad, variance scale, and these over T); measured
    # <= 1e-33 (linear equalities of the NLP, met exactly).
    "continuity": 1e-9,
}


def _covariance(theta: float, s1: float, s2: float) -> NDArray[np.float64]:
    """Sigma = R(theta) diag(s1, s2) R(theta)^T, [BK04] (19)."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([s1, s2]) @ rot.T


def _claim(name: str, error: float, tolerance: float, unit: str, detail: str) -> ClaimCheck:
    ok = bool(math.isfinite(error) and error <= tolerance)
    return ClaimCheck(name, ok, float(error), float(tolerance), unit, detail)


def _g(x: float) -> str:
    return f"{x:.4g}"


def _world_size(problem: PlanningProblem) -> float:
    xmin, ymin, xmax, ymax = problem.bounds
    return float(max(xmax - xmin, ymax - ymin))


def _shape_error(problem: PlanningProblem, a_end: NDArray[np.float64]) -> tuple[float, str, str]:
    """(relative error, what was compared, unit) of the final shape against the goal."""
    goal = problem.goal
    theta, s1, s2 = (float(a_end[INDEX[k]]) for k in ("theta", "s1", "s2"))
    sigma = _covariance(theta, s1, s2)
    got = f"theta = {theta:.6g}, s = [{s1:.6g}, {s2:.6g}]"
    if goal.s is not None:
        g1, g2 = float(goal.s[0]), float(goal.s[1])
        if goal.theta is not None or math.isclose(g1, g2, rel_tol=1e-6):
            # The covariance (19): invariant under theta + k pi/2 with s swapped; for
            # s1 = s2 it is s1 I whatever theta (Remark 5 of [BK04]).
            theta_d = 0.0 if goal.theta is None else float(goal.theta)
            want = _covariance(theta_d, g1, g2)
            err = float(np.linalg.norm(sigma - want) / np.linalg.norm(want))
            what = (
                f"the final covariance (19) of {got} differs from the goal's "
                f"(theta = {theta_d:.6g}, s = [{g1:.6g}, {g2:.6g}]) by {_g(err)} relative"
            )
            return err, what, "relative (Frobenius)"
        # Variances without theta: {s1, s2} as a set, i.e. the eigenvalues of Sigma.
        got_s = np.sort([s1, s2])
        want_s = np.sort([g1, g2])
        err = float(np.max(np.abs(got_s - want_s)) / want_s.max())
        what = (
            f"the final variances {{{s1:.6g}, {s2:.6g}}} differ from goal.s "
            f"{{{g1:.6g}, {g2:.6g}}} by {_g(err)} relative"
        )
        return err, what, "relative"
    if goal.theta is not None:
        # The major axis along theta_d: in the frame of theta_d the covariance is
        # diagonal with the larger entry first.
        theta_d = float(goal.theta)
        c, s = math.cos(theta_d), math.sin(theta_d)
        rot = np.array([[c, -s], [s, c]])
        local = rot.T @ sigma @ rot
        trace = max(float(np.trace(sigma)), 1e-300)
        err = max(abs(local[0, 1]), max(local[1, 1] - local[0, 0], 0.0)) / trace
        what = (
            f"the final major axis ({got}) is off goal.theta = {theta_d:.6g} by {_g(err)} "
            "(off-diagonal covariance in the goal's frame, relative to its trace)"
        )
        return float(err), what, "relative"
    return 0.0, "the goal leaves the shape free", "relative"


def _poly_values(plan: Any, tau: float) -> NDArray[np.float64]:
    """(a, a_dot) state polynomials of every interval at local tau, shape (K, 10)."""
    values, _ = _lagrange(plan.nodes, np.array([tau]))
    return np.einsum("r,krc->kc", values[0], plan.states)


def _lagrange(nodes: NDArray, tau: NDArray) -> tuple[NDArray, NDArray]:
    return lagrange_basis(nodes, tau)


def check_claims(plan: Any) -> tuple[ClaimCheck, ...]:
    """Check what a plan claims besides containment, from its polynomials, in user units.

    Independent of the NLP: only the plan's polynomials (:meth:`Plan.sample` and the
    node values of the (a, a_dot) state) and its problem are read. Each claim is one
    :class:`ClaimCheck` with the tolerance of :data:`CLAIM_TOLERANCES`:

    - ``goal.mu``: |mu(T) - goal.mu|, length units, tolerance x the world size;
    - ``goal.shape``: the final covariance (19) against the goal's (so theta + pi/2
      with s swapped, or theta + pi, is the same goal; with s1 = s2 theta is free),
      or the set {s1, s2} when only s is given, or the major axis when only theta is;
    - ``start.state``: a(0) against the problem's start (centroid and covariance);
    - ``start.rest``, ``end.rest``: the velocity state a_dot at t = 0 and t = T is 0, as
      the transcription imposes (the derivative of the a polynomial at t = 0, which a
      feed-forward tracker follows, is *not* imposed: it is reported in the detail);
    - ``duration``: T finite and > 0, equal to the horizon when it is fixed;
    - ``phases``: phase durations > 0, contiguous from 0 to T on the breakpoints;
    - ``continuity``: (a, a_dot) continuous at every interval and phase boundary;
    - ``cost``: every cost term finite;
    - ``energy``: the reported ``kinetic_energy`` (when reported) against the integral of sum_i
      ||u_i||^2 ([BK04] (40)) at a(t) and its derivative, by Gauss-Legendre with
      :data:`ENERGY_POINTS` points per interval, relative.

    Parameters
    ----------
    plan : planner.plan_result.Plan
        A plan with a trajectory.

    Returns
    -------
    tuple of ClaimCheck, in the order of :data:`REQUIRED_CLAIMS`.
    """
    problem = plan.problem
    size = _world_size(problem)
    breaks = np.asarray(plan.breakpoints, dtype=float)
    T = float(breaks[-1])
    duration_ok = math.isfinite(T) and T > 0.0
    a_end, _ = plan.sample(T)
    a_start, a_dot_start = plan.sample(0.0)
    ref10 = _reference_scales(plan, size, T if duration_ok else 1.0)
    return (
        *_goal_claims(problem, a_end, size),
        _start_claim(problem, a_start, size),
        *_rest_claims(plan, ref10, a_dot_start),
        _duration_claim(plan, T, duration_ok),
        _check_phases(plan, T, CLAIM_TOLERANCES["duration"]),
        _continuity_claim(plan, breaks, ref10),
        _cost_claim(plan),
        _check_energy(plan),
    )


def _goal_claims(problem: PlanningProblem, a_end: NDArray, size: float) -> list[ClaimCheck]:
    """The claims ``goal.mu`` and ``goal.shape`` at the end state ``a_end``."""
    tol = CLAIM_TOLERANCES
    claims: list[ClaimCheck] = []
    goal = problem.goal
    if goal.mu is not None:
        gap = float(np.hypot(*(a_end[:2] - np.asarray(goal.mu, dtype=float))))
        detail = (
            f"goal.mu: the plan ends at mu = [{a_end[0]:.6g}, {a_end[1]:.6g}], "
            f"{_g(gap)} from the goal [{goal.mu[0]:.6g}, {goal.mu[1]:.6g}] "
            f"(tolerance {_g(tol['goal.mu'] * size)})"
        )
        claims.append(_claim("goal.mu", gap, tol["goal.mu"] * size, "length", detail))
    else:
        claims.append(_claim("goal.mu", 0.0, 0.0, "length", "goal.mu: free"))
    err, what, unit = _shape_error(problem, a_end)
    key = "goal.orientation" if goal.s is None and goal.theta is not None else "goal.shape"
    claims.append(
        _claim("goal.shape", err, tol[key], unit, f"goal.shape: {what} (tolerance {_g(tol[key])})")
    )
    return claims


def _start_claim(problem: PlanningProblem, a_start: NDArray, size: float) -> ClaimCheck:
    """The claim ``start.state``: a(0) against the problem's start (centroid and covariance)."""
    tol = CLAIM_TOLERANCES
    start = problem.start
    mu_gap = float(np.hypot(*(a_start[:2] - start[:2])))
    cov_start = _covariance(*(float(start[INDEX[k]]) for k in ("theta", "s1", "s2")))
    cov_plan = _covariance(*(float(a_start[INDEX[k]]) for k in ("theta", "s1", "s2")))
    cov_gap = float(np.linalg.norm(cov_plan - cov_start) / np.linalg.norm(cov_start))
    err = max(mu_gap / size, cov_gap)
    return _claim(
        "start.state", err, tol["start.state"], "relative",
        f"start.state: the plan starts at {np.round(a_start, 6).tolist()}, the problem at "
        f"{np.round(start, 6).tolist()} (centroid {_g(mu_gap)} apart, covariance "
        f"{_g(cov_gap)} relative; tolerance {_g(tol['start.state'])})",
    )  # fmt: skip


def _reference_scales(plan: Any, size: float, t_ref: float) -> NDArray:
    """References of the 10 states (a, a_dot) for rates and jumps: size, 1 rad, variance scale."""
    start = plan.problem.start
    s_scale = float(
        max(
            np.max(np.abs(plan.states[:, :, [INDEX["s1"], INDEX["s2"]]]), initial=0.0),
            start[INDEX["s1"]],
            start[INDEX["s2"]],
        )
    )
    ref = np.array([size, size, 1.0, s_scale, s_scale])
    return np.concatenate([ref, ref / t_ref])


def _rest_claims(plan: Any, ref10: NDArray, a_dot_start: NDArray) -> list[ClaimCheck]:
    """The claims ``start.rest`` and ``end.rest``: the velocity state a_dot is 0 at both ends."""
    tol = CLAIM_TOLERANCES
    claims: list[ClaimCheck] = []
    # A plan starting in motion (a replan, problem.start_rate) starts at that rate.
    v_first = plan.states[0, 0, STATE_DIM:] - plan.problem.initial_rate
    v_last = _poly_values(plan, 1.0)[-1, STATE_DIM:]
    for name, v, extra in (
        ("start.rest", v_first,
         f"; the a polynomial's derivative at t = 0 is {np.round(a_dot_start, 4).tolist()} "
         "(not imposed by the transcription)"),
        ("end.rest", v_last, ""),
    ):  # fmt: skip
        rel = np.abs(v) / ref10[STATE_DIM:]
        err = float(np.max(rel)) if np.all(np.isfinite(rel)) else math.nan
        claims.append(
            _claim(
                name, err, tol["rest"], "relative",
                f"{name}: the velocity state is {np.round(v, 9).tolist()} "
                f"({_g(err)} of the reference rates; tolerance {_g(tol['rest'])}){extra}",
            )
        )  # fmt: skip
    return claims


def _duration_claim(plan: Any, T: float, duration_ok: bool) -> ClaimCheck:
    """The claim ``duration``: T finite and > 0, equal to the horizon when it is fixed."""
    tol = CLAIM_TOLERANCES
    problem = plan.problem
    if not duration_ok:
        return _claim("duration", math.nan, tol["duration"], "relative",
                      f"duration: T = {T!r} s is not a finite positive duration")  # fmt: skip
    errs = [abs(float(plan.duration) - T) / T]
    text = f"duration: T = {T:.9g} s"
    if problem.horizon is not None:
        errs.append(abs(T - problem.horizon) / problem.horizon)
        text += f" against the horizon {problem.horizon:.9g} s"
    err = max(errs) if all(math.isfinite(e) for e in errs) else math.nan
    return _claim("duration", err, tol["duration"], "relative",
                  f"{text} (plan.duration {plan.duration!r}; relative error {_g(err)}, "
                  f"tolerance {_g(tol['duration'])})")  # fmt: skip


def _continuity_claim(plan: Any, breaks: NDArray, ref10: NDArray) -> ClaimCheck:
    """The claim ``continuity``: (a, a_dot) continuous at every interval and phase boundary."""
    tol = CLAIM_TOLERANCES
    names10 = [*STATE_NAMES, *(f"d{n}" for n in STATE_NAMES)]
    k = breaks.size - 1
    if k > 1:
        ends = _poly_values(plan, 1.0)[:-1]
        jumps = np.abs(ends - plan.states[1:, 0, :]) / ref10
        flat = int(np.nanargmax(jumps)) if np.any(np.isfinite(jumps)) else 0
        i, c = divmod(flat, 2 * STATE_DIM)
        err = float(jumps[i, c]) if np.all(np.isfinite(jumps)) else math.nan
        detail = (
            f"continuity: the largest jump of (a, a_dot) is in {names10[c]} at "
            f"t = {breaks[i + 1]:.4f} s: {_g(err * ref10[c])} ({_g(err)} of its reference; "
            f"tolerance {_g(tol['continuity'])})"
        )
    else:
        err, detail = 0.0, "continuity: a single interval"
    return _claim("continuity", err, tol["continuity"], "relative", detail)


def _cost_claim(plan: Any) -> ClaimCheck:
    """The claim ``cost``: every cost term finite."""
    bad = [key for key, value in plan.cost.items() if not math.isfinite(float(value))]
    if "total" not in plan.cost:
        bad.append("total (missing)")
    return ClaimCheck(
        "cost", not bad, 0.0 if not bad else math.nan, 0.0, "",
        "cost: every term finite" if not bad else f"cost: not finite: {', '.join(bad)}",
    )  # fmt: skip


#: Gauss-Legendre points per interval of the ``energy`` claim.
ENERGY_POINTS = 24
#: Energies below this fraction of the scale N L^2 / T (the group crossing the world of
#: size L once in the plan's duration T) compare in absolute terms: a plan that barely
#: moves has an energy of round-off (a fuzz case: 3.8e-14 reported, 5.2e-14 dense, at
#: a scale of about 1e8), whose relative error means nothing.
ENERGY_FLOOR = 1e-12


def _check_energy(plan: Any) -> ClaimCheck:
    """The reported kinetic energy against a dense integral of the plan's polynomials."""
    from planner.energy import energy_rate

    tol = CLAIM_TOLERANCES["energy"]
    if "kinetic_energy" not in plan.cost:
        return _claim("energy", 0.0, tol, "relative", "energy: none reported, nothing to check")
    reported = float(plan.cost["kinetic_energy"])
    tau, w = gauss_legendre(ENERGY_POINTS)
    values, derivs = _lagrange(plan.nodes, tau)
    h = np.diff(np.asarray(plan.breakpoints, dtype=float))
    coeffs = np.asarray(plan.states)[:, :, :STATE_DIM]
    a = np.einsum("qr,krc->kqc", values, coeffs)
    da = np.einsum("qr,krc->kqc", derivs, coeffs) / h[:, None, None]
    with np.errstate(all="ignore"):
        rate = energy_rate(a.reshape(-1, STATE_DIM), da.reshape(-1, STATE_DIM),
                           plan.problem.n_robots).reshape(a.shape[:2])  # fmt: skip
        dense = float(np.sum(h[:, None] * w[None, :] * rate))
        xmin, ymin, xmax, ymax = plan.problem.bounds
        size = max(xmax - xmin, ymax - ymin)
        scale = plan.problem.n_robots * size**2 / max(float(plan.duration), 1e-300)
        err = abs(dense - reported) / max(abs(dense), ENERGY_FLOOR * scale, 1e-300)
    if not math.isfinite(err):
        err = math.nan
    return _claim(
        "energy", err, tol, "relative",
        f"energy: the reported kinetic energy {reported:.9g} against {dense:.9g} integrated "
        f"densely from the plan ({ENERGY_POINTS} Gauss-Legendre points per interval): "
        f"{_g(err)} relative (tolerance {_g(tol)}; of at least {ENERGY_FLOOR:g} x N L^2 / T "
        f"= {_g(ENERGY_FLOOR * scale)})",
    )  # fmt: skip


def _check_phases(plan: Any, T: float, tolerance: float) -> ClaimCheck:
    """Phase durations > 0, contiguous from 0 to T, on the breakpoints of their intervals."""
    breaks = np.asarray(plan.breakpoints, dtype=float)
    phases = plan.phases
    ref = T if math.isfinite(T) and T > 0.0 else 1.0
    if not phases:
        return _claim("phases", math.nan, tolerance, "relative", "phases: the plan has none")
    problems = []
    err = abs(phases[0].start) / ref
    for k, ph in enumerate(phases):
        if not (math.isfinite(ph.end - ph.start) and ph.end - ph.start > 0.0):
            problems.append(f"phase {k} lasts {ph.end - ph.start!r} s (expected > 0)")
        if k + 1 < len(phases):
            err = max(err, abs(phases[k + 1].start - ph.end) / ref)
        rows = np.flatnonzero(np.asarray(plan.interval_phase) == k)
        if rows.size == 0:
            problems.append(f"phase {k} has no collocation interval")
            continue
        first, last = breaks[rows[0]], breaks[rows[-1] + 1]
        err = max(err, abs(first - ph.start) / ref, abs(last - ph.end) / ref)
    err = max(err, abs(phases[-1].end - T) / ref)
    if problems:
        return _claim("phases", math.nan, tolerance, "relative", "phases: " + "; ".join(problems))
    total = sum(ph.end - ph.start for ph in phases)
    return _claim(
        "phases", err, tolerance, "relative",
        f"phases: {len(phases)} phases of total {total:.9g} s, contiguous on the breakpoints "
        f"up to {_g(err)} of T (tolerance {_g(tolerance)})",
    )  # fmt: skip


def _polygon_text(poly: shapely.Polygon) -> str:
    xmin, ymin, xmax, ymax = poly.bounds
    n = len(poly.exterior.coords) - 1
    return f"a polygon of {n} vertices in [{xmin:.6g}, {xmax:.6g}] x [{ymin:.6g}, {ymax:.6g}]"


def _same_polygon(a: shapely.Polygon, b: shapely.Polygon, tol: float) -> bool:
    """Equal up to ``tol`` (vertex order and start free): Hausdorff distance <= tol."""
    return bool(
        shapely.hausdorff_distance(a, b) <= tol
        and abs(a.area - b.area) <= tol * max(a.length, b.length, 1.0)
    )


def _goal_text(goal: Any) -> str:
    items = (("mu", goal.mu), ("theta", goal.theta), ("s", goal.s))
    return ", ".join(f"{name} = {value!r}" for name, value in items)


def check_plan_against(plan: Any, problem: PlanningProblem) -> list[str]:
    """What keeps ``plan`` from being a plan for ``problem``, one sentence per difference.

    Compares what must match (N, region kind, world bounds, obstacles, cells, radius,
    p, start, goal, horizon), naming both values, and then re-verifies the plan's
    trajectory against ``problem``'s free space, radius and p (containment and every
    claim of :func:`check_claims`) and against its robots' limits (separation, top
    speed and acceleration: :func:`verify_limits`), not against the plan's own problem.

    Parameters
    ----------
    plan : planner.plan_result.Plan
        A plan with a trajectory (e.g. from ``Plan.from_json``).
    problem : PlanningProblem
        The problem the plan is meant for, built from the user's scenario.

    Returns
    -------
    list of str
        Empty when the plan is a verified plan for ``problem``.
    """
    own = plan.problem
    size = max(_world_size(problem), 1.0)
    geo_tol = 1e-9 * size  # the plan.json round trip is exact; scenarios are deterministic
    found = [
        *_group_differences(own, problem),
        *_world_differences(own, problem, geo_tol),
        *_data_differences(own, problem, size, geo_tol),
    ]
    if not getattr(plan, "has_trajectory", False):
        found.append(f"the plan has no trajectory (status {plan.status!r})")
        return found
    return found + _trajectory_differences(plan, problem)


def _group_differences(own: PlanningProblem, problem: PlanningProblem) -> list[str]:
    """N and the region kind of the plan's problem against ``problem``'s."""
    found: list[str] = []
    if own.n_robots != problem.n_robots:
        found.append(
            f"the plan was made for robots.count = {own.n_robots}, the scenario has "
            f"{problem.n_robots}"
        )
    if own.region != problem.region:
        found.append(
            f"the plan was made for abstraction.region = {own.region!r}, the scenario has "
            f"{problem.region!r}"
        )
    return found


def _world_differences(own: PlanningProblem, problem: PlanningProblem, geo_tol: float) -> list[str]:
    """World bounds, obstacles and cells of the plan's problem against ``problem``'s."""
    found: list[str] = []
    if not np.allclose(own.bounds, problem.bounds, rtol=0.0, atol=geo_tol):
        found.append(
            f"the plan was made for world.bounds {list(own.bounds)}, the scenario has "
            f"{list(problem.bounds)}"
        )
    found += _polygon_differences(
        "world.obstacles with {}",
        "polygon",
        [(f"world.obstacles[{k}]", p) for k, p in enumerate(own.obstacles)],
        [(f"world.obstacles[{k}]", p) for k, p in enumerate(problem.obstacles)],
        geo_tol,
    )
    found += _polygon_differences(
        "a corridor of {}",
        "cell",
        [(f"cell {c.label}", c.polygon) for c in own.cells],
        [(f"cell {c.label}", c.polygon) for c in problem.cells],
        geo_tol,
    )
    return found


def _polygon_differences(
    what: str,
    noun: str,
    mine: list[tuple[str, Any]],
    theirs: list[tuple[str, Any]],
    geo_tol: float,
) -> list[str]:
    """The plan's named polygons against the scenario's: their count, then each pair.

    ``what`` names the list with a ``{}`` for its count of ``noun``, e.g. "a corridor of
    {}" and "cell".
    """

    def count(n: int) -> str:
        return f"{n} {noun}" if n == 1 else f"{n} {noun}s"

    if len(mine) != len(theirs):
        return [
            f"the plan was made for {what.format(count(len(mine)))}, the scenario has "
            f"{count(len(theirs))}"
        ]
    return [
        f"the plan's {name} is {_polygon_text(a)}, the scenario's "
        f"{'is' if name == other else other + ' is'} {_polygon_text(b)}"
        for (name, a), (other, b) in zip(mine, theirs, strict=True)
        if not _same_polygon(a, b, geo_tol)
    ]


def _data_differences(
    own: PlanningProblem, problem: PlanningProblem, size: float, geo_tol: float
) -> list[str]:
    """Radius, p, start, goal and horizon of the plan's problem against ``problem``'s."""
    found: list[str] = []
    for key, mine, theirs in (
        ("robots.radius", own.radius, problem.radius),
        ("abstraction.probability", own.probability, problem.probability),
    ):
        if not math.isclose(mine, theirs, rel_tol=1e-12, abs_tol=1e-15 * size):
            found.append(f"the plan was made for {key} = {mine!r}, the scenario has {theirs!r}")
    gap = np.abs(np.asarray(own.start) - np.asarray(problem.start))
    scale = max(1.0, float(np.max(np.abs(problem.start))))
    if np.max(gap) > 1e-6 * scale:
        found.append(
            f"the plan starts at phi(q(0)) = {np.round(own.start, 4).tolist()}, the scenario's "
            f"robots at {np.round(problem.start, 4).tolist()}"
        )
    goal_a, goal_b = own.goal, problem.goal
    same_goal = True
    for name in ("mu", "theta", "s"):
        x, y = getattr(goal_a, name), getattr(goal_b, name)
        if (x is None) != (y is None):
            same_goal = False
        elif x is not None and not np.allclose(x, y, rtol=1e-12, atol=geo_tol):
            same_goal = False
    if not same_goal:
        found.append(
            f"the plan was made for the goal {_goal_text(goal_a)}, the scenario's goal is "
            f"{_goal_text(goal_b)}"
        )
    if (own.horizon is None) != (problem.horizon is None) or (
        own.horizon is not None and not math.isclose(own.horizon, problem.horizon, rel_tol=1e-12)  # type: ignore[arg-type]
    ):
        found.append(
            f"the plan was made for horizon = {own.horizon!r} s, the scenario has "
            f"{problem.horizon!r} s"
        )
    return found


def _trajectory_differences(plan: Any, problem: PlanningProblem) -> list[str]:
    """The plan's trajectory re-verified against ``problem``: containment, every claim and
    the robots' limits."""
    own = plan.problem
    found: list[str] = []
    # Re-verify against the given problem: its free space, radius and p, not the plan's.
    from planner.plan_result import Plan

    again = Plan(
        status="solver_failed",
        problem=replace(problem, cells=own.cells),
        duration=plan.duration,
        cost=dict(plan.cost),
        phases=plan.phases,
        scheme=plan.scheme,
        nodes=plan.nodes,
        breakpoints=plan.breakpoints,
        states=plan.states,
        interval_phase=plan.interval_phase,
    )
    times = again.sample_times(12)
    states, rates = again.sample(times)
    contained = verify_trajectory(again.problem, times, states, again.phase_of(times))
    if not contained.ok:
        found.append(
            f"the plan's region, checked against the scenario's free space, radius and p: "
            f"{contained.detail}"
        )
    found += [f"against the scenario, {c.detail}" for c in check_claims(again) if not c.ok]
    limits = verify_plan_limits(again, times, states, rates)
    if not limits.ok:
        found.append(f"the robots' limits, checked against the scenario's: {limits.detail}")
    return found


@dataclass(frozen=True)
class LimitsCheck:
    """Outcome of checking the robots' physical limits along a sampled plan.

    Attributes
    ----------
    ok : bool
        True when the separation (if the problem asks for one), the speed limit and the
        acceleration limit (if any) hold at every sample.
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
    peak_acceleration : float or None
        Largest acceleration bound over the samples
        (:func:`controller.speed_bound.acceleration_bound`, the same robots as
        ``peak_speed``), length units / s^2; None when the problem has no acceleration
        limit (not computed).
    max_acceleration : float or None
        The problem's acceleration limit.
    max_velocity_jump : float or None
        With an acceleration limit: the largest jump of any robot's velocity of the
        region where an interval starts (and at 0 and T), length units / s; None
        without a limit.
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
    peak_acceleration: float | None = None
    max_acceleration: float | None = None
    max_velocity_jump: float | None = None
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

#: A plan with an acceleration limit may change a robot's velocity at once by at most
#: this fraction of max_acceleration x T: the solver keeps the continuity to round-off
#: (on paper-tunnel-bodies with max_acceleration 20 the largest jump measured 1.3e-12,
#: against 3e-7 allowed); a plan made without the limit jumped by 6.39 at t = 0.
_JUMP_TOL = 1e-9


def verify_plan_limits(plan: Any, times: NDArray, states: NDArray, rates: NDArray) -> LimitsCheck:
    """:func:`verify_limits` of a plan at ``times`` (``states``, ``rates``: its
    :meth:`~planner.plan_result.Plan.sample` there), against its own problem, with its
    accelerations and rate jumps when that problem has ``max_acceleration``."""
    problem = plan.problem
    limited = problem.max_acceleration is not None
    sampled = np.asarray(states, dtype=float)
    bad = ~_valid_shape(sampled)
    if np.any(bad):
        # A solved plan whose polynomials let s1 or s2 fall to 0 between the nodes
        # (IPOPT bounds them at the nodes only): no limit can be evaluated there, and
        # the plan fails instead of raising.
        i = int(np.flatnonzero(bad)[0])
        t_bad = float(np.asarray(times, dtype=float)[i])
        s = sampled[:, [INDEX["s1"], INDEX["s2"]]]
        return LimitsCheck(
            ok=False, samples_checked=int(bad.size), min_area_ratio=math.nan,
            min_stretch=math.nan, pair_distance_bound=None, required_pair_distance=None,
            peak_speed=math.nan, max_speed=problem.max_speed, worst_time=t_bad,
            worst_phase=int(plan.phase_of(np.array([t_bad]))[0]),
            detail=(
                f"at t = {t_bad:.4g} s the plan's s1, s2 = {s[i, 0]:.4g}, {s[i, 1]:.4g} "
                "are not both positive: no limit can be checked there"
            ),
        )  # fmt: skip
    return verify_limits(
        problem,
        times,
        states,
        rates,
        plan.phase_of(times),
        plan.sample_acceleration(times) if limited else None,
        plan.rate_jumps() if limited else None,
    )


def verify_limits(
    problem: PlanningProblem,
    times: ArrayLike,
    states: ArrayLike,
    rates: ArrayLike,
    phases: ArrayLike,
    accelerations: ArrayLike | None = None,
    rate_jumps: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
) -> LimitsCheck:
    """Check the body separation, top speed and top acceleration of the robots along a
    sampled plan.

    Separation ([BK04] Remark 6): with the start's smallest pair distance d0, every
    pair stays at least sigma_min(A(t)) d0 apart, A integrated along the samples; it
    must be >= 2 r + clearance. Speed: the region's fastest robot under law (41)
    (:func:`controller.speed_bound.speed_bound`) must be <= ``problem.max_speed``.
    Acceleration: its most accelerating robot
    (:func:`controller.speed_bound.acceleration_bound`) <= ``problem.max_acceleration``,
    and no robot's velocity jumps where an interval starts (a jump is an unbounded
    acceleration): the largest jump over the region, :func:`speed_bound` of the jump
    of a', at most :data:`_JUMP_TOL` x max_acceleration x T.

    Parameters
    ----------
    problem : PlanningProblem
    times : array_like, shape (m,)
        Increasing sample times from 0, seconds.
    states, rates : array_like, shape (m, 5)
        a(t) and its time derivative at the times.
    phases : array_like of int, shape (m,)
        Phase index of each sample.
    accelerations : array_like, shape (m, 5), optional
        a''(t) at the times; needed when the problem has ``max_acceleration``.
    rate_jumps : (times, states, jumps), optional
        :meth:`planner.plan_result.Plan.rate_jumps`; needed with ``max_acceleration``.

    Returns
    -------
    LimitsCheck
    """
    t = np.asarray(times, dtype=float)
    a = np.asarray(states, dtype=float)
    a_dot = np.asarray(rates, dtype=float)
    phase = np.asarray(phases, dtype=int)
    if not np.all(_valid_shape(a)):
        raise ValueError("verify_limits: expected finite states with s1, s2 > 0")
    s = a[:, [INDEX["s1"], INDEX["s2"]]]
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
    peak_acceleration = max_jump = None
    a_max = problem.max_acceleration
    if a_max is not None:
        if accelerations is None or rate_jumps is None:
            raise ValueError(
                "verify_limits: expected accelerations and rate_jumps for a max_acceleration"
            )
        a_ddot = np.asarray(accelerations, dtype=float)
        pushes = acceleration_bound(a, a_dot, a_ddot, kind=problem.region, kappa=problem.scale)
        peak_acceleration = float(pushes.max())
        worst = int(np.argmax(pushes))
        if pushes[worst] - a_max > _LIMIT_TOL * a_max:
            text = (
                f"a robot may accelerate at {_fmt(pushes[worst])} at t = {_fmt(t[worst])} s, "
                f"more than max_acceleration = {_fmt(a_max)}"
            )
            failures.append((float((a_max - pushes[worst]) / a_max), worst, text))
        jump_times, jump_states, jumps = (np.asarray(x, dtype=float) for x in rate_jumps)
        sizes = speed_bound(jump_states, jumps, kind=problem.region, kappa=problem.scale)
        k = int(np.argmax(sizes))
        max_jump = float(sizes[k])
        allowed = _JUMP_TOL * a_max * float(t[-1])
        if max_jump > allowed:
            text = (
                f"the robots' velocities jump by up to {_fmt(max_jump)} at t = "
                f"{_fmt(jump_times[k])} s, where the derivative of a(t) is not continuous "
                f"(an unbounded acceleration; max_acceleration = {_fmt(a_max)} needs a plan "
                "made with it)"
            )
            at = min(int(np.searchsorted(t, jump_times[k])), t.size - 1)
            failures.append((-max_jump / allowed, at, text))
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
        "peak_acceleration": peak_acceleration,
        "max_acceleration": a_max,
        "max_velocity_jump": max_jump,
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
