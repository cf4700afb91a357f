"""The abstraction phi: Q -> A of [BK04] Section IV, its differential and control directions.

Every function here costs O(N) and is vectorised over robots, so it serves
N = 10^6 as well as N = 10.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller._deprecation import deprecated_names
from controller.state import MU, MU_X, MU_Y, S1, S2, STATE_DIM, THETA, DegenerateShapeError

__all__ = [
    "E1",
    "E2",
    "E3",
    "H_matrices",
    "abstract_state",
    "abstract_state_centroid_spread",
    "as_positions",
    "control_directions",
    "covariance",
    "differential",
]

# The names of the (mu, s) abstraction before it was renamed (issue 12): deprecated
# aliases for one release, each warning when looked up.
__getattr__ = deprecated_names(__name__, "abstract_state_3d")

# [BK04] (23)
E1 = np.array([[0.0, 1.0], [1.0, 0.0]])
E2 = np.array([[1.0, 0.0], [0.0, -1.0]])
E3 = np.array([[0.0, -1.0], [1.0, 0.0]])

#: Relative size of the smaller variance below which the shape counts as degenerate.
_DEGENERATE_RATIO = 1e-12


def as_positions(
    q: ArrayLike, *, name: str = "q", minimum: int = 2, check_finite: bool = True
) -> NDArray[np.float64]:
    """Check and convert robot positions to a float array of shape (N, 2).

    ``check_finite=False`` leaves the NaN / inf test to the caller (see :func:`_moments`).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise ValueError(f"{name}: expected robot positions of shape (N, 2), got {q.shape}")
    if q.shape[0] < minimum:
        raise ValueError(f"{name}: expected at least {minimum} robots, got {q.shape[0]}")
    if check_finite and not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: positions must be finite, got NaN or inf")
    return q


def H_matrices(theta: float) -> tuple[NDArray, NDArray, NDArray]:
    """H1, H2, H3 of [BK04] (24) for the rotation R(theta).

    (24): H1 = I + R^2 E2, H2 = I - R^2 E2, H3 = R^2 E1, with R^2 = R(2 theta).

    Parameters
    ----------
    theta : float
        Orientation of the frame {M}, radians.

    Returns
    -------
    tuple of ndarray, each shape (2, 2)
        (H1, H2, H3), symmetric.
    """
    c, s = np.cos(2.0 * theta), np.sin(2.0 * theta)
    R2E2 = np.array([[c, s], [s, -c]])
    R2E1 = np.array([[-s, c], [c, s]])
    eye = np.eye(2)
    return eye + R2E2, eye - R2E2, R2E1


#: Robots per block of the moment sums: two scratch rows of this length stay in cache.
_BLOCK = 32768


class _MomentSums:
    """Running sums of robot positions, block by block, for the centroid (15) and (19).

    Each block is shifted by c (the mean of the first robots seen, close to mu) into
    two cache-sized scratch rows before it is summed and squared, and the shifted sums
    give the centred ones, sum (x - mu)^2 = sum (x - c)^2 - N (mu - c)^2: the round-off
    of the second moments is relative to the spread, not to the distance of the group
    from the origin, and no (N, 2) temporary is formed.
    """

    def __init__(self) -> None:
        self.shift: tuple[float, float] | None = None
        self.n = 0
        self.sums = [0.0] * 5  # x, y, x^2, x y, y^2 of the shifted positions

    def add(self, x: NDArray, y: NDArray, dx: NDArray, dy: NDArray) -> None:
        """Add the robots (x, y) of one block; dx, dy are scratch rows of the same length."""
        if self.shift is None:
            self.shift = (float(x[:1024].mean()), float(y[:1024].mean()))
        np.subtract(x, self.shift[0], out=dx)
        np.subtract(y, self.shift[1], out=dy)
        sums = self.sums
        sums[0] += float(dx.sum())
        sums[1] += float(dy.sum())
        sums[2] += float(np.dot(dx, dx))
        sums[3] += float(np.dot(dx, dy))
        sums[4] += float(np.dot(dy, dy))
        self.n += x.size

    def moments(self, name: str = "q") -> tuple[NDArray, float, float, float]:
        """Centroid mu and the sums of x^2, x y, y^2 of the deviations q_i - mu.

        Raises
        ------
        ValueError
            If a sum is not finite (a NaN or inf position, or overflow).
        """
        n, (sx, sy, sxx, sxy, syy), (cx, cy) = self.n, self.sums, self.shift
        ex, ey = sx / n, sy / n  # mu - c
        mu = np.array([cx + ex, cy + ey])
        moments = (mu, sxx - n * ex * ex, sxy - n * ex * ey, syy - n * ey * ey)
        if not (np.isfinite(mu).all() and math.isfinite(sxx + sxy + syy)):
            raise ValueError(f"{name}: positions must be finite, got NaN or inf (or overflow)")
        return moments


def _second_moments(q: NDArray[np.float64]) -> tuple[NDArray, float, float, float]:
    """Centroid (15) and the centred sums of x^2, x y, y^2 of q (N, 2), one blocked pass."""
    n = q.shape[0]
    x, y = q[:, 0], q[:, 1]
    size = min(n, _BLOCK)
    dx, dy = np.empty(size), np.empty(size)
    sums = _MomentSums()
    for start in range(0, n, size):
        stop = min(n, start + size)
        sums.add(x[start:stop], y[start:stop], dx[: stop - start], dy[: stop - start])
    return sums.moments()


def _moments(q: ArrayLike) -> tuple[NDArray, NDArray, float, float, float]:
    """Checked positions and their :func:`_second_moments`, without a separate NaN pass.

    A NaN or inf position makes the sums non-finite, so the element-wise test runs
    only then, to name the fault.
    """
    q = as_positions(q, check_finite=False)
    try:
        mu, sxx, sxy, syy = _second_moments(q)
    except ValueError:
        as_positions(q)  # names a NaN or inf position
        raise
    return q, mu, sxx, sxy, syy


def _state_from_moments(
    n: int, mu: NDArray, sxx: float, sxy: float, syy: float
) -> NDArray[np.float64]:
    """phi of (15), (28), (29) from the centroid and the centred second-moment sums."""
    # [BK04] (29): sum d^T E1 d = 2 sum x y, sum d^T E2 d = sum (x^2 - y^2).
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    if theta <= -math.pi / 2.0:  # atan2 gives pi, not -pi, on the branch cut; keep (-pi/2, pi/2]
        theta += math.pi
    # [BK04] (28) in closed form: s1, s2 are the eigenvalues of the covariance (19),
    # s1 = (sum d^T H1 d) / (2 (N - 1)) with H1 = I + R(2 theta) E2.
    half_trace = 0.5 * (sxx + syy)
    radius = math.hypot(0.5 * (sxx - syy), sxy)
    s1 = (half_trace + radius) / (n - 1)
    s2 = (half_trace - radius) / (n - 1)
    if s2 <= _DEGENERATE_RATIO * max(s1, np.finfo(float).tiny):
        raise DegenerateShapeError(
            f"robot positions: all {n} robots lie on one line (s2 = {s2:.3g}); "
            "the abstraction needs s1, s2 > 0 ([BK04] Remark 4)"
        )
    return np.array([mu[0], mu[1], theta, s1, s2])


def _centroid_spread_from_moments(
    n: int, mu: NDArray, sxx: float, sxy: float, syy: float
) -> NDArray[np.float64]:
    """(mu, s) of (50) from the centroid and the centred second-moment sums."""
    s = (sxx + syy) / (n - 1)
    if s <= 0.0:
        raise DegenerateShapeError("robot positions: all robots coincide (s = 0, [BK04] (50))")
    return np.array([mu[0], mu[1], s])


def abstract_state(q: ArrayLike) -> NDArray[np.float64]:
    """The abstract state a = phi(q) of [BK04] (15), (28), (29).

    Parameters
    ----------
    q : array_like, shape (N, 2)
        Robot positions, N >= 2.

    Returns
    -------
    ndarray, shape (5,)
        (mu_x, mu_y, theta, s1, s2) with theta in (-pi/2, pi/2] the major-axis angle,
        so that s1 >= s2.

    Raises
    ------
    DegenerateShapeError
        If all robots lie on one line (s2 = 0, [BK04] Remark 4).

    Examples
    --------
    >>> import numpy as np
    >>> a = abstract_state(np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 0.5], [0.0, -0.5]]))
    >>> np.round(a, 6).tolist()
    [0.0, 0.0, 0.0, 0.666667, 0.166667]
    """
    q, mu, sxx, sxy, syy = _moments(q)
    return _state_from_moments(q.shape[0], mu, sxx, sxy, syy)


def abstract_state_centroid_spread(q: ArrayLike) -> NDArray[np.float64]:
    """The centroid-and-spread abstraction (mu, s) of [BK04] Section VI, (50).

    The paper calls it "a simpler three-dimensional (3-D) abstraction": three numbers
    for planar robots, the centroid mu and the spread s = s1 + s2, for when orientation
    does not matter. (Formerly ``abstract_state_3d``, a deprecated alias for one release.)

    Parameters
    ----------
    q : array_like, shape (N, 2)
        Robot positions.

    Returns
    -------
    ndarray, shape (3,)
        (mu_x, mu_y, s) with s = sum ||q_i - mu||^2 / (N - 1) = s1 + s2.
    """
    q, mu, sxx, sxy, syy = _moments(q)
    return _centroid_spread_from_moments(q.shape[0], mu, sxx, sxy, syy)


def covariance(q: ArrayLike) -> NDArray[np.float64]:
    """Sample covariance of [BK04] (19): Sigma = sum (q_i - mu)(q_i - mu)^T / (N - 1).

    Parameters
    ----------
    q : array_like, shape (N, 2)
        Robot positions, the rows of q.

    Returns
    -------
    ndarray, shape (2, 2)
    """
    q = as_positions(q)
    d = q - q.mean(axis=0)
    return d.T @ d / (q.shape[0] - 1)


def differential(q: ArrayLike, a: ArrayLike | None = None) -> NDArray[np.float64]:
    """The differential d(phi) at q, [BK04] (39), as a (5, 2N) matrix.

    Columns 2i and 2i + 1 belong to robot i (x then y). It is dense and O(N) in
    memory: meant for checks and small groups, not for the 10^6-robot loop.

    Parameters
    ----------
    q : array_like, shape (N, 2)
        Robot positions.
    a : array_like, shape (5,), optional
        phi(q), if already known.

    Raises
    ------
    DegenerateShapeError
        At s1 = s2, where d(theta) is undefined ([BK04] Remark 5).
    """
    q = as_positions(q)
    n = q.shape[0]
    a = abstract_state(q) if a is None else np.asarray(a, dtype=float)
    theta, s1, s2 = a[THETA], a[S1], a[S2]
    if abs(s1 - s2) <= 1e-12 * (s1 + s2):
        raise DegenerateShapeError(
            "d(phi): s1 = s2, the orientation has no differential ([BK04] Remark 5)"
        )
    H1, H2, H3 = H_matrices(theta)
    d = q - a[MU]
    D = np.zeros((STATE_DIM, 2 * n))
    # [BK04] (39), row by row: d(mu) = (1/N) sum dq_i; d(theta) from (33); ds1, ds2 from (31), (32).
    D[MU_X, 0::2] = 1.0 / n
    D[MU_Y, 1::2] = 1.0 / n
    D[THETA] = (d @ H3).ravel() / ((n - 1) * (s1 - s2))
    D[S1] = (d @ H1).ravel() / (n - 1)
    D[S2] = (d @ H2).ravel() / (n - 1)
    return D


def control_directions(q: ArrayLike, a: ArrayLike | None = None) -> dict[str, NDArray]:
    """The control directions X^mu, X^theta, X^s1, X^s2 of [BK04] (37), (38).

    Returns
    -------
    dict of str to ndarray
        ``"mu"``: shape (2N, 2), the two columns of X^mu; ``"theta"``, ``"s1"``,
        ``"s2"``: shape (2N,), stacked as (x_1, y_1, x_2, y_2, ...).
    """
    q = as_positions(q)
    n = q.shape[0]
    a = abstract_state(q) if a is None else np.asarray(a, dtype=float)
    H1, H2, H3 = H_matrices(a[THETA])
    d = q - a[MU]
    return {
        "mu": np.tile(np.eye(2), (n, 1)),
        "theta": (d @ H3).ravel(),  # H symmetric: (H d_i)^T = d_i^T H
        "s1": (d @ H1).ravel(),
        "s2": (d @ H2).ravel(),
    }
