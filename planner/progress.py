"""Progress of the CLI's long steps: a bar in a terminal, a line every few seconds in a log.

One home for how the commands show that they are working. A command opens a
:class:`Progress` for its verbosity (:func:`for_command`) and wraps each step that can
take more than a second (planning, tracking, checking, drawing) in :meth:`Progress.stage`:

- ``"bar"`` (stderr is a terminal): a tqdm bar with the step's name and elapsed time,
  redrawn twice a second, also while the work runs in C (IPOPT, shapely, numpy release
  the GIL); a step with a known number of units (:meth:`Stage.advance`) shows them.
  A step that draws its own bar (the simulator's, :func:`controller.track` with
  ``progress=True``) gets none from here.
- ``"lines"`` (a pipe or a log file): nothing for a step shorter than a second; then
  ``swarmplan: planning... 1 s``, one such line every :data:`LINE_EVERY` seconds, and
  ``swarmplan: planning done in 12.3 s`` at its end.
- ``"off"`` (``--quiet``, and under pytest as for the simulator's bar): nothing.

With ``--verbose`` every step is shown as lines, from its start, also in a terminal.

Progress goes to stderr only, so stdout keeps the one summary line per command. The
library functions never print; only the CLI opens a Progress. The planner tells the
running step what it is doing with :func:`note` (``route 2 of 5``, ``IPOPT solve 3``),
which does nothing when no step is shown.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any, Literal, TextIO

__all__ = [
    "LINE_EVERY",
    "SILENT_FOR",
    "Progress",
    "ProgressMode",
    "Stage",
    "for_command",
    "note",
]

ProgressMode = Literal["bar", "lines", "off"]

#: Seconds a step runs before the first line about it is printed (``"lines"`` mode).
SILENT_FOR = 1.0
#: Seconds between two lines about the same step (``"lines"`` mode).
LINE_EVERY = 5.0
#: Seconds between two redraws of a bar (``"bar"`` mode).
_REDRAW_EVERY = 0.5


#: The step being shown in this context (the one :func:`note` describes), if any.
_CURRENT: contextvars.ContextVar[Stage | None] = contextvars.ContextVar(
    "swarmplan_progress_stage", default=None
)


def note(detail: str, part: str = "step") -> None:
    """Say what the step being shown does now; nothing when no step is shown.

    Parameters
    ----------
    detail : str
        E.g. ``"route 2 of 5"`` or ``"IPOPT solve 3, 48 intervals"``.
    part : str
        Which part of the detail this replaces: the notes of different parts are shown
        side by side (``planning (route 2 of 5, IPOPT solve 3, 48 intervals)``).
    """
    stage = _CURRENT.get()
    if stage is not None:
        stage.details[part] = str(detail)


def _interactive(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or replaced stream
        return False


def for_command(
    quiet: bool = False, verbose: bool = False, stream: TextIO | None = None
) -> Progress:
    """The Progress of a command: off with ``--quiet`` (and under pytest, like the
    simulator's bar); with ``--verbose`` a line at the start and the end of every step
    (also in a terminal, where the solver's log goes too); else a bar on a terminal and
    lines in a log."""
    stream = sys.stderr if stream is None else stream
    if quiet or "PYTEST_CURRENT_TEST" in os.environ:  # as the simulator's bar (controller)
        return Progress("off", stream)
    if verbose:
        return Progress("lines", stream, silent_for=0.0)
    return Progress("bar" if _interactive(stream) else "lines", stream)


class Stage:
    """One running step of a :class:`Progress`; :meth:`advance` counts its units."""

    def __init__(self, label: str, total: int | None) -> None:
        self.label = label
        self.total = total
        self.done = 0
        self.details: dict[str, str] = {}
        self.started = time.perf_counter()
        self._bar: Any = None

    def advance(self, n: int = 1) -> None:
        """Count ``n`` more units of the step (frames drawn, routes tried, ...)."""
        self.done += n  # the bar shows it at its next redraw

    def elapsed(self) -> float:
        """Seconds since the step started."""
        return time.perf_counter() - self.started

    def title(self) -> str:
        """The label and, when :func:`note` gave one, the detail: ``planning (route 2 of 5)``."""
        detail = ", ".join(self.details.values())
        return f"{self.label} ({detail})" if detail else self.label

    def describe(self) -> str:
        """``planning (IPOPT solve 2)... 6 s`` or ``drawing animation.gif 12/60... 6 s``."""
        count = f" {self.done}/{self.total}" if self.total else ""
        return f"{self.title()}{count}... {self.elapsed():.0f} s"


class Progress:
    """Shows the steps of one command on ``stream`` (see the module notes).

    Parameters
    ----------
    mode : {"bar", "lines", "off"}
    stream : text stream
        Where progress goes (stderr).
    line_every : float, optional
        Seconds between lines in ``"lines"`` mode; default :data:`LINE_EVERY`.
    silent_for : float, optional
        Seconds a step runs before anything is shown about it; default
        :data:`SILENT_FOR` (0: every step is announced at its start).
    """

    def __init__(
        self,
        mode: ProgressMode,
        stream: TextIO,
        *,
        line_every: float | None = None,
        silent_for: float | None = None,
    ) -> None:
        if mode not in ("bar", "lines", "off"):
            raise ValueError(f"mode: expected 'bar', 'lines' or 'off', got {mode!r}")
        self.mode: ProgressMode = mode
        self.stream = stream
        self.line_every = float(LINE_EVERY if line_every is None else line_every)
        self.silent_for = float(SILENT_FOR if silent_for is None else silent_for)

    @property
    def terminal(self) -> bool:
        """True when a bar is drawn (a step may then draw its own bar instead)."""
        return self.mode == "bar"

    @contextlib.contextmanager
    def stage(
        self, label: str, total: int | None = None, *, own_bar: bool = False
    ) -> Iterator[Stage]:
        """Show the step ``label`` while the block runs.

        Parameters
        ----------
        label : str
            What the step does, e.g. ``"planning"``, ``"drawing animation.gif"``.
        total : int, optional
            Number of units the step counts with :meth:`Stage.advance`.
        own_bar : bool
            The step draws its own bar in a terminal (the simulator's); then this
            draws none there, and lines only in a log.
        """
        stage = Stage(label, total)
        token = _CURRENT.set(stage)
        try:
            if self.mode == "off" or (own_bar and self.mode == "bar"):
                yield stage
            else:
                with self._shown(stage):
                    yield stage
        finally:
            _CURRENT.reset(token)

    @contextlib.contextmanager
    def _shown(self, stage: Stage) -> Iterator[None]:
        stop = threading.Event()
        shown = [False]
        if self.mode == "bar":
            worker = threading.Thread(target=self._redraw, args=(stage, stop), daemon=True)
        else:
            worker = threading.Thread(target=self._lines, args=(stage, stop, shown), daemon=True)
        worker.start()
        finished = False
        try:
            yield
            finished = True
        finally:
            stop.set()
            worker.join()
            if stage._bar is not None:
                stage._bar.n = stage.done
                stage._bar.refresh()
                stage._bar.close()
            elif shown[0] and finished:  # a step cut short by an error says nothing more
                self._print(f"{stage.label} done in {stage.elapsed():.1f} s")

    def _print(self, line: str) -> None:
        with contextlib.suppress(OSError, ValueError):  # a closed stderr must not fail a step
            print(f"swarmplan: {line}", file=self.stream, flush=True)

    def _lines(self, stage: Stage, stop: threading.Event, shown: list[bool]) -> None:
        if self.silent_for <= 0.0:  # every step announced (--verbose)
            self._print(f"{stage.title()}...")
            shown[0] = True
            wait = self.line_every
        else:
            wait = self.silent_for
        while not stop.wait(wait):
            self._print(stage.describe())
            shown[0] = True
            wait = self.line_every

    def _redraw(self, stage: Stage, stop: threading.Event) -> None:
        if stop.wait(self.silent_for):
            return
        from tqdm import tqdm

        stage._bar = tqdm(
            total=stage.total,
            initial=stage.done,
            desc=stage.title(),
            file=self.stream,
            leave=False,
            unit="",
            bar_format=None if stage.total else "{desc}: {elapsed}",
            mininterval=_REDRAW_EVERY,
        )
        while not stop.wait(_REDRAW_EVERY):
            stage._bar.n = stage.done
            stage._bar.set_description_str(stage.title(), refresh=False)
            stage._bar.refresh()
