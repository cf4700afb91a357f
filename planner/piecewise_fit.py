"""Piecewise polynomials of degree 7 fitted to sampled trajectories, C^3 at the joints.

The layout of Crazyswarm's ``uav_trajectory`` files: each piece has a duration and, per
coordinate, eight coefficients p^0 .. p^7 of a polynomial in the time since the piece's
start, in seconds. Crazyswarm's own generator fits such pieces by least squares to
waypoints with the values and first three derivatives continuous at the joints; this
module does the same as one linear problem per set of pieces:

    minimise  sum_s || p(t_s) - y_s ||^2
    subject to p_j^(r)(end of piece j) = p_{j+1}^(r)(start of piece j+1), r = 0 .. 3
               (r = 0 only at a joint where the trajectory's velocity jumps),
               p(0) = y(0),  p(T) = y(T),

solved exactly through its KKT system (sparse, factorised once for any number of
columns). Inside the solve each piece is written in the Legendre basis on [-1, 1]
(well conditioned; the monomial basis of degree 7 is not), then converted to the
monomials in seconds of the file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import NDArray

__all__ = ["CONTINUITY", "DEGREE", "PiecewisePolynomial", "fit_pieces"]

#: Degree of each piece (Crazyswarm's uav_trajectory: x^0 .. x^7).
DEGREE = 7
#: Derivatives continuous at the joints (value, velocity, acceleration, jerk), as in
#: Crazyswarm's generator.
CONTINUITY = 3


@dataclass(frozen=True)
class PiecewisePolynomial:
    """Pieces between break times, each a polynomial in the time since its start.

    Attributes
    ----------
    breaks : ndarray, shape (P + 1,)
        Start of each piece and the end of the last, seconds, increasing.
    coefficients : ndarray, shape (P, C, DEGREE + 1)
        For piece j and column c, p^0 .. p^7 of p(tau) = sum_m p^m tau^m, tau in
        [0, breaks[j + 1] - breaks[j]] seconds.
    """

    breaks: NDArray[np.float64]
    coefficients: NDArray[np.float64]

    @property
    def pieces(self) -> int:
        """P, the number of pieces."""
        return int(self.coefficients.shape[0])

    @property
    def durations(self) -> NDArray[np.float64]:
        """Duration of each piece, seconds, shape (P,)."""
        return np.diff(self.breaks)

    def evaluate(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The polynomials at times t (S,): shape (S, C)."""
        j = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.pieces - 1)
        tau = (t - self.breaks[j])[:, None]
        c = self.coefficients[j]
        value = c[:, :, DEGREE].copy()
        for m in range(DEGREE - 1, -1, -1):  # Horner, as the firmware evaluates a piece
            value *= tau
            value += c[:, :, m]
        return value


def _end_derivatives() -> dict[int, tuple[NDArray, NDArray]]:
    """r-th x-derivative of each Legendre polynomial at x = +1 and x = -1, r = 0 .. 3."""
    n = DEGREE + 1
    basis = np.eye(n)
    out = {}
    for r in range(CONTINUITY + 1):
        der = [legendre.legder(basis[m], r) if r else basis[m] for m in range(n)]
        out[r] = (
            np.array([legendre.legval(1.0, d) for d in der]),
            np.array([legendre.legval(-1.0, d) for d in der]),
        )
    return out


def _joint_rows(lengths: NDArray, smooth: NDArray) -> tuple[NDArray, NDArray, NDArray, int]:
    """(rows, cols, values, count) of the joint constraints, each row scaled to norm 1.

    At a smooth joint the value and derivatives 1 .. CONTINUITY agree; elsewhere the
    value only (a velocity jump of the trajectory stays a jump). d/dt = (2 / L) d/dx.
    """
    n = DEGREE + 1
    ends = _end_derivatives()
    rows, cols, vals = [], [], []
    row = 0
    for j in range(1, lengths.size):
        for r in range(CONTINUITY + 1 if smooth[j - 1] else 1):
            at_end = ends[r][0] * (2.0 / lengths[j - 1]) ** r
            at_start = ends[r][1] * (2.0 / lengths[j]) ** r
            scale = 1.0 / np.linalg.norm(np.concatenate((at_end, at_start)))
            rows += [row] * (2 * n)
            cols += list(range((j - 1) * n, j * n)) + list(range(j * n, (j + 1) * n))
            vals += list(at_end * scale) + list(-at_start * scale)
            row += 1
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(vals), row


def _to_monomials(duration: float) -> NDArray[np.float64]:
    """The (8, 8) map from Legendre coefficients on [0, duration] to monomials in tau."""
    n = DEGREE + 1
    out = np.zeros((n, n))
    for m in range(n):
        series = legendre.Legendre(np.eye(n)[m], domain=[0.0, duration])
        coef = series.convert(kind=np.polynomial.Polynomial).coef
        out[: coef.size, m] = coef
    return out


def fit_pieces(
    times: NDArray[np.float64],
    values: NDArray[np.float64],
    breaks: NDArray[np.float64],
    smooth: NDArray[np.bool_] | None = None,
) -> PiecewisePolynomial:
    """Least-squares pieces of degree 7 through samples, matching both ends exactly.

    Parameters
    ----------
    times : ndarray, shape (S,)
        Sample times, seconds, increasing, from ``breaks[0]`` to ``breaks[-1]``.
    values : ndarray, shape (S, C)
        The samples of C coordinates (robots' x and y, say).
    breaks : ndarray, shape (P + 1,)
        Piece boundaries, seconds; each piece should hold at least 8 samples.
    smooth : ndarray of bool, shape (P - 1,), optional
        Per interior joint: C^3 (True, default) or only continuous (False, for a
        velocity jump of the trajectory).

    Returns
    -------
    PiecewisePolynomial
    """
    from scipy import sparse
    from scipy.sparse.linalg import splu

    n = DEGREE + 1
    breaks = np.asarray(breaks, dtype=float)
    pieces = breaks.size - 1
    lengths = np.diff(breaks)
    smooth = np.ones(pieces - 1, dtype=bool) if smooth is None else np.asarray(smooth, bool)
    j = np.clip(np.searchsorted(breaks, times, side="right") - 1, 0, pieces - 1)
    x = 2.0 * (times - breaks[j]) / lengths[j] - 1.0
    vander = legendre.legvander(x, DEGREE)  # (S, 8)
    S = times.size
    B = sparse.csr_matrix(
        (vander.ravel(), (np.repeat(np.arange(S), n), (j[:, None] * n + np.arange(n)).ravel())),
        shape=(S, pieces * n),
    )
    rows, cols, vals, m_joint = _joint_rows(lengths, smooth)
    # Both ends exactly: the first piece at x = -1, the last at x = +1.
    first = legendre.legvander(np.array([-1.0]), DEGREE)[0]
    last = legendre.legvander(np.array([1.0]), DEGREE)[0]
    rows = np.concatenate((rows, np.full(n, m_joint), np.full(n, m_joint + 1)))
    cols = np.concatenate((cols, np.arange(n), np.arange((pieces - 1) * n, pieces * n)))
    vals = np.concatenate((vals, first / np.linalg.norm(first), last / np.linalg.norm(last)))
    C = sparse.csr_matrix((vals, (rows, cols)), shape=(m_joint + 2, pieces * n))
    H = (B.T @ B).tocsr()
    scale = max(1.0, float(H.diagonal().max()))
    kkt = sparse.bmat([[H / scale, C.T], [C, None]], format="csc")
    rhs = np.zeros((pieces * n + m_joint + 2, values.shape[1]))
    rhs[: pieces * n] = (B.T @ values) / scale
    rhs[pieces * n + m_joint] = values[0] / np.linalg.norm(first)
    rhs[pieces * n + m_joint + 1] = values[-1] / np.linalg.norm(last)
    solution = splu(kkt).solve(rhs)[: pieces * n]  # (P * 8, C) Legendre coefficients
    leg = solution.reshape(pieces, n, -1)  # (P, 8, C)
    mono = np.empty((pieces, values.shape[1], n))
    maps = {L: _to_monomials(L) for L in np.unique(lengths)}
    for p in range(pieces):
        mono[p] = (maps[lengths[p]] @ leg[p]).T
    return PiecewisePolynomial(breaks=breaks, coefficients=mono)
