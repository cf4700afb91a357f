"""The process side of the CLI: lazy imports and ``--no-plots`` (issue 11, "a quick process").

``import planner`` must not load casadi, matplotlib or shapely, ``import controller``
not matplotlib or scipy, and ``swarmplan --version`` not even numpy; every public name
still resolves. ``--no-plots`` writes the data files only and never imports matplotlib
(nor scipy, for a scenario without explicit or sampled start positions).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import controller
import planner
from planner.cli import main

REPO = Path(__file__).resolve().parents[1]


def _modules_after(code: str) -> set[str]:
    """The top-level packages in sys.modules after running ``code`` in a fresh interpreter."""
    listing = "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))"
    script = f"{code}\nimport sys\n{listing}"
    run = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        cwd=REPO,
        timeout=120,
        check=True,
    )
    return set(run.stdout.split("\n")[-2].split())


def test_import_planner_loads_no_heavy_dependency() -> None:
    loaded = _modules_after("import planner")
    assert not loaded & {"casadi", "matplotlib", "shapely", "pydantic", "scipy", "numpy"}


def test_import_controller_loads_no_plotting_or_scipy() -> None:
    loaded = _modules_after("import controller")
    assert not loaded & {"matplotlib", "scipy", "planner"}
    assert "numpy" in loaded  # controller.state, the names of the abstract state


def test_version_loads_no_numpy() -> None:
    code = (
        "import contextlib, io\nfrom planner.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['--version']) == 0"
    )
    loaded = _modules_after(code)
    assert not loaded & {"numpy", "casadi", "matplotlib", "shapely", "pydantic", "yaml"}


@pytest.mark.parametrize("package", [planner, controller], ids=["planner", "controller"])
def test_every_public_name_resolves(package) -> None:
    for name in package.__all__:
        assert getattr(package, name) is not None, name
    assert set(package.__all__) <= set(dir(package))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        package.no_such_name  # noqa: B018


def test_plan_is_one_thing_the_function() -> None:
    """planner.plan is the pipeline's plan(); the result type lives in planner.plan_result.

    (A module planner/plan.py beside the function made ``import planner.plan as m`` give
    the function: one name for two things, issue 9.)
    """
    import importlib

    from planner.pipeline import plan
    from planner.plan_result import Plan

    assert planner.plan is plan
    assert planner.Plan is Plan
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("planner.plan")


def test_plan_no_plots_writes_no_png_and_loads_no_matplotlib(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.png").write_bytes(b"an earlier picture")
    (out / "manifest.json").write_text(
        json.dumps({"run_id": "x", "files": [{"name": "plan.png"}]})
    )  # an earlier set that had a picture: it goes with the new set
    code = (
        "from planner.cli import main\n"
        f"assert main(['plan', 'paper-tunnel-ellipse', '--out', {str(out)!r}, '-q', "
        "'--no-plots']) == 0"
    )
    loaded = _modules_after(code)
    assert "matplotlib" not in loaded
    # scipy (scipy.spatial's KD-tree) loads only to check explicit or sampled positions.
    assert "scipy" not in loaded
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "plan.csv", "plan.json"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(f["name"] for f in manifest["files"]) == ["plan.csv", "plan.json"]


@pytest.mark.slow
def test_run_no_plots_writes_no_png(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "paper-tunnel-ellipse", "--out", str(out), "-q", "--no-plots"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "ensemble.npz",
        "manifest.json",
        "plan.csv",
        "plan.json",
        "report.json",
        "robots.npz",
        "tracking.csv",
    ]
    report = json.loads((out / "report.json").read_text())
    assert report["swarmplan_outputs"] == [
        "tracking.csv",
        "robots.npz",
        "ensemble.npz",
        "report.json",
    ]


@pytest.mark.slow
def test_run_of_point_robots_loads_no_scipy(tmp_path: Path) -> None:
    # scipy.spatial (the KD-tree of planner.pair_monitor) loads only when bodies are checked:
    # 0.49 s of a point-robot run's imports on the 2-core machine.
    code = (
        "from planner.cli import main\n"
        f"assert main(['run', 'paper-tunnel-ellipse', '--out', {str(tmp_path / 'run')!r}, "
        "'-q', '--no-plots']) == 0"
    )
    loaded = _modules_after(code)
    assert "scipy" not in loaded and "matplotlib" not in loaded
