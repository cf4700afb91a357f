"""Every script in examples/ runs as a user would run it, and says what it should.

Each runs as a subprocess from an empty folder, with only the repository on the path.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_example(name: str, tmp_path: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_every_example_has_a_test():
    tested = {
        "abstraction_basics.py",
        "numpy_and_shapely.py",
        "plan_and_track.py",
        "robotarium_loop.py",
    }
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_abstraction_basics(tmp_path):
    out = run_example("abstraction_basics.py", tmp_path)
    error = float(re.search(r"law \(41\): .* matches a_dot within (\S+)", out).group(1))
    assert error < 1e-5  # first-order finite difference with h = 1e-6: measured 4.1e-07
    measured, commanded = map(
        float, re.search(r"s' measured (\S+) for (\S+) commanded", out).groups()
    )
    assert measured == pytest.approx(commanded, rel=1e-5)
    assert float(re.search(r"orientation changed by (\S+) rad", out).group(1)) < 1e-12


@pytest.mark.slow
def test_numpy_and_shapely(tmp_path):
    out = run_example("numpy_and_shapely.py", tmp_path)
    assert "scenario: 40 robots, 2 obstacles (one MultiPolygon), 3 corridor cells" in out
    assert "plan: verified, duration 8 s" in out
    assert "final centroid (8.000, 0.000), goal (8, 0)" in out


@pytest.mark.slow
def test_plan_and_track(tmp_path):
    out = run_example("plan_and_track.py", tmp_path)
    assert "plan: verified, duration 10 s" in out
    assert re.search(
        r"^paper-tunnel-ellipse: promise kept: \d+ of 100 left free space", out, re.M
    ), out


@pytest.mark.slow
def test_robotarium_loop(tmp_path):
    # controller.Tracker in a Robotarium-style loop (get_poses, set_velocities, step; the
    # arena's 0.2 m/s, 3.64 rad/s and 0.033 s Euler steps): the time scale makes the
    # plan's point speed bound the arena's, so no command is clipped, and every body
    # stays in the scaled free space.
    out = run_example("robotarium_loop.py", tmp_path)
    assert "plan: verified, duration 10 s" in out
    assert re.search(r"^loop: \d+ steps of 0.033 s, 0 commands clipped by the limits$", out, re.M)
    assert re.search(r"^bodies outside free space: 0 robot-steps of \d+$", out, re.M), out
    error = float(re.search(r"largest tracking error \(scenario units\): (\S+)", out).group(1))
    assert error < 1e-3  # measured 7.8e-4: the Euler steps of the arena, corrected by (43)
    final, goal = re.search(r"final centroid (\(.*\)) m, goal (\(.*\)) m", out).groups()
    assert final == goal, out
