"""Pictures of a closed-loop rollout: tracking.png, robots.png and animation.gif.

Drawn with matplotlib's object API on an Agg canvas (no global pyplot state), reusing
:func:`planner.plots.draw_world` and :func:`planner.plots.draw_region`. Robot counts
and frame counts are bounded, so N = 10^6 draws as fast as N = 10.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure

from controller import INDEX, STATE_NAMES, Rollout
from planner.plots import draw_region, draw_world, region_at, widen_flat_axis

__all__ = [
    "ROUND_SHAPE",
    "animate_rollout",
    "animation_frames",
    "orientation_undefined",
    "plot_robots",
    "plot_tracking",
    "robots_figure",
    "tracking_figure",
]

#: At most this many robots are drawn in a snapshot or an animation frame.
MAX_DRAWN_ROBOTS = 2000
_LABELS = {
    "mu_x": "mu_x",
    "mu_y": "mu_y",
    "theta": "theta [rad]",
    "s1": "s1",
    "s2": "s2",
}


#: Relative anisotropy |s1 - s2| / (s1 + s2) below which the orientation is taken as
#: undefined: theta of a shape this close to a circle is set by round-off (1e-16 / 1e-9
#: = 1e-7 rad and more), [BK04] Remark 5.
ROUND_SHAPE = 1e-9


def orientation_undefined(states: np.ndarray) -> np.ndarray:
    """Where theta means nothing: s1 = s2 (a circle), to :data:`ROUND_SHAPE`, shape (m,).

    Parameters
    ----------
    states : ndarray, shape (m, 5)
        Abstract states (mu_x, mu_y, theta, s1, s2).
    """
    s1, s2 = states[:, INDEX["s1"]], states[:, INDEX["s2"]]
    return np.abs(s1 - s2) <= ROUND_SHAPE * np.abs(s1 + s2)


def tracking_figure(
    rollout: Rollout, *, title: str = "", replans: Sequence[float] = ()
) -> tuple[Figure, dict[str, Any]]:
    """The figure of ``tracking.png`` and what it drew (see :func:`plot_tracking`).

    Returns
    -------
    fig : matplotlib.figure.Figure
    drawn : dict
        ``axes`` (one per abstract variable, in state order), ``errors`` (the error
        Axes), ``theta_undefined`` (bool per instant: the reference or the measured
        shape is a circle, theta masked there), ``max_error`` (the largest |error| drawn).
    """
    # Fixed margins, not a layout engine (which lays every tick label out once more).
    fig = Figure(figsize=(12.0, 8.0), dpi=100)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(
        3, 2, left=0.07, right=0.99, bottom=0.06, top=0.93, hspace=0.22, wspace=0.16
    )
    t = rollout.times
    undefined = orientation_undefined(rollout.reference) | orientation_undefined(rollout.states)
    theta = INDEX["theta"]

    def masked(values: np.ndarray, k: int) -> np.ndarray:
        return np.where(undefined, np.nan, values) if k == theta else values

    axes = []
    for k, name in enumerate(STATE_NAMES):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        ax.plot(
            t,
            masked(rollout.reference[:, k], k),
            color="k",
            linestyle="--",
            linewidth=1.2,
            label="reference a^d(t)",
        )
        ax.plot(
            t, masked(rollout.states[:, k], k), color="tab:blue", linewidth=1.0,
            label="measured a(t)",
        )  # fmt: skip
        if k == theta and np.any(undefined):
            _shade(ax, t, undefined, "theta undefined (s1 = s2): not drawn")
            ax.legend(fontsize=8, loc="best")
        if rollout.duration < t[-1]:
            ax.axvline(rollout.duration, color="0.6", linewidth=0.8, linestyle=":")
        for _, when in rollout.failures_applied:
            ax.axvline(when, color="tab:red", linewidth=0.8, alpha=0.6)
        for when in replans:
            ax.axvline(when, color="tab:green", linewidth=0.8, linestyle="--", alpha=0.7)
        ax.set_ylabel(_LABELS[name])
        widen_flat_axis(ax)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=8, loc="best")
        axes.append(ax)
    ax = fig.add_subplot(grid[2, 1])
    errors = np.column_stack([masked(rollout.errors[:, k], k) for k in range(len(STATE_NAMES))])
    for k, name in enumerate(STATE_NAMES):
        ax.plot(t, errors[:, k], linewidth=1.0, label=name)
    ax.set_ylabel("error a - a^d")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=3, loc="best")
    fig.axes[-2].set_xlabel("t [s]")
    worst = float(np.nanmax(np.abs(errors))) if np.any(np.isfinite(errors)) else 0.0
    fig.suptitle(
        f"{title + ': ' if title else ''}tracking (43), N = {rollout.n_robots}, "
        f"dt = {rollout.dt:g} s, {rollout.integrator}, max |error| {worst:.3g}"
        + (" (theta where defined)" if np.any(undefined) else "")
        + (f", {len(rollout.failures_applied)} failures (red)" if rollout.failures_applied else "")
        + (f", {len(replans)} replans (green)" if len(replans) else ""),
        fontsize=11,
    )
    drawn = {"axes": axes, "errors": ax, "theta_undefined": undefined, "max_error": worst}
    return fig, drawn


def _shade(ax: Any, t: np.ndarray, where: np.ndarray, label: str) -> None:
    """Shade the time spans where ``where`` holds (one legend entry); a single instant
    gets a thin band of one step."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], where.astype(np.int8), [0]])))
    step = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    for n, (i, j) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        lo, hi = float(t[i]), float(t[j - 1])
        if hi - lo < step:
            lo, hi = lo - 0.5 * step, hi + 0.5 * step
        ax.axvspan(lo, hi, color="0.8", alpha=0.6, zorder=0, label=label if n == 0 else None)


def plot_tracking(
    rollout: Rollout, path: str | Path, *, title: str = "", replans: Sequence[float] = ()
) -> Path:
    """Write ``tracking.png``: each abstract variable against its reference, and the errors.

    theta and its error are not drawn where the reference or the measured shape is a
    circle (s1 = s2, :func:`orientation_undefined`): there theta has no meaning
    ([BK04] Remark 5), and a round goal would show a spike at t = T. Those instants are
    shaded on the theta panel.

    Parameters
    ----------
    rollout : controller.Rollout
    path : path
        PNG file to write.
    title : str
        Figure title (e.g. the scenario name).
    replans : sequence of float
        Times of the replans switched in (package ``replanning``), seconds: a green
        dashed line each.

    Returns
    -------
    Path
    """
    fig, _ = tracking_figure(rollout, title=title, replans=replans)
    fig.savefig(path)
    return Path(path)


def _drawn_columns(rollout: Rollout, limit: int) -> np.ndarray:
    count = rollout.recorded_robots.size
    if count <= limit:
        return np.arange(count)
    return np.linspace(0, count - 1, limit).round().astype(int)


def _frame_indices(rollout: Rollout, count: int) -> np.ndarray:
    last = rollout.record_times.size - 1
    return np.unique(np.linspace(0, last, min(count, last + 1)).round().astype(int))


def _body_size_pixels(fig: Figure, ax: Any, radius: float) -> float:
    """How many pixels the radius spans on the axes (after the world set the limits)."""
    fig.canvas.draw()  # fixes the constrained layout and the equal aspect
    x0, x1 = ax.get_xlim()
    width_px = ax.get_window_extent().width
    return radius * width_px / abs(x1 - x0)


def _draw_bodies(ax: Any, pts: np.ndarray, radius: float, visible: bool, color, size, label):
    """Robots as discs of their radius in data units when visible, else as markers."""
    if visible:
        bodies = EllipseCollection(
            widths=2.0 * radius,
            heights=2.0 * radius,
            angles=0.0,
            units="xy",
            offsets=pts,
            offset_transform=ax.transData,
            facecolors=[color],
            edgecolors="none",
            alpha=0.7,
            zorder=4,
        )
        ax.add_collection(bodies)
        ax.scatter([], [], s=size, color=color, linewidths=0, label=label)  # legend entry
        return bodies
    return ax.scatter(
        pts[:, 0], pts[:, 1], s=size, color=color, linewidths=0, alpha=0.8, zorder=4, label=label
    )


def robots_figure(
    problem: Any,
    rollout: Rollout,
    *,
    snapshots: int = 6,
    left_free: np.ndarray | None = None,
    monitor: Any = None,
    title: str = "",
    replans: Sequence[float] = (),
) -> tuple[Figure, dict[str, Any]]:
    """The figure of ``robots.png`` and what it drew (see :func:`plot_robots`).

    Returns
    -------
    fig : matplotlib.figure.Figure
    drawn : dict
        ``bodies`` (list of the robot artists, one per snapshot), ``bodies_at_radius``
        (bool: discs of radius r in data units, else markers), ``exits`` (the ring
        artist or None), ``exit_robots`` (robots ringed, each once; at most
        MAX_DRAWN_ROBOTS), ``exit_count`` (robots that left free space), ``closest``
        (the closest pair's artist or None), ``replans`` (the replan markers or None).
    """
    frames = _frame_indices(rollout, snapshots)
    cols = _drawn_columns(rollout, MAX_DRAWN_ROBOTS)
    fig = Figure(figsize=(12.0, 7.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_world(ax, problem.bounds, problem.obstacles, problem.cells)
    radius = float(problem.radius)
    visible = bool(radius > 0.0 and _body_size_pixels(fig, ax, radius) >= 1.0)
    cmap = matplotlib.colormaps["viridis"]
    times = rollout.record_times
    index = np.searchsorted(rollout.times, times)
    size = 6.0 if cols.size > 300 else 14.0
    drawn: dict[str, Any] = {"bodies": [], "bodies_at_radius": visible}
    for order, k in enumerate(frames):
        color = cmap(0.9 * order / max(len(frames) - 1, 1))
        ref = rollout.reference[min(index[k], rollout.times.size - 1)]
        draw_region(ax, region_at(problem, ref), edgecolor=color, linewidth=1.3)
        pts = rollout.positions[k, cols]
        alive = rollout.alive[k, cols]
        label = f"t = {times[k]:.3g} s"
        drawn["bodies"].append(_draw_bodies(ax, pts[alive], radius, visible, color, size, label))
        if np.any(~alive):
            ax.scatter(pts[~alive, 0], pts[~alive, 1], s=3 * size, marker="x", color="k", zorder=5)
    drawn.update(_draw_exits(ax, rollout, cols, frames, left_free, monitor, size))
    drawn["closest"] = _draw_closest(ax, monitor)
    drawn["replans"] = _draw_replans(ax, rollout, replans)
    shown = (
        f"all {rollout.n_robots} robots"
        if cols.size == rollout.n_robots
        else f"{cols.size} of {rollout.n_robots} robots"
    )
    ax.legend(fontsize=8, loc="upper left", framealpha=0.85, markerscale=1.5)
    body = f" as discs of r = {radius:g}" if visible else ""
    rings = drawn["exit_robots"].size
    ringed = f"{rings}" if rings == drawn["exit_count"] else f"{rings} of {drawn['exit_count']}"
    ax.set_title(
        f"{title + ': ' if title else ''}{shown}{body}, planned {problem.region} at each instant"
        + (" (x: failed robot)" if rollout.failures_applied else "")
        + (f"; red rings: {ringed} robots where they first left free space" if rings else ""),
        fontsize=10,
    )
    return fig, drawn


def _draw_exits(ax, rollout, cols, frames, left_free, monitor, size) -> dict[str, Any]:
    """Ring each robot that left free space once: where it first did (all robots, from the
    monitor), or, without a monitor, the recorded ones at the last snapshot drawn."""
    if monitor is not None:
        robots, _, where = monitor.first_exits()
    elif left_free is not None:
        k = frames[-1]
        bad = left_free[rollout.recorded_robots[cols]]
        robots, where = rollout.recorded_robots[cols][bad], rollout.positions[k, cols][bad]
    else:
        robots, where = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    total = int(robots.size)
    if robots.size > MAX_DRAWN_ROBOTS:
        keep = np.linspace(0, robots.size - 1, MAX_DRAWN_ROBOTS).round().astype(int)
        robots, where = robots[keep], where[keep]
    if robots.size == 0:
        return {"exits": None, "exit_robots": robots, "exit_count": total}
    rings = ax.scatter(
        where[:, 0],
        where[:, 1],
        s=6 * size,
        facecolors="none",
        edgecolors="tab:red",
        linewidths=1.2,
        zorder=6,
        label="left free space (first exit)",
    )
    return {"exits": rings, "exit_robots": robots, "exit_count": total}


def _draw_replans(ax, rollout, replans: Sequence[float]) -> Any:
    """A green triangle at the measured centroid at each replan switched in."""
    if not len(replans):
        return None
    rows = np.clip(np.searchsorted(rollout.times, np.asarray(replans, dtype=float)), 0,
                   rollout.times.size - 1)  # fmt: skip
    mu = rollout.states[rows][:, :2]
    return ax.scatter(
        mu[:, 0], mu[:, 1], s=60, marker="^", facecolors="none", edgecolors="tab:green",
        linewidths=1.5, zorder=8, label=f"replans ({len(replans)}): centroid then",
    )  # fmt: skip


def _draw_closest(ax, monitor) -> Any:
    """The closest pair of bodies, joined by a black line, with its distance and time."""
    pairs = getattr(monitor, "pairs", None)
    if pairs is None or pairs.closest is None:
        return None
    closest = pairs.closest
    xy = np.array(closest["positions"])
    (line,) = ax.plot(
        xy[:, 0],
        xy[:, 1],
        color="k",
        marker="o",
        markersize=7,
        markerfacecolor="none",
        linewidth=1.5,
        zorder=7,
        label=(
            f"closest pair {closest['robots']}: {closest['distance']:.3g} "
            f"at t = {closest['time']:.3g} s"
        ),
    )
    return line


def plot_robots(
    problem: Any,
    rollout: Rollout,
    path: str | Path,
    *,
    snapshots: int = 6,
    left_free: np.ndarray | None = None,
    monitor: Any = None,
    title: str = "",
    replans: Sequence[float] = (),
) -> Path:
    """Write ``robots.png``: robot snapshots with the planned region, obstacles and cells.

    Robots are drawn as discs of their radius (in data units) where the radius spans at
    least a pixel, else as markers. Each robot that left free space is ringed once, where
    it first left; the closest pair of bodies is joined by a black line.

    Parameters
    ----------
    problem : planner.problem.PlanningProblem
        World, cells, region kind, N, p, radius.
    rollout : controller.Rollout
    path : path
    snapshots : int
        Number of instants drawn, >= 1, spread over the recorded ones.
    left_free : ndarray of bool, shape (N,), optional
        Robots that ever left free space; used without a monitor (the recorded ones
        are ringed at the last snapshot).
    monitor : planner.report.ContainmentMonitor, optional
        The run's monitor: rings every robot (not only the recorded) at its first exit
        from free space, and marks the closest pair.
    title : str
    replans : sequence of float
        Times of the replans switched in, seconds: a green triangle at the centroid.

    Returns
    -------
    Path
    """
    fig, _ = robots_figure(
        problem, rollout, snapshots=snapshots, left_free=left_free, monitor=monitor, title=title,
        replans=replans,
    )  # fmt: skip
    fig.savefig(path)
    return Path(path)


def animation_frames(
    problem: Any,
    rollout: Rollout,
    *,
    frames: int = 60,
    robots: int = 500,
    fps: int = 12,
) -> tuple[Figure, Any, int, dict[str, Any]]:
    """The figure of ``animation.gif``, its frame function and what it shows.

    The number of frames follows the duration: one per 1/fps s of simulated time (real
    speed) up to ``frames``, beyond which the GIF plays faster, by the factor the title
    gives; a time bar under the map shows the time elapsed.

    Returns
    -------
    fig : matplotlib.figure.Figure
    update : callable
        ``update(j)`` draws frame j and returns its changed artists.
    count : int
        Number of frames.
    info : dict
        ``records`` (the recorded instants shown, one per frame), ``speed`` (simulated
        seconds per second of GIF), ``region``, ``goal`` (marker or None), ``trail``,
        ``dots``, ``time_bar`` (artists), ``title`` (the Axes whose title changes).
    """
    times = rollout.record_times
    duration = float(times[-1] - times[0]) if times.size > 1 else 0.0
    # 1e-9 of a frame below: a plan of 9 intervals over 2 s lasts 2 + 4e-16 s, not longer
    wanted = max(2, math.ceil(duration * fps - 1e-9) + 1) if duration > 0.0 else 1
    chosen = _frame_indices(rollout, min(frames, wanted))
    speed = duration / max((len(chosen) - 1) / fps, 1.0 / fps) if duration > 0.0 else 1.0
    cols = _drawn_columns(rollout, min(robots, MAX_DRAWN_ROBOTS))
    # Fixed margins, not a layout engine: constrained layout would lay the figure out
    # again at every frame.
    fig = Figure(figsize=(8.0, 5.4), dpi=80)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(
        2, 1, height_ratios=(30, 1), left=0.08, right=0.98, bottom=0.07, top=0.94, hspace=0.25
    )
    ax = fig.add_subplot(grid[0])
    draw_world(ax, problem.bounds, problem.obstacles, problem.cells)
    index = np.searchsorted(rollout.times, times)
    dots = ax.scatter([], [], s=8, color="tab:blue", zorder=4, label="robots")
    goal = None
    if getattr(problem.goal, "mu", None) is not None:
        (goal,) = ax.plot(
            *problem.goal.mu, marker="*", markersize=13, color="gold", markeredgecolor="k",
            linestyle="none", zorder=6, label="goal centroid",
        )  # fmt: skip
    mu = rollout.states[:, INDEX["mu_x"] : INDEX["mu_y"] + 1]
    (trail,) = ax.plot([], [], color="0.2", linewidth=1.2, zorder=5, label="centroid so far")
    ax.plot([], [], color="tab:purple", linewidth=1.0, label=f"planned {problem.region}")
    ax.legend(fontsize=7, loc="upper left", framealpha=0.85)
    bar_ax = fig.add_subplot(grid[1])
    bar_ax.set_xlim(float(times[0]), float(times[-1]) if duration > 0.0 else 1.0)
    bar_ax.set_yticks([])
    bar_ax.tick_params(axis="x", labelsize=7)
    bar_ax.set_xlabel("t [s]", fontsize=7, labelpad=1)
    time_bar = bar_ax.axvspan(float(times[0]), float(times[0]), color="tab:blue", alpha=0.6)
    holder: dict[str, Any] = {"region": None}
    shown = (
        f"all {rollout.n_robots} robots"
        if cols.size == rollout.n_robots
        else f"showing {cols.size} of {rollout.n_robots} robots"
    )
    pace = "real time" if math.isclose(speed, 1.0, rel_tol=1e-6) else f"{speed:.3g}x real time"

    def update(j: int) -> tuple:
        k = chosen[j]
        pts = rollout.positions[k, cols]
        dots.set_offsets(pts)
        dots.set_color(np.where(rollout.alive[k, cols], "tab:blue", "k").tolist())
        step = min(index[k], rollout.times.size - 1)
        trail.set_data(mu[: step + 1, 0], mu[: step + 1, 1])
        if holder["region"] is not None:
            holder["region"].remove()
        ref = rollout.reference[step]
        holder["region"] = draw_region(ax, region_at(problem, ref), edgecolor="tab:purple")
        time_bar.set_x(float(times[0]))
        time_bar.set_width(float(times[k] - times[0]))
        ax.set_title(f"t = {times[k]:.2f} of {times[-1]:.2f} s ({pace}), {shown}", fontsize=9)
        return dots, trail, holder["region"], time_bar

    info = {
        "records": chosen,
        "speed": speed,
        "goal": goal,
        "trail": trail,
        "dots": dots,
        "time_bar": time_bar,
        "title": ax,
        "region": holder,
    }
    return fig, update, len(chosen), info


def animate_rollout(
    problem: Any,
    rollout: Rollout,
    path: str | Path,
    *,
    frames: int = 60,
    robots: int = 500,
    fps: int = 12,
) -> Path:
    """Write ``animation.gif`` with matplotlib's FuncAnimation and PillowWriter.

    The robots, the planned region (purple), the goal centroid (a star), the centroid's
    trail and a time bar; see :func:`animation_frames`.

    Parameters
    ----------
    problem : planner.problem.PlanningProblem
    rollout : controller.Rollout
    path : path
    frames : int
        At most this many frames (one per 1/fps s of simulated time up to this).
    robots : int
        At most this many robots drawn.
    fps : int
        Frames per second of the GIF.

    Returns
    -------
    Path
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, update, count, _ = animation_frames(
        problem, rollout, frames=frames, robots=robots, fps=fps
    )
    animation = FuncAnimation(fig, update, frames=count, blit=False)
    animation.save(str(path), writer=PillowWriter(fps=fps))
    return Path(path)
