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
import re
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from planner import progress
from planner.output import OutputSet

if TYPE_CHECKING:  # the scenario machinery (pydantic, shapely) loads with the first scenario
    from planner.scenario import Scenario
    from planner.scenario_overrides import Override

__all__ = [
    "SOLVER_HELP",
    "STEPS_HELP",
    "VERBOSE_PRINT_LEVEL",
    "add_no_plots_argument",
    "add_output_arguments",
    "add_override_arguments",
    "add_scenario_argument",
    "add_verbosity_arguments",
    "describe",
    "load_from_args",
    "open_output",
    "output_dir",
    "overrides_from_args",
    "plural",
    "progress_of",
    "say",
    "warn",
]

#: IPOPT ``print_level`` of ``-v``: one line per iteration (objective, infeasibility, step).
VERBOSE_PRINT_LEVEL = 5

#: The shorthand flags of :func:`add_override_arguments` and the key each one sets.
SHORTHANDS = {
    "count": "robots.count",
    "seed": "robots.seed",
    "horizon": "time.horizon",
    "time_limit": "planner.time_limit",
}

_ROLE = re.compile(r":(?:[a-z]+:)*[a-z]+:`~?([^`]+)`")


def describe(doc: str | None) -> str:
    """A command's ``--help`` description from its module docstring, without RST markup.

    The docstring's first line (the usage, which argparse prints itself) is left out
    up to its ``:``; roles (``:func:`x```) become ``x`` and literals (````x````) ``x``.
    """
    text = (doc or "").strip()
    first, _, rest = text.partition("\n")
    summary = first.split("``:", 1)[1].strip() if "``:" in first else first
    body = f"{summary[:1].upper()}{summary[1:]}\n{rest}".strip()
    body = _ROLE.sub(lambda m: m.group(1), body)
    return body.replace("``", "")


def plural(n: int, word: str, many: str | None = None) -> str:
    """``1 cell``, ``2 cells`` (``many`` for an irregular plural)."""
    return f"{n} {word if n == 1 else (many or word + 's')}"


#: What ``-v`` adds, when a command does not say more.
STEPS_HELP = "say more: a line on stderr at the start and the end of every step"
#: What ``-v`` adds to a command that plans.
SOLVER_HELP = "say more: IPOPT's iteration log (on stdout) and every step's start and end"


def add_verbosity_arguments(
    parser: argparse.ArgumentParser, verbose_help: str = STEPS_HELP
) -> None:
    """Add ``--verbose/-v`` (``verbose_help`` says what it adds) and ``--quiet/-q``."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--verbose", "-v", action="store_true", help=verbose_help)
    group.add_argument(
        "--quiet", "-q", action="store_true", help="print nothing on stdout, only errors"
    )


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    """Add the positional ``scenario``: a YAML path or a bundled name (``swarmplan list``)."""
    parser.add_argument(
        "scenario",
        help="scenario YAML file, or the name of a bundled scenario (see 'swarmplan list')",
    )


def add_output_arguments(parser: argparse.ArgumentParser, verbose_help: str = STEPS_HELP) -> None:
    """Add ``--out DIR`` (default ``out/<scenario name>``), ``--verbose`` and ``--quiet``."""
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=str,
        default=None,
        help="output folder (default: out/<scenario name>); its whole set is replaced at once",
    )
    add_verbosity_arguments(parser, verbose_help)


def add_override_arguments(parser: argparse.ArgumentParser, *, planning: bool = True) -> None:
    """Add ``--set KEY=VALUE`` (repeatable), ``--count``, ``--seed``, ``--horizon``.

    With ``planning``, also ``--time-limit``. Every one is applied to the scenario
    before it is validated (:mod:`planner.scenario_overrides`), so a value given here is
    checked like one in the file.
    """
    group = parser.add_argument_group("scenario overrides (validated like the file)")
    group.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="replace one key of the scenario, e.g. --set robots.count=500 or "
        "--set goal.mu=[20,0] (VALUE is YAML; repeatable)",
    )
    group.add_argument("--count", metavar="N", help="the number of robots (robots.count)")
    group.add_argument("--seed", metavar="SEED", help="the seed of the sampled start (robots.seed)")
    group.add_argument(
        "--horizon", metavar="SECONDS", help="the duration, or 'free' (time.horizon)"
    )
    if planning:
        group.add_argument(
            "--time-limit",
            metavar="SECONDS",
            help="stop planning after this wall time (planner.time_limit; status time_limit)",
        )


def add_no_plots_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--no-plots``: write no PNG (the data files only; matplotlib is not loaded)."""
    parser.add_argument(
        "--no-plots",
        action="store_true",
        help="write no PNG pictures, only the data files (faster)",
    )


def overrides_from_args(args: argparse.Namespace) -> list[Override]:
    """The overrides of ``--set`` (in order), then of the shorthand flags and ``-v``.

    ``-v`` sets ``planner.print_level`` to :data:`VERBOSE_PRINT_LEVEL` unless a
    ``--set`` gives it.

    Raises
    ------
    ScenarioError
        When an override is malformed, or a flag and a ``--set`` give the same key.
    """
    from planner.scenario import ScenarioError
    from planner.scenario_overrides import parse_override

    overrides = [parse_override(text) for text in getattr(args, "set", None) or ()]
    given = {o.key: o for o in overrides}
    for attr, key in SHORTHANDS.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        flag = "--" + attr.replace("_", "-")
        if key in given:
            raise ScenarioError(
                f"{flag}: expected one value for {key}, got {flag} {value} and "
                f"--set {given[key].given}"
            )
        overrides.append(parse_override(f"{key}={value}", flag, source=f"{flag} {value}"))
    if getattr(args, "verbose", False) and "planner.print_level" not in given:
        overrides.append(parse_override(f"planner.print_level={VERBOSE_PRINT_LEVEL}", "-v"))
    return overrides


def load_from_args(args: argparse.Namespace) -> Scenario:
    """Load ``args.scenario`` with its overrides; bad input raises :class:`ScenarioError`.

    A :class:`ScenarioWarning` (a deprecated key, a goal angle that looks like degrees)
    is printed as one line on stderr.
    """
    from planner.scenario import ScenarioWarning, load_scenario

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        try:
            with progress_of(args).stage(f"reading {args.scenario}"):
                return load_scenario(args.scenario, overrides_from_args(args))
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


def progress_of(args: argparse.Namespace) -> progress.Progress:
    """The :class:`planner.progress.Progress` of a command (off with ``--quiet``, every
    step from its start with ``--verbose``)."""
    shown = getattr(args, "progress", None)
    if shown is None:
        shown = progress.for_command(
            quiet=bool(getattr(args, "quiet", False)),
            verbose=bool(getattr(args, "verbose", False)),
        )
        args.progress = shown
    return shown


def say(args: argparse.Namespace, line: str) -> None:
    """Print one line on stdout unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(line, flush=True)


def warn(line: str) -> None:
    """Print one line on stderr, prefixed with ``swarmplan:``."""
    print(f"swarmplan: {line}", file=sys.stderr, flush=True)
