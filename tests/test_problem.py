"""PlanningProblem refuses every bad field through the Python API, naming the field.

The rules are those of the scenario file (controller.validation), so a value that the
YAML path refuses is refused here too, before it reaches the region maths of [BK04]
(21), (22).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import shapely

from planner.problem import Cell, GoalSpec, PlanningProblem

GOOD = {
    "start": np.array([1.0, 1.0, 0.0, 0.1, 0.05]),
    "goal": GoalSpec(mu=(3.0, 1.0)),
    "region": "ellipse",
    "n_robots": 10,
    "probability": 0.9,
    "radius": 0.1,
    "cells": (Cell(shapely.box(0, 0, 4, 2), "room"),),
    "bounds": (0.0, 0.0, 4.0, 2.0),
    "horizon": 5.0,
}

# (field, bad value, the whole message)
BAD = [
    ("radius", -3, "PlanningProblem.radius: expected a finite number >= 0, got -3"),
    ("radius", math.nan, "PlanningProblem.radius: expected a finite number >= 0, got nan"),
    ("probability", 1.5, "PlanningProblem.probability: expected a probability 0 < p < 1, got 1.5"),
    ("probability", 0, "PlanningProblem.probability: expected a probability 0 < p < 1, got 0"),
    ("n_robots", 2, "PlanningProblem.n_robots: expected an integer >= 3, got 2"),
    ("n_robots", 10.0, "PlanningProblem.n_robots: expected an integer >= 3, got 10.0"),
    ("n_robots", True, "PlanningProblem.n_robots: expected an integer >= 3, got True"),
    (
        "start",
        [1.0, 2.0],
        "PlanningProblem.start: expected a finite abstract state of shape (5,) "
        "(mu_x, mu_y, theta, s1, s2), got [1.0, 2.0]",
    ),
    (
        "start",
        np.array([1.0, 1.0, math.nan, 0.1, 0.05]),
        "PlanningProblem.start: expected a finite abstract state of shape (5,) "
        "(mu_x, mu_y, theta, s1, s2), got array([1.  , 1.  ,  nan, 0.1 , 0.05])",
    ),
    ("goal", {"mu": (1, 1)}, "PlanningProblem.goal: expected a GoalSpec, got {'mu': (1, 1)}"),
    (
        "goal",
        GoalSpec(mu=(1.0, math.inf)),
        "PlanningProblem.goal.mu: expected a point (x, y) of two finite numbers, got (1.0, inf)",
    ),
    (
        "goal",
        GoalSpec(theta=math.nan),
        "PlanningProblem.goal.theta: expected a finite number, got nan",
    ),
    (
        "goal",
        GoalSpec(s=(1.0, 0.0)),
        "PlanningProblem.goal.s: expected two variances (s1, s2), both finite and > 0, "
        "got (1.0, 0.0)",
    ),
    ("region", "disc", "PlanningProblem.region: expected 'rectangle' or 'ellipse', got 'disc'"),
    ("cells", (), "PlanningProblem.cells: expected a non-empty tuple of Cell, got ()"),
    ("cells", ("room",), "PlanningProblem.cells[0]: expected a Cell, got 'room'"),
    (
        "bounds",
        (0.0, 0.0, -1.0, 2.0),
        "PlanningProblem.bounds: expected (xmin, ymin, xmax, ymax) with xmin < xmax and "
        "ymin < ymax, got (0.0, 0.0, -1.0, 2.0)",
    ),
    (
        "obstacles",
        ((0, 0),),
        "PlanningProblem.obstacles: expected a tuple of shapely.Polygon, got ((0, 0),)",
    ),
    ("horizon", -1.0, "PlanningProblem.horizon: expected a duration > 0 s or None, got -1.0"),
    ("horizon", math.inf, "PlanningProblem.horizon: expected a duration > 0 s or None, got inf"),
    (
        "energy_weight",
        -1.0,
        "PlanningProblem.energy_weight: expected a finite number >= 0, got -1.0",
    ),
    ("time_weight", "1", "PlanningProblem.time_weight: expected a finite number >= 0, got '1'"),
    ("name", 7, "PlanningProblem.name: expected a string, got 7"),
    # The caps of planner.limits, as in the scenario file (issue 8 items 9, 10): a horizon
    # of 1e-300 s gave a non-finite cost, goal.theta 1e300 an OverflowError in the solve.
    (
        "horizon",
        1e-300,
        "PlanningProblem.horizon: expected a duration from 1e-06 to 1e+09 s (the caps in "
        "planner.limits) or None, got 1e-300",
    ),
    (
        "goal",
        GoalSpec(theta=1e300, s=(0.2, 0.1)),
        "PlanningProblem.goal.theta: expected an angle with |theta| <= 1e+06 rad, got 1e+300",
    ),
    (
        "goal",
        GoalSpec(mu=(1e300, 1.0)),
        "PlanningProblem.goal.mu: expected a point (x, y) with |x|, |y| <= 1e+09, got "
        "(1e+300, 1.0)",
    ),
    (
        "bounds",
        (-1e300, 0.0, 1e300, 2.0),
        "PlanningProblem.bounds: expected coordinates with |x|, |y| <= 1e+09, got "
        "(-1e+300, 0.0, 1e+300, 2.0)",
    ),
]


@pytest.mark.parametrize(
    ("field", "value", "message"), BAD, ids=[f"{r[0]}-{i}" for i, r in enumerate(BAD)]
)
def test_bad_field_is_named(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError) as info:
        PlanningProblem(**{**GOOD, field: value})
    assert str(info.value) == message


def test_free_horizon_needs_a_time_weight() -> None:
    with pytest.raises(ValueError) as info:
        PlanningProblem(**{**GOOD, "horizon": None})
    assert str(info.value) == (
        "PlanningProblem.time_weight: expected a weight > 0 when the horizon is free (None), "
        "got 0.0"
    )


def test_both_weights_zero_is_refused() -> None:
    with pytest.raises(
        ValueError, match=re.escape("PlanningProblem.energy_weight: expected energy")
    ):
        PlanningProblem(**{**GOOD, "energy_weight": 0.0})


def test_good_problem_normalises_sequences() -> None:
    problem = PlanningProblem(**{**GOOD, "cells": list(GOOD["cells"]), "bounds": [0, 0, 4, 2]})
    assert problem.cells == GOOD["cells"]
    assert problem.bounds == (0.0, 0.0, 4.0, 2.0)
    assert problem.obstacles == ()
