"""The ``swarmplan`` command line: ``plan | corridor | simulate | run | figures | export``.

Each subcommand lives in ``planner.commands.<name>`` and registers itself with
``register(subparsers)``. Every outcome is one exit code (:data:`EXIT_CODES`) and, on
failure, one line on stderr, never a traceback (set ``SWARMPLAN_DEBUG=1`` to see the
traceback of an internal error):

=== ==================================================================================
0   success
1   a diagnosis: infeasible, solver or verification failure, time limit, broken promise
2   bad input: the scenario, an override, ``--plan``, or an unusable ``--out`` (nothing
    written); also a command line argparse refuses, or an unknown command
70  internal error: a bug in swarmplan, never exit 1 (the folder is left as it was)
74  the outputs could not be written (e.g. a full disk; the folder is left as it was)
75  the output folder is being written by another swarmplan (its lock is held)
130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the folder is left as it was
141 stdout was closed early (``swarmplan list | head -2``): quietly, 128 + SIGPIPE
=== ==================================================================================
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import planner
from planner import interrupts, output
from planner.commands import add_verbosity_arguments, plural, say, warn

__all__ = [
    "COMMANDS",
    "DEBUG_ENV",
    "EXIT_CODES",
    "SCHEMA_FILE",
    "SCHEMA_PATH",
    "build_parser",
    "main",
]

#: Exit codes of every command (sysexits.h numbers for 70, 74, 75).
EXIT_CODES = {
    "success": 0,
    "failed": 1,
    "bad_input": 2,
    "internal_error": 70,
    "write_error": 74,
    "busy": 75,
    "sigint": 130,
    "sigterm": 143,
    "broken_pipe": 141,
}

#: Set this environment variable to a non-empty value other than 0 for tracebacks.
DEBUG_ENV = "SWARMPLAN_DEBUG"

#: The JSON Schema of scenario files shipped with the package.
SCHEMA_PATH = Path(__file__).with_name("scenario.schema.json")
#: The file name ``swarmplan schema --write`` writes in the working folder by default.
SCHEMA_FILE = SCHEMA_PATH.name

#: The subcommand modules under planner.commands, in the order of ``swarmplan --help``.
COMMANDS = ("plan", "corridor", "simulate", "run", "figures", "export")
#: The subcommands defined here.
_OWN_COMMANDS = ("list", "schema")


def _list(args: argparse.Namespace) -> int:
    from planner.scenario import bundled_scenarios, load_scenario

    for name, path in bundled_scenarios().items():
        if args.verbose:
            s = load_scenario(path)
            corridor = "auto" if s.automatic_corridor else plural(len(s.world.corridor), "cell")
            say(
                args,
                f"{name:28s} N = {s.robots.count:<8d} {s.abstraction.region:9s} "
                f"corridor {corridor:9s} {path}",
            )
        else:
            say(args, name)
    return 0


def _schema(args: argparse.Namespace) -> int:
    from planner.scenario import ScenarioError, scenario_schema

    if args.write is None:
        if not args.quiet:
            sys.stdout.write(scenario_schema())
        return 0
    target = Path(args.write)
    if target.is_dir():
        target = target / SCHEMA_FILE
    try:
        target.write_text(scenario_schema())
    except OSError as err:
        raise ScenarioError(
            f"--write: expected a writable file, got {str(target)!r} ({err.strerror})"
        ) from None
    say(args, f"wrote {target.resolve()}")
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
    listing = subparsers.add_parser(
        "list",
        help="list the bundled scenarios",
        description=(
            "Print the names of the bundled scenarios, one a line; any of them can be given "
            "as SCENARIO to the other commands. With -v, also load each and show its robot "
            "count, region, corridor and file."
        ),
    )
    add_verbosity_arguments(listing, "also load each scenario and show its size")
    listing.set_defaults(handler=_list)
    schema = subparsers.add_parser(
        "schema",
        help="print the JSON Schema of scenario files",
        description=(
            "Print the JSON Schema (draft 2020-12) of scenario files, for editors and "
            "validators; it is generated from the models that validate a scenario. With "
            f"--write, write it to a file instead (default: {SCHEMA_FILE} in the working "
            "folder)."
        ),
    )
    schema.add_argument(
        "--write",
        metavar="PATH",
        nargs="?",
        const=SCHEMA_FILE,
        default=None,
        help=f"write it to PATH (a file, or a folder for {SCHEMA_FILE} in it; default: "
        f"./{SCHEMA_FILE}) and say where",
    )
    add_verbosity_arguments(
        schema, "accepted as on every command (the schema has nothing more to say)"
    )
    schema.set_defaults(handler=_schema)
    return parser


def _unknown_command(argv: Sequence[str]) -> str | None:
    """A line for a misspelled subcommand (with a "did you mean"), or None."""
    word = next((a for a in argv if not a.startswith("-")), None)
    if word is None or word in (*COMMANDS, *_OWN_COMMANDS):
        return None
    if argv and argv[0] != word:  # an option came first: argparse says what is wrong
        return None
    close = difflib.get_close_matches(word, [*COMMANDS, *_OWN_COMMANDS], n=1, cutoff=0.5)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return (
        f"unknown command {word!r}{hint}; the commands are "
        f"{', '.join((*COMMANDS, *_OWN_COMMANDS))} (see swarmplan --help)"
    )


def _is_scenario_error(err: Exception) -> bool:
    # ScenarioError lives with the scenario machinery (pydantic), imported only when a
    # scenario or a plan is read: if planner.scenario is not loaded, err cannot be one.
    scenario = sys.modules.get("planner.scenario")
    return scenario is not None and isinstance(err, scenario.ScenarioError)


def _debug() -> bool:
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


def _interrupted(signum: int) -> int:
    saved = interrupts.ignore_signals()  # a second Ctrl-C must not cut the clean-up short
    try:
        discarded = output.discard_open_sets()
        written = output.committed_sets()
        for s in written:
            s.discard()  # the previous set, if the signal came before it was removed
        if discarded:
            where = ", ".join(s.given for s in discarded)
            warn(f"interrupted; {where} left as it was")
        elif written:  # the signal came while the new set was being swapped in
            where = ", ".join(s.given for s in written)
            warn(f"interrupted after {where} was written")
        else:
            warn("interrupted; nothing written")
    finally:
        # After a signal that came once the command's handlers were restored, these are
        # the caller's own: an in-process caller keeps its Ctrl-C.
        interrupts.restore_signals(saved)
    return 128 + signum


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (see :data:`EXIT_CODES`)."""
    output.forget_sets()
    try:
        with interrupts.handle_signals():
            try:
                return _main(argv)
            except interrupts.Interrupted as err:
                return _interrupted(err.signum)
            except KeyboardInterrupt:
                return _interrupted(2)
    except interrupts.Interrupted as err:  # a signal while the handlers were restored
        return _interrupted(err.signum)


def _stdout_closed() -> int:
    """The reader of stdout went away (``| head``): say nothing more, exit 141."""
    # Python would report the failed flush of stdout at exit: point stdout at /dev/null.
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is no file descriptor (a test's capture)
        pass
    finally:
        os.close(devnull)
    return EXIT_CODES["broken_pipe"]


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        unknown = _unknown_command(argv)
        if unknown is not None:
            warn(unknown)
            return EXIT_CODES["bad_input"]
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exit_:  # argparse: --help, --version (0) or a usage error (2)
            return int(exit_.code or 0)
        handler = getattr(args, "handler", None)
        if handler is None:
            parser.print_help(sys.stderr)
            return EXIT_CODES["bad_input"]
        return int(handler(args))
    except BrokenPipeError:
        return _stdout_closed()
    except output.OutputBusy as err:
        warn(str(err))
        return EXIT_CODES["busy"]
    except output.OutputWriteError as err:
        warn(str(err))
        return EXIT_CODES["write_error"]
    except output.OutputError as err:
        warn(str(err))
        return EXIT_CODES["bad_input"]
    except Exception as err:
        if _is_scenario_error(err):
            warn(str(err))
            return EXIT_CODES["bad_input"]
        output.discard_open_sets()
        if _debug():
            raise
        text = " ".join(str(err).split())[:300]
        warn(
            f"internal error: {type(err).__name__}: {text} (a bug in swarmplan; rerun with "
            f"{DEBUG_ENV}=1 for the traceback)"
        )
        return EXIT_CODES["internal_error"]


if __name__ == "__main__":
    raise SystemExit(main())
