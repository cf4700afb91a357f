"""README.md and docs/scenario.md name what the tool has: every bundled scenario, every
``planner:`` and ``simulation:`` field (each also described in the JSON Schema)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from controller import TrackingOptions
from planner.options import PlannerOptions
from planner.scenario import bundled_scenarios, scenario_schema

REPO = Path(__file__).resolve().parent.parent
SCENARIO_DOC = (REPO / "docs" / "scenario.md").read_text(encoding="utf-8")
README = (REPO / "README.md").read_text(encoding="utf-8")


def _table_names(text: str) -> set[str]:
    """The backquoted names in the first column of the markdown tables of ``text``."""
    return set(re.findall(r"^\| `([A-Za-z0-9_.-]+)`", text, flags=re.MULTILINE))


@pytest.mark.parametrize("doc", ["README.md", "docs/scenario.md"])
def test_every_bundled_scenario_is_listed(doc: str) -> None:
    text = README if doc == "README.md" else SCENARIO_DOC
    assert set(bundled_scenarios()) <= _table_names(text)


@pytest.mark.parametrize("cls", [PlannerOptions, TrackingOptions])
def test_every_settings_field_is_documented_and_described_in_the_schema(cls) -> None:
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    section = "### `planner:`" if cls is PlannerOptions else "### `simulation:`"
    table = SCENARIO_DOC.split(section, 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    assert fields <= _table_names(table), fields - _table_names(table)
    schema = json.loads(scenario_schema())
    properties = schema["$defs"][cls.__name__]["properties"]
    empty = [name for name in fields if not properties[name].get("description")]
    assert empty == []
    assert not any("``" in properties[name]["description"] for name in fields)  # no RST
