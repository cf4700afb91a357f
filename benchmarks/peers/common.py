"""Shared pieces of the peer comparison: the problem, the energy meter, the machine.

Every method is scored by the same meter, :func:`robot_energy`: the robots sampled
from the scenario are moved along the method's plan and sum_i ||u_i||^2 is integrated
over their actual motion. For a plan of the abstract state the robots follow law (41)
of [BK04] (``controller.robot_velocities``); a per-robot plan gives the velocities
directly.
"""

from __future__ import annotations

import itertools
import os
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import NDArray

import planner
from controller import robot_velocities

__all__ = [
    "Meter",
    "load_with_count",
    "machine_line",
    "median_time",
    "robot_energy",
    "robot_path_energy",
]

#: Substeps per plan interval of the energy meter (RK4 on the robots, trapezoid on energy).
SUBSTEPS = 40


def load_with_count(name: str, count: int | None) -> planner.Scenario:
    """A bundled scenario, with ``robots.count`` replaced when ``count`` is given.

    The scenario's own file is read, the count changed and the text loaded again
    through :func:`planner.load_scenario`, so it is validated like any user file.
    """
    path = planner.bundled_scenarios()[name]
    if count is None:
        return planner.load_scenario(path)
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    data["robots"]["count"] = int(count)
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / f"{name}.yaml"
        target.write_text(yaml.safe_dump(data), encoding="utf-8")
        return planner.load_scenario(target)


@dataclass(frozen=True)
class Meter:
    """Energy of a motion measured on the robots, and where the robots ended.

    Attributes
    ----------
    energy : float
        Integral of sum_i ||u_i||^2 over [0, T], length^2 / s.
    final : ndarray, shape (N, 2)
        Robot positions at T.
    """

    energy: float
    final: NDArray[np.float64]


def robot_energy(
    sample: Callable[[float], tuple[NDArray, NDArray]],
    breakpoints: NDArray[np.float64],
    q0: NDArray[np.float64],
    substeps: int = SUBSTEPS,
) -> Meter:
    """Move the robots q0 by law (41) along an abstract plan; integrate sum ||u_i||^2.

    Parameters
    ----------
    sample : callable
        t -> (a(t), a_dot(t)), the planned abstract state and its time derivative.
    breakpoints : ndarray
        The plan's interval boundaries; each is cut into ``substeps`` RK4 steps.
    q0 : ndarray, shape (N, 2)
        The robots at t = 0 (phi(q0) is the plan's start).
    """

    def velocity(t: float, q: NDArray) -> NDArray:
        a, a_dot = sample(t)
        return robot_velocities(q, a, a_dot)

    grid = _grid(breakpoints, substeps)
    q = np.array(q0, dtype=float)
    rate = [float(np.sum(velocity(grid[0], q) ** 2))]
    for t0, t1 in itertools.pairwise(grid):
        h = t1 - t0
        k1 = velocity(t0, q)
        k2 = velocity(t0 + 0.5 * h, q + 0.5 * h * k1)
        k3 = velocity(t0 + 0.5 * h, q + 0.5 * h * k2)
        k4 = velocity(t1, q + h * k3)
        q = q + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        rate.append(float(np.sum(velocity(t1, q) ** 2)))
    return Meter(energy=float(np.trapezoid(rate, grid)), final=q)


def robot_path_energy(
    velocities: Callable[[NDArray], NDArray], breakpoints: NDArray[np.float64], substeps: int
) -> float:
    """Integral of sum_i ||q_i'||^2 for a per-robot plan given its velocities u(t), (N, 2)."""
    grid = _grid(breakpoints, substeps)
    rate = [float(np.sum(velocities(np.array([t]))[0] ** 2)) for t in grid]
    return float(np.trapezoid(rate, grid))


def _grid(breakpoints: NDArray[np.float64], substeps: int) -> NDArray[np.float64]:
    b = np.asarray(breakpoints, dtype=float)
    frac = np.arange(substeps) / substeps
    inner = (b[:-1, None] + np.diff(b)[:, None] * frac[None, :]).ravel()
    return np.concatenate([inner, b[-1:]])


def median_time(run: Callable[[], object], repeats: int) -> tuple[float, object]:
    """(median wall time over ``repeats`` calls, the last result)."""
    times = []
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), result


def machine_line() -> str:
    """The machine, its cores and the load average now."""
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; load average {load}"
    )
