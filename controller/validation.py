"""Leaf validation rules shared by every entry point: one rule per kind of value.

Each rule returns the value converted (``float`` or ``int``) or raises
:class:`InvalidValue`, a ``ValueError`` whose message is one line
``name: expected <what>, got <value>``::

    >>> positive(-3, "PlanningProblem.radius")
    Traceback (most recent call last):
    ...
    controller.validation.InvalidValue: PlanningProblem.radius: expected a finite number > 0, got -3

The Python API (dataclasses of :mod:`controller` and :mod:`planner`) names the field;
the scenario layer of :mod:`planner` calls the same rules with no name and puts the
YAML key path in front of ``expected ...`` itself. Booleans are never numbers here:
``True`` is refused where a number is wanted, as YAML's ``true`` is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "InvalidValue",
    "finite_number",
    "integer",
    "nonnegative",
    "number_in",
    "positive",
    "probability",
]


class InvalidValue(ValueError):
    """A value that breaks a rule: ``name: expected <expected>, got <value>``.

    Attributes
    ----------
    name : str
        What was checked (a field such as ``"simulation.dt"``), or ``""``.
    expected : str
        What the rule wants, e.g. ``"a finite number > 0"``.
    value : object
        What came.
    """

    def __init__(self, name: str, expected: str, value: Any) -> None:
        self.name = name
        self.expected = expected
        self.value = value
        text = f"expected {expected}, got {value!r}"
        super().__init__(f"{name}: {text}" if name else text)


def _is_real(value: Any) -> bool:
    return not isinstance(value, bool | np.bool_) and isinstance(value, int | float | np.number)


def finite_number(value: Any, name: str = "", expected: str = "a finite number") -> float:
    """A finite real number (not a boolean, not a string), as a float."""
    if not _is_real(value) or not math.isfinite(value):
        raise InvalidValue(name, expected, value)
    return float(value)


def nonnegative(value: Any, name: str = "", expected: str = "a finite number >= 0") -> float:
    """A finite number >= 0, as a float."""
    x = finite_number(value, name, expected)
    if x < 0.0:
        raise InvalidValue(name, expected, value)
    return x


def positive(value: Any, name: str = "", expected: str = "a finite number > 0") -> float:
    """A finite number > 0, as a float."""
    x = finite_number(value, name, expected)
    if x <= 0.0:
        raise InvalidValue(name, expected, value)
    return x


def number_in(
    value: Any,
    name: str,
    low: float,
    high: float,
    *,
    open_low: bool = True,
    open_high: bool = True,
    expected: str | None = None,
) -> float:
    """A finite number in the interval from ``low`` to ``high`` (open ends by default)."""
    if expected is None:
        expected = (
            f"a number in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
        )
    x = finite_number(value, name, expected)
    above = x > low if open_low else x >= low
    below = x < high if open_high else x <= high
    if not (above and below):
        raise InvalidValue(name, expected, value)
    return x


def probability(value: Any, name: str = "", expected: str = "a probability 0 < p < 1") -> float:
    """A probability strictly between 0 and 1, as a float."""
    return number_in(value, name, 0.0, 1.0, expected=expected)


def integer(
    value: Any,
    name: str = "",
    minimum: int = 0,
    maximum: int | None = None,
    *,
    integral_floats: bool = False,
    expected: str | None = None,
) -> int:
    """An integer in ``minimum..maximum``, as an int.

    Parameters
    ----------
    value : object
        What came.
    name : str
        What is checked, for the message.
    minimum, maximum : int
        The inclusive range; ``maximum`` None means no upper limit.
    integral_floats : bool
        Accept a float with an integral value (YAML ``3.0``); the Python API does not.
    expected : str, optional
        The wording of the message; defaults to ``an integer >= minimum`` (or
        ``an integer in minimum..maximum``).
    """
    if expected is None:
        expected = (
            f"an integer >= {minimum}" if maximum is None else f"an integer in {minimum}..{maximum}"
        )
    if isinstance(value, bool | np.bool_):
        raise InvalidValue(name, expected, value)
    if isinstance(value, int | np.integer):
        n = int(value)
    elif (
        integral_floats
        and isinstance(value, float)
        and math.isfinite(value)
        and value == int(value)
    ):
        n = int(value)
    else:
        raise InvalidValue(name, expected, value)
    if n < minimum or (maximum is not None and n > maximum):
        raise InvalidValue(name, expected, value)
    return n
