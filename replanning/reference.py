"""The reference the robots actually followed: plans switched in at replans, or a hold.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.

A replanning loop tracks one plan until a replan switches in the next one, from the
time it was made; a failed replan may hold the group still instead (a constant state
with zero rate, so every robot's velocity under law (41) is zero and the region keeps
its place). :class:`ExecutedReference` joins these pieces into one reference a^d(t)
with ``sample(t) -> (a^d, a^d')`` over the whole run, so that the monitor, the report
and the plots see what was tracked at each time.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller import STATE_DIM

__all__ = ["ExecutedReference", "Hold"]


@dataclass(frozen=True)
class Hold:
    """Hold the group still at ``state``: a^d = state, a^d' = 0 (the safe fallback).

    Attributes
    ----------
    state : ndarray, shape (5,)
    length : float
        How long the hold is meant to last, seconds, > 0 (until the run's end as it
        stood; a replan may switch away sooner).
    """

    state: NDArray[np.float64]
    length: float

    @property
    def duration(self) -> float:
        return self.length

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(state, 0) at any time."""
        return self.state.copy(), np.zeros(STATE_DIM)


@dataclass
class ExecutedReference:
    """Pieces (start time, source) in time order; source is a ``Plan`` or a :class:`Hold`.

    A plan piece starting at t_k gives a^d(t) = plan.sample(t - t_k) (the plan holds its
    end state at rest after its duration). The object also answers what the report
    asks of a plan: ``problem`` (the first plan's, whose region kind, N and p the
    report names; with ``obstacles`` given, with every obstacle the run ever had, so
    that robots.png draws an obstacle that appeared), ``status``, ``success``,
    ``diagnosis``, ``has_trajectory``.
    """

    first: Any
    obstacles: tuple[Any, ...] | None = None
    starts: list[float] = field(default_factory=lambda: [0.0])
    sources: list[Any] = field(default_factory=list)
    end: float = 0.0

    def __post_init__(self) -> None:
        if not self.sources:
            self.sources.append(self.first)
            self.end = float(self.first.duration)

    def switch(self, t: float, source: Any) -> None:
        """From time t on, follow ``source`` (a plan from its own t = 0, or a hold)."""
        if self.starts and t <= self.starts[-1]:
            self.starts.pop()
            self.sources.pop()
        self.starts.append(float(t))
        self.sources.append(source)
        if not isinstance(source, Hold):
            self.end = float(t) + float(source.duration)

    def piece(self, t: float) -> tuple[float, Any]:
        """(start, source) of the piece followed at time t."""
        k = int(np.searchsorted(np.asarray(self.starts), t, side="right")) - 1
        k = max(k, 0)
        return self.starts[k], self.sources[k]

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(a^d(t), a^d'(t)), shape (5,) each, of the piece followed at t."""
        start, source = self.piece(float(t))
        a, a_dot = source.sample(float(t) - start)
        return np.asarray(a, dtype=float), np.asarray(a_dot, dtype=float)

    @property
    def duration(self) -> float:
        """When the last plan switched in ends, seconds from the run's start."""
        return self.end

    @property
    def problem(self) -> Any:
        if self.obstacles is None:
            return self.first.problem
        return replace(self.first.problem, obstacles=tuple(self.obstacles))

    @property
    def status(self) -> str:
        return self.first.status

    @property
    def success(self) -> bool:
        return bool(self.first.success)

    @property
    def diagnosis(self) -> str:
        return self.first.diagnosis

    @property
    def has_trajectory(self) -> bool:
        return True
