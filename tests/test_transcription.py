"""The collocation transcription: coefficients, analytic answers, goal symmetry, N-invariance.

Every plan produced here is also checked by shapely independently of the NLP
(``planner.verify`` inside ``plan``, and :func:`_regions_in_free_space` below).
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from controller import region_of
from planner.collocation import collocation
from planner.nlp_layout import Layout
from planner.options import PlannerOptions
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.solve import plan
from planner.transcription import Structure, get_transcription, goal_kind

BOX = (-10.0, -10.0, 60.0, 10.0)


def _free_problem(start, goal, *, n=10, horizon=5.0, region="ellipse", bounds=BOX):
    return PlanningProblem(
        start=np.asarray(start, dtype=float),
        goal=goal,
        region=region,
        n_robots=n,
        probability=0.99,
        radius=0.1,
        cells=(Cell(shapely.box(*bounds), "free"),),
        bounds=bounds,
        horizon=horizon,
    )


def _regions_in_free_space(result, per_interval=6):
    """Independent shapely check of sampled regions (grown by r) against free space."""
    problem = result.problem
    free = problem.free_space
    times = result.sample_times(per_interval)
    a, _ = result.sample(times)
    for state in a:
        region = region_of(
            state, problem.region, n=problem.n_robots, p=problem.probability, radius=problem.radius
        )
        assert free.buffer(1e-9).contains(region.polygon()), f"region leaves free space: {state}"


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
@pytest.mark.parametrize("degree", [3, 4, 5])
@given(data=st.data())
def test_collocation_coefficients_are_exact_on_polynomials(scheme, degree, data):
    coeffs = np.array(
        data.draw(st.lists(st.floats(-5, 5), min_size=degree + 1, max_size=degree + 1))
    )
    colloc = collocation(degree, scheme)
    poly = np.polynomial.Polynomial(coeffs)
    values = poly(colloc.tau)
    # C differentiates every polynomial of degree <= d exactly at the collocation points.
    np.testing.assert_allclose(values @ colloc.C, poly.deriv()(colloc.tau[1:]), atol=1e-9)
    # D evaluates it at tau = 1 (continuity to the next interval).
    assert values @ colloc.D == pytest.approx(poly(1.0), abs=1e-9)
    # B integrates it exactly over [0, 1] from the collocation points.
    integral = poly.integ()(1.0) - poly.integ()(0.0)
    assert colloc.B @ poly(colloc.tau[1:]) == pytest.approx(integral, abs=1e-9)


def test_collocation_points_come_from_casadi():
    colloc = collocation(3, "radau")
    # Radau IIA of degree 3: (4 - sqrt 6)/10, (4 + sqrt 6)/10, 1.
    np.testing.assert_allclose(
        colloc.tau, [0.0, (4 - math.sqrt(6)) / 10, (4 + math.sqrt(6)) / 10, 1.0], atol=1e-12
    )
    np.testing.assert_allclose(colloc.D, [0, 0, 0, 1], atol=1e-12)
    assert colloc.B.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="scheme: expected 'radau' or 'legendre', got 'gauss'"):
        collocation(3, "gauss")


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_free_translation_is_a_straight_line_at_the_cauchy_schwarz_bound(scheme):
    start = np.array([0.0, -2.0, 0.4, 4.0, 1.0])
    goal = GoalSpec(mu=(40.0, 3.0), theta=0.4, s=(4.0, 1.0))
    result = plan(_free_problem(start, goal), PlannerOptions(scheme=scheme))
    assert result.success, result.diagnosis
    _regions_in_free_space(result)
    times = np.linspace(0.0, result.duration, 201)
    a, _ = result.sample(times)
    delta = np.array([40.0, 5.0])
    # The centroid stays on the segment from start to goal.
    rel = a[:, :2] - start[:2]
    cross = rel[:, 0] * delta[1] - rel[:, 1] * delta[0]
    assert np.max(np.abs(cross)) / np.linalg.norm(delta) < 1e-4
    # Decoupling of (37), (38): the shape does not move while the group translates.
    np.testing.assert_allclose(a[:, 2:], np.tile(start[2:], (times.size, 1)), atol=1e-4)
    # Energy: never below N ||Delta mu||^2 / T (Cauchy-Schwarz), within a few % of it.
    bound = 10 * float(delta @ delta) / 5.0
    assert result.cost["kinetic_energy"] >= bound * (1 - 1e-9)
    assert result.cost["kinetic_energy"] <= 1.03 * bound
    assert result.cost["kinetic_energy_theta"] == pytest.approx(0.0, abs=1e-6 * bound)
    assert result.cost["regularization"] > 0.0
    assert result.cost["total"] == pytest.approx(
        result.cost["energy"] + result.cost["regularization"]
    )


def test_goal_described_by_the_symmetry_gives_the_same_plan_cost():
    start = np.array([0.0, 0.0, 0.0, 4.0, 1.0])
    theta_d, s_d = 0.6, (3.0, 1.5)
    base = plan(_free_problem(start, GoalSpec(mu=(30.0, 2.0), theta=theta_d, s=s_d)))
    swapped = plan(
        _free_problem(start, GoalSpec(mu=(30.0, 2.0), theta=theta_d + math.pi / 2, s=s_d[::-1]))
    )
    turned = plan(_free_problem(start, GoalSpec(mu=(30.0, 2.0), theta=theta_d + math.pi, s=s_d)))
    assert base.success and swapped.success and turned.success
    assert swapped.cost["total"] == pytest.approx(base.cost["total"], rel=1e-5)
    assert turned.cost["total"] == pytest.approx(base.cost["total"], rel=1e-5)
    # The final covariance (19) is the goal's.
    a_end, _ = base.sample(base.duration)
    R = np.array(
        [[math.cos(a_end[2]), -math.sin(a_end[2])], [math.sin(a_end[2]), math.cos(a_end[2])]]
    )
    Rd = np.array([[math.cos(theta_d), -math.sin(theta_d)], [math.sin(theta_d), math.cos(theta_d)]])
    np.testing.assert_allclose(R @ np.diag(a_end[3:]) @ R.T, Rd @ np.diag(s_d) @ Rd.T, atol=1e-6)


def test_circle_goal_leaves_theta_free():
    start = np.array([0.0, 0.0, 0.3, 4.0, 1.0])
    goal = GoalSpec(mu=(20.0, 0.0), theta=1.0, s=(2.0, 2.0))
    assert goal_kind(goal) == (True, "circle")
    result = plan(_free_problem(start, goal))
    assert result.success, result.diagnosis
    a_end, _ = result.sample(result.duration)
    np.testing.assert_allclose(a_end[3:], [2.0, 2.0], atol=1e-7)
    # No rotation is paid for: theta never leaves its start value by more than noise.
    a, _ = result.sample(np.linspace(0, result.duration, 50))
    assert np.max(np.abs(a[:, 2] - 0.3)) < 1e-3


def test_theta_only_goal_puts_the_major_axis_along_theta():
    start = np.array([0.0, 0.0, 0.0, 4.0, 1.0])
    goal = GoalSpec(mu=(10.0, 0.0), theta=math.pi / 2)
    assert goal_kind(goal) == (True, "orientation")
    result = plan(_free_problem(start, goal))
    assert result.success, result.diagnosis
    a_end, _ = result.sample(result.duration)
    theta, s1, s2 = a_end[2:]
    # Invariantly: an axis lies along theta_d, and the variance of (19) along theta_d is
    # at least the variance across it (the major axis, or a circle -- here the optimum
    # ends almost round, s1 ~ s2, so which of s1, s2 is larger is rounding).
    assert math.sin(2 * (theta - math.pi / 2)) == pytest.approx(0.0, abs=1e-6)
    c2, s2_ = math.cos(theta - math.pi / 2) ** 2, math.sin(theta - math.pi / 2) ** 2
    along, across = s1 * c2 + s2 * s2_, s1 * s2_ + s2 * c2
    assert along >= across - 1e-5 * (s1 + s2)  # IPOPT feasibility tolerance


def test_variances_only_goal_meets_the_set():
    start = np.array([0.0, 0.0, 0.2, 4.0, 1.0])
    goal = GoalSpec(mu=(10.0, 0.0), s=(1.0, 3.0))
    assert goal_kind(goal) == (True, "variances")
    result = plan(_free_problem(start, goal))
    assert result.success, result.diagnosis
    a_end, _ = result.sample(result.duration)
    assert sorted(a_end[3:]) == pytest.approx([1.0, 3.0], abs=1e-6)


def test_n_is_only_a_weight_for_the_ellipse():
    # A tunnel: the ellipse (whose size does not depend on N) must squeeze in.
    bounds = (0.0, 0.0, 60.0, 30.0)
    cells = (
        Cell(shapely.box(0, 0, 20, 30), "room"),
        Cell(shapely.box(10, 12, 60, 18), "tunnel"),
    )
    results = []
    for n in (10, 10**6):
        problem = PlanningProblem(
            start=np.array([6.0, 15.0, 0.3, 3.0, 2.0]),
            goal=GoalSpec(mu=(50.0, 15.0), theta=0.0, s=(3.0, 0.5)),
            region="ellipse",
            n_robots=n,
            probability=0.99,
            radius=0.0,
            cells=cells,
            bounds=bounds,
            horizon=10.0,
        )
        result = plan(problem)
        assert result.success, result.diagnosis
        _regions_in_free_space(result)
        results.append(result)
    times = np.linspace(0.0, 10.0, 101)
    a10, _ = results[0].sample(times)
    a6, _ = results[1].sample(times)
    # Only the weight (N - 1)/N of the shape energy differs (0.9 against 1 - 1e-6).
    assert np.max(np.abs(a10[:, :2] - a6[:, :2])) < 0.5
    assert np.max(np.abs(a10[:, 2:] - a6[:, 2:])) < 0.05 * 3.0
    ratio = results[1].cost["kinetic_energy"] / results[0].cost["kinetic_energy"]
    assert 0.9e5 < ratio < 1.1e5


@pytest.mark.parametrize(
    ("name", "scheme"),
    [
        ("tunnel-angled", "radau"),  # ellipse, density limit, covariance goal
        ("paper-tunnel-rectangle", "legendre"),  # rectangle, density limit, circle goal
        ("l-corridor", "legendre"),  # no density limit
        ("goal-circle", "radau"),
        # bodies, the speed and acceleration limits in the NLP, the continuous rate
        pytest.param("paper-tunnel-bodies+acceleration", "radau", marks=pytest.mark.slow),
    ],
)
def test_block_hessian_equals_the_hessian_casadi_derives(name: str, scheme: str):
    # The Hessian of the Lagrangian handed to IPOPT is assembled from per-interval and
    # per-node pieces; it must equal the one nlpsol derives from the whole NLP, at a
    # solution with drawn multipliers and parameters.
    import dataclasses

    import casadi

    from planner import transcription
    from planner.scenario import load_scenario

    base, _, limit = name.partition("+")
    scenario = load_scenario(base)
    options = dataclasses.replace(
        scenario.planner, scheme=scheme, max_refinements=0, max_mesh_refinements=0
    )
    if limit:
        data = scenario.model_dump()
        data["robots"]["max_acceleration"] = 1000.0
        data["simulation"].pop("max_speed")  # the copy of robots.max_speed, not the alias
        scenario = type(scenario).model_validate(data)
        options = dataclasses.replace(
            options, speed_constraint="nlp", acceleration_constraint="nlp"
        )
    transcription.clear_cache()
    result = plan(scenario, options)
    assert result.has_trajectory
    (tr,) = transcription._CACHE.values()  # the one structure built (no refinement)
    reference = casadi.nlpsol(
        "reference", "ipopt", tr.nlp, {"expand": True, "print_time": False}
    ).get_function("nlp_hess_l")
    rng = np.random.default_rng(7)
    z = result.warm["z"]
    p = np.abs(rng.normal(size=tr.n_p))
    lam_g = rng.normal(size=tr.n_g)
    expected = reference(z, p, 0.7, lam_g).full()
    got = tr.hess_lag(z, p, 0.7, lam_g).full()
    assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
    transcription.clear_cache()


def test_layout_names_the_blocks_of_a_vector():
    """Layout: consecutive named blocks, column-major like casadi.reshape, round trip exact."""
    layout = Layout.of(("durations", 2), ("states", (3, 4)), ("radius", 1))
    assert layout.size == 15
    assert layout.names == ("durations", "states", "radius")
    assert layout.slice("states") == slice(2, 14)
    states = np.arange(12.0).reshape(3, 4)
    z = layout.pack(durations=[7.0, 8.0], states=states, radius=0.5)
    np.testing.assert_array_equal(z[2:14], states.ravel(order="F"))
    parts = layout.unpack(z)
    np.testing.assert_array_equal(parts["states"], states)
    assert parts["radius"].shape == (1,) and parts["radius"][0] == 0.5
    symbolic = layout.symbols(casadi.DM(z))
    np.testing.assert_array_equal(np.asarray(symbolic["states"]), states)
    assert float(symbolic["radius"]) == 0.5
    with pytest.raises(ValueError, match=r"missing blocks \['radius'\], unknown blocks \['r'\]"):
        layout.pack(durations=[1.0, 2.0], states=states, r=0.5)
    with pytest.raises(ValueError, match=r"block 'states' expects 12 values \(shape \(3, 4\)\)"):
        layout.pack(durations=[1.0, 2.0], states=states[:2], radius=0.5)
    with pytest.raises(KeyError, match=r"no block 'speed'"):
        layout.slice("speed")
    with pytest.raises(ValueError, match=r"block 'radius' is named twice"):
        Layout.of(("radius", 1), ("radius", 2))


def test_nlp_layouts_cover_the_built_nlp():
    """The variable and parameter layouts of a structure are the NLP's z and p, and
    Transcription.pack/unpack go through the named blocks."""
    structure = Structure("radau", 3, (4, 5), 6, "ellipse", True, "covariance", area_limit=True)
    tr, _ = get_transcription(structure, PlannerOptions())
    assert tr.variable_layout.size == tr.n_z == tr.nlp["x"].numel()
    assert tr.parameter_layout.size == tr.n_p == tr.nlp["p"].numel()
    assert tr.parameter_layout.shape("offset") == (6, 2)
    rng = np.random.default_rng(0)
    durations, nodes = rng.normal(size=2), rng.normal(size=(9, 4, 10))
    z = tr.pack(durations, nodes)
    back, nodes_back, final = tr.unpack(z)
    np.testing.assert_array_equal(back, durations)
    np.testing.assert_array_equal(nodes_back[:, 0], nodes[:, 0])
    np.testing.assert_array_equal(nodes_back[:, 1:], nodes[:, 1:])
    blocks = tr.variable_layout.unpack(z)
    np.testing.assert_array_equal(blocks["boundary_states"][:, -1], final)
    np.testing.assert_allclose(final, tr.colloc.D @ nodes[-1], rtol=1e-15)
