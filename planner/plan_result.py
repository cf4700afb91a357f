"""The result of planning: :class:`Plan`, with the collocation polynomials and a JSON round trip.

A plan carries everything needed to rebuild the planned abstract trajectory a^d(t)
exactly: the collocation nodes tau_0 = 0 < tau_1 < ... < tau_d of the scheme, the
interval breakpoints t_0 = 0 < ... < t_K = T and the state values (a, a_dot) at the
nodes of every interval. On interval i, with h_i = t_{i+1} - t_i and
tau = (t - t_i) / h_i,

    a(t) = sum_r l_r(tau) A_{i,r},      a_dot(t) = sum_r l_r'(tau) A_{i,r} / h_i,

with l_r the Lagrange basis of the nodes. :meth:`Plan.sample` returns a_dot as the
*exact time derivative of the a polynomial*, not the interpolated velocity state: then
a feed-forward tracker that integrates a_dot lands on a exactly. The two agree at the
collocation points, where the NLP imposes a' = a_dot; at interval boundaries the a
derivative may differ from the (continuous) velocity state by the collocation error.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controller import INDEX, STATE_DIM, STATE_NAMES
from planner.collocation import lagrange_basis, lagrange_second_derivatives
from planner.problem import Cell, GoalSpec, PlanningProblem

__all__ = [
    "CSV_COLUMNS",
    "DIAGNOSIS_KINDS",
    "PLAN_STATUSES",
    "Phase",
    "Plan",
    "PlanStatus",
    "diagnosis_kind_of",
    "problem_digest",
]

PlanStatus = Literal["verified", "infeasible", "solver_failed", "verification_failed", "time_limit"]
PLAN_STATUSES: tuple[str, ...] = (
    "verified",
    "infeasible",
    "solver_failed",
    "verification_failed",
    "time_limit",
)
#: Machine-readable kinds of a failed plan's diagnosis (``Plan.diagnosis_kind``), in the
#: order in which :func:`diagnosis_kind_of` tells them apart.
DIAGNOSIS_KINDS: tuple[str, ...] = (
    "invalid_start",  # the start region is degenerate, leaves free space or its cell
    "invalid_goal",  # the goal (centre, shape or region) cannot be reached as given
    "invalid_corridor",  # a hand-made cell crosses an obstacle or leaves the bounds
    "no_route",  # no connected way: consecutive cells do not overlap, or a pocket
    "too_narrow",  # a cell, an overlap or a gap is too narrow (or small) for the group
    "horizon_too_short",  # the fixed horizon is too short for the speed limit
    "solver_failed",  # IPOPT did not converge
    "verification_failed",  # solved, but the independent verification refused the plan
    "time_limit",  # planning stopped at planner.time_limit (or the corridor's time_budget)
)
#: Columns of :meth:`Plan.write_csv`: time, a, then a_dot ("d" prefix).
CSV_COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES, *(f"d{name}" for name in STATE_NAMES))
_FORMAT = "swarmplan-plan/1"


@dataclass(frozen=True)
class Phase:
    """One phase of a plan: the time span in which the region stays in one corridor cell.

    Attributes
    ----------
    cell_index : int
        Index of the cell in ``problem.cells``.
    label : str
        The cell's label.
    start, end : float
        Start and end time, seconds.
    """

    cell_index: int
    label: str
    start: float
    end: float


def _problem_to_dict(problem: PlanningProblem) -> dict[str, Any]:
    goal = problem.goal
    return {
        "name": problem.name,
        "region": problem.region,
        "n_robots": int(problem.n_robots),
        "probability": float(problem.probability),
        "c": float(problem.c),
        "radius": float(problem.radius),
        "start": [float(x) for x in problem.start],
        "goal": {
            "mu": None if goal.mu is None else [float(x) for x in goal.mu],
            "theta": None if goal.theta is None else float(goal.theta),
            "s": None if goal.s is None else [float(x) for x in goal.s],
        },
        "cells": [
            {
                "label": cell.label,
                "vertices": np.asarray(cell.polygon.exterior.coords)[:-1].tolist(),
            }
            for cell in problem.cells
        ],
        "bounds": [float(x) for x in problem.bounds],
        "obstacles": [
            {
                "exterior": np.asarray(ob.exterior.coords)[:-1].tolist(),
                "holes": [np.asarray(h.coords)[:-1].tolist() for h in ob.interiors],
            }
            for ob in problem.obstacles
        ],
        "horizon": None if problem.horizon is None else float(problem.horizon),
        "energy_weight": float(problem.energy_weight),
        "time_weight": float(problem.time_weight),
        "min_pair_distance": problem.min_pair_distance,
        "separation_clearance": float(problem.separation_clearance),
        "max_speed": problem.max_speed,
        # Only a plan that starts in motion (a replan) records its start rate, so the
        # digest of every plan from rest is what it was.
        **(
            {}
            if problem.start_rate is None
            else {"start_rate": [float(x) for x in problem.start_rate]}
        ),
        # Likewise only a plan with an acceleration limit records it.
        **(
            {}
            if problem.max_acceleration is None
            else {"max_acceleration": float(problem.max_acceleration)}
        ),
    }


def problem_digest(problem: PlanningProblem) -> str:
    """sha256 (hex) of a canonical JSON of the planning problem, without its name.

    Covers what the user gave and the planner used: world bounds, obstacles, cells,
    radius, p, region kind, N, start, goal, horizon and the cost weights. Two problems
    with the same digest are the same problem (floats at full precision).
    """
    d = _jsonable(_problem_to_dict(problem))
    d.pop("name", None)
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _problem_from_dict(d: dict[str, Any]) -> PlanningProblem:
    goal = d["goal"]
    return PlanningProblem(
        start=np.asarray(d["start"], dtype=float),
        goal=GoalSpec(
            mu=None if goal["mu"] is None else tuple(goal["mu"]),
            theta=goal["theta"],
            s=None if goal["s"] is None else tuple(goal["s"]),
        ),
        region=d["region"],
        n_robots=int(d["n_robots"]),
        probability=float(d["probability"]),
        radius=float(d["radius"]),
        cells=tuple(Cell(shapely.Polygon(c["vertices"]), c["label"]) for c in d["cells"]),
        bounds=tuple(d["bounds"]),
        obstacles=tuple(shapely.Polygon(o["exterior"], o["holes"]) for o in d["obstacles"]),
        horizon=d["horizon"],
        energy_weight=float(d["energy_weight"]),
        time_weight=float(d["time_weight"]),
        name=d["name"],
        min_pair_distance=d.get("min_pair_distance"),
        separation_clearance=float(d.get("separation_clearance", 0.0)),
        max_speed=d.get("max_speed"),
        start_rate=None if d.get("start_rate") is None else np.asarray(d["start_rate"], float),
        max_acceleration=d.get("max_acceleration"),
    )


def _jsonable(value: Any) -> Any:
    """Plain JSON types; non-finite floats become None."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


#: The kinds that are a plan status of their own (the rest are kinds of "infeasible").
_STATUS_KINDS = ("solver_failed", "verification_failed")


def _finding_kind(finding: str) -> str:
    """The kind of one sentence of a precheck or corridor diagnosis (see DIAGNOSIS_KINDS).

    The sentences start with the key or the thing they are about (``start: ...``,
    ``goal.s: ...``, ``horizon: ...``, ``cell 2: too narrow ...``, ``the start region
    is ...``), so the kind is read from that subject and the words that follow it.
    """
    text = finding.strip()
    subject, _, rest = text.partition(":")
    subject = subject.strip()
    if "pocket of free space" in text or "do not overlap" in text:
        return "no_route"
    if "too complex for the automatic corridor" in text:
        return "time_limit"
    if subject in ("start", "separation") or text.startswith("the start region"):
        return "invalid_start"
    if subject.startswith("goal") or text.startswith(("the goal region", "the goal ")):
        return "invalid_goal"
    if subject == "horizon":
        return "horizon_too_short"
    if "too narrow" in text or "too short for the group" in text or "too small" in text:
        return "too_narrow"
    if "no route wide enough" in text:
        return "too_narrow"
    if "the cell crosses obstacle" in rest or "the cell leaves the world bounds" in rest:
        return "invalid_corridor"
    return "no_route"


def diagnosis_kind_of(status: str, diagnosis: str | None) -> str | None:
    """The machine-readable kind (one of :data:`DIAGNOSIS_KINDS`) of a plan's outcome.

    None for a verified plan; the status itself for ``solver_failed``,
    ``verification_failed`` and ``time_limit``; for ``infeasible``, the kind of the
    diagnosis's first finding (the findings of :func:`planner.diagnostics.precheck`
    and of the corridor search, joined by ``". "`` or ``"; "``).

    Examples
    --------
    >>> diagnosis_kind_of("infeasible", "goal.mu: the goal centre (9, 0) is not inside cell c")
    'invalid_goal'
    >>> diagnosis_kind_of("solver_failed", "IPOPT status ...")
    'solver_failed'
    """
    if status == "verified":
        return None
    if status != "infeasible":
        return status
    text = (diagnosis or "").strip()
    if text.startswith("no route of the automatic corridor verified"):
        return "no_route"
    return _finding_kind(text)


@dataclass(frozen=True)
class Plan:
    """An abstract trajectory a^d(t) planned through a corridor, or the reason there is none.

    Attributes
    ----------
    status : {"verified", "infeasible", "solver_failed", "verification_failed", "time_limit"}
        ``"verified"``: solved and checked by :func:`planner.verify.verify_plan` (the
        constructor refuses it without a ``verification`` that passed);
        ``"infeasible"``: a precheck (or the corridor search) showed no plan can exist;
        ``"solver_failed"``: IPOPT did not converge; ``"verification_failed"``: solved,
        but the sampled regions leave free space even after refinement;
        ``"time_limit"``: planning stopped at ``planner.time_limit`` (``--time-limit``)
        before a plan verified.
    problem : PlanningProblem
        What was planned.
    diagnosis : str or None
        Human sentence(s) saying why the plan is not verified; None when verified.
    diagnosis_kind : str or None
        The diagnosis as one word of :data:`DIAGNOSIS_KINDS` (``invalid_start``,
        ``too_narrow``, ...); None when verified. It is derived from the status and the
        diagnosis by :func:`diagnosis_kind_of`; only an ``"infeasible"`` plan may be
        given another kind of infeasibility (the others follow their status).
    duration : float
        T, seconds (NaN when there is no trajectory).
    cost : dict of str to float
        Weighted terms that sum to ``total``: ``energy`` = energy_weight x
        kinetic_energy, ``time`` = time_weight x duration, ``regularization`` (the
        acceleration regulariser), ``total`` = energy + time + regularization; and the
        raw quantities: ``kinetic_energy`` (integral of sum_i ||u_i||^2, length^2/s)
        with its terms ``kinetic_energy_mu``, ``kinetic_energy_theta``,
        ``kinetic_energy_s1``, ``kinetic_energy_s2``, and ``duration`` (T, s).
    phases : tuple of Phase
    solver : dict
        ``iterations``, ``return_status`` (IPOPT's), ``return_status_text`` (in words),
        ``t_build``, ``t_solve``, ``t_verify`` (s), ``cache_hit`` (solver reused),
        ``warm_started``, ``refinements``, ``n_variables``, ``n_constraints``.
    verification : planner.verify.Verification or None
    corridor : dict or None
        For an automatic corridor: ``cells``, ``graph`` size, ``route`` chosen,
        ``routes_tried`` with their outcomes.
    scheme : {"radau", "legendre"}
        Collocation scheme of the polynomials.
    nodes : ndarray, shape (d + 1,)
        Interpolation nodes tau_0 = 0, tau_1..tau_d (the collocation points) in [0, 1].
    breakpoints : ndarray, shape (K + 1,)
        Interval boundaries t_0 = 0 < ... < t_K = T, seconds.
    states : ndarray, shape (K, d + 1, 10)
        (a, a_dot) at the nodes of each interval.
    interval_phase : ndarray of int, shape (K,)
        Phase index of each interval.
    limits : planner.verify.LimitsCheck or None
        The robots' limits checked along the plan: body separation, top speed, and how
        far the group was compressed (``min_area_ratio``, ``min_stretch``).
    warnings : tuple of str
        Things to tell the user though the plan holds (e.g. compressed below 1 % of the
        start area).
    warm : object
        Solver data for a warm start (not serialised, not compared).
    """

    status: PlanStatus
    problem: PlanningProblem
    diagnosis: str | None = None
    duration: float = math.nan
    cost: dict[str, float] = field(default_factory=dict)
    phases: tuple[Phase, ...] = ()
    solver: dict[str, Any] = field(default_factory=dict)
    verification: Any = None
    corridor: dict[str, Any] | None = None
    scheme: str = "radau"
    nodes: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    breakpoints: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    states: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 2 * STATE_DIM)))
    interval_phase: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=int))
    limits: Any = None
    warnings: tuple[str, ...] = ()
    warm: Any = field(default=None, repr=False, compare=False)
    diagnosis_kind: str | None = None

    def __post_init__(self) -> None:
        if self.status not in PLAN_STATUSES:
            raise ValueError(f"plan.status: expected one of {PLAN_STATUSES}, got {self.status!r}")
        kind = self.diagnosis_kind
        # Only an infeasible plan's kind is more than its status; a kind carried over by
        # dataclasses.replace(plan, status=...) from another status is derived again.
        if self.status != "infeasible" or kind in (None, *_STATUS_KINDS):
            kind = diagnosis_kind_of(self.status, self.diagnosis)
        elif kind not in DIAGNOSIS_KINDS:
            raise ValueError(
                f"plan.diagnosis_kind: expected one of {DIAGNOSIS_KINDS}, got {kind!r}"
            )
        object.__setattr__(self, "diagnosis_kind", kind)
        if not isinstance(self.problem, PlanningProblem):
            raise ValueError(
                f"plan.problem: expected a PlanningProblem, got a {type(self.problem).__name__}"
            )
        nodes = np.asarray(self.nodes, dtype=float)
        breaks = np.asarray(self.breakpoints, dtype=float)
        states = np.asarray(self.states, dtype=float)
        phase = np.asarray(self.interval_phase, dtype=int)
        if breaks.size:
            k = breaks.size - 1
            if states.shape != (k, nodes.size, 2 * STATE_DIM):
                raise ValueError(
                    f"plan.states: expected shape ({k}, {nodes.size}, 10), got {states.shape}"
                )
            if np.any(np.diff(breaks) <= 0.0) or breaks[0] != 0.0:
                raise ValueError("plan.breakpoints: expected increasing times from 0")
            if phase.shape != (k,):
                raise ValueError(f"plan.interval_phase: expected shape ({k},), got {phase.shape}")
        if self.status == "verified" and not breaks.size:
            raise ValueError("plan.breakpoints: a verified plan needs its trajectory")
        if self.status == "verified":
            from planner.verify import Verification

            v = self.verification
            if not isinstance(v, Verification) or not v.passed:
                got = (
                    "none"
                    if v is None
                    else f"a {type(v).__name__}"
                    if not isinstance(v, Verification)
                    else f"one that did not pass ({v.detail})"
                )
                raise ValueError(
                    "plan.verification: status 'verified' needs a passing verification of "
                    f"containment and every claim (planner.verify.verify_plan), got {got}"
                )
        for name, value in (
            ("nodes", nodes),
            ("breakpoints", breaks),
            ("states", states),
            ("interval_phase", phase),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def success(self) -> bool:
        """True when the plan is verified."""
        return self.status == "verified"

    @property
    def has_trajectory(self) -> bool:
        """True when the plan carries polynomials (verified, or the last solver iterate)."""
        return self.breakpoints.size > 1

    @property
    def degree(self) -> int:
        """Polynomial degree d."""
        return int(self.nodes.size - 1)

    @property
    def n_intervals(self) -> int:
        """Number K of collocation intervals."""
        return int(max(self.breakpoints.size - 1, 0))

    def _locate(self, t: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Interval index, local tau and a mask of times outside [0, T]."""
        T = self.breakpoints[-1]
        outside = (t < 0.0) | (t > T)
        tc = np.clip(t, 0.0, T)
        i = np.clip(
            np.searchsorted(self.breakpoints, tc, side="right") - 1, 0, self.n_intervals - 1
        )
        h = self.breakpoints[i + 1] - self.breakpoints[i]
        return i, (tc - self.breakpoints[i]) / h, outside

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The planned state a(t) and its time derivative a_dot(t).

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Times, seconds. Outside [0, T] the plan holds its end state at rest.

        Returns
        -------
        a, a_dot : ndarray, shape (5,) each for a float t, (m, 5) each otherwise
            a from the state polynomial of the interval holding t (theta unwrapped,
            s1 < s2 allowed) and a_dot its exact time derivative.
        """
        if not self.has_trajectory:
            raise ValueError(
                f"plan.sample: this plan has no trajectory (status {self.status!r}: "
                f"{self.diagnosis})"
            )
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise ValueError(f"t: expected a finite float or an array of shape (m,), got {t!r}")
        idx, tau, outside = self._locate(times)
        # One basis evaluation for all samples, then each sample's own interval.
        values, derivs = lagrange_basis(self.nodes, tau)  # (m, d + 1)
        coeffs = self.states[idx, :, :STATE_DIM]  # (m, d + 1, 5)
        h = self.breakpoints[idx + 1] - self.breakpoints[idx]
        # Summed node by node, in one fixed order (bitwise reproducible for any layout).
        a = np.zeros((times.size, STATE_DIM))
        da = np.zeros((times.size, STATE_DIM))
        for r in range(coeffs.shape[1]):
            a += values[:, r, None] * coeffs[:, r, :]
            da += derivs[:, r, None] * coeffs[:, r, :]
        a_dot = da / h[:, None]
        a_dot[outside] = 0.0
        if scalar:
            return a[0], a_dot[0]
        return a, a_dot

    def sample_acceleration(self, t: ArrayLike) -> NDArray[np.float64]:
        """The planned acceleration a''(t), from the state polynomials.

        The second time derivative of the polynomial of the interval holding t (zero
        outside [0, T], where the plan holds its end state at rest).

        Parameters
        ----------
        t : array_like, shape (m,)
            Times, seconds.

        Returns
        -------
        ndarray, shape (m, 5)
        """
        if not self.has_trajectory:
            raise ValueError(
                f"plan.sample_acceleration: this plan has no trajectory ({self.status})"
            )
        times = np.atleast_1d(np.asarray(t, dtype=float))
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise ValueError(f"t: expected a finite array of shape (m,), got {t!r}")
        idx, tau, outside = self._locate(times)
        second = lagrange_second_derivatives(self.nodes, tau)  # (m, d + 1)
        coeffs = self.states[idx, :, :STATE_DIM]
        h = self.breakpoints[idx + 1] - self.breakpoints[idx]
        dda = np.zeros((times.size, STATE_DIM))
        for r in range(coeffs.shape[1]):
            dda += second[:, r, None] * coeffs[:, r, :]
        a_ddot = dda / (h * h)[:, None]
        a_ddot[outside] = 0.0
        return a_ddot

    def rate_jumps(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The jumps of the derivative of a(t), which the robots follow, at the breakpoints.

        At t_0 = 0 against the rate the plan starts with (``problem.start_rate``, else
        rest), at each interior breakpoint between the two intervals' polynomials, and at
        T against the rest the plan holds after it. Zero (to the solver's tolerance) for
        a plan made with ``max_acceleration`` (see
        :attr:`planner.transcription.Structure.rate_continuous`).

        Returns
        -------
        times : ndarray, shape (K + 1,)
            The breakpoints, seconds.
        states : ndarray, shape (K + 1, 5)
            a at each breakpoint.
        jumps : ndarray, shape (K + 1, 5)
            a'(t+) - a'(t-), in the units of each rate.
        """
        if not self.has_trajectory:
            raise ValueError(f"plan.rate_jumps: this plan has no trajectory ({self.status})")
        values, derivs = lagrange_basis(self.nodes, np.array([0.0, 1.0]))  # (2, d + 1)
        coeffs = self.states[:, :, :STATE_DIM]  # (K, d + 1, 5)
        h = np.diff(self.breakpoints)[:, None]
        starts = np.einsum("r,krj->kj", derivs[0], coeffs) / h  # a'(t_k+)
        ends = np.einsum("r,krj->kj", derivs[1], coeffs) / h  # a'(t_k+1 -)
        before = np.zeros(STATE_DIM)
        if self.problem.start_rate is not None:
            before = np.asarray(self.problem.start_rate, dtype=float)
        after = np.vstack([starts, np.zeros((1, STATE_DIM))])
        prior = np.vstack([before[None, :], ends])
        states = np.vstack([
            np.einsum("r,krj->kj", values[0], coeffs),
            np.einsum("r,rj->j", values[1], coeffs[-1])[None, :],
        ])  # fmt: skip
        return np.asarray(self.breakpoints, dtype=float), states, after - prior

    def sample_times(self, per_interval: int) -> NDArray[np.float64]:
        """Times with ``per_interval`` uniform samples per interval and the end time, shape (m,)."""
        tau = np.arange(per_interval) / per_interval
        h = np.diff(self.breakpoints)
        inner = self.breakpoints[:-1, None] + h[:, None] * tau[None, :]
        return np.append(inner.ravel(), self.breakpoints[-1])

    def phase_of(self, t: ArrayLike) -> NDArray[np.int64]:
        """Phase index of each time, shape (m,) (a switch time belongs to the later phase)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        idx, _, _ = self._locate(times)
        return self.interval_phase[idx]

    def min_area_ratio(self, per_interval: int = 12) -> float:
        """Smallest area of the region relative to the start's, over the sampled plan.

        The area of the regions (21), (22) is proportional to sqrt(s1 s2), so this is
        min sqrt(s1 s2) / sqrt(s1(0) s2(0)) over :meth:`sample_times` (``per_interval``
        samples per collocation interval); NaN without a trajectory. Compare with
        ``solver["min_area_ratio"]``, the density limit the planner imposed (or None),
        for a plan from its own start; a replan's floor, ``solver["area_floor"]``
        (s1 s2, length units to the fourth), is its first plan's.
        """
        if not self.has_trajectory:
            return math.nan
        a, _ = self.sample(self.sample_times(per_interval))
        s1, s2 = a[:, INDEX["s1"]], a[:, INDEX["s2"]]
        start = self.problem.start
        return float(
            np.min(
                np.sqrt(np.maximum(s1 * s2, 0.0))
                / math.sqrt(start[INDEX["s1"]] * start[INDEX["s2"]])
            )
        )

    def to_json_dict(self) -> dict[str, Any]:
        """Everything about the plan as plain JSON types (see :meth:`from_json`)."""
        problem = _problem_to_dict(self.problem)
        verification = None
        if self.verification is not None:
            verification = asdict(self.verification)
        return _jsonable(
            {
                "format": _FORMAT,
                "status": self.status,
                "success": self.success,
                "name": problem["name"],
                "region": problem["region"],
                "n_robots": problem["n_robots"],
                "probability": problem["probability"],
                "c": problem["c"],
                "radius": problem["radius"],
                "start": problem["start"],
                "goal": problem["goal"],
                "duration": self.duration,
                "min_area_ratio": self.min_area_ratio(),
                "cost": dict(self.cost),
                "phases": [asdict(p) for p in self.phases],
                "cells": problem["cells"],
                "solver": dict(self.solver),
                "verification": verification,
                "limits": None if self.limits is None else self.limits.to_json_dict(),
                "warnings": list(self.warnings),
                "diagnosis": self.diagnosis,
                "diagnosis_kind": self.diagnosis_kind,
                "corridor": self.corridor,
                "problem": problem,
                "problem_digest": problem_digest(self.problem),
                "polynomials": {
                    "scheme": self.scheme,
                    "state_names": [*STATE_NAMES, *(f"d{n}" for n in STATE_NAMES)],
                    "nodes": self.nodes,
                    "breakpoints": self.breakpoints,
                    "interval_phase": self.interval_phase,
                    "states": self.states,
                },
            }
        )

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_json_dict` to ``path`` (floats with full precision)."""
        Path(path).write_text(json.dumps(self.to_json_dict(), indent=1))

    @classmethod
    def from_json(cls, source: str | Path | dict[str, Any]) -> Plan:
        """Rebuild a plan from :meth:`to_json_dict` output or a ``plan.json`` path.

        The rebuilt plan samples exactly as the original (same nodes and states).
        """
        if isinstance(source, dict):
            d = source
        else:
            d = json.loads(Path(source).read_text())
        if d.get("format") != _FORMAT:
            raise ValueError(f"plan.format: expected {_FORMAT!r}, got {d.get('format')!r}")
        poly = d["polynomials"]
        verification = None
        if d.get("verification") is not None:
            from planner.verify import Verification

            v = dict(d["verification"])
            for key in ("min_clearance", "worst_time", "min_cell_margin"):
                if key in v and v[key] is None:
                    v[key] = math.nan
            verification = Verification(**v)
        limits = None
        if d.get("limits") is not None:
            from planner.verify import LimitsCheck

            limits = LimitsCheck.from_json_dict(d["limits"])
        problem = _problem_from_dict(d["problem"])
        recorded = d.get("problem_digest")
        if recorded is not None and recorded != problem_digest(problem):
            raise ValueError(
                "plan.problem_digest: the plan's problem was changed after planning "
                f"(recorded {recorded[:12]}..., the file's problem gives "
                f"{problem_digest(problem)[:12]}...)"
            )
        if d["status"] == "verified" and (verification is None or not verification.passed):
            raise ValueError(
                "plan.status: 'verified' without a passing verification record of "
                "containment and every claim"
            )
        if d["status"] == "verified" and limits is not None and not limits.ok:
            raise ValueError(
                "plan.status: 'verified' with a failing check of the robots' limits "
                f"({limits.detail})"
            )
        duration = d["duration"]
        nodes = np.asarray(poly["nodes"], dtype=float)
        states = np.asarray(poly["states"], dtype=float)
        # A plan without a trajectory (infeasible before solving) has no nodes: (0, 0, 10).
        states = (
            states.reshape(-1, nodes.size, 2 * STATE_DIM)
            if nodes.size
            else states.reshape(0, 0, 2 * STATE_DIM)
        )
        return cls(
            status=d["status"],
            problem=problem,
            diagnosis=d["diagnosis"],
            duration=math.nan if duration is None else float(duration),
            cost={k: (math.nan if v is None else float(v)) for k, v in d["cost"].items()},
            phases=tuple(Phase(**p) for p in d["phases"]),
            solver=dict(d["solver"]),
            verification=verification,
            corridor=d["corridor"],
            scheme=poly["scheme"],
            nodes=nodes,
            breakpoints=np.asarray(poly["breakpoints"], dtype=float),
            states=states,
            interval_phase=np.asarray(poly["interval_phase"], dtype=int),
            limits=limits,
            warnings=tuple(d.get("warnings", ())),
            diagnosis_kind=d.get("diagnosis_kind"),
        )

    def write_csv(self, path: str | Path, *, rows_per_interval: int = 40) -> None:
        """Write the sampled trajectory with columns :data:`CSV_COLUMNS`.

        The energy rate of [BK04] (40) (:func:`planner.energy.energy_rate`) on the rows,
        integrated by the trapezoid rule over the time column, gives the plan's
        ``cost["kinetic_energy"]`` to within 0.1 % at the default density (measured
        <= 3e-4 on the bundled tunnels; 10 rows per interval left up to 1e-3).

        Parameters
        ----------
        path : str or Path
        rows_per_interval : int
            Uniform samples per collocation interval (>= 10), plus the end time.
        """
        if rows_per_interval < 10:
            raise ValueError(
                f"rows_per_interval: expected an integer >= 10, got {rows_per_interval}"
            )
        times = self.sample_times(rows_per_interval)
        a, a_dot = self.sample(times)
        with Path(path).open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(CSV_COLUMNS)
            for row in np.column_stack([times, a, a_dot]):
                writer.writerow([repr(float(x)) for x in row])
