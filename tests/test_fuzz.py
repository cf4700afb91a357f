"""Fuzz of the whole planner: random scenarios through the public path, every outcome checked.

Each case is a scenario mapping drawn by the strategies of ``conftest.py`` (maps with
convex and L-shaped obstacles that may or may not leave a route, normal / uniform /
explicit starts of 3-200 robots, goals with any subset of mu, theta, s, radii, ellipse or
rectangle regions with p in [0.5, 0.999], hand-made or automatic corridors). It is
validated through the public path (``planner.scenario.validate_scenario`` or a YAML file
and ``planner.load_scenario``), planned with ``planner.plan``, and the outcome is checked
against [BK04] by this file alone, independently of ``planner/verify.py``:

- ``verified``: the plan is sampled densely (50 samples per collocation interval); each
  region, built here from the state with numpy and shapely ((21): half sides
  sqrt((N - 1) s_k); (22): semi-axes sqrt(c s_k), c = -2 ln(1 - p)) and grown by the robot
  radius, lies in free space (bounds minus obstacles); the plan starts at phi(q(0)) of the
  scenario's robots; it ends at rest at the goal, compared on the centroid and the
  covariance (19) so that the description (theta + pi/2, s swapped) is as good as
  (theta, s); it lasts the horizon; the state is continuous across intervals.
- ``infeasible``, ``solver_failed``, ``verification_failed``: a non-empty diagnosis, and a
  sufficient condition for feasibility checked with shapely (the convex hull of discs
  holding the start and goal regions lies in one convex part of free space, or of the
  single hand-made cell) does not hold: else the planner refused a problem known to be
  feasible.
- invalid input: ``planner.ScenarioError``, one line, starting with the key path.

The big runs are ``slow`` (random maps: 70 cases, 24 s; known-feasible: 140 cases, 49 s;
bad values: 200 cases, 6 s; 80 s in all on a shared 2-core machine, 2026-12-16). On
2026-12-22 the 70 random maps took 206 to 260 s at load 1 (a third of the suite, which
then took 11.5 min, and 10.5 min with 45); they are 30 now and the known-feasible 100,
to keep the suite under 10 minutes. Random
maps stay out of the fast subset: some draws take IPOPT 40-130 s (issue 8 item 8); on
2026-12-20 draw 49 of the random maps (3 bodies of radius 0.1, rectangle, an automatic
corridor through a gap 0.99 wide in a wall) had not finished after 16 min of CPU (open).
The fast subset is 10 known-feasible cases, one bad value per key, and the reproductions
at the end.
"""

from __future__ import annotations

import copy
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from conftest import (
    circumscribed_radius,
    feasible_scenarios,
    random_scenarios,
    rotation,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.scenario import validate_scenario

#: Samples of the plan per collocation interval in the independent dense check.
SAMPLES_PER_INTERVAL = 50
#: Vertices of the polygon inscribed in each ellipse (and quarter-circle segments of the
#: radius disc): the exact region exceeds it by at most h_max (1 - cos(pi / 256)),
#: 7.5e-5 of the longest semi-axis h_max (an affine image of the circle's chord gap).
VERTICES = 256
#: Free space is grown by this fraction of the world's diagonal for rounding (measured
#: poke-outs of verified plans are reported in the failure message).
CONTAINMENT_TOL = 1e-6
#: Goal and start: centroid within this fraction of the region's size sqrt(s1 + s2),
#: covariance (19) within this fraction of its largest variance, state jumps at interval
#: boundaries within this fraction of the size (user's units, not the NLP's scaling).
#: Measured on 150 cases: at most 1.7e-13 (continuity), 3e-14 (goal); an error at IPOPT's
#: tolerance (1e-8 in scaled units), the defect of issue 8 item 1, breaks it.
STATE_TOL = 1e-10
#: The robots start and end at rest: |mu'| T / L, |theta'| T, |s_k'| T / s_k below this
#: (measured at most 6e-14).
REST_TOL = 1e-10

#: The planner fuzz runs a fixed set of cases (derandomized, so its time is known and a
#: failure repeats); set SWARMPLAN_FUZZ_EXPLORE=1 to draw new ones on every run.
_FIXED = not os.environ.get("SWARMPLAN_FUZZ_EXPLORE")
FAST = settings(
    max_examples=10,
    deadline=None,
    derandomize=_FIXED,
    database=None if _FIXED else settings.default.database,
    suppress_health_check=list(HealthCheck),
    print_blob=True,
)
SLOW_RANDOM = settings(FAST, max_examples=30)
SLOW_FEASIBLE = settings(FAST, max_examples=100)


# ----------------------------------------------------------------------------- geometry here


def _free_space(data: dict) -> shapely.Geometry:
    """Bounds minus obstacles, straight from the scenario mapping."""
    box = shapely.box(*data["world"]["bounds"])
    obstacles = [shapely.Polygon(o) for o in data["world"].get("obstacles", [])]
    return box.difference(shapely.union_all(obstacles)) if obstacles else box


def _scale(data: dict) -> float:
    """K of the region: c = -2 ln(1 - p) (22), or N - 1 (21)."""
    region = data.get("abstraction", {}).get("region", "ellipse")
    if region == "ellipse":
        p = data.get("abstraction", {}).get("probability", 0.99)
        return -2.0 * math.log(1.0 - p)
    return float(data["robots"]["count"] - 1)


def _region_polygon(a: np.ndarray, region: str, k: float, radius: float) -> shapely.Polygon:
    """The region of state a = (mu, theta, s1, s2), inscribed polygon, grown by ``radius``."""
    mu, theta = a[:2], a[2]
    h = np.sqrt(k * np.asarray(a[3:5]))
    r = rotation(theta)
    if region == "rectangle":
        corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * h
    else:
        phi = 2.0 * math.pi * np.arange(VERTICES) / VERTICES
        corners = np.column_stack([h[0] * np.cos(phi), h[1] * np.sin(phi)])
    poly = shapely.Polygon(mu + corners @ r.T)
    # A radius below 1e-9 of the region (1e-197 is drawn) is covered by the tolerance:
    # shapely's buffer by a subnormal distance returns an empty polygon.
    return poly.buffer(radius, quad_segs=VERTICES // 4) if radius > 1e-9 * h.max() else poly


def _covariance(a: np.ndarray) -> np.ndarray:
    """Sigma = R(theta) diag(s1, s2) R(theta)^T of (19), shape (2, 2)."""
    r = rotation(a[2])
    return r @ np.diag(a[3:5]) @ r.T


def _start_of(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (15) and covariance (19) of the scenario's robots, by numpy."""
    q = np.asarray(scenario.initial_positions(), dtype=float)
    d = q - q.mean(axis=0)
    return q.mean(axis=0), d.T @ d / (len(q) - 1)


def _values_at(plan, i: int, tau: float) -> np.ndarray:
    """The state polynomial of interval i at local time tau, by numpy's own fit."""
    nodes = np.asarray(plan.nodes)
    coeffs = np.polynomial.polynomial.polyfit(nodes, plan.states[i], len(nodes) - 1)
    return np.polynomial.polynomial.polyval(tau, coeffs).T


# ----------------------------------------------------------------------------- the checks


def check_verified(plan, data: dict, scenario) -> dict:
    """Assert every claim of a verified plan, independently; return the measured errors."""
    region = data.get("abstraction", {}).get("region", "ellipse")
    k = _scale(data)
    radius = float(data["robots"].get("radius", 0.0))
    breaks = np.asarray(plan.breakpoints)
    T = float(breaks[-1])
    assert math.isfinite(T) and T > 0.0
    assert plan.duration == pytest.approx(T, rel=1e-12)
    horizon = data["time"]["horizon"]
    if horizon != "free":
        assert T == pytest.approx(float(horizon), rel=1e-9), (T, horizon)

    # Dense samples: 50 per interval and the end.
    tau = np.arange(SAMPLES_PER_INTERVAL) / SAMPLES_PER_INTERVAL
    times = np.concatenate([(breaks[:-1, None] + np.diff(breaks)[:, None] * tau).ravel(), [T]])
    a, a_dot = plan.sample(times)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(a_dot))
    assert np.all(a[:, 3:5] > 0.0), "a variance reached zero"

    # Containment in free space, (21) / (22) grown by the radius.
    free = _free_space(data)
    x0, y0, x1, y1 = data["world"]["bounds"]
    tol = CONTAINMENT_TOL * math.hypot(x1 - x0, y1 - y0) + 1e-9 * radius
    grown = free.buffer(tol)
    shapely.prepare(grown)
    polys = [_region_polygon(ai, region, k, radius) for ai in a]
    inside = shapely.contains(grown, polys)
    if not inside.all():
        j = int(np.flatnonzero(~inside)[0])
        out = shapely.get_coordinates(polys[j])
        poke = max(free.distance(shapely.Point(p)) for p in out)
        raise AssertionError(
            f"verified plan leaves free space at t = {times[j]:.4g} s by {poke:.3g} "
            f"(tolerance {tol:.2g}); state {a[j].tolist()}"
        )

    errors: dict = {}
    # Start: phi(q(0)) of the user's robots, centroid and covariance.
    mu0, cov0 = _start_of(scenario)
    size0 = float(np.trace(cov0))
    errors["start_mu"] = float(np.abs(a[0, :2] - mu0).max()) / math.sqrt(size0)
    errors["start_cov"] = float(np.abs(_covariance(a[0]) - cov0).max()) / size0
    # Goal, in the user's units, invariant to the description of the region.
    goal = data.get("goal", {})
    end = a[-1]
    cov_end = _covariance(end)
    size_end = float(np.trace(cov_end))
    if "mu" in goal:
        errors["goal_mu"] = float(np.abs(end[:2] - np.asarray(goal["mu"])).max()) / math.sqrt(
            size_end
        )
    if "s" in goal:
        s_goal = np.asarray(goal["s"], dtype=float)
        if "theta" in goal:
            want = _covariance(np.array([0.0, 0.0, goal["theta"], *s_goal]))
            errors["goal_cov"] = float(np.abs(cov_end - want).max()) / s_goal.max()
        else:
            got = np.linalg.eigvalsh(cov_end)
            errors["goal_cov"] = float(np.abs(got - np.sort(s_goal)).max()) / s_goal.max()
    elif "theta" in goal:
        # s free: the goal frame must be a principal frame (theta + k pi/2 all the same).
        r = rotation(goal["theta"])
        in_goal_frame = r.T @ cov_end @ r
        errors["goal_cov"] = abs(float(in_goal_frame[0, 1])) / size_end
    # Rest at both ends (the velocity state of (a, a_dot) in R^10), relative to the
    # state's own scale over the duration: |mu'| T / L, |theta'| T, |s_k'| T / s_k.
    for name, v, ref in (
        ("rest_start", plan.states[0, 0, 5:], a[0]),
        ("rest_end", _values_at(plan, plan.n_intervals - 1, 1.0)[5:], end),
    ):
        length = math.sqrt(ref[3] + ref[4])
        unit = np.array([length, length, 1.0, ref[3], ref[4]])
        errors[name] = float(np.abs(v * T / unit).max())
    # Continuity of a across interval boundaries.
    jumps = [
        np.abs(_values_at(plan, i, 1.0)[:5] - _values_at(plan, i + 1, 0.0)[:5]).max()
        for i in range(plan.n_intervals - 1)
    ]
    errors["continuity"] = float(max(jumps, default=0.0)) / math.sqrt(size0 + size_end)
    for name, value in errors.items():
        limit = REST_TOL if name.startswith("rest") else STATE_TOL
        assert value <= limit, f"{name}: relative error {value:.3g} > {limit:g} ({errors})"
    return errors


def _disc(centre, radius: float) -> shapely.Geometry:
    return shapely.Point(centre).buffer(radius, quad_segs=64)


def _goal_squeezes_bodies_together(data: dict, scenario, radius: float) -> bool:
    """True when the goal shape alone rules out the guaranteed separation of the bodies.

    The final affine map A of law (41) takes the start covariance to the goal's,
    Sigma_g = A Sigma_0 A^T ([BK04] Remark 6). At the goal's minor axis
    min(s_g) >= min(s_0) sigma_min(A)^2, and at the start's major axis
    max(s_0) <= max(s_g) / sigma_min(A)^2; the aligned map reaches the smaller of the
    two. With sigma_min(A) d0 below 2 r no plan guarantees the bodies apart; above it
    the aligned path (each variance monotone from start to goal) keeps them apart.
    """
    goal_s = data.get("goal", {}).get("s")
    if goal_s is None:
        return False
    lam = np.linalg.eigvalsh(_start_of(scenario)[1])
    g = np.sort(np.asarray(goal_s, dtype=float))
    stretch = math.sqrt(min(g[0] / lam[0], g[1] / lam[1]))
    return stretch * scenario.min_pair_distance() < 2.0 * radius


def clearly_feasible(data: dict, scenario) -> bool:
    """A sufficient condition for a plan to exist, checked with shapely.

    The start region lies in the disc D0 about mu(0) of its circumscribed radius grown by
    the robot radius; a goal region (free components taken from the start) in the disc
    D1 about mu^d. If the convex hull of D0 and D1, grown by 5 % of the larger radius
    plus 0.05, lies in free space (automatic corridor) or in the single hand-made cell,
    then the regions interpolated between start and goal all lie in it: a plan exists.
    """
    region = data.get("abstraction", {}).get("region", "ellipse")
    n = data["robots"]["count"]
    p = data.get("abstraction", {}).get("probability", 0.99)
    radius = float(data["robots"].get("radius", 0.0))
    if radius > 0.0 and _goal_squeezes_bodies_together(data, scenario, radius):
        return False
    mu0, cov0 = _start_of(scenario)
    lam = np.linalg.eigvalsh(cov0)
    s0 = (float(lam[1]), float(lam[0]))
    goal = data.get("goal", {})
    mu1 = tuple(goal.get("mu", mu0))
    s1 = tuple(goal.get("s", s0))
    big = max(circumscribed_radius(region, n, p, s0), circumscribed_radius(region, n, p, s1))
    big += radius
    hull = shapely.union_all([_disc(mu0, big), _disc(mu1, big)]).convex_hull
    room = hull.buffer(0.05 * big + 0.05)
    corridor = data["world"].get("corridor", "auto")
    if corridor == "auto":
        return bool(_free_space(data).contains(room))
    if len(corridor) != 1:
        return False
    return bool(shapely.Polygon(corridor[0]).contains(room))


def _validate(data: dict, via_yaml: bool):
    if not via_yaml:
        return validate_scenario(copy.deepcopy(data))
    with tempfile.TemporaryDirectory(prefix="fuzz-") as folder:
        path = Path(folder) / "fuzz.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        return planner.load_scenario(path)


def check_case(data: dict, *, via_yaml: bool = False, known_feasible: bool = False):
    """Validate, plan and check one scenario mapping; returns the plan."""
    scenario = _validate(data, via_yaml)
    if known_feasible:
        assert clearly_feasible(data, scenario), "the strategy drew a case not known feasible"
    result = planner.plan(scenario)
    if result.status == "verified":
        check_verified(result, data, scenario)
        return result
    assert result.diagnosis and result.diagnosis.strip(), f"{result.status} without a diagnosis"
    assert not known_feasible, f"known feasible, got {result.status}: {result.diagnosis}"
    if _separation_left_to_verification(result):
        # A known limitation (issue 10, open): for a start too elongated for
        # the variance bound the NLP does not plan the separation, so a plan that exists
        # can end verification_failed; the verification itself is right to refuse it.
        return result
    assert not clearly_feasible(data, scenario), (
        f"{result.status} for a problem shapely shows feasible: {result.diagnosis}"
    )
    return result


def _separation_left_to_verification(result) -> bool:
    """A verification failure on the bodies' separation of a start the NLP did not bound."""
    from planner.separation import required_stretch, variance_bound_applies

    problem = result.problem
    return (
        result.status == "verification_failed"
        and "two robots may come" in (result.diagnosis or "")
        and required_stretch(problem) is not None
        and not variance_bound_applies(problem)
    )


# ----------------------------------------------------------------------------- random maps


# The two defects the full fuzz found on 2026-12-16 are fixed, each with its
# reproduction at the end: bodies reshaped to a goal below the variance floor (the NLP
# was infeasible by its own bound, the plan exists) and an energy claim the quadrature
# missed by 0.36 % (a plan failing only its energy claim is now refined further).


@pytest.mark.slow
@SLOW_RANDOM
@given(random_scenarios(), st.booleans())
def test_random_scenarios(data, via_yaml):
    check_case(data, via_yaml=via_yaml)


# ----------------------------------------------------------------------------- known feasible


@FAST
@given(feasible_scenarios())
def test_known_feasible_scenarios_fast(data):
    result = check_case(data, known_feasible=True)
    assert result.status == "verified"


@pytest.mark.slow
@SLOW_FEASIBLE
@given(feasible_scenarios())
def test_known_feasible_scenarios(data):
    result = check_case(data, known_feasible=True)
    assert result.status == "verified"


# ----------------------------------------------------------------------------- invalid input

_NAN, _INF = float("nan"), float("inf")

#: (key path, a bad value for it). The path is where the error must point.
BAD_VALUES: tuple[tuple[str, object], ...] = (
    ("robots.count", -5),
    ("robots.count", 2),
    ("robots.count", 2.5),
    ("robots.count", "ten"),
    ("robots.count", True),
    ("robots.radius", -1.0),
    ("robots.radius", _NAN),
    ("robots.radius", _INF),
    ("robots.seed", -1),
    ("robots.initial", {}),
    ("robots.initial.normal", {"mean": [0, 0], "cov": [[1, 2], [2, 1]]}),
    ("robots.initial.uniform", {"low": [1, 1], "high": [0, 0]}),
    ("robots.initial.positions", [[0, 0], [1, 1], [2, 2]]),
    ("robots.cuont", 3),
    ("abstraction.region", "circle"),
    ("abstraction.probability", 0.0),
    ("abstraction.probability", 1.0),
    ("abstraction.probability", 1.5),
    ("abstraction.probability", _NAN),
    ("world.bounds", [0, 0, -1, 5]),
    ("world.bounds", [0, 0, 1]),
    ("world.bounds", "box"),
    ("world.bounds", [0, 0, _INF, 1]),
    ("world.obstacles", [[[0, 0], [1, 0]]]),
    ("world.obstacles", "rocks"),
    ("world.corridor", "manual"),
    ("world.corridor", [[[0, 0], [1, 0]]]),
    ("goal.mu", [1e9, 1e9]),
    ("goal.mu", [_NAN, 0.0]),
    ("goal.theta", "north"),
    ("goal.theta", _INF),
    ("goal.s", [1.0, -1.0]),
    ("goal.s", [0.0, 1.0]),
    ("goal.s", [1.0]),
    ("goal.speed", 1.0),
    ("time.horizon", -1.0),
    ("time.horizon", 0.0),
    ("time.horizon", "soon"),
    ("time.horizon", _NAN),
    ("objective.energy", -1.0),
    ("planner.degree", 1),
    ("planner.intervals_per_phase", 0),
    ("planner.tolerance", "small"),
    ("planner.speed_constraint", "fast"),
    ("planner.frobnicate", 1),
    ("simulation.dt", -0.01),
    ("naem", "x"),
)


def _set(data: dict, path: str, value: object) -> dict:
    out = copy.deepcopy(data)
    keys = path.split(".")
    node = out
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    if len(keys) >= 3 and keys[-2] == "initial":
        node.clear()  # exactly one of normal, uniform, positions
    node[keys[-1]] = value
    return out


def _check_refused(data: dict, path: str) -> None:
    with pytest.raises(planner.ScenarioError) as caught:
        validate_scenario(data)
    message = str(caught.value)
    assert "\n" not in message, f"not one line: {message!r}"
    assert message.startswith(path) and message[len(path)] in ":.[", (
        f"expected the message to start with {path!r}, got {message!r}"
    )


@pytest.mark.parametrize(("path", "value"), BAD_VALUES, ids=[p for p, _ in BAD_VALUES])
def test_each_bad_value_names_its_key(path, value):
    base = {
        "robots": {"count": 10, "initial": {"normal": {"mean": [0, 0], "cov": [[1, 0], [0, 1]]}}},
        "world": {"bounds": [-10, -10, 10, 10]},
        "goal": {"mu": [5, 5]},
        "time": {"horizon": 5},
    }
    _check_refused(_set(base, path, value), path)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck))
@given(random_scenarios(), st.sampled_from(BAD_VALUES))
def test_bad_values_in_random_scenarios_name_their_key(data, bad):
    path, value = bad
    if path == "robots.initial.positions":  # three collinear rows: give them to count = 3
        data = _set(data, "robots.count", 3)
    _check_refused(_set(data, path, value), path)


# ----------------------------------------------------------------------------- reproductions
#
# Minimal cases where today's planner breaks an invariant above. Each is marked
# xfail(strict=True), so that it turns into a failure (to be unmarked) when the fix lands.


THETA_FREE_GOAL_FITS_ONLY_UPRIGHT = """\
# A room 6 wide and 60 high. Start and goal: the 0.99 ellipse with s = (6, 0.16),
# semi-axes 7.43 x 1.21; upright it fits the room (1.21 < 3), lying down it does not.
# goal.theta is free, so the upright goal is allowed; the start is upright already:
# translating it by 35 up is a plan.
robots:
  count: 4
  initial: {positions: [[3, 7], [3, 13], [2.5, 10], [3.5, 10]]}
world: {bounds: [0, 0, 6, 60]}
goal: {mu: [3, 45], s: [6, 0.16]}
time: {horizon: 10}
"""


def test_theta_free_goal_that_fits_only_upright_is_planned(tmp_path):
    # The translation (s varying linearly from (6, 1/6) to (6, 0.16), upright) stays in
    # the room: the shapely disc test is too coarse for a thin room, so check it here.
    data = yaml.safe_load(THETA_FREE_GOAL_FITS_ONLY_UPRIGHT)
    c = -2.0 * math.log(1.0 - 0.99)
    assert math.sqrt(c * 6.0) + 10.0 < 60.0 and math.sqrt(c / 6.0) < 3.0
    path = tmp_path / "case.yaml"
    path.write_text(THETA_FREE_GOAL_FITS_ONLY_UPRIGHT, encoding="utf-8")
    scenario = planner.load_scenario(path)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, data, scenario)


def _tight_start(clearance: float) -> str:
    # Four robots with s = (1, 1): the 0.99 ellipse is a disc of radius sqrt(c) = 3.0349,
    # centred ``clearance`` further from the wall x = 0 than its radius.
    a, h = math.sqrt(1.5), math.sqrt(-2.0 * math.log(0.01))
    x = h + clearance
    rows = [[x - a, 50.0], [x + a, 50.0], [x, 50.0 - a], [x, 50.0 + a]]
    rows = [[round(u, 6), round(v, 6)] for u, v in rows]
    return (
        f"# The start disc (radius 3.0349) is {clearance} from the wall x = 0 of an empty\n"
        "# box; moving it to the middle is a plan.\n"
        f"robots: {{count: 4, initial: {{positions: {rows}}}}}\n"
        "world: {bounds: [0, 0, 100, 100]}\n"
        "goal: {mu: [50, 50]}\n"
        "time: {horizon: 10}\n"
    )


def test_start_region_near_a_wall_is_planned(tmp_path):
    # 0.005 from the wall: inflation needs 2e-3 x 3.03 = 0.0061 (0.01 plans, measured).
    text = _tight_start(0.005)
    data = yaml.safe_load(text)
    path = tmp_path / "case.yaml"
    path.write_text(text, encoding="utf-8")
    scenario = planner.load_scenario(path)
    mu0, cov0 = _start_of(scenario)
    assert mu0[0] - math.sqrt(-2.0 * math.log(0.01) * np.linalg.eigvalsh(cov0).max()) > 0.004
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, data, scenario)


def test_start_region_with_room_to_inflate_is_planned(tmp_path):
    # The control of the reproduction above: 0.01 from the wall plans and checks.
    text = _tight_start(0.01)
    path = tmp_path / "case.yaml"
    path.write_text(text, encoding="utf-8")
    scenario = planner.load_scenario(path)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, yaml.safe_load(text), scenario)


AUTO_CORRIDOR_FREE_GOAL_MU = """\
# An empty box, an automatic corridor, goal.mu left out (free, as docs/scenario.md
# allows): staying where it is and reshaping to s = (2, 1) is a plan.
robots:
  count: 4
  initial: {positions: [[9, 10], [11, 10], [10, 9], [10, 11]]}
world: {bounds: [0, 0, 20, 20]}
goal: {s: [2, 1]}
time: {horizon: 5}
"""


def test_automatic_corridor_with_free_goal_mu_is_refused_naming_goal_mu(tmp_path):
    # Found by the fuzz: it was planned as 'infeasible' (a claim that no plan exists).
    path = tmp_path / "case.yaml"
    path.write_text(AUTO_CORRIDOR_FREE_GOAL_MU, encoding="utf-8")
    with pytest.raises(planner.ScenarioError) as error:
        planner.load_scenario(path)
    assert str(error.value) == (
        "goal.mu: expected a goal centroid when world.corridor is automatic (the corridor "
        "is a route to it), got none; give goal.mu or a hand-made world.corridor"
    )


SMALL_GROUP_IN_AN_EMPTY_BOX = """\
# Three robots (a group 0.2 wide, s = (0.0159, 0.0016)) cross an empty box 66 x 31 by
# 33: nothing is in the way, yet IPOPT stopped with Error_In_Step_Computation (found by
# test_random_scenarios with 150 cases); the planner now retries such a numerical
# failure once on a finer mesh with a larger regulariser and variance floor.
robots:
  count: 3
  initial: {normal: {mean: [16.5, 15.5], cov: [[0.0427748, 0.0], [0.0, 0.0427748]]}}
abstraction: {probability: 0.5}
world: {bounds: [0, 0, 66, 31]}
goal: {mu: [49.5, 15.5]}
time: {horizon: 10}
"""


def test_small_group_crosses_an_empty_box(tmp_path):
    path = tmp_path / "case.yaml"
    path.write_text(SMALL_GROUP_IN_AN_EMPTY_BOX, encoding="utf-8")
    data = yaml.safe_load(SMALL_GROUP_IN_AN_EMPTY_BOX)
    scenario = planner.load_scenario(path)
    assert clearly_feasible(data, scenario)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, data, scenario)


NEARLY_COLLINEAR_GROUP = """\
# Found by test_random_scenarios: three nearly collinear robots (s2 ~ 1e-3 s1) with a
# free horizon; IPOPT stopped twice with Error_In_Step_Computation (s2 dipping below 0
# between nodes) before the retry raised the variance floor as well.
robots:
  count: 3
  initial: {positions: [[9.10551, 16.1648], [9.19967, 15.2417], [9.18159, 15.1224]]}
abstraction: {region: ellipse, probability: 0.5}
world: {bounds: [0.0, 0.0, 30.0, 30.0], obstacles: []}
goal: {mu: [22.5, 15.0]}
time: {horizon: free}
objective: {energy: 1.0, time: 1.0}
"""


def test_a_numerical_solver_failure_is_retried_and_verified(tmp_path):
    path = tmp_path / "case.yaml"
    path.write_text(NEARLY_COLLINEAR_GROUP, encoding="utf-8")
    data = yaml.safe_load(NEARLY_COLLINEAR_GROUP)
    scenario = planner.load_scenario(path)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    # The direct solve at the final regulariser weight stops on numerics; the
    # continuation from 1e-4 then verifies on the same mesh (before the direct solve,
    # the 1e-4 solve failed too and the retry on a finer mesh verified).
    direct = result.solver["mesh"]["direct"]
    assert direct.startswith("not kept: IPOPT status Error_In_Step_Computation"), direct
    check_verified(result, data, scenario)


GOAL_BELOW_THE_VARIANCE_FLOOR = """\
# Found by test_random_scenarios: 36 robots of radius 0.1 (start spacing d0 = 0.462,
# s(0) = (39.9, 19.5)) reshape to the goal s = (9.79, 4.89). The planner's variance bound
# (min s(t) >= (2 r / d0)^2 max s(0) = 7.48) cannot hold at that goal, so IPOPT found
# the NLP infeasible; yet the aligned map A = diag(sqrt(s_goal / s(0))) keeps
# sigma_min(A) = 0.495 >= 2 r / d0 = 0.433. The NLP now leaves the separation of such a
# goal to the exact verification (A integrated along the plan), as for an elongated start.
robots:
  count: 36
  radius: 0.1
  initial:
    positions: [
    [-30.263, 48.5282], [-26.6324, 45.4542], [-24.1145, 48.2531], [-29.3371,
    39.8833], [-14.1201, 41.7232], [-26.2987, 49.5492], [-14.1774, 44.1599],
    [-26.0429, 55.3315], [-17.461, 55.2854], [-23.8215, 38.5439], [-18.0131,
    42.9315], [-25.908, 36.2365], [-23.6952, 48.0594], [-30.7701, 42.3526],
    [-29.3508, 49.6785], [-23.9009, 37.479], [-21.4337, 39.7437], [-29.8761,
    45.0695], [-27.406, 46.7955], [-18.0407, 48.7428], [-19.5668, 51.582],
    [-19.1834, 44.4532], [-10.5193, 40.6191], [-20.0648, 47.9782], [-18.156,
    40.6795], [-37.1439, 43.6988], [-10.3705, 43.6117], [-30.788, 48.2016],
    [-29.4336, 47.1332], [-18.2288, 44.4151], [-21.8701, 42.8716], [-26.0069,
    40.882], [-18.6818, 44.0146], [-25.0976, 44.0181], [-21.1107, 42.5268],
    [-13.0925, 42.3308]
    ]
abstraction: {region: ellipse, probability: 0.513687}
world:
  bounds: [-36.6805, 0, 23.3195, 111.832]
  obstacles:
    - [[-26.8701, 103.858], [-22.0537, 103.858], [-22.0537, 105.524],
       [-24.9436, 105.524], [-24.9436, 108.023], [-26.8701, 108.023]]
    - [[-1.49025, 6.13999], [5.29025, 6.13999], [5.29025, 8.09847],
       [1.22195, 8.09847], [1.22195, 11.0362], [-1.49025, 11.0362]]
    - [[-28.6314, 21.9189], [-20.2974, 21.9189], [-20.2974, 25.1576], [-28.6314, 25.1576]]
    - [[-11.7085, 88.8289], [-9.57761, 88.8289], [-9.57761, 92.0902],
       [-10.8561, 92.0902], [-10.8561, 96.9822], [-11.7085, 96.9822]]
goal: {mu: [12.1169, 33.1558], theta: 0.1, s: [9.78529, 4.89264]}
time: {horizon: 25.7811}
"""


def test_a_goal_below_the_variance_floor_that_keeps_the_bodies_apart_is_planned(tmp_path):
    from planner.separation import goal_stretch, required_stretch, variance_floor

    path = tmp_path / "case.yaml"
    path.write_text(GOAL_BELOW_THE_VARIANCE_FLOOR, encoding="utf-8")
    data = yaml.safe_load(GOAL_BELOW_THE_VARIANCE_FLOOR)
    scenario = planner.load_scenario(path)
    assert clearly_feasible(data, scenario)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, data, scenario)
    problem = result.problem
    assert min(problem.goal.s) < variance_floor(problem)  # the bound could not hold
    assert goal_stretch(problem) > required_stretch(problem)  # but the bodies fit
    # measured sigma_min(A) >= 0.456 along the plan: every pair >= 0.211 > 2 r = 0.2
    assert result.limits.ok and result.limits.pair_distance_bound >= 0.2


def _planned_and_verified(tmp_path, data: dict):
    """Write, load, plan and check a known feasible case through its YAML file."""
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    scenario = planner.load_scenario(path)
    assert clearly_feasible(data, scenario)
    result = planner.plan(scenario)
    assert result.status == "verified", f"{result.status}: {result.diagnosis}"
    check_verified(result, data, scenario)
    return result


ENERGY_OF_A_GROUP_GROWING_FROM_NEARLY_COLLINEAR = """\
# Found by test_known_feasible_scenarios: 3 robots nearly collinear (s2 = 0.0069) spread
# to s = (17.7, 17.7) in a free horizon, s2 x 2550 from rest. The NLP's Radau quadrature
# of s2'^2 / (4 s2) ([BK04] (40)) missed the dense integral by 2.8 % at 8 intervals and
# 0.36 % at 16 (the one refinement allowed), so the energy claim refused the plan; a plan
# failing only that claim is now refined further (0.011 % at 32 intervals).
robots:
  count: 3
  radius: 0.010192
  initial:
    positions: [[-0.0527846, 1.23305], [-1.58055, 1.14506], [-1.18441, 1.31745]]
abstraction: {region: ellipse, probability: 0.503752}
world:
  bounds: [-14.779, -11.3246, 8.66913, 10.8402]
  corridor:
  - [
    [-4.41653, -9.23127], [-9.95131, -7.56334], [-12.6856, -2.47026], [-11.0177,
    3.06452], [-6.78635, 6.01261], [-1.69327, 8.74688], [3.84151, 7.07895],
    [6.57578, 1.98587], [4.90785, -3.5489], [0.676551, -6.497]
    ]
goal: {mu: [-5.17055, -1.71624], s: [17.6627, 17.6627]}
time: {horizon: free}
objective: {energy: 1.0, time: 0.911419}
"""


def test_energy_of_a_group_growing_by_orders_of_magnitude_is_honest(tmp_path):
    from planner.solve import dense_energy

    data = yaml.safe_load(ENERGY_OF_A_GROUP_GROWING_FROM_NEARLY_COLLINEAR)
    # The mesh the fuzz found it on (8 intervals of degree 3 a phase, the default then):
    # only the energy claim fails after max_mesh_refinements = 1, so the plan is refined
    # past it (issue 10's fuzz defect 2).
    data["planner"] = {"degree": 3, "intervals_per_phase": 8}
    result = _planned_and_verified(tmp_path, data)
    dense = float(dense_energy(result).sum())
    # measured 1.1e-4 at 32 intervals (the claim's tolerance is 1e-3)
    assert abs(result.cost["kinetic_energy"] - dense) <= 2e-4 * dense
    assert result.n_intervals == 32 and result.solver["mesh"]["rounds"] == 2


ENERGY_CLAIM_OF_A_COARSE_PLAN_WITH_A_LOWER_COST = """\
# Found by test_known_feasible_scenarios (2026-12-22): 3 robots nearly collinear in an
# octagon, free horizon with energy and time. The plan on 9 intervals failed only its
# energy claim (0.7363 reported against 0.7678 integrated densely: 4.1 %), and the
# refinement's plan (1.47339 in total, verified) was thrown away as "a worse local
# minimum" than the coarse plan's 1.47265, whose cost was the too-low quadrature's.
robots:
  count: 3
  initial:
    positions: [[-0.343566, -0.414335], [-0.340546, 0.492906], [-0.352861, -0.970531]]
abstraction: {region: ellipse, probability: 0.5}
world:
  bounds: [-3.73264, -3.6843, 3.04132, 3.08966]
  corridor:
  - [[-0.169444, -2.05358], [-1.46292, -1.66378], [-2.10192, -0.473534],
     [-1.71212, 0.81994], [-0.521871, 1.45894], [0.771603, 1.06914],
     [1.4106, -0.121106], [1.02081, -1.41458]]
goal: {theta: 0.0}
time: {horizon: free}
objective: {energy: 1.0, time: 1.0}
"""


@pytest.mark.slow
def test_a_refinement_is_not_judged_by_the_cost_of_a_plan_that_failed_its_energy(tmp_path):
    from planner.solve import dense_energy

    data = yaml.safe_load(ENERGY_CLAIM_OF_A_COARSE_PLAN_WITH_A_LOWER_COST)
    result = _planned_and_verified(tmp_path, data)
    dense = float(dense_energy(result).sum())
    # measured 1.5e-4 after two rounds (36 intervals; the claim's tolerance is 1e-3)
    assert abs(result.cost["kinetic_energy"] - dense) <= 2e-4 * dense
    assert result.solver["mesh"]["rounds"] == 2  # the refined plan, not the coarse one
