"""The group regions of [BK04] Section IV-A: spanning rectangle (21), concentration ellipse (22).

Regression values from [BK04] Section IV-A3: c(0.99) = 9.2103, the area ratio
(N - 1)/c = 10.7488 at N = 100, and "the spanning rectangle becomes larger for N >= 11".
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
import shapely
from conftest import states
from hypothesis import given
from hypothesis import strategies as st

from controller import (
    Region,
    concentration_constant,
    ellipse_semi_axes,
    rectangle_half_sides,
    region_geometry,
    region_of,
)


def test_concentration_constant_099():
    """[BK04] Section IV-A3: c = -2 ln(1 - p) = 9.2103 for p = 0.99 (22)."""
    assert concentration_constant(0.99) == pytest.approx(9.2103, abs=1e-4)


def test_area_ratio_at_100_robots():
    """[BK04] Section IV-A3: (N - 1)/c = 10.7488 for N = 100, p = 0.99."""
    a = np.array([0.0, 0.0, 0.4, 2.0, 0.5])
    rect = region_of(a, "rectangle", n=100)
    ellipse = region_of(a, "ellipse", p=0.99)
    box_area = 4.0 * ellipse.half_axes[0] * ellipse.half_axes[1]  # rectangle around the ellipse
    ratio = rect.polygon().area / box_area
    assert ratio == pytest.approx(10.7488, abs=1e-4)
    assert 99 / concentration_constant(0.99) == pytest.approx(10.7488, abs=1e-4)


def test_rectangle_larger_from_11_robots():
    """[BK04] Section IV-A3: the spanning rectangle exceeds the ellipse's box from N = 11 on."""
    for n in range(2, 200):
        h = rectangle_half_sides(1.0, 0.3, n)
        e = ellipse_semi_axes(1.0, 0.3, 0.99)
        assert (h[0] * h[1] > e[0] * e[1]) == (n >= 11), n


def test_paper_gathering_shapes():
    """[BK04] Section VII-A: s^d = (10.8574, 0.3518) gives semi-axes 10, 1.8 (p = 0.99);
    s^d = (11.1111, 0.36) with N = 10 gives rectangle sides 20 and 3.6."""
    assert ellipse_semi_axes(10.8574, 0.3518, 0.99) == pytest.approx((10.0, 1.8), abs=1e-3)
    h = rectangle_half_sides(11.1111, 0.36, 10)
    assert (2 * h[0], 2 * h[1]) == pytest.approx((20.0, 3.6), abs=1e-3)


@pytest.mark.parametrize("p", [0.0, 1.0, -0.5, 2.0])
def test_concentration_constant_rejects_bad_probability(p):
    """(22) needs 0 < p < 1; the message names the value."""
    with pytest.raises(ValueError, match=rf"probability: expected 0 < p < 1, got {p!r}"):
        concentration_constant(p)


def _exact_inner_polygon(region: Region, resolution: int = 720) -> shapely.Polygon:
    """An inscribed polygon of the exact region (vertices on its boundary): inside it."""
    h1, h2 = region.half_axes
    t = np.linspace(0.0, 2.0 * np.pi, resolution, endpoint=False)
    if region.kind == "ellipse":
        local = np.column_stack([h1 * np.cos(t), h2 * np.sin(t)])
    else:
        local = np.array([[h1, h2], [-h1, h2], [-h1, -h2], [h1, -h2]])
    return shapely.Polygon(local @ region.axes.T + np.asarray(region.center))


@given(
    states(max_offset=50.0),
    st.sampled_from(["rectangle", "ellipse"]),
    st.integers(0, 2**32 - 1),
)
def test_contains_agrees_with_shapely(a, kind, seed):
    """Region.contains agrees with shapely: inside an inscribed polygon -> True, outside the
    circumscribed polygon() -> False; only a thin boundary band is left undecided."""
    region = region_of(a, kind, n=10, p=0.99)
    inner = _exact_inner_polygon(region)
    outer = region.polygon(resolution=256)
    rng = np.random.default_rng(seed)
    reach = 1.5 * max(region.half_axes)
    points = np.asarray(region.center) + rng.uniform(-reach, reach, size=(500, 2))
    inside = region.contains(points)
    in_inner = shapely.contains_xy(inner, points[:, 0], points[:, 1])
    out_outer = ~shapely.covers(outer, shapely.points(points))
    assert np.all(inside[in_inner])
    assert not np.any(inside[out_outer])
    if kind == "rectangle":  # polygon() is exact: agreement everywhere off the boundary
        exact = shapely.contains_xy(outer, points[:, 0], points[:, 1])
        far = shapely.distance(outer.boundary, shapely.points(points)) > 1e-9 * (1 + outer.length)
        assert np.array_equal(inside[far], exact[far])


@given(
    states(max_offset=50.0),
    st.sampled_from(["rectangle", "ellipse"]),
    st.floats(0.0, 2.0),
)
def test_polygon_is_a_close_outer_approximation(a, kind, radius):
    """polygon() covers the exact region grown by r and is close to it.

    Exact boundary points x(t) + r n(t) (n the outward unit normal) lie in the polygon;
    its area exceeds the exact area (Steiner: A + r P + pi r^2) by under 1 %.
    """
    region = region_of(a, kind, n=10, p=0.99, radius=radius)
    poly = region.polygon()
    h1, h2 = region.half_axes
    t = np.linspace(0.0, 2.0 * np.pi, 2000, endpoint=False)
    if kind == "ellipse":
        local = np.column_stack([h1 * np.cos(t), h2 * np.sin(t)])
        normal = np.column_stack([h2 * np.cos(t), h1 * np.sin(t)])
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        speed = np.hypot(h1 * np.sin(t), h2 * np.cos(t))
        perimeter = float(speed.mean() * 2.0 * np.pi)
        core_area = math.pi * h1 * h2
    else:
        # the corners grown by r: quarter circles around each vertex
        corner = np.column_stack([np.sign(np.cos(t)) * h1, np.sign(np.sin(t)) * h2])
        local, normal = corner, np.column_stack([np.cos(t), np.sin(t)])
        perimeter = 4.0 * (h1 + h2)
        core_area = 4.0 * h1 * h2
    boundary = (local + radius * normal) @ region.axes.T + np.asarray(region.center)
    scale = max(h1, h2) + radius
    grown = poly.buffer(1e-9 * scale)
    assert np.all(shapely.covers(grown, shapely.points(boundary)))
    exact_area = core_area + radius * perimeter + math.pi * radius**2
    assert exact_area <= poly.area * (1.0 + 1e-9)
    assert poly.area <= exact_area * 1.01


@given(states(max_offset=50.0), st.sampled_from(["rectangle", "ellipse"]), st.floats(0.0, 2.0))
def test_support_matches_polygon(a, kind, radius):
    """Region.support(n) equals the exact support; the outer polygon exceeds it only slightly."""
    region = region_of(a, kind, n=10, p=0.99, radius=radius)
    poly = np.asarray(region.polygon(resolution=256).exterior.coords)
    angles = np.linspace(0, 2 * np.pi, 37)
    n = np.column_stack([np.cos(angles), np.sin(angles)])
    exact = region.support(n)
    from_poly = (n @ poly.T).max(axis=1)
    scale = max(region.half_axes) + radius
    assert np.all(from_poly >= exact - 1e-9 * scale)
    assert np.all(from_poly <= exact + 2e-3 * scale)


def test_region_validation_messages():
    """Malformed regions name the problem."""
    with pytest.raises(ValueError, match=r"region: expected 'rectangle' or 'ellipse', got 'disc'"):
        region_of(np.array([0, 0, 0, 1.0, 1.0]), "disc", n=3)
    with pytest.raises(ValueError, match=r"spanning rectangle needs the robot count"):
        region_of(np.array([0, 0, 0, 1.0, 1.0]), "rectangle")
    with pytest.raises(ValueError, match=r"concentration ellipse needs the probability"):
        region_of(np.array([0, 0, 0, 1.0, 1.0]), "ellipse")
    with pytest.raises(ValueError, match=r"half-axes and radius must be >= 0"):
        Region("ellipse", (0.0, 0.0), 0.0, (1.0, 1.0), radius=-1.0)


@pytest.mark.parametrize("kind", ["rectangle", "ellipse"])
@pytest.mark.parametrize("backend", [casadi.SX, casadi.MX])
def test_region_geometry_symbolic_equals_numeric(kind, backend):
    """One formula, two evaluations: controller.region_geometry as a casadi.Function and in
    numpy agree on 200 random states and half-planes (the support of [BK04] (21), (22),
    its margins with radius and inflation, the half-axes and the map to world coordinates).
    """
    rng = np.random.default_rng(11)
    m = 200
    mu_x, mu_y = rng.uniform(-50.0, 50.0, (2, m))
    theta = rng.uniform(-4.0 * math.pi, 4.0 * math.pi, m)
    s1, s2 = 10.0 ** rng.uniform(-2.0, 3.0, (2, m))
    angle = rng.uniform(-math.pi, math.pi, m)
    length = rng.uniform(0.5, 2.0, m)  # any normal length is valid
    nx, ny = length * np.cos(angle), length * np.sin(angle)
    b = rng.uniform(-60.0, 60.0, m)
    x, y = rng.uniform(-5.0, 5.0, (2, m))
    kappa = 9.0 if kind == "rectangle" else concentration_constant(0.95)
    radius, inflation = 0.7, 2e-3
    sym = [backend.sym(name) for name in ("mu_x", "mu_y", "theta", "s1", "s2", "nx", "ny", "b")]
    px, py = backend.sym("x"), backend.sym("y")
    margins = region_geometry.support_margins(
        *sym, kind=kind, kappa=kappa, radius=radius, inflation=inflation, xp=casadi
    )
    h = region_geometry.support(*sym[:7], kind=kind, kappa=kappa, radius=radius, xp=casadi)
    half = region_geometry.half_axes(sym[3], sym[4], kappa, xp=casadi)
    world = region_geometry.to_world(sym[0], sym[1], sym[2], px, py, xp=casadi)
    f = casadi.Function("geometry", [*sym, px, py], [*margins, h, *half, *world]).map(m)
    symbolic = [np.asarray(out).ravel() for out in f(mu_x, mu_y, theta, s1, s2, nx, ny, b, x, y)]
    args = (mu_x, mu_y, theta, s1, s2, nx, ny)
    numeric = [
        *region_geometry.support_margins(
            *args, b, kind=kind, kappa=kappa, radius=radius, inflation=inflation
        ),
        region_geometry.support(*args, kind=kind, kappa=kappa, radius=radius),
        *region_geometry.half_axes(s1, s2, kappa),
        *region_geometry.to_world(mu_x, mu_y, theta, x, y),
    ]
    assert len(symbolic) == len(numeric) == (1 if kind == "ellipse" else 4) + 5
    for got, want in zip(symbolic, numeric, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
    # The support is the largest term, and for unit normals it is what Region.support says.
    terms = region_geometry.support_margins(*args, 0.0, kind=kind, kappa=kappa, radius=radius)
    np.testing.assert_array_equal(numeric[-5], -np.minimum.reduce(terms))
    i = 7
    half_axes = (float(numeric[-4][i]), float(numeric[-3][i]))
    region = Region(kind, (mu_x[i], mu_y[i]), theta[i], half_axes, radius)
    unit = np.array([[nx[i], ny[i]]]) / length[i]
    assert region.support(unit)[0] == pytest.approx(numeric[-5][i] / length[i], rel=1e-13)


def test_half_axes_of_21_and_22():
    """(21): h_k = sqrt((N - 1) s_k); (22): sqrt(c s_k), the same function for math and numpy."""
    assert region_geometry.region_scale("rectangle", n=10) == 9.0
    assert region_geometry.region_scale("ellipse", p=0.99) == concentration_constant(0.99)
    assert rectangle_half_sides(4.0, 1.0, 10) == (6.0, 3.0)
    h = region_geometry.half_axes(np.array([4.0]), np.array([1.0]), 9.0)
    assert (float(h[0][0]), float(h[1][0])) == (6.0, 3.0)
    with pytest.raises(ValueError, match=r"robot count: expected N >= 2, got 1"):
        region_geometry.region_scale("rectangle", n=1)
