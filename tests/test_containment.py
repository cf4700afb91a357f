"""planner.containment and controller.Region.support against shapely, on drawn cases.

The exact condition "region in the half-plane n . x <= b" is "support h(n) <= b" for
the spanning rectangle (21) and the concentration ellipse (22) of [BK04], grown by r.
shapely has no exact ellipse, so each drawn region is sandwiched between an inscribed
polygon (vertices on the ellipse, inscribed buffer) and a circumscribed one
(controller.Region.polygon): inside-by-formula must imply the inscribed polygon is
inside, outside-by-formula must imply the circumscribed polygon crosses.
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from controller import Region, concentration_constant
from planner.containment import (
    CORNER_SIGNS,
    constraints_per_halfplane,
    halfplane_margins,
    symbolic_margins,
)

#: Vertices of the ellipse polygons and segments per quarter circle of the buffers.
RESOLUTION = 64
QUAD_SEGS = 16


@st.composite
def cases(draw):
    """A region (kind, pose, half-axes, radius, kappa) and a half-plane (unit n, b)."""
    kind = draw(st.sampled_from(["ellipse", "rectangle"]))
    if kind == "ellipse":
        kappa = concentration_constant(draw(st.floats(0.05, 0.999)))
    else:
        kappa = float(draw(st.integers(2, 10**6)) - 1)
    mu = np.array([draw(st.floats(-50.0, 50.0)), draw(st.floats(-50.0, 50.0))])
    theta = draw(st.floats(-4.0 * math.pi, 4.0 * math.pi))
    h1, h2 = draw(st.floats(0.05, 10.0)), draw(st.floats(0.05, 10.0))
    if draw(st.booleans()):
        h2 = h1  # s1 = s2 exactly: a circle or a square
    radius = draw(st.sampled_from([0.0, draw(st.floats(0.0, 3.0))]))
    phi = draw(st.floats(-math.pi, math.pi))
    n = np.array([math.cos(phi), math.sin(phi)])
    b = float(n @ mu) + draw(st.floats(-15.0, 25.0))
    a = np.array([mu[0], mu[1], theta, h1**2 / kappa, h2**2 / kappa])
    return kind, kappa, a, (h1, h2), radius, n, b


def _halfplane_complement(n, b, far=1e4):
    """The open side n . x > b as a large polygon."""
    t = np.array([-n[1], n[0]])
    foot = b * n
    return shapely.Polygon(
        [foot + far * t, foot - far * t, foot - far * t + far * n, foot + far * t + far * n]
    )


def _inscribed(kind, a, half, radius):
    """A polygon inside the exact region grown by r: vertices on it, an inscribed buffer."""
    h1, h2 = half
    if kind == "rectangle":
        local = np.array([[h1, h2], [-h1, h2], [-h1, -h2], [h1, -h2]])
    else:
        t = np.linspace(0.0, 2.0 * np.pi, RESOLUTION, endpoint=False)
        local = np.column_stack([h1 * np.cos(t), h2 * np.sin(t)])
    c, s = math.cos(a[2]), math.sin(a[2])
    poly = shapely.Polygon(local @ np.array([[c, s], [-s, c]]) + a[:2])
    # GEOS turns a buffer below the rounding of the coordinates into nonsense.
    return poly.buffer(radius, quad_segs=QUAD_SEGS) if _real(radius, a, half) else poly


def _real(radius, a, half):
    """Whether the radius is above the rounding of the coordinates (else treat as 0)."""
    return radius > 1e-12 * max(1.0, abs(a[0]), abs(a[1]), *half)


def _formula_margin(kind, kappa, a, radius, n, b):
    out = halfplane_margins(a, n[None, :], np.array([b]), kind=kind, kappa=kappa, radius=radius)
    return float(out[0]) if kind == "ellipse" else float(np.min(out[0]))


def _tolerance(half, radius):
    """Distance between the inscribed and circumscribed polygons, plus rounding."""
    ellipse_gap = max(half) * (
        1.0 / math.cos(math.pi / RESOLUTION) - math.cos(math.pi / RESOLUTION)
    )
    disc_gap = radius * (
        1.0 / math.cos(math.pi / (4 * QUAD_SEGS)) - math.cos(math.pi / (4 * QUAD_SEGS))
    )
    return ellipse_gap + disc_gap + 1e-9 * (1.0 + max(half) + radius + 100.0)


@given(cases())
def test_containment_formula_agrees_with_shapely(case):
    kind, kappa, a, half, radius, n, b = case
    margin = _formula_margin(kind, kappa, a, radius, n, b)
    region = Region(kind, (a[0], a[1]), a[2], half, radius)
    inner = _inscribed(kind, a, half, radius)
    outer = region.polygon(RESOLUTION)
    outside = _halfplane_complement(n, b)
    # The support of each polygon in direction n, by shapely's vertices.
    h_inner = float(np.max(shapely.get_coordinates(inner) @ n))
    h_outer = float(np.max(shapely.get_coordinates(outer) @ n))
    h_formula = b - margin
    tol = _tolerance(half, radius)
    assert h_inner <= h_formula + 1e-9 * (1.0 + abs(b))
    assert h_formula <= h_outer + 1e-9 * (1.0 + abs(b))
    assert h_outer - h_inner <= tol
    if margin > 1e-9 * (1.0 + abs(b)):
        assert not inner.intersects(outside)
    if margin < -1e-9 * (1.0 + abs(b)):
        assert outer.intersects(outside)


@given(cases())
def test_region_support_agrees_with_shapely(case):
    kind, _, a, half, radius, n, b = case
    region = Region(kind, (a[0], a[1]), a[2], half, radius)
    h = float(region.support(n[None, :])[0])
    inner = _inscribed(kind, a, half, radius)
    outer = region.polygon(RESOLUTION)
    h_inner = float(np.max(shapely.get_coordinates(inner) @ n))
    h_outer = float(np.max(shapely.get_coordinates(outer) @ n))
    scale = 1e-9 * (1.0 + abs(h))
    assert h_inner <= h + scale
    assert h <= h_outer + scale
    assert h_outer - h_inner <= _tolerance(half, radius)
    if h < b - scale:
        assert not inner.intersects(_halfplane_complement(n, b))
    if h > b + scale:
        assert outer.intersects(_halfplane_complement(n, b))


@given(cases())
def test_formula_equals_region_support(case):
    kind, kappa, a, half, radius, n, b = case
    region = Region(kind, (a[0], a[1]), a[2], half, radius)
    expected = b - float(region.support(n[None, :])[0])
    margin = _formula_margin(kind, kappa, a, radius, n, b)
    assert margin == pytest.approx(expected, abs=1e-9 * (1.0 + abs(b) + max(half)))


@given(cases())
def test_rectangle_corners_and_buffer(case):
    kind, kappa, a, half, radius, n, b = case
    if kind != "rectangle":
        a = a.copy()
        kappa = 9.0
        a[3], a[4] = half[0] ** 2 / kappa, half[1] ** 2 / kappa
    corners = halfplane_margins(
        a, n[None, :], np.array([b]), kind="rectangle", kappa=kappa, radius=radius
    )[0]
    assert corners.shape == (4,)
    # Each corner margin is b - n . (corner) - r, the corner mu + R [s1 h1, s2 h2] of (21).
    c, s = math.cos(a[2]), math.sin(a[2])
    rot = np.array([[c, -s], [s, c]])
    for k, (g1, g2) in enumerate(CORNER_SIGNS):
        corner = a[:2] + rot @ np.array([g1 * half[0], g2 * half[1]])
        assert corners[k] == pytest.approx(b - n @ corner - radius, abs=1e-9 * (1 + abs(b)))
    # The minimum over the corners against box.buffer(r), up to the buffer's error.
    box = shapely.Polygon(
        [a[:2] + rot @ np.array([g1 * half[0], g2 * half[1]]) for g1, g2 in CORNER_SIGNS]
    )
    grown = box.buffer(radius, quad_segs=QUAD_SEGS) if _real(radius, a, half) else box
    h_buffer = float(np.max(shapely.get_coordinates(grown) @ n))
    error = radius * (1.0 - math.cos(math.pi / (4 * QUAD_SEGS))) + 1e-9 * (1 + abs(b))
    assert h_buffer - error <= b - corners.min() <= h_buffer + error


@given(cases(), st.integers(1, 5), st.randoms(use_true_random=False))
def test_symbolic_equals_numeric(case, k, rnd):
    kind, kappa, a, _, radius, n, b = case
    angles = np.array([rnd.uniform(-math.pi, math.pi) for _ in range(k)])
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    normals[0] = n
    offsets = normals @ a[:2] + np.array([rnd.uniform(-5.0, 5.0) for _ in range(k)])
    offsets[0] = b
    inflation = rnd.choice([0.0, 2e-3])
    for backend in (casadi.SX, casadi.MX):
        x = backend.sym("a", 5)
        N = backend.sym("n", k, 2)
        B = backend.sym("b", k)
        f = casadi.Function(
            "margins",
            [x, N, B],
            [symbolic_margins(x, N, B, kind=kind, kappa=kappa, radius=radius, inflation=inflation)],
        )
        symbolic = np.asarray(f(a, normals, offsets)).ravel()
        numeric = halfplane_margins(
            a, normals, offsets, kind=kind, kappa=kappa, radius=radius, inflation=inflation
        )
        assert symbolic.shape == (k * constraints_per_halfplane(kind),)
        # Rectangle rows are corner-major: corner 0 for all k half-planes, then corner 1, ...
        expected = numeric if kind == "ellipse" else numeric.T.ravel()
        np.testing.assert_allclose(symbolic, expected, rtol=1e-12, atol=1e-10)


def test_batched_states_equal_single_states():
    rng = np.random.default_rng(3)
    states = np.column_stack(
        [rng.normal(size=(6, 2)), rng.uniform(-3, 3, 6), rng.uniform(0.1, 2, (6, 2))]
    )
    normals = np.array([[1.0, 0.0], [0.0, 1.0], [-0.6, 0.8]])
    offsets = np.array([2.0, 3.0, 1.0])
    for kind in ("ellipse", "rectangle"):
        batch = halfplane_margins(states, normals, offsets, kind=kind, kappa=4.0, radius=0.2)
        for i, a in enumerate(states):
            single = halfplane_margins(a, normals, offsets, kind=kind, kappa=4.0, radius=0.2)
            np.testing.assert_allclose(batch[i], single, rtol=0, atol=0)


def test_malformed_inputs_are_named():
    with pytest.raises(ValueError, match=r"a: expected abstract states of shape \(5,\)"):
        halfplane_margins(np.zeros(4), np.ones((1, 2)), np.ones(1), kind="ellipse", kappa=1.0)
    with pytest.raises(ValueError, match=r"normals, offsets: expected shapes \(k, 2\) and \(k,\)"):
        halfplane_margins(np.ones(5), np.ones((2, 2)), np.ones(3), kind="ellipse", kappa=1.0)
    with pytest.raises(ValueError, match="region: expected 'rectangle' or 'ellipse', got 'disc'"):
        constraints_per_halfplane("disc")
