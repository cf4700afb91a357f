"""The ``swarmplan`` command line: ``swarmplan plan | corridor | simulate | run | figures``.

Each subcommand lives in ``planner.commands.<name>`` and registers itself with
``register(subparsers)``. Exit codes: 0 success, 1 infeasible / solver failure /
broken promise, 2 bad input (a :class:`planner.ScenarioError`, printed as one line on
stderr, with nothing written).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

import planner
from planner.commands import warn
from planner.scenario import ScenarioError, bundled_scenarios, load_scenario, scenario_schema

__all__ = ["COMMANDS", "SCHEMA_PATH", "build_parser", "main"]

#: The JSON Schema of scenario files shipped with the package.
SCHEMA_PATH = Path(__file__).with_name("scenario.schema.json")

#: The subcommand modules under planner.commands, in the order of ``swarmplan --help``.
COMMANDS = ("plan", "corridor", "simulate", "run", "figures")


def _list(args: argparse.Namespace) -> int:
    for name, path in bundled_scenarios().items():
        if args.verbose:
            s = load_scenario(path)
            corridor = "auto" if s.automatic_corridor else f"{len(s.world.corridor)} cells"
            print(
                f"{name:28s} N = {s.robots.count:<8d} {s.abstraction.region:9s} "
                f"corridor {corridor:9s} {path}"
            )
        else:
            print(name)
    return 0


def _schema(args: argparse.Namespace) -> int:
    if args.write:
        SCHEMA_PATH.write_text(scenario_schema())
        print(f"wrote {SCHEMA_PATH}")
    else:
        sys.stdout.write(scenario_schema())
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="swarmplan",
        description=(
            "Plan and control large groups of planar robots through cluttered spaces with "
            "the abstraction of Belta & Kumar (IEEE T-RO 2004)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"swarmplan {planner.__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"planner.commands.{name}").register(subparsers)
    listing = subparsers.add_parser("list", help="list the bundled scenarios")
    listing.add_argument(
        "--verbose", "-v", action="store_true", help="also load each and show its size"
    )
    listing.set_defaults(handler=_list)
    schema = subparsers.add_parser("schema", help="print the JSON Schema of scenario files")
    schema.add_argument(
        "--write", action="store_true", help=f"write it to {SCHEMA_PATH.name} in the package"
    )
    schema.set_defaults(handler=_schema)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 success, 1 failed promise, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse: --help, --version (0) or a usage error (2)
        return int(exit_.code or 0)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(handler(args))
    except ScenarioError as err:
        warn(str(err))
        return 2
    except KeyboardInterrupt:
        warn("interrupted")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
