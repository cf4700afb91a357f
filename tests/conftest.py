"""Shared test configuration: hypothesis profiles and strategies for robot ensembles.

Profiles (select with the environment variable ``HYPOTHESIS_PROFILE``):

- ``ci``: more examples, the default when the variable ``CI`` is set;
- ``dev``: fewer examples for a quick local run, the default otherwise.

The strategies draw real values (counts, coordinates, poses, rates) so that hypothesis
can shrink a failure to a small ensemble. Test modules import them with
``from conftest import ...`` (pytest puts ``tests/`` on ``sys.path``).
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

__all__ = [
    "abstract_rates",
    "body_radius_cap",
    "ensemble_with_state",
    "ensembles",
    "relative_gap",
    "rotation",
    "shape_ok",
    "states",
]

settings.register_profile(
    "ci",
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile(
    "dev",
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
_DEFAULT_PROFILE = "ci" if os.environ.get("CI") else "dev"
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or _DEFAULT_PROFILE)


def rotation(angle: float) -> np.ndarray:
    """R(angle) as in [BK04] (23)-(24): [[cos, -sin], [sin, cos]], shape (2, 2)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def relative_gap(q: np.ndarray) -> tuple[float, float]:
    """(s2 / s1, (s1 - s2) / (s1 + s2)) of the sample covariance (19) of q, shape (N, 2).

    Computed from the eigenvalues with numpy, independently of :mod:`controller`.
    """
    d = q - q.mean(axis=0)
    lam = np.linalg.eigvalsh(d.T @ d / (len(q) - 1))
    s2, s1 = float(lam[0]), float(lam[1])
    if s1 <= 0.0:
        return 0.0, 0.0
    return s2 / s1, (s1 - s2) / (s1 + s2)


def shape_ok(q: np.ndarray, *, min_aspect: float = 1e-3, min_gap: float = 0.0) -> bool:
    """True when the ensemble is far from collinear (Remark 4) and, if asked, from s1 = s2."""
    aspect, gap = relative_gap(q)
    return aspect >= min_aspect and gap >= min_gap


_unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def ensembles(
    draw: st.DrawFn,
    *,
    min_n: int = 3,
    max_n: int = 40,
    max_scale: float = 100.0,
    max_offset: float = 100.0,
) -> np.ndarray:
    """Robot positions q of shape (N, 2): drawn points in a box of drawn size and place.

    Degenerate draws are not filtered here; tests ``assume(shape_ok(q, ...))``.
    """
    n = draw(st.integers(min_n, max_n))
    points = draw(st.lists(st.tuples(_unit, _unit), min_size=n, max_size=n))
    scale = draw(st.floats(1e-2, max_scale))
    aspect = draw(st.floats(0.05, 1.0))
    offset = np.array(
        [draw(st.floats(-max_offset, max_offset)), draw(st.floats(-max_offset, max_offset))]
    )
    q = np.asarray(points, dtype=float) * np.array([scale, scale * aspect])
    return q @ rotation(draw(st.floats(-math.pi, math.pi))).T + offset


@st.composite
def states(
    draw: st.DrawFn,
    *,
    min_gap: float = 0.0,
    max_offset: float = 100.0,
    theta_range: float = 4.0 * math.pi,
) -> np.ndarray:
    """An abstract state (mu_x, mu_y, theta, s1, s2) of shape (5,), any description.

    theta is drawn unwrapped in [-theta_range, theta_range]; s1 < s2 is allowed.
    ``min_gap`` bounds |s1 - s2| / (s1 + s2) from below.
    """
    mu = [draw(st.floats(-max_offset, max_offset)) for _ in range(2)]
    theta = draw(st.floats(-theta_range, theta_range))
    s1 = draw(st.floats(1e-2, 1e3))
    ratio = draw(st.floats(1e-3, 1.0))
    s2 = s1 * ratio
    if draw(st.booleans()):
        s1, s2 = s2, s1
    if abs(s1 - s2) < min_gap * (s1 + s2):
        # Push the shape away from the circle: widen the larger variance.
        big = (1.0 + min_gap) / (1.0 - min_gap) * min(s1, s2) * 1.01
        s1, s2 = (big, s2) if s1 >= s2 else (s1, big)
    return np.array([mu[0], mu[1], theta, s1, s2])


@st.composite
def abstract_rates(draw: st.DrawFn, *, scale: float = 10.0) -> np.ndarray:
    """An abstract velocity a_dot = (mu_x', mu_y', theta', s1', s2'), shape (5,)."""
    return np.array([draw(st.floats(-scale, scale)) for _ in range(5)])


def ensemble_with_state(a: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """N robots whose abstract state is exactly ``a`` (up to rounding), shape (N, 2).

    Whitened standard normal points r_i (zero mean, sample covariance I) mapped by
    q_i = mu + R(theta) diag(sqrt(s1), sqrt(s2)) r_i, so that (15), (18), (19) give a.
    """
    z = rng.standard_normal((n, 2))
    z -= z.mean(axis=0)
    cov = z.T @ z / (n - 1)
    w = np.linalg.cholesky(np.linalg.inv(cov))  # z w has identity sample covariance
    z = z @ w
    scale = np.diag(np.sqrt(a[3:5]))
    return a[:2] + z @ scale @ rotation(a[2]).T


# ----------------------------------------------------------------------------- scenarios
#
# Strategies for whole scenario files (mappings as ``yaml.safe_load`` returns them), for the
# fuzz of the planner in ``test_fuzz.py``. Sizes are drawn as the size R of the region
# (its circumscribed radius) and turned into variances through the region's scale
# K = c = -2 ln(1 - p) for the concentration ellipse (22) and K = N - 1 for the spanning
# rectangle (21), so that regions of 3 or 200 robots, p = 0.5 or 0.999, fit the same maps.


def region_scale(region: str, n: int, p: float) -> float:
    """K with semi-axes (half sides) sqrt(K s_k): c = -2 ln(1 - p), (22), or N - 1, (21)."""
    return -2.0 * math.log(1.0 - p) if region == "ellipse" else float(n - 1)


def circumscribed_radius(region: str, n: int, p: float, s: tuple[float, float]) -> float:
    """Radius of the smallest disc about mu holding the region of variances s (no radius).

    The ellipse's longest semi-axis sqrt(c max s); the rectangle's half diagonal
    sqrt((N - 1)(s1 + s2)).
    """
    k = region_scale(region, n, p)
    return math.sqrt(k * max(s)) if region == "ellipse" else math.sqrt(k * (s[0] + s[1]))


def _round(x: float) -> float:
    return float(f"{x:.6g}")


@st.composite
def region_settings(draw: st.DrawFn) -> tuple[int, dict]:
    """(robots.count, the ``abstraction`` mapping): ellipse or rectangle, p in [0.5, 0.999]."""
    n = draw(st.sampled_from([3, 4, 10, 30, 100, 200]) | st.integers(3, 200))
    region = draw(st.sampled_from(["ellipse", "rectangle"]))
    p = draw(st.sampled_from([0.5, 0.9, 0.99, 0.999]) | st.floats(0.5, 0.999))
    return n, {"region": region, "probability": _round(p)}


def _shape(draw: st.DrawFn, size: float, k: float) -> tuple[float, float]:
    """Variances (s1, s2) whose larger one gives the region a circumscribed radius ~ size."""
    ratio = draw(st.sampled_from([1.0, 0.5, 0.1]) | st.floats(0.05, 1.0))
    s_big = size**2 / (2.0 * k)
    return _round(s_big), _round(s_big * ratio)


@st.composite
def starts(
    draw: st.DrawFn,
    n: int,
    abstraction: dict,
    centre: tuple[float, float],
    size: float,
    *,
    explicit: bool = False,
) -> dict:
    """The ``robots`` mapping: N robots near ``centre`` whose region has a size ~ ``size``.

    ``initial`` is ``normal`` (drawn variances and angle), ``uniform`` (a box) or explicit
    ``positions`` (normal or uniform draws of a drawn seed, written out; always so with
    ``explicit``, so that the start state is known before the planner samples it).
    """
    k = region_scale(abstraction["region"], n, abstraction["probability"])
    s1, s2 = _shape(draw, size, k)
    angle = draw(st.floats(-math.pi, math.pi))
    kind = "positions" if explicit else draw(st.sampled_from(["normal", "uniform", "positions"]))
    cx, cy = centre
    if kind == "normal":
        r = rotation(angle)
        cov = r @ np.diag([s1, s2]) @ r.T
        off = _round(cov[0, 1])
        cov = [[_round(cov[0, 0]), off], [off, _round(cov[1, 1])]]
        initial = {"normal": {"mean": [_round(cx), _round(cy)], "cov": cov}}
    elif kind == "uniform":
        # Uniform on [-w, w]: variance w^2 / 3.
        wx, wy = math.sqrt(3.0 * s1), math.sqrt(3.0 * s2)
        initial = {
            "uniform": {
                "low": [_round(cx - wx), _round(cy - wy)],
                "high": [_round(cx + wx), _round(cy + wy)],
            }
        }
    else:
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        if draw(st.booleans()):
            z = rng.standard_normal((n, 2))
        else:
            z = rng.uniform(-math.sqrt(3.0), math.sqrt(3.0), (n, 2))
        z = z * np.sqrt([s1, s2]) @ rotation(angle).T
        initial = {"positions": [[_round(cx + x), _round(cy + y)] for x, y in z]}
    radius = _round(draw(st.sampled_from([0.0, 0.1]) | st.floats(0.0, 0.05 * size)))
    robots = {"count": n, "seed": draw(st.integers(0, 1000)), "initial": initial}
    return {**robots, "radius": min(radius, body_radius_cap(robots))}


def body_radius_cap(robots: dict) -> float:
    """The largest robot radius the ``robots`` start admits, rounded down.

    Explicit positions: 0.45 of the smallest pair distance (bodies 2r apart at least).
    Sampled starts: the default spacing 2.5 r packed hexagonally into a tenth of the
    area of the start's 2-sigma ellipse, N (sqrt(3)/2) (2.5 r)^2 <= 0.1 pi 4 sqrt(s1 s2),
    so the hard-core sampler fits the robots without widening the start much.
    """
    initial = robots["initial"]
    if "positions" in initial:
        q = np.asarray(initial["positions"], dtype=float)
        d = np.sqrt(((q[:, None, :] - q[None, :, :]) ** 2).sum(-1))
        d[np.diag_indices(len(q))] = np.inf
        return math.floor(0.45 * float(d.min()) * 1e6) / 1e6
    if "normal" in initial:
        det = float(np.linalg.det(np.asarray(initial["normal"]["cov"], dtype=float)))
    else:
        lo, hi = np.asarray(initial["uniform"]["low"]), np.asarray(initial["uniform"]["high"])
        det = float(np.prod((hi - lo) ** 2 / 12.0))
    area = 0.1 * math.pi * 4.0 * math.sqrt(max(det, 0.0))
    r = math.sqrt(area / (robots["count"] * math.sqrt(3.0) / 2.0)) / 2.5
    return math.floor(r * 1e6) / 1e6


@st.composite
def goals(
    draw: st.DrawFn, n: int, abstraction: dict, centre: tuple[float, float], size: float
) -> dict:
    """The ``goal`` mapping: any subset of mu (``centre``), theta and s (size ~ ``size``)."""
    k = region_scale(abstraction["region"], n, abstraction["probability"])
    goal: dict = {}
    if draw(st.booleans()) or draw(st.booleans()):
        goal["mu"] = [_round(centre[0]), _round(centre[1])]
    if draw(st.booleans()):
        goal["theta"] = _round(draw(st.floats(-2.0 * math.pi, 2.0 * math.pi)))
    if draw(st.booleans()) or draw(st.booleans()):
        goal["s"] = list(_shape(draw, size, k))
    return goal


def _convex_polygon(draw: st.DrawFn, cx: float, cy: float, size: float) -> list:
    """A convex polygon (the hull of 3-8 drawn points) about (cx, cy), extent ~ size."""
    import shapely

    while True:
        m = draw(st.integers(3, 8))
        pts = [(cx + size * draw(_unit), cy + size * draw(_unit)) for _ in range(m)]
        hull = shapely.MultiPoint(pts).convex_hull
        if hull.geom_type == "Polygon" and hull.area > 0.05 * size**2:
            return [[_round(x), _round(y)] for x, y in hull.exterior.coords[:-1]]
        # Degenerate hull: redraw (rare; hypothesis shrinks towards the first try).


@st.composite
def obstacles_in(draw: st.DrawFn, bounds: list[float], max_count: int = 4) -> list:
    """0 to ``max_count`` obstacles inside ``bounds``: convex, boxes, or L-shaped (non-convex)."""
    xmin, ymin, xmax, ymax = bounds
    width, height = xmax - xmin, ymax - ymin
    out = []
    for _ in range(draw(st.integers(0, max_count))):
        size = draw(st.floats(0.05, 0.25)) * min(width, height)
        cx = draw(st.floats(xmin + size, xmax - size))
        cy = draw(st.floats(ymin + size, ymax - size))
        kind = draw(st.sampled_from(["convex", "box", "L"]))
        if kind == "convex":
            out.append(_convex_polygon(draw, cx, cy, size))
            continue
        w, h = size * draw(st.floats(0.2, 1.0)), size * draw(st.floats(0.2, 1.0))
        if kind == "box":
            pts = [(cx - w, cy - h), (cx + w, cy - h), (cx + w, cy + h), (cx - w, cy + h)]
        else:
            t = 0.4
            pts = [
                (cx - w, cy - h),
                (cx + w, cy - h),
                (cx + w, cy - h + t * 2 * h),
                (cx - w + t * 2 * w, cy - h + t * 2 * h),
                (cx - w + t * 2 * w, cy + h),
                (cx - w, cy + h),
            ]
        out.append([[_round(x), _round(y)] for x, y in pts])
    return out


def _horizon(draw: st.DrawFn) -> tuple[dict, dict]:
    """(time, objective): a fixed horizon of 2-40 s, or a free one with a time weight."""
    if draw(st.integers(0, 5)) == 0:
        return {"horizon": "free"}, {"energy": 1.0, "time": _round(draw(st.floats(0.1, 10.0)))}
    return {"horizon": _round(draw(st.floats(2.0, 40.0)))}, {"energy": 1.0, "time": 0.0}


@st.composite
def random_scenarios(draw: st.DrawFn) -> dict:
    """A scenario on a random map: a box with up to four obstacles and maybe a wall with a
    gap (of any width, or none), so that a route may or may not exist; a start on the left,
    a goal on the right; the corridor omitted or 'auto'.
    """
    n, abstraction = draw(region_settings())
    x0, y0 = draw(st.floats(-50.0, 50.0)), draw(st.floats(-50.0, 50.0))
    width, height = draw(st.floats(30.0, 120.0)), draw(st.floats(30.0, 120.0))
    bounds = [_round(x0), _round(y0), _round(x0 + width), _round(y0 + height)]
    # Region size from 0.5 % to 20 % of the map (log-uniform): small groups in big worlds
    # are where a goal error hidden by the NLP's scaling would show.
    size = math.exp(draw(st.floats(math.log(0.005), math.log(0.2)))) * min(width, height)
    start_c = (x0 + draw(st.floats(0.15, 0.35)) * width, y0 + draw(st.floats(0.2, 0.8)) * height)
    goal_c = (x0 + draw(st.floats(0.65, 0.85)) * width, y0 + draw(st.floats(0.2, 0.8)) * height)
    robots = draw(starts(n, abstraction, start_c, size))
    goal = draw(goals(n, abstraction, goal_c, draw(st.floats(0.5, 1.5)) * size))
    # An automatic corridor routes to goal.mu (test_fuzz has the case of a free one).
    goal["mu"] = [_round(goal_c[0]), _round(goal_c[1])]
    obstacles = draw(obstacles_in(bounds))
    if draw(st.integers(0, 2)) == 0:
        # A wall across the map between start and goal, with a gap of drawn width and
        # place (width 0: no route).
        wx = x0 + draw(st.floats(0.45, 0.55)) * width
        half = 0.01 * width
        gap = draw(st.sampled_from([0.0]) | st.floats(0.0, 3.0 * size))
        gy = y0 + draw(st.floats(0.2, 0.8)) * height
        low, high = max(gy - gap / 2.0, y0), min(gy + gap / 2.0, y0 + height)
        for ya, yb in ((y0, low), (high, y0 + height)):
            if yb - ya > 1e-3 * height:
                box = [(wx - half, ya), (wx + half, ya), (wx + half, yb), (wx - half, yb)]
                obstacles.append([[_round(x), _round(y)] for x, y in box])
    if "mu" in goal:  # validation refuses a goal centroid inside an obstacle: keep it free
        import shapely

        point = shapely.Point(goal["mu"])
        obstacles = [o for o in obstacles if not shapely.Polygon(o).intersects(point)]
    time, objective = _horizon(draw)
    world: dict = {"bounds": bounds, "obstacles": obstacles}
    if draw(st.booleans()):
        world["corridor"] = "auto"
    return {
        "name": "fuzz",
        "robots": robots,
        "abstraction": abstraction,
        "world": world,
        "goal": goal,
        "time": time,
        "objective": objective,
    }


def _circumscribed_polygon(cx: float, cy: float, radius: float, m: int, phase: float) -> list:
    """Vertices of a regular m-gon holding the disc of ``radius`` about (cx, cy)."""
    outer = radius / math.cos(math.pi / m)
    return [
        (
            cx + outer * math.cos(phase + 2 * math.pi * j / m),
            cy + outer * math.sin(phase + 2 * math.pi * j / m),
        )
        for j in range(m)
    ]


@st.composite
def feasible_scenarios(draw: st.DrawFn) -> dict:
    """A scenario known to be feasible: one convex cell holds the start and goal regions.

    The start positions are explicit, so the start state is known here. The cell is the
    convex hull of two regular octagons circumscribing discs about the start and goal
    centroids (the start's if the goal's is free) of radius 1.3 times the larger
    circumscribed radius of the two regions, plus the robot radius, plus 0.5. Both regions
    and every region in between (centroid, orientation and variances interpolated, so the
    region stays in a disc of the larger radius about a centroid on the segment) lie in
    the cell, a convex subset of free space: a plan exists for any horizon. The corridor
    is that cell (hand-made, obstacles drawn outside it) or automatic in the cell's bounding
    box with no obstacles.
    """
    import shapely

    n, abstraction = draw(region_settings())
    size = draw(st.floats(1.0, 15.0))
    robots = draw(starts(n, abstraction, (0.0, 0.0), size, explicit=True))
    robots["radius"] = min(_round(draw(st.floats(0.0, 0.1 * size))), body_radius_cap(robots))
    distance = draw(st.floats(0.0, 6.0)) * size
    direction = draw(st.floats(-math.pi, math.pi))
    goal_c = (distance * math.cos(direction), distance * math.sin(direction))
    goal = draw(goals(n, abstraction, goal_c, draw(st.floats(0.5, 1.5)) * size))
    mu_start, s_start = start_shape(robots)
    r_start = circumscribed_radius(abstraction["region"], n, abstraction["probability"], s_start)
    s_goal = tuple(goal.get("s", s_start))
    r_goal = circumscribed_radius(abstraction["region"], n, abstraction["probability"], s_goal)
    centre_goal = tuple(goal.get("mu", mu_start))
    # Bodies: the affine map from the start to the goal covariance compresses some pair
    # to at least sqrt(min s_goal / max s_start) of its distance ([BK04] Remark 6); keep
    # 2 r below half of that times d0, so that a plan keeping the bodies apart exists.
    squeeze = math.sqrt(min(*s_goal, *s_start) / max(s_start))
    robots["radius"] = math.floor(robots["radius"] * min(1.0, 0.5 * squeeze) * 1e6) / 1e6
    r = robots["radius"]
    big = 1.3 * max(r_start, r_goal) + r + 0.5
    polys = [
        _circumscribed_polygon(*mu_start, big, 8, 0.1),
        _circumscribed_polygon(*centre_goal, big, 8, 0.1),
    ]
    cell = shapely.MultiPoint([p for poly in polys for p in poly]).convex_hull
    cell_vertices = [[_round(x), _round(y)] for x, y in cell.exterior.coords[:-1]]
    cell = shapely.Polygon(cell_vertices)
    time, objective = _horizon(draw)
    if draw(st.booleans()):
        xmin, ymin, xmax, ymax = cell.bounds
        world = {"bounds": [_round(xmin), _round(ymin), _round(xmax), _round(ymax)]}
        if draw(st.booleans()):
            world["corridor"] = "auto"
        # An automatic corridor routes to goal.mu (test_fuzz has the case of a free one).
        goal["mu"] = [_round(centre_goal[0]), _round(centre_goal[1])]
    else:
        pad = draw(st.floats(0.3, 1.0)) * big
        xmin, ymin, xmax, ymax = cell.bounds
        bounds = [_round(xmin - pad), _round(ymin - pad), _round(xmax + pad), _round(ymax + pad)]
        obstacles = [
            o for o in draw(obstacles_in(bounds)) if not shapely.Polygon(o).intersects(cell)
        ]
        world = {"bounds": bounds, "obstacles": obstacles, "corridor": [cell_vertices]}
    return {
        "name": "fuzz-feasible",
        "robots": robots,
        "abstraction": abstraction,
        "world": world,
        "goal": goal,
        "time": time,
        "objective": objective,
    }


def start_shape(robots: dict) -> tuple[tuple[float, float], tuple[float, float]]:
    """(mu, (s1, s2)) with s1 >= s2 of explicit start ``positions``: (15) and (19) by numpy."""
    q = np.asarray(robots["initial"]["positions"], dtype=float)
    d = q - q.mean(axis=0)
    lam = np.linalg.eigvalsh(d.T @ d / (len(q) - 1))
    mu = q.mean(axis=0)
    return (float(mu[0]), float(mu[1])), (float(lam[1]), float(lam[0]))
