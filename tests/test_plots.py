"""The pictures say what is true and hide nothing: plan.png, tracking.png, animation.gif.

Each test draws a small case and checks the figure's content: which artists are there,
their labels, and that no two text boxes (or a text box and what it is about) overlap.
robots.png is tested with the report (tests/test_report.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from matplotlib.patches import Ellipse, Rectangle

import planner
from controller import TrackingOptions, track
from planner.corridor import search_corridor
from planner.plan_result import Plan
from planner.plots import plan_figure
from planner.rollout_plots import animation_frames, orientation_undefined, tracking_figure

#: A small plan that moves: 10 robots to a round goal (s1 = s2: theta undefined at T).
SMALL = {
    "name": "small",
    "robots": {
        "count": 10,
        "seed": 2,
        "initial": {"normal": {"mean": [3, 3], "cov": [[1, 0.3], [0.3, 0.5]]}},
    },
    "world": {"bounds": [0, 0, 30, 12], "corridor": [[[0, 0], [30, 0], [30, 12], [0, 12]]]},
    "goal": {"mu": [24, 6], "s": [0.6, 0.6]},
    "time": {"horizon": 2},
    "planner": {"max_mesh_refinements": 0},
    "simulation": {"dt": 0.01},
}


@pytest.fixture(scope="module")
def small_run():
    scenario = planner.load_scenario(SMALL)
    plan = planner.plan(scenario)
    assert plan.status == "verified", plan.diagnosis
    rollout = track(plan, scenario.initial_positions(), TrackingOptions(dt=0.01))
    return plan, rollout


def _boxes(fig, artists):
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    return [a.get_window_extent(renderer) for a in artists]


def _overlapping(boxes) -> list[tuple[int, int]]:
    return [
        (i, j)
        for i in range(len(boxes))
        for j in range(i + 1, len(boxes))
        if boxes[i].overlaps(boxes[j])
    ]


def _legend_handle(legend, label: str):
    texts = [t.get_text() for t in legend.get_texts()]
    return legend.legend_handles[texts.index(label)]


def test_an_infeasible_plan_png_is_one_map_with_the_goal_and_the_diagnosis_below_it() -> None:
    result = planner.plan(planner.load_scenario("radius-too-large"))
    assert result.status == "infeasible"
    fig, drawn = plan_figure(result)
    assert fig.axes == [drawn["map"]] and drawn["series"] == []  # no empty panels
    assert drawn["goal"] is not None and drawn["goal"].get_linestyle() == "--"
    assert drawn["diagnosis"].get_text().startswith("world.corridor[1]: too narrow")
    text, map_box, start = _boxes(fig, [drawn["diagnosis"], drawn["map"], drawn["start"]])
    assert not text.overlaps(map_box) and not text.overlaps(start)
    # The start region is an ellipse: so is its legend key.
    assert isinstance(_legend_handle(drawn["legend"], "start region"), Ellipse)


def test_plan_png_tells_time_by_a_colour_scale_not_by_labels_on_the_map(small_run) -> None:
    plan, _ = small_run
    fig, drawn = plan_figure(plan, snapshots=8)
    assert len(drawn["series"]) == 3
    on_map = [t.get_text() for t in drawn["map"].texts]
    assert not any(t.startswith("t=") for t in on_map), on_map
    times = drawn["snapshot_times"]
    assert times == pytest.approx(np.linspace(0.0, plan.duration, 8).tolist())
    assert drawn["time_colorbar"].get_ticks() == pytest.approx(times)
    assert drawn["goal"] is not None  # the round goal, dashed
    text_boxes = _boxes(fig, [t for t in drawn["map"].texts])
    assert _overlapping(text_boxes) == []


def test_the_legend_key_of_a_rectangle_is_a_rectangle() -> None:
    scenario = planner.load_scenario("paper-tunnel-rectangle")
    problem = scenario.to_problem()
    blank = Plan(status="infeasible", problem=problem, diagnosis="drawn without a solve")
    _, drawn = plan_figure(blank)
    handle = _legend_handle(drawn["legend"], "start region")
    assert isinstance(handle, Rectangle) and not isinstance(handle, Ellipse)


def test_an_automatic_corridor_labels_only_the_route_cells_and_not_on_each_other() -> None:
    scenario = planner.load_scenario("auto-maze")
    request = scenario.to_problem(
        cells=(planner.problem.Cell(shapely.box(*scenario.world.bounds), "b"),)
    )
    search = search_corridor(request, scenario.planner)
    route = list(search.routes[0].indices)
    assert len(search.cells) > len(route)  # cells off the route exist
    corridor = {
        "cells": [
            {"label": c.label, "vertices": np.asarray(c.polygon.exterior.coords)[:-1].tolist()}
            for c in search.cells
        ],
        "route": route,
    }
    problem = scenario.to_problem(cells=search.routes[0].cells)
    blank = Plan(
        status="infeasible", problem=problem, diagnosis="drawn without a solve", corridor=corridor
    )
    fig, drawn = plan_figure(blank)
    labels = [t for t in drawn["map"].texts]
    assert sorted(t.get_text() for t in labels) == sorted(search.cells[k].label for k in route)
    assert _overlapping(_boxes(fig, labels)) == []
    # Each label sits in its own cell.
    for text in labels:
        cell = next(c for c in search.cells if c.label == text.get_text())
        assert cell.polygon.covers(shapely.Point(text.xy))


def test_tracking_png_does_not_draw_theta_where_the_shape_is_a_circle(small_run) -> None:
    _, rollout = small_run
    undefined = orientation_undefined(rollout.reference) | orientation_undefined(rollout.states)
    assert undefined[-1]  # the goal is a circle
    assert not undefined[0]
    fig, drawn = tracking_figure(rollout, title="small")
    assert np.array_equal(drawn["theta_undefined"], undefined)
    theta_error = drawn["errors"].get_lines()[2]
    assert theta_error.get_label() == "theta"
    assert np.all(np.isnan(np.asarray(theta_error.get_ydata())[undefined]))
    theta_axes = drawn["axes"][2]
    for line in theta_axes.get_lines():
        assert np.all(np.isnan(np.asarray(line.get_ydata())[undefined]))
    defined = np.abs(np.delete(rollout.errors, 2, axis=1)).max()
    defined = max(defined, np.abs(rollout.errors[~undefined, 2]).max())
    assert drawn["max_error"] == pytest.approx(defined)
    assert "theta where defined" in fig.texts[0].get_text()


def test_the_animation_shows_goal_trail_and_time_at_a_pace_it_states(small_run) -> None:
    plan, rollout = small_run
    duration = float(rollout.record_times[-1])
    _, update, count, info = animation_frames(plan.problem, rollout, frames=60, fps=12)
    assert count == math.ceil(duration * 12 - 1e-9) + 1  # one frame per 1/12 s: real time
    assert info["speed"] == pytest.approx(1.0, rel=0.05)
    update(count - 1)
    title = info["title"].get_title()
    assert title.startswith(f"t = {duration:.2f} of {duration:.2f} s (real time)")
    assert title.endswith("all 10 robots")
    assert info["goal"] is not None and tuple(info["goal"].get_xydata()[0]) == (24.0, 6.0)
    trail = info["trail"].get_xydata()
    assert trail[-1] == pytest.approx(rollout.states[-1, :2])
    assert info["time_bar"].get_width() == pytest.approx(duration)
    region = info["region"]["region"]
    assert region.get_edgecolor()[:3] != pytest.approx((0.839, 0.153, 0.157), abs=0.01)  # not red
    # Fewer frames than the duration asks for: the GIF plays faster and says by how much.
    _, update, count, info = animation_frames(plan.problem, rollout, frames=9, robots=5, fps=12)
    update(0)
    assert count == 9 and info["speed"] == pytest.approx(duration / (8 / 12))
    assert f"({info['speed']:.3g}x real time), showing 5 of 10 robots" in info["title"].get_title()
