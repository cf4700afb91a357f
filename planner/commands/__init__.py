"""Subcommands of the ``swarmplan`` CLI and the helpers they share.

Each module ``planner.commands.<name>`` has ``register(subparsers)``, which adds its
subcommand and sets ``handler=fn`` with ``fn(args) -> int`` (the exit code: 0 success,
1 infeasible / solver failure / broken promise). Bad input is raised as
:class:`planner.ScenarioError`, an unusable output folder as
:class:`planner.output.OutputError`; :func:`planner.cli.main` prints either as one line
and maps every outcome to its exit code (:data:`planner.cli.EXIT_CODES`).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from planner.output import OutputSet

if TYPE_CHECKING:  # the scenario machinery (pydantic, shapely) loads with the first scenario
    from planner.scenario import Scenario

__all__ = [
    "add_no_plots_argument",
    "add_output_arguments",
    "add_scenario_argument",
    "load_from_args",
    "open_output",
    "output_dir",
    "say",
    "warn",
]


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    """Add the positional ``scenario``: a YAML path or a bundled name (``swarmplan list``)."""
    parser.add_argument(
        "scenario",
        help="scenario YAML file, or the name of a bundled scenario (see 'swarmplan list')",
    )


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--out DIR`` (default ``out/<scenario name>``) and ``--quiet``."""
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=str,
        default=None,
        help="output folder (default: out/<scenario name>); its whole set is replaced at once",
    )
    parser.add_argument(
        "--quiet", "-q", action="store_true", help="print nothing on stdout, only errors"
    )


def add_no_plots_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--no-plots``: write no PNG (the data files only; matplotlib is not loaded)."""
    parser.add_argument(
        "--no-plots",
        action="store_true",
        help="write no PNG pictures, only the data files (faster)",
    )


def load_from_args(args: argparse.Namespace) -> Scenario:
    """Load ``args.scenario``; a bad file raises :class:`ScenarioError` (one line).

    A :class:`ScenarioWarning` (a deprecated key) is printed as one line on stderr.
    """
    from planner.scenario import ScenarioWarning, load_scenario

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        try:
            return load_scenario(args.scenario)
        finally:  # also before the error of a file that is refused after the note
            for note in caught:
                if issubclass(note.category, ScenarioWarning):
                    warn(str(note.message))


def output_dir(args: argparse.Namespace, scenario: Scenario) -> str | Path:
    """``args.out`` as given, or ``out/<scenario name>`` relative to the working folder."""
    out = getattr(args, "out", None)
    if out is None:
        return Path("out") / scenario.name
    return out


def open_output(args: argparse.Namespace, scenario: Scenario | None, command: str) -> OutputSet:
    """Check the output folder, lock it and open a new set in it, before any work.

    Raises :class:`planner.output.OutputError` (one line) when ``--out`` cannot be used
    and :class:`planner.output.OutputBusy` when another process is writing it.
    """
    out = getattr(args, "out", None)
    if out is None and scenario is not None:
        out = output_dir(args, scenario)
    return OutputSet("" if out is None else str(out), command)


def say(args: argparse.Namespace, line: str) -> None:
    """Print one line on stdout unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(line, flush=True)


def warn(line: str) -> None:
    """Print one line on stderr, prefixed with ``swarmplan:``."""
    print(f"swarmplan: {line}", file=sys.stderr, flush=True)
