"""Collocation polynomials: the Lagrange basis of the nodes and the coefficients of a scheme.

On one interval, rescaled to tau in [0, 1], a state is the polynomial of degree d
through its values at the nodes tau_0 = 0 < tau_1 < ... < tau_d (the collocation points
of ``casadi.collocation_points``, Radau or Legendre):

    p(tau) = sum_r l_r(tau) p(tau_r),

with l_r the Lagrange basis. The NLP builder (:mod:`planner.transcription`) needs the
derivative, continuity and quadrature coefficients of :class:`Collocation`; the plan
(:mod:`planner.plan_result`) evaluates the same polynomials to sample a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Collocation",
    "collocation",
    "gauss_legendre",
    "lagrange_basis",
    "lagrange_second_derivatives",
]


@lru_cache(maxsize=8)
def gauss_legendre(points: int) -> tuple[NDArray, NDArray]:
    """The Gauss-Legendre rule of ``points`` points on [0, 1]: nodes and weights (summing
    to 1), read-only, computed once per size (numpy's ``leggauss`` solves an eigenproblem
    each call: 0.9 ms at 24 points, once per plan verification)."""
    x, w = np.polynomial.legendre.leggauss(points)
    nodes, weights = 0.5 * (x + 1.0), 0.5 * w
    nodes.setflags(write=False)
    weights.setflags(write=False)
    return nodes, weights


def lagrange_basis(nodes: ArrayLike, tau: ArrayLike) -> tuple[NDArray, NDArray]:
    """Lagrange basis l_r and its derivative l_r' of the nodes, evaluated at tau.

    Parameters
    ----------
    nodes : array_like, shape (d + 1,)
        Distinct interpolation nodes.
    tau : array_like, shape (m,)
        Evaluation points.

    Returns
    -------
    values, derivatives : ndarray, shape (m, d + 1)
        l_r(tau_j) and l_r'(tau_j).
    """
    nodes = np.asarray(nodes, dtype=float)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    values = np.empty((tau.size, nodes.size))
    derivs = np.empty((tau.size, nodes.size))
    for start in range(0, tau.size, _BASIS_BLOCK):
        cut = slice(start, start + _BASIS_BLOCK)
        values[cut], derivs[cut] = _basis_block(nodes, tau[cut])
    return values, derivs


#: Evaluation points per block of :func:`lagrange_basis`: its (d + 1)^2 scratch rows of
#: this length stay in cache.
_BASIS_BLOCK = 1024


def _basis_block(nodes: NDArray, tau: NDArray) -> tuple[NDArray, NDArray]:
    """:func:`lagrange_basis` for one block of points, vectorised over the points.

    factors[r, j] = tau - x_j for j != r, and 1 for j = r, so l_r = prod_j factors[r, j]
    / prod_{j != r} (x_r - x_j). Its derivative, sum_{j != r} prod_{l != j, r} (tau - x_l),
    sums the products that leave one factor out, formed from exclusive prefix and
    suffix products (no division, so exact at the nodes); the j = r term of that sum is
    the whole product, and is taken off.
    """
    k = nodes.size
    rows = np.arange(k)
    factors = np.repeat((tau[None, :] - nodes[:, None])[None], k, axis=0)  # (r, j, m)
    factors[rows, rows] = 1.0
    gaps = nodes[:, None] - nodes[None, :]
    gaps[rows, rows] = 1.0
    denom = np.prod(gaps, axis=1)[:, None]
    before = np.empty_like(factors)  # prod_{l < j} factors[r, l]
    after = np.empty_like(factors)  # prod_{l > j} factors[r, l]
    before[:, 0] = 1.0
    after[:, -1] = 1.0
    for j in range(1, k):
        np.multiply(before[:, j - 1], factors[:, j - 1], out=before[:, j])
        np.multiply(after[:, k - j], factors[:, k - j], out=after[:, k - j - 1])
    values = before[:, -1] * factors[:, -1] / denom
    leave_one_out = before * after
    derivs = (leave_one_out.sum(axis=1) - leave_one_out[rows, rows]) / denom
    return values.T, derivs.T


def lagrange_second_derivatives(nodes: ArrayLike, tau: ArrayLike) -> NDArray:
    """Second derivatives l_r'' of the Lagrange basis of the nodes, evaluated at tau.

    Parameters
    ----------
    nodes : array_like, shape (d + 1,)
        Distinct interpolation nodes.
    tau : array_like, shape (m,)
        Evaluation points.

    Returns
    -------
    ndarray, shape (m, d + 1)
        l_r''(tau_j).
    """
    nodes = np.asarray(nodes, dtype=float)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    P = np.polynomial.polynomial
    out = np.empty((tau.size, nodes.size))
    for r in range(nodes.size):
        others = np.delete(nodes, r)
        coeffs = P.polyfromroots(others) / np.prod(nodes[r] - others)
        out[:, r] = P.polyval(tau, P.polyder(coeffs, 2))
    return out


@dataclass(frozen=True)
class Collocation:
    """Collocation coefficients of one scheme and degree, computed with numpy.

    Attributes
    ----------
    scheme : {"radau", "legendre"}
    degree : int
        d.
    tau : ndarray, shape (d + 1,)
        0 followed by the collocation points of ``casadi.collocation_points(d, scheme)``.
    C : ndarray, shape (d + 1, d)
        Derivative matrix: C[r, j] = l_r'(tau_{j+1}), so that for a polynomial p of
        degree <= d, p'(tau_{j+1}) = sum_r C[r, j] p(tau_r).
    D : ndarray, shape (d + 1,)
        Continuity coefficients D[r] = l_r(1): p(1) = sum_r D[r] p(tau_r).
    B : ndarray, shape (d,)
        Quadrature weights on the collocation points: integral_0^1 p = sum_j B[j]
        p(tau_{j+1}), exact for degree <= 2d - 1 (Legendre) or 2d - 2 (Radau).
    C2 : ndarray, shape (d + 1, d + 1)
        Second-derivative matrix at every node: p''(tau_j) = sum_r C2[r, j] p(tau_r),
        tau_0 = 0 included.
    """

    scheme: str
    degree: int
    tau: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    B: NDArray[np.float64]
    C2: NDArray[np.float64]


def collocation(degree: int, scheme: str) -> Collocation:
    """The :class:`Collocation` of ``casadi.collocation_points(degree, scheme)``."""
    if scheme not in ("radau", "legendre"):
        raise ValueError(f"scheme: expected 'radau' or 'legendre', got {scheme!r}")
    points = np.asarray(casadi.collocation_points(degree, scheme), dtype=float)
    tau = np.concatenate([[0.0], points])
    _, derivs = lagrange_basis(tau, points)  # (d, d + 1)
    values_end, _ = lagrange_basis(tau, [1.0])
    # Quadrature: integrate the Lagrange basis of the collocation points alone.
    weights = np.empty(degree)
    P = np.polynomial.polynomial
    for j in range(degree):
        others = np.delete(points, j)
        coeffs = P.polyfromroots(others) / np.prod(points[j] - others)
        antiderivative = P.polyint(coeffs)
        weights[j] = P.polyval(1.0, antiderivative) - P.polyval(0.0, antiderivative)
    second = lagrange_second_derivatives(tau, tau).T.copy()
    return Collocation(scheme, degree, tau, derivs.T.copy(), values_end[0].copy(), weights, second)
