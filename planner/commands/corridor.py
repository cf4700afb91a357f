"""``swarmplan corridor SCENARIO [--out DIR]``: the automatic corridor of a map, without planning.

Finds the convex cells of free space, their graph and the best route from the start
region to the goal (:func:`planner.corridor.find_corridor`), prints a summary and writes
``corridor.png`` (world, obstacles, cells, route) and ``corridor.json`` (cells as vertex
lists, graph edges, routes, diagnosis) as the folder's new set (:mod:`planner.output`).
The map is decomposed even when the scenario also gives a hand-made ``world.corridor``
(which ``swarmplan plan`` would use).

Exit 0 when a route wide enough for the group was found, 1 when none (the diagnosis is
printed on stderr and saved in corridor.json), 2 for bad input (nothing is written).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.commands import (
    add_output_arguments,
    add_override_arguments,
    add_scenario_argument,
    describe,
    load_from_args,
    open_output,
    plural,
    progress_of,
    say,
    warn,
)

if TYPE_CHECKING:  # numpy, shapely and matplotlib load when the command runs
    from controller import Region
    from planner.corridor import CorridorSearch
    from planner.scenario import Scenario

__all__ = ["OUTPUT_FILES", "corridor_inputs", "plot_corridor", "register", "run_corridor"]

#: Files this command owns in the output folder.
OUTPUT_FILES = ("corridor.png", "corridor.json")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``corridor`` subcommand."""
    parser = subparsers.add_parser(
        "corridor",
        help="show the automatic convex cells and route of a scenario's map, without planning",
        description=describe(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_argument(parser)
    add_output_arguments(parser)
    add_override_arguments(parser, planning=False)
    parser.set_defaults(handler=run_corridor)


def corridor_inputs(scenario: Scenario) -> dict[str, Any]:
    """The arguments of :func:`find_corridor` for a scenario, as ``swarmplan plan`` sets them.

    They come from the scenario's problem (:func:`planner.corridor.corridor_arguments`):
    the start region of phi(q(0)), the goal region when the goal fixes the shape (free to
    turn when it leaves theta free) and ``min_width`` from the scenario's ``planner:``
    options.

    Raises
    ------
    ScenarioError
        When the goal has no centroid ``goal.mu`` to route to.
    """
    import shapely

    from planner.corridor import corridor_arguments
    from planner.problem import Cell
    from planner.scenario import ScenarioError

    if scenario.goal_spec().mu is None:
        raise ScenarioError(
            "goal.mu: expected a goal centroid for the automatic corridor to route to, got none"
        )
    bounds_cell = Cell(shapely.box(*scenario.world.bounds), "world.bounds")
    return corridor_arguments(scenario.to_problem(cells=(bounds_cell,)), scenario.planner)


def plot_corridor(
    search: CorridorSearch,
    inputs: dict[str, Any],
    path: Path,
    title: str = "",
) -> None:
    """Write a picture of the cells, the best route and the start and goal regions."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from planner.plots import draw_region, draw_world

    figure = Figure(figsize=(8.0, 6.0))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    route = search.routes[0] if search.routes else None
    draw_world(
        ax,
        inputs["bounds"],
        inputs["obstacles"],
        cells=search.cells,
        route=None if route is None else list(route.indices),
    )
    start_region: Region = inputs["start_region"]
    draw_region(ax, start_region, edgecolor="tab:blue", linewidth=1.2)
    goal_region: Region | None = inputs["goal_region"]
    if goal_region is not None:
        if route is not None and route.goal_theta is not None:  # the goal turned to fit
            goal_region = replace(goal_region, theta=route.goal_theta)
        draw_region(ax, goal_region, edgecolor="tab:green", linewidth=1.2)
    gx, gy = inputs["goal_center"]
    ax.plot([gx], [gy], marker="x", color="tab:green", zorder=4)
    if route is not None and route.waypoints:
        xy = np.asarray(route.waypoints)
        ax.plot(xy[:, 0], xy[:, 1], "-o", color="tab:red", markersize=3, linewidth=1.2, zorder=4)
        status = f"best route: {route_words(route, search.min_width)}"
    else:
        status = f"no route: {search.diagnosis}"
    ax.set_title(
        f"{title}: {plural(len(search.cells), 'cell')}, "
        f"{plural(len(search.edges), 'overlap')} wide enough\n{status}",
        fontsize=8,
    )
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def route_words(route: Any, min_width: float) -> str:
    """A route in words: its cells, its narrowest overlap against the group's width."""
    return (
        f"cells {list(route.indices)}, narrowest overlap {route.narrowest_gap:.2f} wide "
        f"(the group needs >= {min_width:.2f})"
    )


def run_corridor(args: argparse.Namespace) -> int:
    """Run ``swarmplan corridor``; returns the exit code."""
    from planner.corridor import find_corridor

    scenario = load_from_args(args)
    with open_output(args, scenario, "corridor") as output:
        out = output.given
        inputs = corridor_inputs(scenario)
        with progress_of(args).stage("finding the corridor"):
            search = find_corridor(**inputs)
        data = search.to_json_dict()
        data["run_id"] = output.run_id
        data["scenario"] = scenario.name
        data["scenario_source"] = str(args.scenario)
        data["hand_made_corridor"] = not scenario.automatic_corridor
        with progress_of(args).stage("drawing corridor.png"):
            plot_corridor(search, inputs, output.path / "corridor.png", title=scenario.name)
        (output.path / "corridor.json").write_text(json.dumps(data, indent=1, allow_nan=False))
        output.commit()
    summary = (
        f"{scenario.name}: {plural(len(search.cells), 'convex cell')}, "
        f"{plural(len(search.edges), 'overlap')} at least {search.min_width:.2f} wide "
        "(the group's thinnest width), "
    )
    if search.routes:
        best = search.routes[0]
        summary += (
            f"best of {plural(len(search.routes), 'route')}: "
            f"{route_words(best, search.min_width)}, estimated cost {best.estimated_cost:.1f}"
        )
    else:
        summary += "no route"
    say(args, f"{summary}, {search.seconds:.3f} s -> {out}")
    if not search.routes:
        warn(f"{scenario.name}: {search.diagnosis}")
        return 1
    return 0
