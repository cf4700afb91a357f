"""``swarmplan export RUN_DIR --format csv|crazyswarm|npz``: every robot of a run, exactly.

Reads the run's ``ensemble.npz`` (q_i(t) = d(t) + A(t) q_i(0), [BK04] Remark 6; for
unicycles every pose and held (v, omega), moved along the simulator's arcs: the csv adds
``heading,v,omega`` and x, y are the body centres) and writes the chosen robots
(``--robots``: a count K or ids such as ``0,5,10-19``) at every simulator step or
every ``--dt`` seconds as a long csv table or an npz of arrays, or fits Crazyswarm's
piecewise polynomials per robot within ``--tolerance`` (:mod:`planner.export`;
docs/outputs.md describes each format). Exit 0 when written,
2 on bad input (nothing written: a folder without ensemble.npz, an export too large,
a tolerance no fit meets).
"""

from __future__ import annotations

import argparse

from planner.commands import add_verbosity_arguments, describe, progress_of, say

__all__ = ["register", "run_export"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    from planner.export import DEFAULT_ALTITUDE, DEFAULT_TOLERANCE, FORMATS

    parser = subparsers.add_parser(
        "export",
        help="export every robot of a run (csv, Crazyswarm trajectories, npz)",
        description=describe(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run_dir", metavar="RUN_DIR", help="folder of 'swarmplan run' / 'simulate'")
    parser.add_argument(
        "--format", metavar="|".join(FORMATS), default=None, help="what to write (required)"
    )
    parser.add_argument(
        "--robots",
        metavar="K|IDS",
        default=None,
        help="the first K robots, or ids such as 0,5,10-19 (robot 7 alone: 7-7; default: all)",
    )
    parser.add_argument(
        "--out",
        metavar="PATH",
        default=None,
        help="file (csv, npz) or folder (crazyswarm); default: next to RUN_DIR, named after it",
    )
    parser.add_argument(
        "--dt",
        default=None,
        metavar="SECONDS",
        help="csv/npz: an instant every SECONDS (default: every simulator step)",
    )
    parser.add_argument(
        "--altitude",
        default=DEFAULT_ALTITUDE,
        help=f"crazyswarm: fixed z of every robot (default {DEFAULT_ALTITUDE})",
    )
    parser.add_argument(
        "--scale",
        default=1.0,
        help="crazyswarm: file units (metres) per scenario length unit (default 1)",
    )
    parser.add_argument(
        "--tolerance",
        default=DEFAULT_TOLERANCE,
        help="crazyswarm: largest distance between the pieces and the trajectory, in "
        f"file units (default {DEFAULT_TOLERANCE:g})",
    )
    add_verbosity_arguments(parser)
    parser.set_defaults(handler=run_export)


def _number(name: str, value: object) -> float | None:
    """A number option as a float (None stays None), or a one-line error naming it."""
    if value is None or isinstance(value, float):
        return value
    try:
        return float(str(value))
    except ValueError:
        from planner.scenario import ScenarioError

        raise ScenarioError(f"{name}: expected a number, got {value!r}") from None


def run_export(args: argparse.Namespace) -> int:
    """Run ``swarmplan export``; returns the exit code."""
    from planner.export import export_run

    numbers = {
        "dt": _number("--dt", args.dt),
        "altitude": _number("--altitude", args.altitude),
        "tolerance": _number("--tolerance", args.tolerance),
        "scale": _number("--scale", args.scale),
    }
    with progress_of(args).stage(f"exporting {args.run_dir} as {args.format}"):
        result = export_run(args.run_dir, args.format, robots=args.robots, out=args.out, **numbers)
    say(args, result.summary_line())
    return 0
