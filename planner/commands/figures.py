"""``swarmplan figures [--out DIR]``: reproduce Figs. 2, 3, 4 of [BK04] Section VII.

Writes ``fig2.png`` (N = 100 robots through the tunnel with the 0.99 concentration
ellipse), ``fig3.png`` (N = 10 with the spanning rectangle) and ``fig4.png`` (the
expansion of N = 30 robots under law (53)) atomically into the folder, and prints one
line per figure with its key numbers. Exit code 1 if a promise of the paper is broken
(a robot in a wall, a robot outside the spanning rectangle, a shape not preserved).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.commands import add_verbosity_arguments, progress_of, say, warn
from planner.output import OutputSet

__all__ = ["register", "run_figures"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``figures`` subcommand.

    Parameters
    ----------
    subparsers : argparse subparsers action
        From :meth:`argparse.ArgumentParser.add_subparsers`.
    """
    parser = subparsers.add_parser(
        "figures",
        help="reproduce Figs. 2, 3, 4 of Belta & Kumar (2004) as PNG files",
        description=(
            "Run the paper's three simulation experiments (tunnel with the 0.99 ellipse, "
            "tunnel with the spanning rectangle, expansion under law (53)) and write "
            "fig2.png, fig3.png, fig4.png."
        ),
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("out") / "figures",
        help="output folder (default: out/figures); written atomically",
    )
    parser.add_argument(
        "--seed", type=int, default=2004, help="seed of the initial robots (default 2004)"
    )
    add_verbosity_arguments(parser)
    parser.set_defaults(handler=run_figures)


def run_figures(args: argparse.Namespace) -> int:
    """Run the experiments, write the PNGs and print one line per figure.

    Parameters
    ----------
    args : argparse.Namespace
        With ``out`` (folder), ``seed`` and ``quiet``.

    Returns
    -------
    int
        0 when every promise held, 1 when one was broken.
    """
    from controller.experiments import fig2_experiment, fig3_experiment, fig4_experiment
    from planner.paper_figures import plot_expansion_experiment, plot_tunnel_experiment

    shown = progress_of(args)
    with OutputSet(str(args.out), "figures") as out:
        with shown.stage("running the experiment of Fig. 2"):
            fig2 = fig2_experiment(seed=args.seed)
        with shown.stage("running the experiment of Fig. 3"):
            fig3 = fig3_experiment(seed=args.seed)
        with shown.stage("running the experiment of Fig. 4"):
            fig4 = fig4_experiment()
        with shown.stage("drawing fig2.png, fig3.png, fig4.png"):
            plot_tunnel_experiment(fig2, out.path / "fig2.png")
            plot_tunnel_experiment(fig3, out.path / "fig3.png")
            plot_expansion_experiment(fig4, out.path / "fig4.png")
        out.commit()
    say(args, f"fig2.png: {fig2.summary()}")
    say(args, f"fig3.png: {fig3.summary()}")
    say(args, f"fig4.png: {fig4.summary()}")
    broken = []
    if fig2.wall_hits_pass or fig3.wall_hits_pass:
        broken.append(
            f"robots in the tunnel walls during the pass: {fig2.wall_hits_pass} (fig2), "
            f"{fig3.wall_hits_pass} (fig3)"
        )
    if fig3.outside_max:
        broken.append(f"fig3: up to {fig3.outside_max} robots outside the spanning rectangle")
    if max(fig4.direction_error, fig4.parallel_error, fig4.ratio_error) > 1e-9:
        broken.append("fig4: law (53) did not preserve orientation, parallelism or ratios")
    for line in broken:
        warn(line)
    return 1 if broken else 0
