"""Every pair of robot bodies, at every checked instant: who came closer than 2 r.

A :class:`PairMonitor` is called (like :class:`planner.report.ContainmentMonitor`) with
the true positions of all working robots at the checked instants, and finds, exactly and
for all N robots, every pair closer than 2 r and the smallest centre distance, without
an O(N^2) loop.

It uses the affine structure of law (41) when the motion has it ([BK04] Remark 6:
q_i(t) = d(t) + A(t) q_i(0)). At each instant it fits the affine map from the first
checked positions x_i to the current ones q_i by least squares, and measures the
largest residual eps = max_i ||q_i - m - A (x_i - m0)||. Then, for every pair,

    ||q_i - q_j|| >= sigma_min(A) ||x_i - x_j|| - 2 eps,

so a pair can be closer than a distance T only if ||x_i - x_j|| < (T + 2 eps) / sigma_min(A).
Those candidate pairs are found once, by a KD-tree (scipy's ``cKDTree``) on the first
positions, and their distances computed exactly at each instant: O(candidates) per
instant. When the motion is far from affine (saturation, actuation noise: eps large)
or the candidates would be too many, that instant is checked with a KD-tree of the
current positions instead. Both ways are exact: no pair closer than T is missed.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.
"""

from __future__ import annotations

import math
import time as _time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = ["PairMonitor"]

#: Candidate pairs kept per robot at most before an instant falls back to a KD-tree.
_CANDIDATES_PER_ROBOT = 8
#: Margin on the candidate radius when it must grow, so that it is not regrown every instant.
_GROWTH = 1.5


class PairMonitor:
    """Finds every pair of working robots closer than 2 r, at each instant it is called.

    Parameters
    ----------
    radius : float
        Robot radius r > 0: bodies overlap when their centres are closer than 2 r.

    Attributes
    ----------
    min_distance : float
        Smallest centre distance between two working robots over all checked instants
        (inf before two robots were seen).
    closest : dict or None
        ``robots`` [i, j], ``time`` and ``distance`` of the closest pair.
    colliding_at_start : int
        Pairs closer than 2 r at the first checked instant.
    colliding_pairs : ndarray of int, shape (k, 2)
        Every distinct pair (i < j) closer than 2 r at some checked instant.
    max_instant_pairs, max_instant_time : int, float
        The most pairs closer than 2 r at one instant, and when.
    instants, affine_instants, tree_instants : int
        Instants checked; of them, by the affine candidates and by a KD-tree.
    seconds : float
        Time spent.
    """

    def __init__(self, radius: float) -> None:
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"radius: expected a robot radius > 0, got {radius!r}")
        self.radius = float(radius)
        self.min_distance = math.inf
        self.closest: dict[str, Any] | None = None
        self.colliding_at_start = 0
        self.max_instant_pairs = 0
        self.max_instant_time = math.nan
        self.instants = 0
        self.affine_instants = 0
        self.tree_instants = 0
        self.max_residual = 0.0
        self.seconds = 0.0
        self._key_chunks: list[NDArray[np.int64]] = []
        self._keys_cache: NDArray[np.int64] | None = np.zeros(0, dtype=np.int64)
        self._n_total = 0
        self._x0: NDArray[np.float64] | None = None
        self._row: NDArray[np.int64] | None = None
        self._tree0: cKDTree | None = None
        self._cand = np.zeros((0, 2), dtype=np.int64)
        self._cand_d0 = np.zeros(0)
        self._cand_radius = 0.0

    @property
    def _keys(self) -> NDArray[np.int64]:
        """Pairs closer than 2 r at some instant, as sorted distinct keys i N + j."""
        if self._keys_cache is None:
            self._keys_cache = np.unique(np.concatenate(self._key_chunks))
            self._key_chunks = [self._keys_cache]
        return self._keys_cache

    @property
    def colliding_pairs(self) -> NDArray[np.int64]:
        """Every distinct pair (i < j) closer than 2 r at some checked instant, shape (k, 2)."""
        n = max(self._n_total, 1)
        return np.column_stack([self._keys // n, self._keys % n]).astype(np.int64)

    @property
    def colliding_count(self) -> int:
        """Number of distinct pairs closer than 2 r at some checked instant."""
        return int(self._keys.size)

    def __call__(self, t: float, q: NDArray[np.float64], ids: NDArray[np.int64]) -> None:
        """Check the working robots q (shape (n, 2), indices ``ids``) at time t."""
        start = _time.perf_counter()
        q = np.asarray(q, dtype=float)
        ids = np.asarray(ids, dtype=np.int64)
        if q.shape[0] >= 2:
            if self._x0 is None:
                self._first(q, ids)
            pairs, dist = self._close_pairs(q, ids)
            self._account(t, q, ids, pairs, dist)
        self.instants += 1
        self.seconds += _time.perf_counter() - start

    # -- the first instant: the reference positions and the candidate pairs ---------------

    def _first(self, q: NDArray[np.float64], ids: NDArray[np.int64]) -> None:
        self._n_total = int(ids.max()) + 1
        self._x0 = q.copy()
        self._row = np.full(self._n_total, -1, dtype=np.int64)
        self._row[ids] = np.arange(ids.size)
        self._tree0 = cKDTree(self._x0)
        # Grow the search radius from 4 r until some pair is found, so that the closest
        # pair of the start is among the candidates (the smallest distance is exact).
        radius = 4.0 * self.radius
        while True:
            cand = self._tree0.query_pairs(radius, output_type="ndarray")
            if cand.shape[0] > 0 or radius > 1e6 * self.radius:
                break
            radius *= 2.0
        self._set_candidates(cand, radius)

    def _set_candidates(self, cand: NDArray, radius: float) -> None:
        """Keep the candidate pairs sorted by their distance at the first instant."""
        cand = cand.astype(np.int64)
        diff = self._x0[cand[:, 0]] - self._x0[cand[:, 1]]
        d0 = np.hypot(diff[:, 0], diff[:, 1])
        order = np.argsort(d0)
        self._cand, self._cand_d0, self._cand_radius = cand[order], d0[order], radius

    # -- each instant: pairs closer than the target distance ------------------------------

    def _target(self) -> float:
        """Pairs closer than this matter: those under 2 r, and any closer than the best so far.

        At the first instant (no best yet) it is the candidate radius, within which at
        least one pair lies, so that the start's closest pair is found.
        """
        if math.isinf(self.min_distance):
            return self._cand_radius
        return max(2.0 * self.radius, self.min_distance)

    def _close_pairs(self, q, ids) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(pairs as columns of q, their distances) of every pair closer than the target."""
        target = self._target()
        rows = self._row[ids]
        x0 = self._x0[rows]
        # The first instant is the reference itself: A = I exactly, no residual.
        sigma, eps = (1.0, 0.0) if self.instants == 0 else _affine_fit(x0, q)
        self.max_residual = max(self.max_residual, eps)
        need = (target + 2.0 * eps) / sigma if sigma > 0.0 else math.inf
        cap = _CANDIDATES_PER_ROBOT * q.shape[0]
        if need > self._cand_radius and math.isfinite(need):
            grown = need * _GROWTH
            estimate = max(self._cand.shape[0], 1) * (grown / self._cand_radius) ** 2
            if estimate <= cap:
                self._cand = self._tree0.query_pairs(grown, output_type="ndarray").astype(np.int64)
                self._cand_radius = grown
        if need <= self._cand_radius and self._cand.shape[0] <= cap:
            self.affine_instants += 1
            col = self._column_of_row(rows, q.shape[0])
            a, b = col[self._cand[:, 0]], col[self._cand[:, 1]]
            working = (a >= 0) & (b >= 0)
            a, b = a[working], b[working]
            dist = np.hypot(q[a, 0] - q[b, 0], q[a, 1] - q[b, 1])
            close = dist < target
            return np.column_stack([a[close], b[close]]), dist[close]
        self.tree_instants += 1
        pairs = cKDTree(q).query_pairs(target, output_type="ndarray").astype(np.int64)
        diff = q[pairs[:, 0]] - q[pairs[:, 1]]
        return pairs, np.hypot(diff[:, 0], diff[:, 1])

    def _column_of_row(self, rows: NDArray[np.int64], n: int) -> NDArray[np.int64]:
        if n == self._x0.shape[0]:
            return np.arange(n)  # no robot failed: columns are the first instant's rows
        col = np.full(self._x0.shape[0], -1, dtype=np.int64)
        col[rows] = np.arange(n)
        return col

    def _account(self, t, q, ids, pairs, dist) -> None:
        colliding = dist < 2.0 * self.radius
        count = int(np.count_nonzero(colliding))
        if self.instants == 0:
            self.colliding_at_start = count
        if count > self.max_instant_pairs:
            self.max_instant_pairs, self.max_instant_time = count, float(t)
        if count:
            i, j = ids[pairs[colliding, 0]], ids[pairs[colliding, 1]]
            lo, hi = np.minimum(i, j), np.maximum(i, j)
            self._key_chunks.append(lo * self._n_total + hi)
            self._keys_cache = None
        if dist.size:
            k = int(np.argmin(dist))
            if dist[k] < self.min_distance:
                i, j = sorted((int(ids[pairs[k, 0]]), int(ids[pairs[k, 1]])))
                self.min_distance = float(dist[k])
                self.closest = {
                    "robots": [i, j],
                    "time": float(t),
                    "distance": float(dist[k]),
                    "positions": [q[pairs[k, 0]].tolist(), q[pairs[k, 1]].tolist()],
                }

    def basis(self) -> str:
        """In words: what was checked, and how."""
        return (
            f"exact over all working robots at {self.instants} checked instants: "
            f"{self.affine_instants} by the affine map of law (41) (candidate pairs within "
            f"{self._cand_radius:.3g} at the start, largest residual {self.max_residual:.2g}), "
            f"{self.tree_instants} by a KD-tree of the positions"
        )


def _affine_fit(x0: NDArray[np.float64], q: NDArray[np.float64]) -> tuple[float, float]:
    """(sigma_min(A), largest residual) of the least-squares affine map x0 -> q."""
    m0, mt = x0.mean(axis=0), q.mean(axis=0)
    X0 = x0 - m0
    Xt = q - mt
    gram = X0.T @ X0
    if not np.all(np.isfinite(gram)) or np.linalg.det(gram) <= 1e-300:
        return 0.0, math.inf
    A = np.linalg.solve(gram, X0.T @ Xt).T  # Xt ~ X0 A^T
    Xt -= X0 @ A.T
    eps = math.sqrt(float(np.max(np.einsum("ij,ij->i", Xt, Xt))))
    # Round-off of the fit itself, relative to the size of the positions.
    eps += 1e-12 * float(np.max(np.abs(q)) + np.max(np.abs(x0)))
    sigma = float(np.linalg.svd(A, compute_uv=False)[-1])
    return sigma, eps
