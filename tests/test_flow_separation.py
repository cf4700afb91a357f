"""The exact separation (``planner.separation: flow``): the affine map A of [BK04]
Remark 6 carried as NLP states, A' = M(a, a_dot) A, A(0) = I, with
lambda_min(A^T A) >= ((2 r + clearance) / d0)^2 (issue 10 section 3)."""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest

from controller.affine_flow import affine_flow, smallest_singular_value
from planner.options import PlannerOptions
from planner.separation import separation_method
from planner.transcription import NA, Structure, _build
from tests.test_solve import _corridor_problem


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_flow_block_hessian_equals_the_hessian_casadi_derives(scheme):
    # The flow residuals and separation margins add per-interval Hessian blocks on
    # (x0, xc, A0, Ac, h); with the speed limit's blocks they must equal CasADi's.
    structure = Structure(
        scheme, 3, (2, 3), 4, "ellipse", True, "covariance", speed_limit=True, separation="flow"
    )
    tr = _build(structure, PlannerOptions())
    lam_f, lam_g = casadi.MX.sym("lam_f"), casadi.MX.sym("lam_g", tr.n_g)
    lagrangian = lam_f * tr.nlp["f"] + casadi.dot(lam_g, tr.nlp["g"])
    reference = casadi.Function(
        "H", [tr.nlp["x"], tr.nlp["p"], lam_f, lam_g],
        [casadi.triu(casadi.hessian(lagrangian, tr.nlp["x"])[0])],
    )  # fmt: skip
    rng = np.random.default_rng(3)
    z, p = rng.uniform(0.5, 1.5, tr.n_z), rng.uniform(0.5, 1.5, tr.n_p)
    lam = rng.normal(size=tr.n_g)
    expected = reference(z, p, 0.7, lam).full()
    got = tr.hess_lag(z, p, 0.7, lam).full()
    assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
    assert {"flow_collocation", "flow_continuity", "separation"} <= set(tr.g_blocks)


def test_flow_initial_point_carries_the_start_covariance_onto_each_shape():
    # The initial A = R(theta) diag(s / s(0))^(1/2) R(theta(0))^T satisfies
    # A Sigma(0) A^T = Sigma(t) at every node, as the map of Remark 6 does.
    structure = Structure("radau", 3, (2,), 4, "ellipse", True, "covariance", separation="flow")
    tr = _build(structure, PlannerOptions())
    rng = np.random.default_rng(5)
    nodes = np.zeros((2, 4, 10))
    nodes[:, :, 2] = rng.uniform(-2.0, 2.0, size=(2, 4))
    nodes[:, :, 3:5] = rng.uniform(0.1, 4.0, size=(2, 4, 2))
    parts = tr._flow_guess(np.array([1.0]), nodes, nodes[-1, -1])
    A = np.vstack([parts["flow_boundary"][:, :2].T, parts["flow_collocation"].T])
    x = np.vstack([nodes[:, 0], nodes[:, 1:].reshape(-1, 10)])

    def cov(a):
        c, s = np.cos(a[2]), np.sin(a[2])
        R = np.array([[c, -s], [s, c]])
        return R @ np.diag(a[3:5]) @ R.T

    sigma0 = cov(nodes[0, 0])
    for a_k, x_k in zip(A.reshape(-1, 2, 2), x, strict=True):
        assert np.allclose(a_k @ sigma0 @ a_k.T, cov(x_k), atol=1e-12)
    assert np.allclose(A[0], [1.0, 0.0, 0.0, 1.0]) and A.shape[1] == NA


def test_separation_method_follows_the_option_and_the_start():
    elongated = _corridor_problem(min_pair_distance=0.5)  # k = 0.16 > 0.25 / 3
    round_enough = _corridor_problem(min_pair_distance=2.0)  # k = 0.01
    assert separation_method(elongated, "variance") == "none"
    assert separation_method(elongated, "flow") == "flow"
    assert separation_method(round_enough, "variance") == "variance"
    assert separation_method(_corridor_problem(radius=0.0), "flow") == "none"


@pytest.mark.slow
def test_flow_separation_plans_the_paper_tunnel_and_holds_densely():
    # [BK04] Section VII-A1 with bodies r = 0.1, d0 = 2: the exact separation plans,
    # verifies, and every pair keeps >= 2 r at 40 samples per interval (A integrated
    # there independently of the verification's samples). The separation is inactive
    # here (sigma_min 0.286 against 0.1 needed), so the cost equals the variance
    # bound's (measured equal to 1e-11).
    from planner.pipeline import plan
    from planner.scenario import load_scenario

    scenario = load_scenario("paper-tunnel-ellipse")
    problem = dataclasses.replace(scenario.to_problem(), radius=0.1, min_pair_distance=2.0)
    results = {
        name: plan(problem, dataclasses.replace(scenario.planner, separation=name))
        for name in ("flow", "variance")
    }
    flow = results["flow"]
    assert flow.status == "verified", flow.diagnosis
    assert flow.solver["n_variables"] > results["variance"].solver["n_variables"]
    times = flow.sample_times(40)
    a, a_dot = flow.sample(times)
    stretch = smallest_singular_value(affine_flow(times, a, a_dot))
    assert float(stretch.min()) * 2.0 >= 0.2
    assert flow.cost["total"] == pytest.approx(results["variance"].cost["total"], rel=1e-6)
