"""Overrides of a scenario's keys from the command line: ``--set key.path=value``.

An override names a key by its path as the one-line errors do (``robots.count``,
``time.horizon``, ``world.obstacles[1]``, ``planner.time_limit``) and gives its value as
YAML (``500``, ``free``, ``[20, 0]``, ``{mean: [0, 0], cov: [[1, 0], [0, 1]]}``), read
with the checks of a scenario file (:func:`planner.scenario_yaml.parse_text`). The
overrides are applied to the parsed document before it is validated, so an overridden
value is checked exactly like one in the file, by the same rules and with the same
one-line error naming the key; the error then also names the ``--set`` it came from.

>>> doc = {"robots": {"count": 100}, "time": {"horizon": 10}}
>>> apply_overrides(doc, [parse_override("robots.count=500"), parse_override("time.horizon=free")])
{'robots': {'count': 500}, 'time': {'horizon': 'free'}}
>>> doc["robots"]["count"]  # the document given is not changed
100
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from planner.scenario_errors import ScenarioError
from planner.scenario_rules import kind
from planner.scenario_yaml import parse_text

__all__ = ["Override", "apply_overrides", "explain_error", "parse_override"]

#: One step of a key path: a key (letters, digits, _ and -), then any [index].
_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)")


@dataclass(frozen=True)
class Override:
    """One ``--set``: the key path, its parsed steps and the value.

    Attributes
    ----------
    key : str
        The key path as given, e.g. ``"world.obstacles[1]"``.
    steps : tuple of (str or int)
        Mapping keys (str) and list indices (int) from the top of the document.
    value : object
        The value, parsed as YAML.
    given : str
        The override as typed, ``KEY=VALUE``.
    source : str
        Where it came from, as the error messages name it: ``--set robots.count=5``,
        or ``--count 5`` for a shorthand flag.
    """

    key: str
    steps: tuple[str | int, ...]
    value: Any
    given: str
    source: str = ""


def parse_override(text: str, option: str = "--set", source: str | None = None) -> Override:
    """Parse ``KEY=VALUE``; the value is YAML (``500``, ``free``, ``[20, 0]``).

    ``option`` names the override in the errors of its syntax, ``source`` (default
    ``"{option} KEY=VALUE"``) in the errors of its value.

    Raises
    ------
    ScenarioError
        One line naming ``option`` when there is no ``=``, the key is not a key path
        or the value is not valid YAML.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep:
        raise ScenarioError(
            f"{option}: expected KEY=VALUE, e.g. robots.count=500, got {text!r} (no '=')"
        )
    steps: list[str | int] = []
    for part in key.split(".") if key else [""]:
        match = _STEP.fullmatch(part)
        if match is None:
            raise ScenarioError(
                f"{option}: expected a key path such as robots.count or world.obstacles[0] "
                f"before '=', got {key!r}"
            )
        steps.append(match.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    if not raw.strip():
        raise ScenarioError(f"{option} {key}: expected a value after '=', got nothing")
    value = parse_text(raw, f"{option} {key}")
    given = f"{key}={raw.strip()}"
    return Override(
        key=key,
        steps=tuple(steps),
        value=value,
        given=given,
        source=source or f"{option} {given}",
    )


def _path(steps: Iterable[str | int]) -> str:
    out = ""
    for step in steps:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out


def apply_overrides(document: Mapping[str, Any], overrides: Iterable[Override]) -> dict[str, Any]:
    """A copy of the parsed scenario ``document`` with each override applied in order.

    A missing mapping on the way is created (``planner.time_limit`` in a file without a
    ``planner:`` section); a list item must exist.

    Raises
    ------
    ScenarioError
        One line naming the ``--set`` when its path goes through a value that is not a
        mapping or a list, or names a list item that does not exist.
    """
    data: dict[str, Any] = copy.deepcopy(dict(document))
    for item in overrides:
        node: Any = data
        for depth, step in enumerate(item.steps):
            last = depth == len(item.steps) - 1
            where = _path(item.steps[:depth]) or "the scenario"
            if isinstance(step, int):
                if not isinstance(node, list):
                    raise ScenarioError(
                        f"{item.source}: expected a list at {where}, got {kind(node)}"
                    )
                if step >= len(node):
                    raise ScenarioError(
                        f"{item.source}: expected an index in 0..{len(node) - 1} "
                        f"({where} has {len(node)} item{'s' if len(node) != 1 else ''}), "
                        f"got {step}"
                    )
            elif not isinstance(node, dict):
                raise ScenarioError(
                    f"{item.source}: expected a mapping of keys at {where}, got {kind(node)}"
                )
            if last:
                node[step] = item.value
            else:
                if isinstance(step, str) and node.get(step) is None:
                    node[step] = {}
                node = node[step]
    return data


def explain_error(err: ScenarioError, overrides: Iterable[Override]) -> ScenarioError:
    """``err``, naming the override that gave the key it is about (if one did)."""
    text = str(err)
    for item in overrides:
        if text.startswith((f"{item.key}:", f"{item.key}.", f"{item.key}[")):
            return ScenarioError(f"{text} (from {item.source})")
    return err
