"""planner.diagnostics: each precheck finding on a small hand-made problem, by message.

Regions are the concentration ellipse (22) and spanning rectangle (21) of [BK04];
kappa = c(0.99) = 9.2103 for the ellipse, N - 1 for the rectangle.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import given
from hypothesis import strategies as st

from controller import concentration_constant
from planner.diagnostics import describe_violation, precheck
from planner.problem import Cell, GoalSpec, PlanningProblem

C = concentration_constant(0.99)  # 9.2103, [BK04] (22)


def _s(semi_axis: float, kappa: float = C) -> float:
    """Variance s with sqrt(kappa s) = semi_axis."""
    return semi_axis**2 / kappa


def _cells(*boxes, labels=None):
    labels = labels or [f"world.corridor[{k}]" for k in range(len(boxes))]
    return tuple(Cell(shapely.box(*b), label) for b, label in zip(boxes, labels, strict=True))


def _problem(**changes) -> PlanningProblem:
    """An L-shaped route around one obstacle; clean unless changed."""
    base = PlanningProblem(
        start=np.array([2.0, 2.0, 0.0, _s(1.0), _s(1.0)]),
        goal=GoalSpec(mu=(16.0, 8.0), s=(_s(1.0), _s(1.0))),
        region="ellipse",
        n_robots=100,
        probability=0.99,
        radius=0.2,
        cells=_cells((0.0, 0.0, 20.0, 4.0), (12.0, 0.0, 20.0, 10.0)),
        bounds=(0.0, 0.0, 20.0, 10.0),
        obstacles=(shapely.box(4.0, 5.0, 10.0, 10.0),),
        horizon=10.0,
    )
    return dataclasses.replace(base, **changes)


S_MIN = _s(0.3)  # thinnest allowed ellipse: half-axes 0.3 + r = 0.5, width 1.0


def test_clean_problem_has_no_findings():
    assert precheck(_problem(), S_MIN) == []


def test_start_crossing_an_obstacle_is_named_with_depth_largest_p_and_move():
    # Centre y = 4.2, semi-axis 1 + r = 1.2 in y: the top reaches 5.4, the obstacle starts
    # at y = 5, so it crosses by 0.4; about the same centre the semi-axes fit when
    # 4.2 + k + 0.2 <= 5, k = 0.6: c' = 0.36 c(0.99), p' = 1 - exp(-c'/2) = 0.809.
    problem = _problem(start=np.array([7.0, 4.2, 0.0, _s(2.0), _s(1.0)]))
    found = precheck(problem, S_MIN)
    assert found[0] == (
        "start: the start region (concentration ellipse, semi-axes 2 x 1, grown by the robot "
        "radius 0.2) is not inside free space: it crosses obstacle 0 by 0.4 (for an obstacle: "
        "the shortest move of the centre off it); about the same centre it fits with "
        "abstraction.probability <= 0.809 (semi-axes 1.2 x 0.6); it fits moved by (0, -0.4) "
        "to (7, 3.8)"
    )


def test_start_outside_the_first_cell_names_the_edge():
    # Centre y = 3, half-axis 1 + r = 1.2 in y: crosses the top edge y = 4 by 0.2.
    problem = _problem(start=np.array([2.0, 3.0, 0.0, _s(1.0), _s(1.0)]))
    found = precheck(problem, S_MIN)
    assert found == [
        "start: the concentration ellipse (semi-axes 1 x 1) is not inside the first cell "
        "world.corridor[0]: it crosses the edge from (20, 4) to (0, 4) by 0.2; it fits the "
        "cell with its centre moved by (0, -0.2) to (2, 2.8)"
    ]


def test_start_leaving_the_bounds_is_named():
    # Centre x = 0.5, semi-axis 1 + r = 1.2: 0.7 past x = 0; k = 0.3 fits: p' = 0.339.
    problem = _problem(start=np.array([0.5, 2.0, 0.0, _s(1.0), _s(1.0)]))
    found = precheck(problem, S_MIN)
    assert found[0] == (
        "start: the start region (concentration ellipse, semi-axes 1 x 1, grown by the robot "
        "radius 0.2) is not inside free space: it crosses the left side of the bounds (x = 0) "
        "by 0.7; about the same centre it fits with abstraction.probability <= 0.339 "
        "(semi-axes 0.3 x 0.3); it fits moved by (0.7, 0) to (1.2, 2)"
    )
    assert any("crosses the edge from (0, 4) to (0, 0) by 0.7" in f for f in found), found


def test_start_too_large_for_the_room_fits_nowhere():
    # Semi-axes 5 + r = 5.2 in a cell 4 high: no centre fits the cell or free space.
    problem = _problem(start=np.array([2.0, 2.0, 0.0, _s(5.0), _s(5.0)]))
    found = precheck(problem, S_MIN)
    assert found[0].endswith("at this size it fits nowhere in free space"), found
    assert "crosses obstacle 0 by 1.59" in found[0]  # hypot(2, 3) = 3.61 from (4, 5): 5.2 - 3.61
    assert found[1].endswith("at this size it fits nowhere in the cell (4 wide)"), found


def test_start_below_s_min():
    found = precheck(_problem(), _s(1.5))
    assert any(
        f.startswith(
            "start: min(s1, s2) = 0.109 is below the planner's minimum variance s_min = 0.244"
        )
        for f in found
    ), found


def test_goal_centre_outside_the_last_cell():
    found = precheck(_problem(goal=GoalSpec(mu=(8.0, 2.0))), S_MIN)
    assert found == [
        "goal.mu: the goal centre (8, 2) is not inside the last cell world.corridor[1]"
    ]


def test_goal_shape_fixed_orientation_does_not_fit_but_free_orientation_does():
    # A goal ellipse 3.5 x 1 at (16, 5) in the last cell (x in [12, 20], width 8): along x
    # it needs 2 (3.5 + 0.2) = 7.4 < 8 -- fits; at theta = pi/2 along y it fits too
    # (height 10); a 4.5-long ellipse only fits along y.
    long = (_s(4.5), _s(1.0))
    fixed = _problem(goal=GoalSpec(mu=(16.2, 5.0), theta=0.0, s=long))
    found = precheck(fixed, S_MIN)
    assert found == [
        "goal: the concentration ellipse (semi-axes 4.5 x 1) at (16.2, 5) at theta = 0 rad is "
        "not inside the last cell world.corridor[1]: it crosses the edge from (20, 0) to "
        "(20, 10) by 0.9; at this size it fits nowhere in the cell (8 wide)"
    ]
    free = _problem(goal=GoalSpec(mu=(16.2, 5.0), s=long))
    assert precheck(free, S_MIN) == []


def test_goal_shape_free_orientation_that_never_fits():
    too_big = (_s(5.5), _s(4.5))
    found = precheck(_problem(goal=GoalSpec(mu=(16.0, 5.0), s=too_big)), S_MIN)
    assert len(found) == 1
    assert found[0].startswith(
        "goal: the concentration ellipse (semi-axes 5.5 x 4.5) at (16, 5) even at its best "
        "orientation (theta = "
    )
    assert "is not inside the last cell world.corridor[1]" in found[0]


def test_goal_circle_is_checked_without_orientation():
    found = precheck(_problem(goal=GoalSpec(mu=(16.0, 5.0), s=(_s(4.2), _s(4.2)))), S_MIN)
    assert len(found) == 1 and "(a circle: orientation does not matter)" in found[0], found


def test_goal_shape_with_free_centre():
    # The last cell is 8 wide and 10 high: a 4.9 x 3.5 ellipse fits only across it.
    fits = _problem(goal=GoalSpec(s=(_s(4.5), _s(3.5))))
    assert precheck(fits, S_MIN) == []
    fixed_theta = _problem(goal=GoalSpec(theta=0.0, s=(_s(4.5), _s(3.5))))
    assert precheck(fixed_theta, S_MIN) == [
        "goal.s: the concentration ellipse (semi-axes 4.5 x 3.5) does not fit in the last cell "
        "world.corridor[1] at the goal orientation (the cell is 8 wide)"
    ]
    never = _problem(goal=GoalSpec(s=(_s(5.5), _s(4.5))))
    assert precheck(never, S_MIN) == [
        "goal.s: the concentration ellipse (semi-axes 5.5 x 4.5) does not fit in the last cell "
        "world.corridor[1] at any orientation (the cell is 8 wide)"
    ]


def test_consecutive_cells_that_do_not_overlap():
    cells = _cells((0.0, 0.0, 11.0, 4.0), (12.0, 0.0, 20.0, 10.0))
    found = precheck(_problem(cells=cells), S_MIN)
    assert found == [
        "world.corridor[0] and world.corridor[1]: consecutive cells do not overlap, so the group "
        "cannot pass from one to the next"
    ]


def test_cell_too_narrow_reports_needed_and_available_width():
    # The thinnest allowed ellipse: half-axes sqrt(c s_min) + r = 0.3 + 0.2, width 1.0.
    cells = _cells((0.0, 0.0, 20.0, 4.0), (12.0, 3.2, 20.0, 4.0), (12.0, 0.0, 20.0, 10.0))
    found = precheck(_problem(cells=cells), S_MIN)
    assert (
        "world.corridor[1]: too narrow for the group: the thinnest allowed concentration "
        "ellipse needs a width of 1, the cell is 0.8 wide"
    ) in found
    # Its overlaps are no wider than the cell: not reported a second time.
    assert not any(f.startswith("the overlap of") for f in found), found
    assert len(found) == 1


def test_overlap_too_narrow_for_the_rectangle():
    # Rectangle: kappa = N - 1 = 99; sqrt(99 s_min) + r = 0.5 needs a width of 1.
    problem = _problem(
        region="rectangle",
        start=np.array([2.0, 2.0, 0.0, _s(1.0, 99.0), _s(1.0, 99.0)]),
        goal=GoalSpec(mu=(16.0, 8.0)),
        cells=_cells((0.0, 0.0, 12.6, 4.0), (12.0, 0.0, 20.0, 10.0)),
    )
    found = precheck(problem, _s(0.3, 99.0))
    assert found == [
        "the overlap of world.corridor[0] and world.corridor[1]: too narrow for the group: the "
        "thinnest allowed spanning rectangle needs a width of 1, the overlap is 0.6 wide"
    ]


def test_cell_crossing_an_obstacle():
    cells = _cells((0.0, 0.0, 20.0, 6.0), (12.0, 0.0, 20.0, 10.0))
    found = precheck(_problem(cells=cells), S_MIN)
    assert found == [
        "world.corridor[0]: the cell crosses obstacle 0 (area 6): keeping the group in the cell "
        "would not keep it clear of the obstacle"
    ]


def test_s_min_must_be_positive():
    with pytest.raises(ValueError, match=r"s_min: expected a finite number > 0, got -1"):
        precheck(_problem(), -1)


def _through_top_edge():
    """Samples moving up in phase 1 until the ellipse pokes through y = 10 at t = 1."""
    problem = _problem()
    m = 11
    times = np.linspace(0.0, 1.0, m)
    y = np.linspace(6.0, 9.0, m)
    states = np.column_stack(
        [np.full(m, 16.0), y, np.zeros(m), np.full(m, _s(1.0)), np.full(m, S_MIN)]
    )
    return problem, times, states, np.ones(m, dtype=int)


def test_describe_violation_names_cell_edge_time_and_amount():
    problem, times, states, phases = _through_top_edge()
    # Half-axis in y: sqrt(c s_min) + r = 0.5; at y = 9 it stays inside y <= 10 by 0.5.
    # Raise the last sample to y = 9.8: crosses by 0.3.
    states[-1, 1] = 9.8
    text = describe_violation(problem, times, states, phases)
    assert text == (
        "the largest containment violation is in phase 1 (world.corridor[1]) at t = 1.000 s: "
        "the concentration ellipse crosses the edge from (20, 10) to (12, 10) by 0.3"
    )
    squeezed = describe_violation(problem, times, states, phases, s_min=S_MIN)
    assert squeezed.endswith(
        "; there s2 = 0.00977 sits on its lower bound s_min = 0.00977, so the group cannot be "
        "squeezed further"
    )


def test_describe_violation_in_phase_zero_names_other_edge():
    problem = _problem()
    states = np.array([[19.5, 2.0, math.pi / 2, _s(1.0), _s(0.5)]])  # x half-width 0.5 + 0.2
    text = describe_violation(problem, [2.5], states, [0])
    assert text.startswith(
        "the largest containment violation is in phase 0 (world.corridor[0]) at t = 2.500 s"
    )
    assert "crosses the edge from (20, 0) to (20, 4) by 0.2" in text


def test_describe_violation_without_violation():
    problem, times, states, phases = _through_top_edge()
    text = describe_violation(problem, times, states, phases)
    assert text.startswith("no containment constraint is violated on the 11 samples; the tightest")
    assert "0.5 from the edge from (20, 10) to (12, 10)" in text


def test_degenerate_start_is_named_without_building_a_region():
    found = precheck(_problem(start=np.array([2.0, 2.0, 0.0, 0.1, 0.0])), S_MIN)
    assert found == [
        "start: the shape is degenerate (s1 = 0.1, s2 = 0; expected both > 0, [BK04] Remark 4)"
    ]


def test_cell_leaving_the_world_bounds():
    cells = _cells((0.0, 0.0, 20.0, 4.0), (12.0, 0.0, 21.0, 10.0))
    found = precheck(_problem(cells=cells), S_MIN)
    assert found == ["world.corridor[1]: the cell leaves the world bounds (0.0, 0.0, 20.0, 10.0)"]


def test_describe_violation_of_a_degenerate_sample():
    problem, times, states, phases = _through_top_edge()
    states[3, 4] = -1e-3
    text = describe_violation(problem, times, states, phases)
    assert text == (
        "at t = 0.300 s (phase 1, world.corridor[1]) the shape is degenerate or not finite: "
        "s1 = 0.1086, s2 = -0.001"
    )


def _half_third_digit(x: float) -> float:
    """Half a unit of the third significant digit of x (the rounding of ``:.3g``)."""
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - 2)


@given(
    ratio=st.floats(0.95, 1.05) | st.floats(0.3, 3.0),
    semi=st.floats(0.05, 2.0),
    radius=st.floats(0.0, 1.0),
    angle=st.floats(-math.pi, math.pi),
    kind=st.sampled_from(["ellipse", "rectangle"]),
)
def test_width_finding_iff_the_thinnest_region_cannot_fit(ratio, semi, radius, angle, kind):
    # One rotated strip cell, 40 long, of width ratio * need; the start sits in its middle.
    # The thinnest allowed region has half-axes sqrt(kappa s_min) + r = semi + r.
    kappa = C if kind == "ellipse" else 99.0
    need = 2.0 * (semi + radius)
    width = ratio * need
    strip = shapely.affinity.rotate(
        shapely.box(-20.0, -width / 2, 20.0, width / 2), angle, origin=(0, 0), use_radians=True
    )
    tiny = 1e-3 * min(width, 2 * semi)
    problem = PlanningProblem(
        start=np.array([0.0, 0.0, angle, _s(tiny, kappa), _s(tiny, kappa)]),
        goal=GoalSpec(mu=(0.0, 0.0)),
        region=kind,
        n_robots=100,
        probability=0.99,
        radius=0.0,
        cells=(Cell(strip, "world.corridor[0]"),),
        bounds=(-50.0, -50.0, 50.0, 50.0),
        horizon=1.0,
    )
    problem = dataclasses.replace(problem, radius=radius)
    found = precheck(problem, _s(semi, kappa))
    narrow = [f for f in found if "too narrow" in f]
    if width < need * (1.0 - 1e-4):
        assert len(narrow) == 1
        match = re.fullmatch(
            r"world\.corridor\[0\]: too narrow for the group: the thinnest allowed "
            r"(concentration ellipse|spanning rectangle) needs a width of (\S+), "
            r"the cell is (\S+) wide",
            narrow[0],
        )
        assert match, narrow[0]
        # Three significant digits: within half a unit of the third digit of the drawn
        # widths; the cell's width is the inscribed disc's plus its accuracy (1e-6 of the
        # cell's 40-long extent, added so that a width is never under-reported).
        assert abs(float(match[2]) - need) <= _half_third_digit(need)
        accuracy = 2.0 * 1e-6 * 40.0
        assert abs(float(match[3]) - width) <= _half_third_digit(width) + accuracy
    elif width > need * (1.0 + 1e-4):
        assert narrow == [], found


def _tight_start(h1: float) -> PlanningProblem:
    """A start ellipse with semi-axes h1 x 2 at (7, 5) in the cell x in [2, 12]: it fits
    with 5 - h1 of room at both ends (the cell edges are not walls)."""
    return PlanningProblem(
        start=np.array([7.0, 5.0, 0.0, _s(h1), _s(2.0)]),
        goal=GoalSpec(mu=(30.0, 5.0)),
        region="ellipse",
        n_robots=20,
        probability=0.99,
        radius=0.0,
        cells=_cells((2, 0, 12, 10), (8, 0, 40, 10), labels=["cell 0", "cell 1"]),
        bounds=(0.0, 0.0, 40.0, 10.0),
        horizon=10.0,
    )


def test_precheck_tests_the_exact_start_region_not_the_inflated_one():
    # 5e-3 of room: less than the planner's default region_inflation 2e-3 of the
    # semi-axis (1e-2), but the exact region fits, so the precheck finds nothing.
    assert precheck(_tight_start(4.995), 1e-3) == []
    # Over the edge by 1e-6 (just above the 1e-9 relative tolerance): found, by how much.
    found = precheck(_tight_start(5.0 + 1e-6), 1e-3)
    assert len(found) == 1 and "is not inside the first cell cell 0" in found[0]
    assert "by 1.00e-06" in found[0]
