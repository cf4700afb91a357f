"""The abstract state a = (mu, theta, s1, s2) of [BK04] Section IV and its symmetries.

[BK04]: C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Trans. Robotics 20(5):865-875, 2004.

The state is always stored as a flat array in the order of :data:`STATE_NAMES`;
index it by name, with :data:`MU`, :data:`THETA`, :data:`S` (or :data:`INDEX`), rather
than by number. The same names index the last axis of a stack of states, ``a[..., S]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "HYSTERESIS",
    "INDEX",
    "MU",
    "MU_X",
    "MU_Y",
    "S1",
    "S2",
    "SHAPE",
    "STATE_DIM",
    "STATE_NAMES",
    "S_3D",
    "THETA",
    "AbstractState",
    "DegenerateShapeError",
    "S",
    "equivalent_descriptions",
    "nearest_description",
    "variances",
]

#: Order of the components of the abstract state in every flat array of this package.
STATE_NAMES: tuple[str, ...] = ("mu_x", "mu_y", "theta", "s1", "s2")
#: Position of each named component in a flat abstract-state array.
INDEX: dict[str, int] = {name: i for i, name in enumerate(STATE_NAMES)}
STATE_DIM = len(STATE_NAMES)

#: Centroid mu = (mu_x, mu_y) of (15): ``a[MU]``, shape (2,).
MU = slice(INDEX["mu_x"], INDEX["mu_y"] + 1)
MU_X: int = INDEX["mu_x"]
MU_Y: int = INDEX["mu_y"]
#: Orientation theta of the group frame {M} (29).
THETA: int = INDEX["theta"]
S1: int = INDEX["s1"]
S2: int = INDEX["s2"]
#: Variances s = (s1, s2) of (18): ``a[S]``, shape (2,).
S = slice(S1, S2 + 1)
#: The shape part (theta, s1, s2) of the state, the factor S x SO(2) of A = SE(2) x S.
SHAPE = slice(THETA, S2 + 1)
#: Position of s in the state (mu_x, mu_y, s) of the 3-D abstraction (50); ``a[MU]`` is mu.
S_3D = 2


def variances(a: ArrayLike) -> tuple[float, float]:
    """The variances (s1, s2) of the abstract state ``a`` (18), as two floats.

    Parameters
    ----------
    a : array_like, shape (5,)
        An abstract state in the order of :data:`STATE_NAMES`.

    Returns
    -------
    (float, float)
        s1 and s2, length units squared.
    """
    a = np.asarray(a)
    return float(a[S1]), float(a[S2])


class DegenerateShapeError(ValueError):
    """The shape has s1 or s2 at (or numerically near) zero: all robots on a line.

    [BK04] Remark 4: d(phi) loses rank and law (41) is undefined there.
    """


@dataclass(frozen=True)
class AbstractState:
    """A point a = (mu, theta, s1, s2) of the abstract manifold A = SE(2) x S.

    Attributes
    ----------
    mu_x, mu_y : float
        Centroid (15), in world length units.
    theta : float
        Orientation of the group frame {M} (29), in radians. A state read off robots
        by :func:`controller.abstract_state` has theta in (-pi/2, pi/2]; a planned
        state may carry any (unwrapped) value.
    s1, s2 : float
        Variances along the axes of {M} (18), in length units squared, both > 0.
    """

    mu_x: float
    mu_y: float
    theta: float
    s1: float
    s2: float

    def __post_init__(self) -> None:
        for name in STATE_NAMES:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"AbstractState.{name}: expected a finite number, got {value!r}")
        for name in ("s1", "s2"):
            if getattr(self, name) <= 0.0:
                raise DegenerateShapeError(
                    f"AbstractState.{name}: expected a variance > 0 ([BK04] Remark 4), "
                    f"got {getattr(self, name)!r}"
                )

    @property
    def mu(self) -> NDArray[np.float64]:
        """Centroid as an array of shape (2,)."""
        return np.array([self.mu_x, self.mu_y])

    def as_array(self) -> NDArray[np.float64]:
        """The state as an array of shape (5,) in the order of :data:`STATE_NAMES`."""
        return np.array([getattr(self, name) for name in STATE_NAMES], dtype=float)

    @classmethod
    def from_array(cls, a: ArrayLike) -> AbstractState:
        """Build a state from an array of shape (5,) in the order of :data:`STATE_NAMES`."""
        a = np.asarray(a, dtype=float)
        if a.shape != (STATE_DIM,):
            raise ValueError(f"abstract state: expected an array of shape (5,), got {a.shape}")
        return cls(*(float(x) for x in a))


def equivalent_descriptions(a: ArrayLike, k: ArrayLike) -> NDArray[np.float64]:
    """The description of the same group region obtained by rotating theta by k * pi/2.

    (theta, s1, s2) and (theta + pi/2, s2, s1) describe the same covariance
    Sigma = R(theta) diag(s1, s2) R(theta)^T of (19), and so do theta and theta + pi.
    Adding k quarter turns swaps s1 and s2 when k is odd.

    Parameters
    ----------
    a : array_like, shape (5,)
        An abstract state.
    k : array_like of int, shape (m,)
        Numbers of quarter turns.

    Returns
    -------
    ndarray, shape (m, 5)
        One equivalent state per k.
    """
    a = np.asarray(a, dtype=float)
    k = np.atleast_1d(np.asarray(k, dtype=int))
    out = np.repeat(a[None, :], k.size, axis=0)
    out[:, THETA] = a[THETA] + k * (np.pi / 2.0)
    odd = (k % 2) == 1
    out[odd, S1] = a[S2]
    out[odd, S2] = a[S1]
    return out


def _description_cost(candidates: NDArray[np.float64], anchor: NDArray[np.float64]) -> NDArray:
    """Distance of each candidate description to ``anchor``; see :func:`nearest_description`."""
    th, s1r, s2r = anchor[THETA], anchor[S1], anchor[S2]
    scale = s1r + s2r
    w = ((s1r - s2r) / scale) ** 2 + 1e-3
    return (candidates[:, THETA] - th) ** 2 * w + (
        (candidates[:, S1] - s1r) ** 2 + (candidates[:, S2] - s2r) ** 2
    ) / scale**2


#: How much closer to the reference another description must be before a tracker leaves
#: the one it used at the previous observation (in the units of the cost below).
HYSTERESIS = 0.05


def nearest_description(
    a: ArrayLike, reference: ArrayLike, previous: ArrayLike | None = None
) -> NDArray[np.float64]:
    """The description of state ``a`` closest to ``reference`` modulo the symmetry of (29).

    A reference from a planner may carry an unwrapped theta and either order of
    (s1, s2). Comparing it with a measured state (theta in (-pi/2, pi/2], s1 >= s2)
    component by component would make a tracking law chase a jump of pi/2 or pi.
    This picks, among theta + k pi/2 (s1, s2 swapped for odd k), the description
    that minimises

        (theta_k - theta_ref)^2 w  +  ((s1_k - s1_ref)^2 + (s2_k - s2_ref)^2) / (s1_ref + s2_ref)^2

    with w = ((s1_ref - s2_ref) / (s1_ref + s2_ref))^2 + 1e-3: the orientation counts
    only as much as the reference shape has one ([BK04] Remark 5), so near
    s1 = s2 the choice follows the shape and stays continuous.

    Parameters
    ----------
    a, reference : array_like, shape (5,)
        The state to redescribe and the reference.
    previous : array_like, shape (5,), optional
        The description chosen at the previous observation of a run. The description
        nearest to it is kept unless another is closer to the reference by more than
        :data:`HYSTERESIS`: where two descriptions tie (a group a quarter turn off its
        reference) rounding then cannot flip the choice from one step to the next.

    Returns
    -------
    ndarray, shape (5,)
        A state equal to ``a`` as a group region, closest to ``reference``.
    """
    a = np.asarray(a, dtype=float)
    reference = np.asarray(reference, dtype=float)
    k0 = int(np.round((reference[THETA] - a[THETA]) / (np.pi / 2.0)))
    candidates = equivalent_descriptions(a, np.arange(k0 - 2, k0 + 3))
    cost = _description_cost(candidates, reference)
    best = int(np.argmin(cost))
    if previous is not None:
        previous = np.asarray(previous, dtype=float)
        k1 = int(np.round((previous[THETA] - a[THETA]) / (np.pi / 2.0)))
        near_previous = equivalent_descriptions(a, np.arange(k1 - 2, k1 + 3))
        kept = near_previous[int(np.argmin(_description_cost(near_previous, previous)))]
        if _description_cost(kept[None, :], reference)[0] <= cost[best] + HYSTERESIS:
            return kept
    return candidates[best]
