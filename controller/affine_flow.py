"""The affine map by which law (41) moves the whole group, and the spacing it guarantees.

[BK04] Remark 6: under law (41) every robot obeys q_i' = mu' + M (q_i - mu) with the
same symmetric M(a, a_dot) (:func:`controller.affine_rate_components`), so

    q_i(t) - q_j(t) = A(t) (q_i(0) - q_j(0)),   A' = M A,   A(0) = I,

and every pair keeps ||q_i(t) - q_j(t)|| >= sigma_min(A(t)) d0, with d0 the start's
smallest pair distance. Robots of radius r with a clearance stay apart when
sigma_min(A)^2 >= k = ((2 r + clearance) / d0)^2 (:func:`separation_ratio`). With
B = A^T A, lambda_min(B) >= k is smooth as tr B >= 2 k and det B - k tr B + k^2 >= 0
(:func:`separation_margins`, plain arithmetic: numpy or CasADi).

A cheaper, state-only bound follows from Sigma(t) = A Sigma(0) A^T (the covariance
(19) moves by the same map): A = Sigma(t)^(1/2) Q Sigma(0)^(-1/2) with Q orthogonal,
so sigma_min(A)^2 >= min(s1, s2)(t) / max(s1, s2)(0) (:func:`variance_bound`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.laws import affine_rate_components

__all__ = [
    "affine_flow",
    "separation_margins",
    "separation_ratio",
    "smallest_singular_value",
    "variance_bound",
]


def separation_ratio(radius: float, clearance: float, min_pair_distance: float) -> float:
    """The least sigma_min(A) that keeps every pair apart: (2 r + clearance) / d0.

    Parameters
    ----------
    radius : float
        Robot body radius r >= 0, length units.
    clearance : float
        Extra gap kept between bodies, length units, >= 0.
    min_pair_distance : float
        d0 > 0, the start's smallest centre distance, length units.
    """
    return (2.0 * radius + clearance) / min_pair_distance


def separation_margins(A: Any, k: Any) -> list[Any]:
    """Smooth margins, both >= 0 exactly when lambda_min(A^T A) >= k (k >= 0).

    The eigenvalues l1, l2 of B = A^T A are >= k exactly when their sum minus 2 k and
    the product (l1 - k)(l2 - k) = det B - k tr B + k^2 are both >= 0.

    Parameters
    ----------
    A : indexable (a00, a01, a10, a11)
        Entries of A, row-major (floats, arrays or casadi expressions).
    k : float or casadi scalar
        Floor of sigma_min(A)^2.
    """
    a00, a01, a10, a11 = A[0], A[1], A[2], A[3]
    trace = a00**2 + a01**2 + a10**2 + a11**2
    det = (a00 * a11 - a01 * a10) ** 2
    return [trace - 2.0 * k, det - k * trace + k * k]


def variance_bound(s: ArrayLike, start_s: tuple[float, float]) -> NDArray[np.float64]:
    """min(s1, s2)(t) / max(s1, s2)(0), a lower bound of sigma_min(A(t))^2.

    Parameters
    ----------
    s : array_like, shape (m, 2)
        (s1, s2) along the plan.
    start_s : tuple of float
        (s1, s2) at t = 0.
    """
    s = np.asarray(s, dtype=float)
    return np.min(s, axis=-1) / max(start_s)


def _expm_symmetric(S: NDArray[np.float64]) -> NDArray[np.float64]:
    """exp of symmetric 2 x 2 matrices, shape (m, 2, 2)."""
    w, V = np.linalg.eigh(S)
    return np.einsum("mij,mj,mkj->mik", V, np.exp(w), V)


def affine_flow(times: ArrayLike, a: ArrayLike, a_dot: ArrayLike) -> NDArray[np.float64]:
    """A(t) of [BK04] Remark 6 along sampled states: A' = M(a, a_dot) A, A(0) = I.

    Each step multiplies by exp(h (M_i + M_{i+1}) / 2), a second-order Magnus step that
    is exact when M is constant and keeps det A = exp(integral tr M) > 0.

    Parameters
    ----------
    times : array_like, shape (m,)
        Increasing sample times from the start, seconds.
    a, a_dot : array_like, shape (m, 5)
        Abstract states (s1, s2 > 0) and velocities at the times.

    Returns
    -------
    ndarray, shape (m, 2, 2)
        A at each time, A[0] = I.
    """
    t = np.asarray(times, dtype=float)
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    m00, m01, m11 = affine_rate_components(a.T, a_dot.T, xp=np)
    M = np.stack([np.stack([m00, m01], -1), np.stack([m01, m11], -1)], -2)  # (m, 2, 2)
    h = np.diff(t)
    out = np.empty((t.size, 2, 2))
    out[0] = np.eye(2)
    out[1:] = _expm_symmetric(0.5 * (M[1:] + M[:-1]) * h[:, None, None])
    return _prefix_products(out)


def _prefix_products(P: NDArray[np.float64]) -> NDArray[np.float64]:
    """P[i] @ P[i - 1] @ ... @ P[0] for every i, in place, shape (m, 2, 2), in log2(m) rounds.

    A scan in the manner of Hillis and Steele: after the round of offset k, P[i] holds
    the product of the 2k factors ending at i (fewer at the start), so each round is one
    batched matrix product instead of m small ones in a Python loop (0.2 against 1.3 ms
    at the 325 samples of a plan's verification).
    """
    k = 1
    while k < P.shape[0]:
        P[k:] = P[k:] @ P[:-k]  # the right side is evaluated before the assignment
        k *= 2
    return P


def smallest_singular_value(A: ArrayLike) -> NDArray[np.float64]:
    """sigma_min of each 2 x 2 matrix, shape (m,) for A of shape (m, 2, 2)."""
    return np.linalg.svd(np.asarray(A, dtype=float), compute_uv=False)[..., -1]
