"""What the world does to the robots that the plan did not expect (``disturbances:``).

A push moves each chosen robot by a vector, a scatter by a normal draw of a standard
deviation per axis, both at one instant; a drift carries every working robot at a
constant velocity over an interval. Failed robots ([BK04] Remark 8) stand where they
stopped and are not moved. The choice of a fraction of the robots and the scatter are
drawn from the disturbance's own seed, so a run with and one without replanning see
the same disturbance.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["chosen_robots", "displace", "drift_velocity"]


def chosen_robots(disturbance, working: NDArray[np.int64]) -> NDArray[np.int64]:
    """The robots a push or scatter moves: its list (those still working), or a fraction.

    A fraction f of the n working robots is round(f n) of them (at least one), drawn
    without replacement with ``disturbance.seed``.
    """
    if isinstance(disturbance.robots, tuple):
        return np.intersect1d(np.asarray(disturbance.robots, dtype=np.int64), working)
    count = max(1, round(float(disturbance.robots) * working.size))
    rng = np.random.default_rng(disturbance.seed)
    return np.sort(rng.choice(working, size=min(count, working.size), replace=False))


def displace(q: NDArray[np.float64], disturbance, working: NDArray[np.int64]) -> NDArray[np.int64]:
    """Apply a push or a scatter to the positions q (N, 2) in place; returns the robots moved."""
    moved = chosen_robots(disturbance, working)
    if disturbance.push is not None:
        q[moved] += np.asarray(disturbance.push, dtype=float)
    else:
        rng = np.random.default_rng([disturbance.seed, 1])
        q[moved] += rng.normal(0.0, float(disturbance.scatter), size=(moved.size, 2))
    return moved


def drift_velocity(disturbances, t: float) -> NDArray[np.float64]:
    """The sum of the drifts active on [t, t + dt): those with at <= t < until, shape (2,)."""
    total = np.zeros(2)
    for d in disturbances:
        if d.drift is not None and d.at <= t < d.until:
            total += np.asarray(d.drift, dtype=float)
    return total
