"""Hostile scenario input: caps on work, numbers that gave tracebacks, unsafe YAML files.

Each row changes one key of the paper's tunnel ([BK04] Section VII-A1, Fig. 2) or
writes one file, and matches the whole one-line message. The alias bomb, the deep
nesting and the big file tests prove that the work is bounded: each is refused before
any expansion or read of the whole input.
"""

from __future__ import annotations

import copy
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from planner import limits
from planner.cli import main
from planner.options import PlannerOptions
from planner.scenario import ScenarioError, load_scenario, validate_scenario

REPO = Path(__file__).resolve().parent.parent
BASE = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())
TUNNEL = (REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text()


def _with(path: str, value: object) -> dict:
    doc = copy.deepcopy(BASE)
    keys = path.split(".")
    node = doc
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value
    return doc


def _square(x: float, y: float, side: float = 0.5) -> list[list[float]]:
    return [[x, y], [x + side, y], [x + side, y + side], [x, y + side]]


def _ring(n: int, cx: float = 50.0, cy: float = 40.0) -> list[list[float]]:
    """A regular n-gon of radius 2 (convex), counter-clockwise."""
    import math

    return [
        [cx + 2 * math.cos(2 * math.pi * k / n), cy + 2 * math.sin(2 * math.pi * k / n)]
        for k in range(n)
    ]


# (key path, value, the whole message as a regular expression)
REFUSED = [
    (
        "robots.initial.normal.cov",
        [[1e-300, 0], [0, 1e-300]],
        r"robots\.initial\.normal\.cov: expected a covariance with eigenvalues from 9\.03e-15 "
        r"to 9\.02e\+09 \(\(1e-09 to 1000\) x the world size 95, squared\), "
        r"got \[\[1e-300, 0\], \[0, 1e-300\]\]",
    ),
    (
        "robots.initial.normal.cov",
        [[1e12, 0], [0, 1]],
        r"robots\.initial\.normal\.cov: expected a covariance with eigenvalues from 9\.03e-15 "
        r"to 9\.02e\+09 .*got \[\[1e\+12, 0\], \[0, 1\]\]",
    ),
    (
        "goal.s",
        [20, 1e-30],
        r"goal\.s: expected variances from 9\.03e-15 to 9\.02e\+09 \(\(1e-09 to 1000\) x the "
        r"world size 95, squared\), got \[20, 1e-30\]",
    ),
    (
        "robots.initial",
        {"uniform": {"low": [0, 0], "high": [1e-10, 1]}},
        r"robots\.initial\.uniform: expected a box whose variances side\^2 / 12 are from "
        r"9\.03e-15 to 9\.02e\+09 .*got \{low: \[0, 0\], high: \[1e-10, 1\]\}",
    ),
    (
        "goal.theta",
        1e300,
        r"goal\.theta: expected an angle with \|theta\| <= 1e\+06 rad, got 1e\+300",
    ),
    (
        "world.bounds",
        [-1e300, -1e300, 1e300, 1e300],
        r"world\.bounds: expected coordinates with \|x\|, \|y\| <= 1e\+09, "
        r"got \[-1e\+300, -1e\+300, 1e\+300, 1e\+300\]",
    ),
    (
        "goal.mu",
        [2e9, 0],
        r"goal\.mu: expected a point \[x, y\] with \|x\|, \|y\| <= 1e\+09, got \[2e\+09, 0\]",
    ),
    (
        "time.horizon",
        1e-300,
        r"time\.horizon: expected a duration from 1e-06 to 1e\+09 s \(the caps in "
        r"planner\.limits\) or 'free', got 1e-300",
    ),
    (
        "time.horizon",
        1e10,
        r"time\.horizon: expected a duration from 1e-06 to 1e\+09 s .*got 1e\+10",
    ),
    (
        "planner.intervals_per_phase",
        100000,
        r"planner\.intervals_per_phase: expected an integer <= 200 \(the cap in "
        r"planner\.limits\), got 100000",
    ),
    (
        "planner.max_iterations",
        10**12,
        r"planner\.max_iterations: expected an integer <= 100000 \(the cap in "
        r"planner\.limits\), got 1000000000000",
    ),
    (
        "simulation",
        {"dt": 1e-9},
        r"simulation\.dt: 1e-09 s gives 1e\+10 steps over 10 s \(time\.horizon \+ "
        r"simulation\.settle_time\), above the cap of 1e\+07 steps \(planner\.limits\)",
    ),
    (
        "simulation",
        {"dt": 0.01, "settle_time": 1e6},
        r"simulation\.dt: 0\.01 s gives 1e\+08 steps over 1\.00001e\+06 s \(time\.horizon \+ "
        r"simulation\.settle_time\), above the cap of 1e\+07 steps \(planner\.limits\)",
    ),
    (
        "world.obstacles",
        [_square(-20 + 0.6 * (i % 50), -4 + 0.6 * (i // 50)) for i in range(2001)],
        r"world\.obstacles: expected at most 2000 obstacles \(the cap in planner\.limits\), "
        r"got 2001",
    ),
    (
        "world.obstacles",
        [_ring(10001)],
        r"world\.obstacles: expected at most 20000 obstacle vertices in total|"
        r"world\.obstacles\[0\]: expected a polygon of at most 10000 vertices \(the cap in "
        r"planner\.limits\), got 10001",
    ),
    (
        "world.obstacles",
        [_ring(9000, cx=50 + 5 * k) for k in range(3)],
        r"world\.obstacles: expected at most 20000 obstacle vertices in total \(the cap in "
        r"planner\.limits\), got 27000",
    ),
    (
        "world.corridor",
        [_square(0, 0)] * 201,
        r"world\.corridor: expected at most 200 cells \(the cap in planner\.limits\), got 201",
    ),
    (
        "world.corridor",
        [_ring(257)],
        r"world\.corridor\[0\]: expected a cell of at most 256 vertices \(the cap in "
        r"planner\.limits\), got 257",
    ),
]


@pytest.mark.parametrize(
    ("path", "value", "expected"), REFUSED, ids=[f"{i:02d}-{r[0]}" for i, r in enumerate(REFUSED)]
)
def test_numbers_and_caps_are_refused_naming_the_key(path: str, value: object, expected: str):
    with pytest.raises(ScenarioError) as info:
        validate_scenario(_with(path, value))
    message = str(info.value)
    assert "\n" not in message
    assert re.fullmatch(expected, message), message


def test_one_polygon_above_its_cap_is_refused_before_the_total() -> None:
    with pytest.raises(ScenarioError) as info:
        validate_scenario(_with("world.obstacles", [_ring(10001)]))
    assert str(info.value) == (
        "world.obstacles[0]: expected a polygon of at most 10000 vertices (the cap in "
        "planner.limits), got 10001"
    )


def test_free_horizon_weight_that_gives_an_absurd_duration_is_refused() -> None:
    doc = _with("time.horizon", "free")
    doc["objective"] = {"energy": 1.0, "time": 1e-300}
    with pytest.raises(ScenarioError) as info:
        validate_scenario(doc)
    assert str(info.value) == (
        "objective.time: expected a weight that gives a free time.horizon from 1e-06 to 1e+09 s "
        "(the caps in planner.limits), got 1e-300: the duration balancing it with "
        "objective.energy, sqrt(1.2 N energy D^2 / time), is 5.2e+151 to 1.18e+153 s for a "
        "route D from 0.05 x the world size to its diagonal"
    )
    doc["objective"] = {"energy": 1.0, "time": 1.0}
    validate_scenario(doc)  # a sensible weight passes


def test_caps_hold_for_the_python_api() -> None:
    with pytest.raises(
        ValueError, match=r"^planner\.max_iterations: expected an integer <= 100000"
    ):
        PlannerOptions(max_iterations=10**12)
    PlannerOptions(intervals_per_phase=limits.MAX_INTERVALS_PER_PHASE)  # the cap itself is fine


# --------------------------------------------------------------------------- YAML files


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_duplicate_top_level_key_names_both_lines(tmp_path: Path) -> None:
    # A second world: without obstacles used to replace the first and drop the walls.
    text = TUNNEL + "world:\n  bounds: [-25, -5, 70, 45]\n"
    first = next(i for i, line in enumerate(TUNNEL.splitlines(), 1) if line.startswith("world:"))
    last = len(TUNNEL.splitlines()) + 1
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, text))
    assert str(info.value) == f"world: duplicate key (lines {first} and {last})"


def test_duplicate_nested_key_names_its_path(tmp_path: Path) -> None:
    text = TUNNEL.replace(
        "  bounds: [-25, -5, 70, 45]\n",
        "  bounds: [-25, -5, 70, 45]\n  bounds: [-25, -5, 80, 45]\n",
    )
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("  bounds:"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, text))
    assert str(info.value) == f"world.bounds: duplicate key (lines {line} and {line + 1})"


def test_duplicate_key_inside_a_list_item(tmp_path: Path) -> None:
    text = "simulation:\n  failures:\n    - {robot: 1, time: 2, robot: 3}\n"
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, text))
    assert str(info.value) == "simulation.failures[0].robot: duplicate key (lines 3 and 3)"


def _bomb(levels: int) -> str:
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    previous = "a"
    for k in "bcdefghijk"[: levels - 1]:
        lines.append(f"{k}: &{k} [" + ", ".join([f"*{previous}"] * 9) + "]")
        previous = k
    lines.append(f"robots: *{previous}")
    return "\n".join(lines) + "\n"


def test_alias_bomb_is_refused_before_expansion(tmp_path: Path) -> None:
    path = _write(tmp_path, _bomb(9))
    assert path.stat().st_size < 1300
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f"{path}: aliases expand to 926177086 more nodes than the file holds, above the cap of "
        "10000 (planner.limits)"
    )


def test_too_many_aliases_are_refused(tmp_path: Path) -> None:
    text = "a: &a 1\nb: [" + ", ".join(["*a"] * 101) + "]\n"
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, text))
    assert str(info.value) == (
        f"{tmp_path / 's.yaml'}: more than 100 aliases (line 2; the cap in planner.limits)"
    )


def test_recursive_alias_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(_write(tmp_path, "robots: &r [1, *r]\n"))
    assert str(info.value) == "robots[1]: recursive alias (a node that contains itself)"


def test_a_few_aliases_are_fine(tmp_path: Path) -> None:
    text = TUNNEL.replace("  region: ellipse\n", "  region: &kind ellipse\n") + "x-kind: *kind\n"
    with pytest.raises(ScenarioError, match=r"^x-kind: unknown key"):
        load_scenario(_write(tmp_path, text))  # parsed; only the extra key is refused


def test_deep_nesting_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "robots: " + "[" * 1000 + "]" * 1000 + "\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert (
        str(info.value)
        == f"{path}: nested deeper than 32 levels (line 1; the cap in planner.limits)"
    )


def test_big_file_is_refused_without_reading_it(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    with path.open("wb") as stream:
        stream.truncate(1 << 30)  # 1 GiB, sparse: reading it whole would take seconds
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f"{path}: expected a scenario file of at most 4194304 bytes (the cap in planner.limits), "
        "got 1073741824 bytes"
    )


def test_read_stops_at_the_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = _write(tmp_path, TUNNEL)
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", len(TUNNEL.encode()))
    load_scenario(path)  # exactly the cap is read
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", len(TUNNEL.encode()) - 1)
    with pytest.raises(ScenarioError, match=r"expected a scenario file of at most \d+ bytes"):
        load_scenario(path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_fifo_is_named_as_a_fifo(tmp_path: Path) -> None:
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)  # must not block waiting for a writer
    assert str(info.value) == f"{path}: expected a scenario file, got a FIFO (named pipe)"


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_device_is_named_as_a_device() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("/dev/zero")
    assert str(info.value) == "/dev/zero: expected a scenario file, got a character device"


def test_cli_gives_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = _write(tmp_path, _bomb(9))
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "aliases expand to" in err


@pytest.mark.slow
def test_cli_process_refuses_dt_under_run(tmp_path: Path) -> None:
    doc = _with("simulation", {"dt": 1e-9})
    path = _write(tmp_path, yaml.safe_dump(doc))
    done = subprocess.run(
        [sys.executable, "-m", "planner.cli", "run", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip().endswith("above the cap of 1e+07 steps (planner.limits)")
    assert "Traceback" not in done.stderr


def test_libyaml_reading_gives_the_documents_of_pyyaml() -> None:
    # The checks run on libyaml's events where PyYAML has libyaml (3-5x faster on the
    # largest files allowed); the documents must be those of the pure-Python parser.
    from planner import scenario_yaml
    from planner.scenario_bundled import bundled_scenarios

    if getattr(getattr(yaml, "_yaml", None), "CParser", None) is not None:
        assert scenario_yaml._FastLoader is not scenario_yaml._CheckedLoader
    for path in bundled_scenarios().values():
        text = path.read_text(encoding="utf-8")
        assert scenario_yaml.parse_text(text, str(path)) == yaml.safe_load(text)
    anchored = "a: &p [[0, 0], [1, 0], [1, 1]]\nb: [*p, *p]\nc: {x: 1e3, y: .5, z: ~}\n"
    assert scenario_yaml.parse_text(anchored, "t") == yaml.safe_load(anchored)
