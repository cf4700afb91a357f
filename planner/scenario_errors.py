"""Error translation of the scenario layer: pydantic's errors as one line naming the key.

Every failure becomes a :class:`ScenarioError` whose message is one line
``key.path: expected ..., got ...``; an unknown key gets a "did you mean" from the
keys that the model at that place knows::

    robots.cuont: unknown key (did you mean 'count'?)
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from planner.scenario_rules import At, kind

__all__ = ["ScenarioError", "ScenarioWarning", "key_path", "message", "one_line"]


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line ``key.path: expected ..., got``."""


class ScenarioWarning(FutureWarning):
    """A scenario that is used, with a one-line note for its author (a deprecated key).

    A ``FutureWarning``, so Python shows it by default (it is meant for the user of the
    CLI, not only for developers); the CLI prints it as one line ``swarmplan: ...``.
    """


def key_path(loc: tuple) -> str:
    """The YAML key path of a pydantic location, ``world.corridor[1]``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif out:
            out += f".{part}"
        else:
            out = str(part)
    return out


def _join(path: str, subpath: str) -> str:
    """``path`` followed by ``subpath`` (``[2]``, ``.high`` or a dotted name)."""
    if not subpath:
        return path
    if subpath.startswith(("[", ".")):
        return (path + subpath).lstrip(".")
    return f"{path}.{subpath}" if path else subpath


def _known_keys(loc: tuple, root: type) -> list[str]:
    """The field names of the model or dataclass that the key at ``loc[-1]`` was given to."""
    current: Any = root
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if isinstance(current, type) and issubclass(current, BaseModel):
            field = current.model_fields.get(part)
            hint = field.annotation if field is not None else None
        elif dataclasses.is_dataclass(current):
            hint = typing.get_type_hints(current).get(part)
        else:
            return []
        current = None
        for arg in (hint, *typing.get_args(hint)):
            if isinstance(arg, type) and (
                issubclass(arg, BaseModel) or dataclasses.is_dataclass(arg)
            ):
                current = arg
                break
        if current is None:
            return []
    if isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    if dataclasses.is_dataclass(current):
        return [f.name for f in dataclasses.fields(current) if f.init]
    return []


def message(error: dict, root: type) -> str:
    """One line ``key.path: expected ..., got ...`` from one pydantic error.

    Parameters
    ----------
    error : dict
        One entry of ``ValidationError.errors()``.
    root : type
        The pydantic model validated (the scenario), whose fields name the keys.
    """
    loc = tuple(error["loc"])
    path = key_path(loc)
    error_type = error["type"]
    cause = (error.get("ctx") or {}).get("error")
    if error_type in ("extra_forbidden", "unexpected_keyword_argument"):
        known = _known_keys(loc, root)
        close = difflib.get_close_matches(str(loc[-1]), known, n=1)
        hint = (
            f" (did you mean {close[0]!r}?)"
            if close
            else (f" (known keys: {', '.join(known)})" if known else "")
        )
        return f"{path}: unknown key{hint}"
    if error_type in ("missing", "missing_argument"):
        return f"{path}: missing required key"
    if isinstance(cause, At):
        return f"{_join(path, cause.subpath)}: {cause.message}"
    if isinstance(cause, Exception):
        text = str(cause)
        # A dataclass __post_init__ names its own field ("gains.k_theta: ..."): prefix the
        # scenario key above it so the path is complete.
        head, _, rest = text.partition(":")
        if rest and re.fullmatch(r"[A-Za-z_][\w.\[\]]*", head):
            # "planner.degree: ..." raised for the key planner, or "failures[].time: ..."
            # for simulation.failures[0]: do not say the key twice.
            names = [part for part in loc if isinstance(part, str)]
            first = re.match(r"[A-Za-z_]\w*(\[\d*\])?", head)
            if names and first and first.group(0).split("[")[0] == names[-1]:
                return f"{path}{'.' if head[first.end() :].strip('.') else ''}" + (
                    f"{head[first.end() :].lstrip('.')}:{rest}"
                )
            return f"{_join(path, head)}:{rest}"
        return f"{path}: {text}" if path else text
    if error_type in ("model_type", "dataclass_type", "model_attributes_type"):
        return f"{path}: expected a mapping of keys, got {kind(error['input'])}"
    msg = error["msg"]
    msg = re.sub(r"^Input should be ", "expected ", msg)
    return f"{path or 'scenario'}: {msg}, got {kind(error['input'])}"


def one_line(err: ValidationError, root: type) -> ScenarioError:
    """The first problem of a pydantic ``ValidationError`` as a :class:`ScenarioError`."""
    errors = err.errors()
    line = message(errors[0], root)
    if len(errors) > 1:
        line += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
    return ScenarioError(line)
