"""The wheel holds every package and the bundled scenarios (a flat layout lists them by hand)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setuptools() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_python_package_is_listed_for_the_wheel():
    listed = set(_setuptools()["packages"])
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for top in ("controller", "planner")
        for init in (ROOT / top).rglob("__init__.py")
    }
    missing = found - listed
    assert not missing, f"pyproject.toml [tool.setuptools] packages misses {sorted(missing)}"


def test_bundled_scenarios_ship_as_package_data():
    config = _setuptools()
    assert config["package-dir"]["planner.scenarios"] == "scenarios"
    assert "*.yaml" in config["package-data"]["planner.scenarios"]
    assert sorted((ROOT / "scenarios").glob("*.yaml")), "no bundled scenarios found"


def test_tests_stay_out_of_the_wheel():
    assert not any(p.split(".")[0] == "tests" for p in _setuptools()["packages"])
