"""The experiments of [BK04] Section VII (Figs. 2, 3, 4) reproduced with controller.simulate.

Tolerances: the gather and spread phases run 6 s with k = 2, so the abstract errors
shrink by (1 - 2 dt)^600 = e^-12.1 (dt = 0.01 s; the observer step is forward Euler
on A); the pass commands only mu, so the shape drifts by round-off only (the exact
affine step of Remark 6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import abstract_state, concentration_constant, region_of
from controller.experiments import (
    PAPER_TUNNEL,
    Tunnel,
    fig2_experiment,
    fig3_experiment,
    fig4_experiment,
)
from planner.paper_figures import plot_expansion_experiment, plot_tunnel_experiment

DECAY = (1.0 - 2.0 * 0.01) ** 600  # k = 2, dt = 0.01 s, 6 s


@pytest.fixture(scope="module")
def fig2():
    return fig2_experiment()


@pytest.fixture(scope="module")
def fig3():
    return fig3_experiment()


@pytest.fixture(scope="module")
def fig4():
    return fig4_experiment()


def _initial_error(e) -> np.ndarray:
    from controller import nearest_description

    return e.goals[0] - nearest_description(e.states[0], e.goals[0])


def test_fig2_gather_converges_to_paper_shape(fig2):
    """[BK04] Section VII-A1: (42) to mu^d = [3, 23], theta^d = 0, s^d = (10.8574, 0.3518);
    semi-axes sqrt(c s^d) = 10 and 1.8 (to 1e-3)."""
    c = concentration_constant(0.99)
    assert math.sqrt(c * 10.8574) == pytest.approx(10.0, abs=1e-3)
    assert math.sqrt(c * 0.3518) == pytest.approx(1.8, abs=1e-3)
    err = fig2.final_errors[0]
    e0 = np.abs(_initial_error(fig2))
    # mu follows (42) discretised exactly: the error is e0 (1 - k dt)^n.
    np.testing.assert_allclose(np.abs(err[:2]), e0[:2] * DECAY, rtol=1e-6)
    assert np.all(np.abs(err[2:]) <= 1.1 * e0[2:] * DECAY + 1e-12)
    h = fig2.region_at(int(fig2.snapshots[0, -1])).half_axes
    assert h == pytest.approx((10.0, 1.8), abs=1e-3)


def test_fig2_pass_keeps_shape_and_orientation(fig2):
    """[BK04] Section VII-A1: (43) with mu_x^d(t) = (1 - t) 3 + 50 t; shape and orientation
    constant (decoupling, Section IV-B) to round-off; mu_x reaches 50."""
    assert fig2.pass_shape_drift < 1e-10
    assert abs(fig2.final_errors[1][0]) < 1e-9  # feed-forward 47 plus feedback: exact
    in_pass = fig2.phase_of == 1
    # the pass lasts 1 s and moves the centroid uniformly at 47 per second
    t = fig2.times[in_pass] - fig2.phase_bounds[1]
    start_x = fig2.states[np.flatnonzero(fig2.phase_of == 0)[-1], 0]
    expected = (1.0 - t) * start_x + 50.0 * t
    np.testing.assert_allclose(fig2.states[in_pass, 0], expected, atol=1e-9)


def test_fig2_spread_to_circle_with_pose_fixed(fig2):
    """[BK04] Section VII-A1: (42) with mu' = 0, theta' = 0 and s1^d = s2^d = 20."""
    err = fig2.final_errors[2]
    assert np.all(np.abs(err[:2]) < 1e-9)  # pose untouched
    assert np.all(np.abs(err[3:]) <= 1.1 * 20.0 * DECAY)
    spread = fig2.phase_of == 2
    np.testing.assert_allclose(fig2.states[spread, 2], fig2.states[spread, 2][0], atol=1e-6)


def test_fig2_outside_counts_plausible_and_invariant(fig2):
    """[BK04] Section IV-A2: about (1 - p) N = 1 of 100 robots is outside the 0.99 ellipse.

    Under (41) the group moves by an affine map (Remark 6) and the sample Mahalanobis
    distances are affine invariant: the count is the same at every step. For N = 100,
    Binomial(100, 0.01) gives P(count <= 4) = 0.996.
    """
    assert 0 <= fig2.outside_max <= 4
    assert set(fig2.outside_end) == {fig2.outside_max}
    counts = [
        int(np.count_nonzero(~region_of(a, "ellipse", p=0.99).contains(q)))
        for a, q in zip(fig2.states[::50], fig2.positions[::50], strict=True)
    ]
    assert len(set(counts)) == 1


def test_ellipse_count_matches_its_exact_distribution():
    """The count outside the 0.99 ellipse over 200 seeds of N = 100 normal robots.

    With the sample mean and covariance, N d_i^2 / (N - 1)^2 ~ Beta(1, (N - 3)/2) in the
    plane, so P(d_i^2 > c) = (1 - c N/(N - 1)^2)^((N - 3)/2) = 0.00834 (not 0.01: the
    sample covariance fits the sample). 20000 robots: mean 166.8, std 12.9.
    """
    n, seeds, c = 100, 200, concentration_constant(0.99)
    p_out = (1.0 - c * n / (n - 1) ** 2) ** ((n - 3) / 2)
    total = 0
    for seed in range(seeds):
        q = np.random.default_rng(seed).multivariate_normal(
            [-5.0, 12.0], [[16.0, 4.0], [4.0, 9.0]], size=n
        )
        total += int(np.count_nonzero(~region_of(abstract_state(q), "ellipse", p=0.99).contains(q)))
    mean = seeds * n * p_out
    std = math.sqrt(seeds * n * p_out * (1 - p_out))
    assert abs(total - mean) <= 4.0 * std, (total, mean, std)


FIG2_SEEDS = range(10)


@pytest.mark.slow
def test_fig2_wall_touches_over_seeds_within_what_22_allows():
    """[BK04] Fig. 2 over seeds: robots that ever touch a wall are as rare as (22) allows.

    (22) promises each normal robot lies inside the p = 0.99 ellipse with probability p,
    and the ellipse stays in free space. Under law (41) the robots move by one affine map
    (Remark 6), which keeps each robot's Mahalanobis distance to the group, so a robot
    outside the ellipse at t = 0 stays outside and one inside stays inside: only robots
    outside at t = 0 can touch a wall. Hence, over K seeds of N robots, the fraction that
    ever touched a wall (walls y = 23 +- 2.5 for x in [14, 34]) is at most 1 - p plus
    three binomial standard deviations sqrt(p (1 - p) / (N K)). Seeds 0-29 measured: 2 of
    3000 robots touched (seeds 9 and 23, one robot each), a fraction of 6.7e-4; the bound
    for K = 10 is 0.0194.
    """
    p, touched, total = 0.99, 0, 0
    c = concentration_constant(p)
    for seed in FIG2_SEEDS:
        e = fig2_experiment(seed)
        hit = e.tunnel.in_walls(e.positions).any(axis=0)  # (N,): ever inside a wall
        q0 = e.positions[0]
        d = q0 - q0.mean(axis=0)
        cov = d.T @ d / (len(q0) - 1)  # (19)
        outside0 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d) > c
        assert not np.any(hit & ~outside0), f"seed {seed}: a robot inside the ellipse hit a wall"
        in_pass = e.phase_of == 1
        in_strip = (e.positions[in_pass, :, 0] >= 14.0) & (e.positions[in_pass, :, 0] <= 34.0)
        assert in_strip.any()  # they really are in the tunnel during the pass
        touched += int(hit.sum())
        total += e.n_robots
    bound = (1.0 - p) + 3.0 * math.sqrt(p * (1.0 - p) / total)
    assert touched / total <= bound, (touched, total, bound)


def test_fig3_rectangle_holds_every_robot_at_every_step(fig3):
    """[BK04] Section VII-A2, (21): N = 10, sides 2 sqrt((N - 1) s^d) = 20 and 3.6; every robot
    inside the spanning rectangle of the measured state at every step."""
    assert fig3.n_robots == 10
    h = fig3.region_at(int(fig3.snapshots[0, -1])).half_axes
    assert (2 * h[0], 2 * h[1]) == pytest.approx((20.0, 3.6), abs=1e-3)
    for a, q in zip(fig3.states, fig3.positions, strict=True):
        assert np.all(region_of(a, "rectangle", n=10).contains(q))
    assert fig3.outside_max == 0
    assert fig3.wall_hits_total == 0
    assert fig3.pass_shape_drift < 1e-10
    e0 = np.abs(_initial_error(fig3))
    np.testing.assert_allclose(np.abs(fig3.final_errors[0][:2]), e0[:2] * DECAY, rtol=1e-6)


def test_fig4_expansion_preserves_shape(fig4):
    """[BK04] Section VII-B, (53): k_s = 2, s^d = 400, centroid fixed: orientation,
    parallelism and ratios of lengths preserved (to 1e-9, exact integrator)."""
    assert fig4.positions.shape[1] == 30
    assert fig4.direction_error < 1e-9
    assert fig4.parallel_error < 1e-9
    assert fig4.ratio_error < 1e-9
    assert fig4.centroid_drift < 1e-9
    # s follows s' = 2 (400 - s): close to s(t) = 400 - (400 - s(0)) e^(-2 t) for dt = 1 ms
    # (the observer holds the command over each step; the error is O(dt)).
    s = fig4.states[:, 2]
    continuous = 400.0 - (400.0 - s[0]) * np.exp(-2.0 * fig4.times)
    assert np.abs(s - continuous).max() < 1.1
    assert abs(s[-1] - 400.0) < 0.2
    # concentric circles stay concentric circles: equal distances on each circle
    r = np.linalg.norm(fig4.positions[-1] - fig4.states[-1, :2], axis=1).reshape(3, 10)
    np.testing.assert_allclose(r, r[:, :1] * np.ones((1, 10)), rtol=1e-12)
    np.testing.assert_allclose(r[:, 0] / r[0, 0], [1.0, 2.0, 3.0], rtol=1e-12)


def test_tunnel_geometry_matches_paper_numbers():
    """The gathered group (semi-axis 10 at mu_x = 3) ends in front of the entrance x = 14,
    the spread circle (radius sqrt(20 c) = 13.57 at mu_x = 50) behind the exit x = 34,
    and the gathered half-height 1.8 fits the half-width 2.5."""
    c = concentration_constant(0.99)
    assert 3.0 + 10.0 < PAPER_TUNNEL.x_min
    assert 50.0 - math.sqrt(20.0 * c) > PAPER_TUNNEL.x_max
    assert 1.8 < PAPER_TUNNEL.half_width
    walls = PAPER_TUNNEL.in_walls(np.array([[20.0, 23.0], [20.0, 25.6], [20.0, 10.0], [35, 30]]))
    assert walls.tolist() == [False, True, True, False]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"x_min": 5.0, "x_max": 1.0}, r"tunnel.x_max: expected > x_min = 5.0, got 1.0"),
        ({"half_width": 0.0}, r"tunnel.half_width: expected a length > 0, got 0.0"),
    ],
)
def test_tunnel_validation(kwargs, message):
    """Malformed tunnels are rejected with the field named."""
    with pytest.raises(ValueError, match=message):
        Tunnel(**kwargs)


def test_plots_write_pngs(tmp_path, fig2, fig3, fig4):
    """The three figures are written as PNG files."""
    for name, draw, data in (
        ("fig2.png", plot_tunnel_experiment, fig2),
        ("fig3.png", plot_tunnel_experiment, fig3),
        ("fig4.png", plot_expansion_experiment, fig4),
    ):
        path = draw(data, tmp_path / name)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 20_000


@pytest.mark.slow
def test_figures_command(tmp_path, capsys):
    """``swarmplan figures --out DIR`` writes fig2.png, fig3.png, fig4.png, one line each."""
    from planner.cli import main

    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out)]) == 0
    # The three figures and the output set's manifest (planner.output).
    assert sorted(p.name for p in out.iterdir()) == [
        "fig2.png",
        "fig3.png",
        "fig4.png",
        "manifest.json",
    ]
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("fig2.png: N = 100, ellipse p = 0.99: gathered semi-axes 10.000 x")
    assert lines[1].startswith("fig3.png: N = 10, spanning rectangle: gathered sides 20.000 x")
    assert lines[2].startswith("fig4.png: N = 30, law (53)")


def test_figures_command_rejects_a_file_as_out(tmp_path, capsys):
    """--out naming a file is bad input: exit 2 with one line on stderr, nothing written."""
    from planner.cli import main

    target = tmp_path / "not-a-folder"
    target.write_text("x")
    assert main(["figures", "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"swarmplan: --out: expected a folder, got the file {target}"]


def test_importing_controller_does_not_import_matplotlib():
    """The robot package runs the experiments; drawing them is the planner's job."""
    import subprocess
    import sys

    code = "import controller, controller.experiments, sys; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
