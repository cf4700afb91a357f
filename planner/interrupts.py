"""Interrupts (SIGINT, SIGTERM) that stop a command without losing the last good result.

The CLI installs :func:`handle_signals` for the length of a command. Its handlers
record the signal and raise :class:`Interrupted`, so Python code unwinds and the output
set being written is discarded (:mod:`planner.output`). CasADi checks for signals during
an IPOPT solve and *swallows* the exception: the solve returns early with the status
``NonIpopt_Exception_Thrown`` (or ``User_Requested_Stop``) and the planner would carry
on as if the solver had failed (and try the next route of an automatic corridor). So
the first signal is raised once more 10 ms later (a one-shot SIGALRM): that second
:class:`Interrupted` comes out of the Python code after the solve, or stops the next
solve at its first iteration. Should that one be swallowed too,
:func:`check` and :func:`check_plan` turn the recorded signal (or such a status) back
into :class:`Interrupted` where a command would use the result, and
:mod:`planner.output` checks once more before it replaces a folder: an interrupt is
never written down as a solver failure.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

__all__ = [
    "SOLVER_STOP_STATUSES",
    "Interrupted",
    "check",
    "check_plan",
    "deferred",
    "handle_signals",
    "ignore_signals",
    "pending",
    "restore_signals",
]

#: The signals a command stops on; the exit code is 128 + the signal number.
SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: IPOPT statuses that mean the solve was stopped from outside, not that it failed.
SOLVER_STOP_STATUSES = ("User_Requested_Stop",)

_received: list[int] = []
_saved_alarm: list[Any] = []  # the SIGALRM handler to restore after a repeat


class Interrupted(KeyboardInterrupt):
    """A command was stopped by a signal; ``exit_code`` is 128 + the signal number.

    Parameters
    ----------
    signum : int
        The signal received (``signal.SIGINT`` or ``signal.SIGTERM``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM (the shell's convention)."""
        return 128 + self.signum


#: Seconds after a first signal when it is raised once more (see the module notes).
REPEAT_AFTER = 0.01


def _repeat(signum: int, frame: FrameType | None) -> None:
    if _received:
        raise Interrupted(_received[0])


def _handler(signum: int, frame: FrameType | None) -> None:
    first = not _received
    _received.append(signum)
    if first and threading.current_thread() is threading.main_thread():
        # Once more, shortly: if CasADi swallows this raise inside a solve, the solve
        # stops, and the repeat is raised in the Python code after it (or stops the
        # next solve at once), so no further solve runs to its end.
        _saved_alarm.append(signal.signal(signal.SIGALRM, _repeat))
        signal.setitimer(signal.ITIMER_REAL, REPEAT_AFTER)
    raise Interrupted(signum)


def _cancel_repeat() -> None:
    if _saved_alarm:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, _saved_alarm.pop())


def pending() -> int | None:
    """The first signal received since :func:`handle_signals` was entered, or None."""
    return _received[0] if _received else None


def check() -> None:
    """Raise :class:`Interrupted` when a signal was received (and perhaps swallowed)."""
    signum = pending()
    if signum is not None:
        raise Interrupted(signum)


def check_plan(plan: Any) -> None:
    """Raise :class:`Interrupted` when ``plan`` is the result of an interrupted solve.

    That is when a signal was received during the solve, or when the solver (of the
    plan, or of any route tried by the automatic corridor) stopped with a status of
    :data:`SOLVER_STOP_STATUSES`.
    """
    check()
    solver = getattr(plan, "solver", None) or {}
    statuses = [solver.get("return_status")]
    corridor = getattr(plan, "corridor", None) or {}
    for route in corridor.get("routes_tried", []) if isinstance(corridor, dict) else []:
        statuses.append(str(route.get("diagnosis") or ""))
    for status in statuses:
        if status and any(stop in str(status) for stop in SOLVER_STOP_STATUSES):
            raise Interrupted(signal.SIGINT)


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` (main thread only).

    A signal that is ignored on entry stays ignored. Outside the main thread (where
    Python cannot install handlers) the block runs with the handlers unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    # A signal ignored on entry (a shell's background job ignores SIGINT) stays ignored.
    previous = {
        s: signal.signal(s, _handler) for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN
    }
    try:
        yield
    finally:
        _cancel_repeat()
        for s, old in previous.items():
            signal.signal(s, old)
        _received.clear()


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT, SIGTERM (and the repeat's SIGALRM) back within the block.

    For the few renames that must not be split; a signal that arrives meanwhile is
    delivered when the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, (*SIGNALS, signal.SIGALRM))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_signals() -> dict[int, Any]:
    """Ignore further SIGINT and SIGTERM (while a command cleans up after an interrupt).

    Returns the handlers replaced, for :func:`restore_signals` (empty outside the main
    thread).
    """
    if threading.current_thread() is not threading.main_thread():
        return {}
    _cancel_repeat()
    return {s: signal.signal(s, signal.SIG_IGN) for s in SIGNALS}


def restore_signals(saved: dict[int, Any]) -> None:
    """Put back the handlers :func:`ignore_signals` replaced: a command run in-process
    (tests, notebooks) must not leave Ctrl-C ignored after its clean-up."""
    if threading.current_thread() is threading.main_thread():
        for s, handler in saved.items():
            signal.signal(s, handler)
