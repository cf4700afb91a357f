"""The ensemble kinetic energy under law (41) of [BK04], in closed form from (a, a_dot).

Derivation
----------
Law (41) sets every robot velocity to the component of the minimum-norm vector (40),

    q' = X^mu mu' + (s1 - s2)/(s1 + s2) theta' X^theta + s1'/(4 s1) X^s1 + s2'/(4 s2) X^s2,

with the control directions X^mu, X^theta of (37) and X^s1, X^s2 of (38). These four
directions are mutually orthogonal ([BK04] Section IV-B, from (15), (25), (26), (27)),
so sum_i ||u_i||^2 = ||q'||^2 is the sum of the squared norms of the four terms:

- ||X^mu mu'||^2 = sum_i ||mu'||^2 = N ||mu'||^2;
- ||X^theta||^2 = sum_i (q_i - mu)^T H3^T H3 (q_i - mu) = sum_i ||q_i - mu||^2
  = (N - 1)(s1 + s2), by H3^2 = I of (25) (H3 symmetric) and (47);
- ||X^s_k||^2 = sum_i (q_i - mu)^T H_k^2 (q_i - mu) = 2 sum_i (q_i - mu)^T H_k (q_i - mu)
  = 4 (N - 1) s_k, by H_k^2 = 2 H_k of (25) and (28).

Hence

    sum_i ||u_i||^2 = N ||mu'||^2
                      + (N - 1) [ (s1 - s2)^2 / (s1 + s2) theta'^2
                                  + s1'^2 / (4 s1) + s2'^2 / (4 s2) ],

which needs no N-sized quantity (N enters only as a weight) and is regular at s1 = s2
(the theta term vanishes there, as the orientation does, [BK04] Remark 5). It is
finite for s1, s2 > 0, which the planner keeps with the bound s_k >= s_min.

The planner integrates this rate over time for the cost, and reports the four
integrals separately (:data:`ENERGY_TERMS`).

One formula, :func:`_rate_terms`, serves numpy (:func:`energy_rate`,
:func:`energy_rate_terms`) and CasADi (:func:`symbolic_energy_rate`).
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller import INDEX

__all__ = [
    "ENERGY_TERMS",
    "energy_rate",
    "energy_rate_terms",
    "symbolic_energy_rate",
    "unit_rate_terms",
]

#: Names of the four terms of the energy rate, in the order of :func:`energy_rate_terms`.
ENERGY_TERMS: tuple[str, ...] = ("mu", "theta", "s1", "s2")


def unit_rate_terms(
    s1: Any, s2: Any, dmu_x: Any, dmu_y: Any, dtheta: Any, ds1: Any, ds2: Any
) -> tuple[Any, Any, Any, Any]:
    """The four per-robot factors of the energy rate, elementwise (numpy or CasADi).

    Returns ``(||mu'||^2, (s1 - s2)^2/(s1 + s2) theta'^2, s1'^2/(4 s1), s2'^2/(4 s2))``;
    the rate is N times the first plus (N - 1) times the sum of the other three.
    """
    # [BK04] (40) with ||X^theta||^2 = (N - 1)(s1 + s2), ||X^s_k||^2 = 4 (N - 1) s_k.
    ds = s1 - s2
    return (
        dmu_x * dmu_x + dmu_y * dmu_y,
        ds * ds / (s1 + s2) * dtheta * dtheta,
        ds1 * ds1 / (4.0 * s1),
        ds2 * ds2 / (4.0 * s2),
    )


def _split(a: ArrayLike, a_dot: ArrayLike) -> tuple[NDArray, ...]:
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    if a.shape[-1] != 5 or a_dot.shape != a.shape:
        raise ValueError(
            f"a, a_dot: expected equal shapes (5,) or (m, 5), got {a.shape} and {a_dot.shape}"
        )
    return (
        a[..., INDEX["s1"]],
        a[..., INDEX["s2"]],
        a_dot[..., INDEX["mu_x"]],
        a_dot[..., INDEX["mu_y"]],
        a_dot[..., INDEX["theta"]],
        a_dot[..., INDEX["s1"]],
        a_dot[..., INDEX["s2"]],
    )


def energy_rate_terms(a: ArrayLike, a_dot: ArrayLike, n_robots: int) -> NDArray[np.float64]:
    """The four terms of sum_i ||u_i||^2 under law (41): mu, theta, s1, s2.

    Parameters
    ----------
    a, a_dot : array_like, shape (5,) or (m, 5)
        Abstract states (s1, s2 > 0) and velocities.
    n_robots : int
        N >= 2.

    Returns
    -------
    ndarray, shape (4,) or (m, 4)
        N ||mu'||^2, (N - 1)(s1 - s2)^2/(s1 + s2) theta'^2, (N - 1) s1'^2/(4 s1),
        (N - 1) s2'^2/(4 s2), in length^2 / time^2 summed over robots.
    """
    if n_robots < 2:
        raise ValueError(f"n_robots: expected N >= 2, got {n_robots}")
    mu, th, s1, s2 = unit_rate_terms(*_split(a, a_dot))
    shape = n_robots - 1
    return np.stack([n_robots * mu, shape * th, shape * s1, shape * s2], axis=-1)


def energy_rate(a: ArrayLike, a_dot: ArrayLike, n_robots: int) -> NDArray[np.float64] | float:
    """sum_i ||u_i||^2 of the ensemble under law (41), shape () or (m,)."""
    return energy_rate_terms(a, a_dot, n_robots).sum(axis=-1)


def symbolic_energy_rate(
    a: casadi.SX | casadi.MX,
    a_dot: casadi.SX | casadi.MX,
    mu_weight: Any,
    shape_weight: Any,
) -> casadi.SX | casadi.MX:
    """CasADi: mu_weight ||mu'||^2 + shape_weight [(s1 - s2)^2/(s1 + s2) theta'^2 + ...].

    With ``mu_weight = N`` and ``shape_weight = N - 1`` this is sum_i ||u_i||^2; the
    transcription passes scaled weights (see :mod:`planner.transcription`).

    Parameters
    ----------
    a, a_dot : casadi SX or MX, shape (5, 1)
    mu_weight, shape_weight : float or casadi scalar
    """
    mu, th, s1, s2 = unit_rate_terms(
        a[INDEX["s1"]],
        a[INDEX["s2"]],
        a_dot[INDEX["mu_x"]],
        a_dot[INDEX["mu_y"]],
        a_dot[INDEX["theta"]],
        a_dot[INDEX["s1"]],
        a_dot[INDEX["s2"]],
    )
    return mu_weight * mu + shape_weight * (th + s1 + s2)
