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
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

from controller import INDEX, Region, region_of
from planner.problem import Cell, PlanningProblem

__all__ = ["draw_region", "draw_world", "plot_plan", "region_at", "widen_flat_axis"]

_OBSTACLE = {"facecolor": "0.35", "edgecolor": "0.15", "linewidth": 0.8, "zorder": 2}
_CELL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:olive")
_STATUS_COLOR = {
    "verified": "tab:green",
    "infeasible": "tab:red",
    "solver_failed": "tab:red",
    "verification_failed": "tab:orange",
}


#: Margins and gaps of plan.png's grid (fractions of the figure), room for the labels.
_PLAN_MARGINS = {"left": 0.04, "right": 0.99, "bottom": 0.08, "top": 0.95, "wspace": 0.1}


def _polygon_of(cell: Cell | shapely.Polygon) -> shapely.Polygon:
    return cell.polygon if isinstance(cell, Cell) else cell


def _vertices(poly: shapely.Polygon) -> np.ndarray:
    return np.asarray(poly.exterior.coords)


def _patch(poly: shapely.Polygon, **style: Any) -> PolygonPatch:
    return PolygonPatch(_vertices(poly), closed=True, **style)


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
        Corridor cells, drawn as lightly tinted outlines with their index.
    route : sequence of int, optional
        Indices into ``cells`` of a chosen route: these are drawn solid and numbered
        in route order, the other cells faint (e.g. the rest of an automatic corridor).
    """
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    ax.add_patch(
        _patch(shapely.box(xmin, ymin, xmax, ymax), fill=False, edgecolor="k", linewidth=1.2)
    )
    cells = list(cells)
    labels = [c.label if isinstance(c, Cell) else f"cell {k}" for k, c in enumerate(cells)]
    cells = [_polygon_of(c) for c in cells]
    chosen = list(range(len(cells))) if route is None else list(route)
    # One collection per style rather than a patch per polygon: fewer artists to draw.
    others = [_vertices(poly) for k, poly in enumerate(cells) if k not in chosen]
    if others:
        ax.add_collection(
            PolyCollection(
                others, facecolors="none", edgecolors="0.7", linewidths=0.5, linestyles=":"
            )
        )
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
        poly = cells[k]
        c = poly.representative_point()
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


def _wrap(text: str, width: int = 110) -> str:
    words, lines, line = text.split(), [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    lines.append(line)
    return "\n".join(lines[:4])


def widen_flat_axis(ax: Any, min_span: float = 0.1) -> None:
    """Give a y axis at least ``min_span`` of range, so a nearly constant curve reads as flat.

    Without it matplotlib zooms into round-off (ticks such as 0.699303886 ... 0.699303890).
    """
    lo, hi = ax.get_ylim()
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * min_span, mid + 0.5 * min_span)
    ax.ticklabel_format(axis="y", useOffset=False)


def plot_plan(plan: Any, path: str | Path, *, snapshots: int = 8) -> Path:
    """Write ``plan.png``: the world with the regions along the plan, and a(t).

    Left: bounds, obstacles, corridor cells, the centroid path mu(t), the region at
    ``snapshots`` instants (the start and end emphasised) and the goal centre. Right:
    three stacked time series, mu(t), theta(t) and s1(t), s2(t), with the phase
    boundaries dashed. A plan without a trajectory (e.g. infeasible before the solve)
    shows the world, the start region and the diagnosis.

    Parameters
    ----------
    plan : planner.Plan
        Any status; reads ``problem``, ``status``, ``diagnosis``, ``duration``,
        ``sample(t)``, ``phases`` and ``cost``.
    path : path
        The PNG file to write.
    snapshots : int
        Number of regions drawn along the path, >= 2.

    Returns
    -------
    Path
        ``path``.
    """
    if snapshots < 2:
        raise ValueError(f"snapshots: expected an integer >= 2, got {snapshots!r}")
    problem: PlanningProblem = plan.problem
    status = str(getattr(plan, "status", "unknown"))
    # Fixed margins rather than a layout engine: constrained layout lays out every tick
    # label once more before the drawing, for the same picture.
    fig = Figure(figsize=(13.0, 6.2), dpi=110)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.55, 1.0), **_PLAN_MARGINS)
    ax = fig.add_subplot(grid[:, 0])
    corridor = getattr(plan, "corridor", None) or {}
    if corridor.get("cells") and corridor.get("route") is not None:
        # An automatic corridor: every cell found, faint, and the chosen route solid.
        found = [Cell(shapely.Polygon(c["vertices"]), c["label"]) for c in corridor["cells"]]
        draw_world(ax, problem.bounds, problem.obstacles, found, route=corridor["route"])
    else:
        draw_world(ax, problem.bounds, problem.obstacles, problem.cells)
    traj = _trajectory(plan)

    start = region_at(problem, problem.start)
    draw_region(ax, start, edgecolor="k", linewidth=1.4, label="start region")
    goal = problem.goal
    if goal.mu is not None:
        ax.plot(*goal.mu, marker="*", color="tab:red", markersize=12, zorder=5, label="goal mu")

    title = f"{problem.name}: {status}"
    if traj is not None:
        t, a = traj
        ax.plot(a[:, 0], a[:, 1], color="tab:red", linewidth=1.2, zorder=4, label="centroid mu(t)")
        cmap = matplotlib.colormaps["viridis"]
        for i, tk in enumerate(np.linspace(0.0, t[-1], snapshots)):
            ak = plan.sample(float(tk))[0]
            color = cmap(0.9 * i / (snapshots - 1))
            width = 1.6 if i in (0, snapshots - 1) else 0.9
            draw_region(ax, region_at(problem, ak), edgecolor=color, linewidth=width)
            ax.annotate(f"t={tk:.3g}", (ak[0], ak[1]), fontsize=6, color=color, zorder=6)
        cost = getattr(plan, "cost", None) or {}
        if "total" in cost:
            title += f", cost {cost['total']:.6g}"
        title += f", T = {t[-1]:.3g} s"
    title += f", N = {problem.n_robots}, {problem.region}"
    if problem.radius > 0:
        title += f", r = {problem.radius:g}"
    ax.set_title(title, fontsize=10, color=_STATUS_COLOR.get(status, "k"))
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    diagnosis = getattr(plan, "diagnosis", None)
    if diagnosis:
        ax.text(
            0.01,
            0.01,
            _wrap(str(diagnosis), 80),
            transform=ax.transAxes,
            fontsize=7,
            color="tab:red",
            va="bottom",
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "tab:red"},
            zorder=7,
        )

    series = (
        ("centroid", (("mu_x", "tab:blue"), ("mu_y", "tab:orange"))),
        ("orientation [rad]", (("theta", "tab:green"),)),
        ("variances", (("s1", "tab:purple"), ("s2", "tab:brown"))),
    )
    for row, (label, names) in enumerate(series):
        sub = fig.add_subplot(grid[row, 1])
        if traj is None:
            sub.text(0.5, 0.5, "no trajectory", ha="center", va="center", transform=sub.transAxes)
            sub.set_xticks([])
            sub.set_yticks([])
            continue
        t, a = traj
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
    path = Path(path)
    fig.savefig(path)
    return path
