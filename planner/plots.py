"""Pictures of worlds, group regions and plans (``plan.png``).

Everything draws on a given matplotlib ``Axes`` or builds its own
:class:`matplotlib.figure.Figure` with the Agg canvas, so no pyplot state and no
display are needed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerPatch
from matplotlib.patches import Ellipse, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from controller import INDEX, Region, region_of
from planner.problem import Cell, PlanningProblem

__all__ = [
    "draw_region",
    "draw_world",
    "plan_figure",
    "plot_plan",
    "region_at",
    "widen_flat_axis",
]

_OBSTACLE = {"facecolor": "0.35", "edgecolor": "0.15", "linewidth": 0.8, "zorder": 2}
_CELL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:olive")
_STATUS_COLOR = {
    "verified": "tab:green",
    "infeasible": "tab:red",
    "solver_failed": "tab:red",
    "verification_failed": "tab:orange",
    "time_limit": "tab:orange",
}


#: Margins and gaps of plan.png's grid (fractions of the figure), room for the labels.
_PLAN_MARGINS = {"left": 0.04, "right": 0.99, "bottom": 0.08, "top": 0.95, "wspace": 0.22}


def _polygon_of(cell: Cell | shapely.Polygon) -> shapely.Polygon:
    return cell.polygon if isinstance(cell, Cell) else cell


def _vertices(poly: shapely.Polygon) -> np.ndarray:
    return np.asarray(poly.exterior.coords)


def _patch(poly: shapely.Polygon, **style: Any) -> PolygonPatch:
    return PolygonPatch(_vertices(poly), closed=True, **style)


def _label_point(cell: shapely.Polygon, neighbours: list[shapely.Polygon]) -> shapely.Point:
    """Where a cell's label goes: inside the part of the cell no other drawn cell covers
    (so the labels of overlapping cells do not sit on each other), else inside the cell."""
    own = cell.difference(shapely.union_all(neighbours)) if neighbours else cell
    if own.is_empty or own.area < 1e-6 * cell.area:
        own = cell
    parts = [p for p in shapely.get_parts(own) if isinstance(p, shapely.Polygon)]
    return max(parts, key=lambda p: p.area).representative_point() if parts else cell.centroid


def draw_world(
    ax: Axes,
    bounds: Sequence[float],
    obstacles: Iterable[shapely.Polygon] = (),
    cells: Iterable[Cell | shapely.Polygon] = (),
    route: Sequence[int] | None = None,
) -> None:
    """Draw the world box, the obstacles and the corridor cells on ``ax``.

    Parameters
    ----------
    ax : matplotlib Axes
    bounds : sequence of float, length 4
        (xmin, ymin, xmax, ymax).
    obstacles : iterable of shapely.Polygon
        Drawn filled grey.
    cells : iterable of Cell or shapely.Polygon
        Corridor cells, drawn as lightly tinted dashed outlines with their label, placed
        where no other drawn cell overlaps the cell.
    route : sequence of int, optional
        Indices into ``cells`` of a chosen route: these are drawn and labelled in route
        order; the other cells (e.g. the rest of an automatic corridor) only as their
        union, lightly, without outlines or labels.
    """
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    ax.add_patch(
        _patch(shapely.box(xmin, ymin, xmax, ymax), fill=False, edgecolor="k", linewidth=1.2)
    )
    cells = list(cells)
    labels = [c.label if isinstance(c, Cell) else f"cell {k}" for k, c in enumerate(cells)]
    cells = [_polygon_of(c) for c in cells]
    chosen = list(range(len(cells))) if route is None else list(route)
    # The cells off the route (the rest of an automatic corridor) as one light area,
    # their union: overlapping outlines would clutter the map.
    others = [poly for k, poly in enumerate(cells) if k not in chosen]
    if others:
        for part in shapely.get_parts(shapely.union_all(others)):
            if isinstance(part, shapely.Polygon) and not part.is_empty:
                ax.add_patch(_patch(part, facecolor="0.5", alpha=0.06, edgecolor="none", zorder=0))
    colors = [_CELL_COLORS[order % len(_CELL_COLORS)] for order in range(len(chosen))]
    if chosen:
        route_cells = [_vertices(cells[k]) for k in chosen]
        ax.add_collection(
            PolyCollection(route_cells, facecolors=colors, alpha=0.08, edgecolors="none", zorder=0)
        )
        ax.add_collection(
            PolyCollection(
                route_cells,
                facecolors="none",
                edgecolors=colors,
                linewidths=1.0,
                linestyles="--",
                zorder=1,
            )
        )
    for k, color in zip(chosen, colors, strict=True):
        c = _label_point(cells[k], [cells[j] for j in chosen if j != k])
        ax.annotate(
            labels[k],
            (c.x, c.y),
            color=color,
            fontsize=7,
            ha="center",
            va="center",
            alpha=0.9,
            zorder=1,
        )
    obstacles = [_vertices(poly) for poly in obstacles]
    if obstacles:
        ax.add_collection(
            PolyCollection(
                obstacles,
                facecolors=_OBSTACLE["facecolor"],
                edgecolors=_OBSTACLE["edgecolor"],
                linewidths=_OBSTACLE["linewidth"],
                zorder=_OBSTACLE["zorder"],
            )
        )
    pad = 0.02 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def draw_region(ax: Axes, region: Region, **style: Any) -> PolygonPatch:
    """Draw a group region (:class:`controller.Region`, grown by its radius) on ``ax``.

    Parameters
    ----------
    ax : matplotlib Axes
    region : controller.Region
    **style
        Patch properties (``edgecolor``, ``facecolor``, ``alpha``, ...). The default is
        a blue outline.

    Returns
    -------
    matplotlib.patches.Polygon
        The added patch.
    """
    defaults = {"edgecolor": "tab:blue", "linewidth": 1.0, "zorder": 3}
    if "facecolor" not in style:
        defaults["fill"] = False
    style = defaults | style
    patch = _patch(region.polygon(), **style)
    ax.add_patch(patch)
    return patch


def region_at(problem: PlanningProblem, a: np.ndarray) -> Region:
    """The group region of abstract state ``a`` for ``problem``, grown by the robot radius."""
    return region_of(
        a, problem.region, n=problem.n_robots, p=problem.probability, radius=problem.radius
    )


def _trajectory(plan: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, a) sampled densely from the plan, or None when it carries no trajectory.

    A failed plan may still carry the solver's last iterate (``has_trajectory``); it is
    drawn too, so the picture shows where the plan went wrong.
    """
    if not getattr(plan, "has_trajectory", False):
        return None
    duration = float(getattr(plan, "duration", math.nan))
    if not (math.isfinite(duration) and duration > 0):
        duration = float(plan.breakpoints[-1])
    if not (math.isfinite(duration) and duration > 0):
        return None
    t = np.linspace(0.0, duration, 400)
    a, _ = plan.sample(t)
    a = np.asarray(a, dtype=float)
    if not np.all(np.isfinite(a)):
        return None
    return t, a


def _phase_starts(plan: Any) -> list[float]:
    return [float(phase.start) for phase in plan.phases if phase.start > 0.0]


def _wrap(text: str, width: int = 110, max_lines: int = 4) -> str:
    words, lines, line = text.split(), [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    lines.append(line)
    return "\n".join(lines[:max_lines])


def widen_flat_axis(ax: Any, min_span: float = 0.1) -> None:
    """Give a y axis at least ``min_span`` of range, so a nearly constant curve reads as flat.

    Without it matplotlib zooms into round-off (ticks such as 0.699303886 ... 0.699303890).
    """
    lo, hi = ax.get_ylim()
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * min_span, mid + 0.5 * min_span)
    ax.ticklabel_format(axis="y", useOffset=False)


def _region_legend_handler(kind: str) -> HandlerPatch:
    """A legend key drawn as the region's shape: an ellipse for the ellipse (22), a
    rectangle for the spanning rectangle (21)."""

    def patch(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
        centre = (0.5 * width - xdescent, 0.5 * height - ydescent)
        if kind == "ellipse":
            return Ellipse(centre, width, 1.3 * height)
        return Rectangle((-xdescent, -ydescent), width, height)

    return HandlerPatch(patch_func=patch)


def _goal_region(plan: Any, problem: PlanningProblem) -> tuple[Region, str] | None:
    """The goal region to draw and its legend label, when the goal fixes mu and s."""
    goal = problem.goal
    if goal.mu is None or goal.s is None:
        return None
    label = "goal region"
    theta = goal.theta
    if theta is None:
        if math.isclose(goal.s[0], goal.s[1], rel_tol=1e-12):
            theta = 0.0  # a circle (or square): any orientation
        else:
            theta, label = 0.0, "goal region (orientation free; drawn at theta = 0)"
    return region_at(problem, np.array([*goal.mu, theta, *goal.s])), label


def _diagnosis_lines(text: str, width: int) -> str:
    """The diagnosis wrapped to ``width`` characters, at most 8 lines (then '...')."""
    lines = _wrap(text, width, max_lines=9).split("\n")
    return "\n".join(lines[:8] if len(lines) <= 8 else [*lines[:7], lines[7] + " ..."])


def plan_figure(plan: Any, *, snapshots: int = 8) -> tuple[Figure, dict[str, Any]]:
    """The figure of ``plan.png`` and what it drew (see :func:`plot_plan`).

    Returns
    -------
    fig : matplotlib.figure.Figure
    drawn : dict
        ``map`` (the world's Axes), ``series`` (the Axes of mu, theta, s; empty without a
        trajectory), ``start`` and ``goal`` (the region patches; goal None when the goal
        leaves mu or s free), ``snapshot_times`` (the instants drawn), ``time_colorbar``
        (the colour scale of the instants, or None), ``diagnosis`` (the Text under the
        map, or None), ``legend``.
    """
    if snapshots < 2:
        raise ValueError(f"snapshots: expected an integer >= 2, got {snapshots!r}")
    problem: PlanningProblem = plan.problem
    status = str(getattr(plan, "status", "unknown"))
    traj = _trajectory(plan)
    diagnosis = getattr(plan, "diagnosis", None)
    width_in = 13.0 if traj is not None else 9.0
    text = _diagnosis_lines(str(diagnosis), int(width_in * 12.5)) if diagnosis else None
    # Room under the map for the diagnosis, so that it covers nothing it is about.
    extra = 0.3 + 0.15 * (text.count("\n") + 1) if text else 0.0
    if traj is not None:
        height_in = 6.2 + extra
    else:  # the map alone: as tall as its aspect asks, so no band of the figure is empty
        xmin, ymin, xmax, ymax = (float(b) for b in problem.bounds)
        map_height = 0.9 * width_in * (ymax - ymin) / (xmax - xmin)
        height_in = min(max(map_height, 2.0), 8.0) + 0.9 + extra
    # Fixed margins rather than a layout engine: constrained layout lays out every tick
    # label once more before the drawing, for the same picture.
    fig = Figure(figsize=(width_in, height_in), dpi=110)
    FigureCanvasAgg(fig)
    margins = dict(_PLAN_MARGINS)
    margins["bottom"] = (0.5 + extra) / height_in
    margins["top"] = 1.0 - 0.35 / height_in
    if traj is not None:
        grid = fig.add_gridspec(3, 2, width_ratios=(1.55, 1.0), **margins)
        ax = fig.add_subplot(grid[:, 0])
    else:
        margins.pop("wspace")
        margins["left"] = 0.07
        ax = fig.add_subplot(fig.add_gridspec(1, 1, **margins)[0, 0])
    corridor = getattr(plan, "corridor", None) or {}
    if corridor.get("cells") and corridor.get("route") is not None:
        # An automatic corridor: the chosen route's cells, the others as a light area.
        found = [Cell(shapely.Polygon(c["vertices"]), c["label"]) for c in corridor["cells"]]
        draw_world(ax, problem.bounds, problem.obstacles, found, route=corridor["route"])
    else:
        draw_world(ax, problem.bounds, problem.obstacles, problem.cells)
    drawn: dict[str, Any] = {"map": ax, "series": [], "snapshot_times": [], "time_colorbar": None}

    start = draw_region(
        ax, region_at(problem, problem.start), edgecolor="k", linewidth=1.4, label="start region"
    )
    drawn["start"] = start
    handler = {start: _region_legend_handler(problem.region)}
    goal_region = _goal_region(plan, problem)
    drawn["goal"] = None
    if goal_region is not None:
        drawn["goal"] = draw_region(
            ax, goal_region[0], edgecolor="tab:red", linestyle="--", linewidth=1.2,
            label=goal_region[1],
        )  # fmt: skip
        handler[drawn["goal"]] = _region_legend_handler(problem.region)
    goal = problem.goal
    if goal.mu is not None:
        ax.plot(*goal.mu, marker="*", color="tab:red", markersize=12, zorder=5, label="goal mu")

    title = f"{problem.name}: {status}"
    if traj is not None:
        t, a = traj
        ax.plot(a[:, 0], a[:, 1], color="tab:red", linewidth=1.2, zorder=4, label="centroid mu(t)")
        # The instants are told by colour, on a colour scale beside the map (labels on
        # the map piled up where the group slows down or squeezes).
        cmap = ListedColormap(matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, 256)))
        norm = Normalize(0.0, float(t[-1]))
        times = np.linspace(0.0, t[-1], snapshots)
        for i, tk in enumerate(times):
            ak = plan.sample(float(tk))[0]
            width = 1.6 if i in (0, snapshots - 1) else 0.9
            draw_region(ax, region_at(problem, ak), edgecolor=cmap(norm(tk)), linewidth=width)
        drawn["snapshot_times"] = [float(tk) for tk in times]
        # A slim scale just right of the map (an inset follows the map's equal aspect).
        scale = fig.colorbar(
            ScalarMappable(norm=norm, cmap=cmap), cax=ax.inset_axes((1.01, 0.0, 0.018, 1.0)),
            ticks=times,
        )  # fmt: skip
        scale.ax.set_yticklabels([f"{tk:.3g}" for tk in times], fontsize=7)
        scale.set_label("t [s] of the regions", fontsize=8, labelpad=2)
        drawn["time_colorbar"] = scale
        cost = getattr(plan, "cost", None) or {}
        if "total" in cost:
            title += f", cost {cost['total']:.6g}"
        title += f", T = {t[-1]:.3g} s"
    title += f", N = {problem.n_robots}, {problem.region}"
    if problem.radius > 0:
        title += f", r = {problem.radius:g}"
    ax.set_title(title, fontsize=10, color=_STATUS_COLOR.get(status, "k"))
    drawn["legend"] = ax.legend(loc="upper left", fontsize=7, framealpha=0.8, handler_map=handler)
    drawn["diagnosis"] = None
    if text:
        drawn["diagnosis"] = fig.text(
            0.01,
            0.15 / height_in,
            text,
            fontsize=8,
            color="tab:red",
            va="bottom",
            ha="left",
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "tab:red"},
        )

    if traj is None:
        return fig, drawn
    series = (
        ("centroid", (("mu_x", "tab:blue"), ("mu_y", "tab:orange"))),
        ("orientation [rad]", (("theta", "tab:green"),)),
        ("variances", (("s1", "tab:purple"), ("s2", "tab:brown"))),
    )
    t, a = traj
    for row, (label, names) in enumerate(series):
        sub = fig.add_subplot(grid[row, 1])
        for name, color in names:
            sub.plot(t, a[:, INDEX[name]], color=color, label=name)
        for ts in _phase_starts(plan):
            sub.axvline(ts, color="0.6", linestyle="--", linewidth=0.8)
        sub.set_ylabel(label, fontsize=8)
        widen_flat_axis(sub)
        sub.legend(loc="best", fontsize=7)
        sub.grid(True, alpha=0.3)
        if row == len(series) - 1:
            sub.set_xlabel("t [s]")
        drawn["series"].append(sub)
    return fig, drawn


def plot_plan(plan: Any, path: str | Path, *, snapshots: int = 8) -> Path:
    """Write ``plan.png``: the world with the regions along the plan, and a(t).

    Left: bounds, obstacles, corridor cells (of an automatic corridor the route's cells,
    the rest as one light area), the start region, the goal region (dashed, when the
    goal fixes mu and s) and centre, the centroid path mu(t) and the region at
    ``snapshots`` instants coloured by time, with the colour scale beside the map.
    Right: three stacked time series, mu(t), theta(t) and s1(t), s2(t), with the phase
    boundaries dashed. A plan without a trajectory (e.g. infeasible before the solve)
    shows the world alone, at full width. A diagnosis is written under the map, where it
    covers nothing.

    Parameters
    ----------
    plan : planner.Plan
        Any status; reads ``problem``, ``status``, ``diagnosis``, ``duration``,
        ``sample(t)``, ``phases``, ``cost`` and ``corridor``.
    path : path
        The PNG file to write.
    snapshots : int
        Number of regions drawn along the path, >= 2.

    Returns
    -------
    Path
        ``path``.
    """
    fig, _ = plan_figure(plan, snapshots=snapshots)
    path = Path(path)
    fig.savefig(path)
    return path
