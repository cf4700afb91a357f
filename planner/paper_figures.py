"""The figures of [BK04] Section VII (Figs. 2, 3, 4) drawn from the controller's experiments.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5):865-875, 2004.

:func:`plot_tunnel_experiment` draws Fig. 2 or 3 (three rows, gather / pass / spread, of
four snapshots of the robots, the tunnel and the region), :func:`plot_expansion_experiment`
Fig. 4 (four snapshots of the expansion under law (53)), in the style of the paper, on a
:class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from controller import MU, S_3D, region_of
from controller.experiments import PHASES, ExpansionExperiment, Tunnel, TunnelExperiment

__all__ = ["plot_expansion_experiment", "plot_tunnel_experiment"]


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path, top: float) -> Path:
    """Lay the panels out below the title (the top ``1 - top`` of the figure) and write it."""
    fig.tight_layout(rect=(0, 0, 1, top))
    path = Path(path)
    fig.savefig(path)
    return path


def _draw_tunnel(ax: Axes, tunnel: Tunnel) -> None:
    for x0, y0, x1, y1 in tunnel.walls():
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.55", edgecolor="0.2", lw=0.6)
        )


def plot_tunnel_experiment(experiment: TunnelExperiment, path: str | Path) -> Path:
    """Draw Fig. 2 or 3 of [BK04]: three rows (gather, pass, spread) of four snapshots.

    Each panel shows the tunnel walls, the robots and the region of the measured
    state (solid), with the goal region of the sub-task dashed in the last panel.

    Parameters
    ----------
    experiment : TunnelExperiment
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
        The file written.
    """
    e = experiment
    # One window for all panels: every robot, every drawn region, the tunnel.
    rings = [e.region_at(int(k)).boundary(128) for k in e.snapshots.ravel()]
    rings += [region_of(g, e.region, n=e.n_robots, p=e.probability).boundary(128) for g in e.goals]
    walls = np.array(e.tunnel.walls())
    points = np.vstack([e.positions[e.snapshots.ravel()].reshape(-1, 2), *rings])
    pad = 2.0
    xlim = (
        min(points[:, 0].min(), walls[:, 0].min()) - pad,
        max(points[:, 0].max(), walls[:, 2].max()) + pad,
    )
    ylim = (
        min(points[:, 1].min(), walls[:, 1].min()) - pad,
        max(points[:, 1].max(), walls[:, 3].max()) + pad,
    )
    panel_w = 3.4
    panel_h = panel_w * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    fig = _new_figure(4 * panel_w + 0.8, 3 * (panel_h + 0.45) + 0.6)
    axes = fig.subplots(3, 4, sharex=True, sharey=True)
    color = "tab:blue"
    for row, phase in enumerate(PHASES):
        for col in range(4):
            ax = axes[row, col]
            k = int(e.snapshots[row, col])
            _draw_tunnel(ax, e.tunnel)
            region = e.region_at(k)
            ring = np.vstack([region.boundary(128), region.boundary(128)[:1]])
            ax.plot(ring[:, 0], ring[:, 1], color=color, lw=1.2)
            q = e.positions[k]
            outside = ~region.contains(q)
            ax.plot(q[~outside, 0], q[~outside, 1], ".", color="k", ms=3.0)
            if outside.any():
                ax.plot(q[outside, 0], q[outside, 1], "x", color="tab:red", ms=4.0, mew=1.0)
            if col == 3:
                goal = region_of(e.goals[row], e.region, n=e.n_robots, p=e.probability)
                gring = np.vstack([goal.boundary(128), goal.boundary(128)[:1]])
                ax.plot(gring[:, 0], gring[:, 1], "--", color="tab:orange", lw=0.9)
            ax.set_title(f"{phase}: t = {e.times[k]:.2f} s", fontsize=8)
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
    kind = (
        f"{e.probability:g} concentration ellipse (22)"
        if e.region == "ellipse"
        else "spanning rectangle (21)"
    )
    fig.suptitle(
        f"[BK04] Fig. {e.name[-1]} reproduced: N = {e.n_robots} robots, {kind}; "
        f"robots outside at the end of each row: {', '.join(map(str, e.outside_end))} (red x)",
        fontsize=10,
    )
    return _save(fig, path, top=0.95)


def plot_expansion_experiment(experiment: ExpansionExperiment, path: str | Path) -> Path:
    """Draw Fig. 4 of [BK04]: four snapshots of the expansion under law (53).

    The robots of each circle are joined by a polygon, so that the preserved
    orientation and parallelism can be seen; all panels share one window.

    Parameters
    ----------
    experiment : ExpansionExperiment
        The run of :func:`controller.experiments.fig4_experiment`.
    path : str or Path
        Where the PNG goes.

    Returns
    -------
    Path
        ``path``.
    """
    e = experiment
    n = e.positions.shape[1]
    fig = _new_figure(14.0, 4.0)
    axes = fig.subplots(1, 4, sharex=True, sharey=True)
    colors = ("tab:blue", "tab:orange", "tab:green")
    # One window for all panels, as in the paper: the expansion shows as growth.
    mu0 = e.states[0, MU]
    reach = 1.1 * float(np.abs(e.positions[e.snapshots] - mu0).max())
    for col, ax in enumerate(axes):
        k = int(e.snapshots[col])
        q = e.positions[k]
        mu, s = e.states[k, MU], e.states[k, S_3D]
        for c in range(len(e.radii)):
            ring = q[c * e.per_circle : (c + 1) * e.per_circle]
            ring = np.vstack([ring, ring[:1]])
            ax.plot(ring[:, 0], ring[:, 1], "-", color=colors[c % 3], lw=0.8)
            ax.plot(ring[:-1, 0], ring[:-1, 1], "o", color=colors[c % 3], ms=3.0)
        ax.plot(*mu, "+", color="k", ms=8)
        ax.set_xlim(mu0[0] - reach, mu0[0] + reach)
        ax.set_ylim(mu0[1] - reach, mu0[1] + reach)
        ax.set_aspect("equal")
        ax.set_title(f"t = {e.times[k]:.2f} s, s = {s:.1f}", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(
        f"[BK04] Fig. 4 reproduced: N = {n} robots on three circles, law (53), "
        f"s' = k_s (s^d - s) with s^d = {e.s_goal:g}, k_s = {e.k_s:g}, centroid fixed (+)",
        fontsize=10,
    )
    return _save(fig, path, top=0.93)
