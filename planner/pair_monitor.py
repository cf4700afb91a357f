"""Every pair of robot bodies, at every checked instant: who came closer than 2 r.

A :class:`PairMonitor` is called (like :class:`planner.report.ContainmentMonitor`) with
the true positions of all working robots at the checked instants, and finds, exactly and
for all N robots, every pair closer than 2 r and the smallest centre distance, without
an O(N^2) loop.

It uses the affine structure of law (41) when the motion has it ([BK04] Remark 6:
q_i(t) = d(t) + A(t) q_i(0)). At each instant it fits the affine map from the first
checked positions x_i to the current ones q_i by least squares (from the sums of the
positions: the first instant's centred Gram matrix is kept), and measures the largest
residual eps = max_i ||q_i - m - A (x_i - m0)||. Then, for every pair,

    ||q_i - q_j|| >= ||A (x_i - x_j)|| - 2 eps >= sigma_min(A) ||x_i - x_j|| - 2 eps,

so a pair can be closer than a distance T only if ||A (x_i - x_j)|| < T + 2 eps, and
hence only if ||x_i - x_j|| < (T + 2 eps) / sigma_min(A). T is 2 r, or the smallest
distance seen so far when that is larger (so that the smallest distance is exact).

The candidate pairs are found lazily, by a KD-tree (scipy's ``cKDTree``) of the first
positions only: all pairs with start distance below a covered radius, kept in shells
of start distance. At each instant only the shells below (T + 2 eps) / sigma_min(A) are
scanned, each pair's ||A (x_i - x_j)|| is computed from its stored start difference
(sequential memory, in chunks), and the exact distance of the current positions is
computed for the few that pass. When an instant needs a larger radius, only the new
shell of pairs is added (never a KD-tree of the current positions). When the motion is
far from affine (saturation, actuation noise: eps large) or the candidates would be too
many, that instant is checked with a KD-tree of the current positions instead. Both ways
are exact: no pair closer than T is missed.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE T-RO 20(5), 2004.
"""

from __future__ import annotations

import math
import time as _time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # scipy.spatial (0.49 s to import here) loads when bodies are checked
    from scipy.spatial import cKDTree

__all__ = ["PairMonitor"]

#: Candidate pairs kept per robot at most before an instant falls back to a KD-tree.
_CANDIDATES_PER_ROBOT = 8
#: Margin on the covered radius when it must grow, so that it is not regrown every instant.
_GROWTH = 1.5
#: Shells of start distance the pairs of one KD-tree query are split into (equal in d^2).
_SHELLS_PER_QUERY = 32
#: Candidate pairs scanned at once (the chunk's temporaries stay in cache).
_CHUNK = 1 << 15
#: A pair's start distance as the KD-tree and as numpy compute it may differ by round-off:
#: a query of radius R covers (by numpy's distance) the pairs at most R (1 - this).
_QUERY_ROUNDOFF = 1e-9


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
    max_residual : float
        Largest residual eps of the affine fit over the checked instants.
    scanned_pairs, measured_pairs : int
        Candidate pairs scanned (||A (x_i - x_j)|| computed) and pairs whose current
        distance was computed, summed over the affine instants.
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
        self.scanned_pairs = 0
        self.measured_pairs = 0
        self.seconds = 0.0
        self._key_chunks: list[NDArray[np.int64]] = []
        self._keys_cache: NDArray[np.int64] | None = np.zeros(0, dtype=np.int64)
        self._n_total = 0
        self._x0: NDArray[np.float64] | None = None
        self._row: NDArray[np.int64] | None = None
        self._tree0: cKDTree | None = None
        # Candidate pairs (rows of the first instant), their start differences x_i - x_j,
        # in shells of start distance: shell k holds the pairs with
        # _shell_edge[k - 1] < d0 <= _shell_edge[k], from _shell_start[k] on.
        self._ci = np.zeros(0, dtype=np.int32)
        self._cj = np.zeros(0, dtype=np.int32)
        self._cdx = np.zeros(0)
        self._cdy = np.zeros(0)
        self._shell_edge: list[float] = []
        self._shell_start: list[int] = []
        self._covered = 0.0  # every pair with start distance <= this is a candidate
        self._fit: dict[str, Any] = {}

    @property
    def _keys(self) -> NDArray[np.int64]:
        """Pairs closer than 2 r at some instant, as sorted distinct keys i N + j."""
        if self._keys_cache is None:
            keys = np.sort(np.concatenate(self._key_chunks))
            distinct = np.ones(keys.size, dtype=bool)
            np.not_equal(keys[1:], keys[:-1], out=distinct[1:])
            self._keys_cache = keys[distinct]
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

    @property
    def candidate_count(self) -> int:
        """Candidate pairs found at the first instant so far (all within the covered radius)."""
        return int(self._ci.size)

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
        from scipy.spatial import cKDTree

        self._tree0 = cKDTree(self._x0, balanced_tree=False)
        # Grow the search radius from 4 r until some pair is found, so that the closest
        # pair of the start is among the candidates (the smallest distance is exact).
        radius = 4.0 * self.radius
        while not self._cover(radius) and radius < 1e6 * self.radius:
            radius *= 2.0
        self._fit = self._fit_basis(np.arange(ids.size))

    def _cover(self, radius: float) -> int:
        """Make every pair with start distance <= radius (1 - round-off) a candidate.

        Only the pairs beyond the radius covered so far are added, split into shells of
        start distance. Returns the number of candidates.
        """
        pairs = self._tree0.query_pairs(radius, output_type="ndarray")
        diff = self._x0[pairs[:, 0]] - self._x0[pairs[:, 1]]
        d2 = np.einsum("ij,ij->i", diff, diff)
        covered = radius * (1.0 - _QUERY_ROUNDOFF)
        lo2, hi2 = self._covered**2, covered**2
        new = np.flatnonzero((d2 > lo2) & (d2 <= hi2) if self._shell_edge else d2 <= hi2)
        pairs, d2 = pairs[new], d2[new]
        dx, dy = diff[new, 0], diff[new, 1]
        del diff
        # Shells equal in d^2 (so about equal in count); a stable integer sort is a radix sort.
        shell = np.minimum(
            ((d2 - lo2) * (_SHELLS_PER_QUERY / max(hi2 - lo2, np.finfo(float).tiny))).astype(
                np.int16
            ),
            _SHELLS_PER_QUERY - 1,
        )
        order = np.argsort(shell, kind="stable")
        counts = np.bincount(shell, minlength=_SHELLS_PER_QUERY)
        base = self._ci.size
        offsets = base + np.concatenate([[0], np.cumsum(counts)[:-1]])
        for k in range(_SHELLS_PER_QUERY):
            self._shell_start.append(int(offsets[k]))
            self._shell_edge.append(math.sqrt(lo2 + (hi2 - lo2) * (k + 1) / _SHELLS_PER_QUERY))
        self._shell_edge[-1] = covered
        self._ci = np.concatenate([self._ci, pairs[order, 0].astype(np.int32)])
        self._cj = np.concatenate([self._cj, pairs[order, 1].astype(np.int32)])
        self._cdx = np.concatenate([self._cdx, dx[order]])
        self._cdy = np.concatenate([self._cdy, dy[order]])
        self._covered = covered
        return int(self._ci.size)

    def _prefix(self, radius: float) -> int:
        """How many candidates (in shell order) include every one with start distance < radius."""
        # The shells' edges are rounded like the pairs' start distances: widen a little.
        k = int(np.searchsorted(self._shell_edge, radius * (1.0 + 1e-9), side="left"))
        return self._ci.size if k + 1 >= len(self._shell_start) else self._shell_start[k + 1]

    # -- each instant: pairs closer than the target distance ------------------------------

    def _target(self) -> float:
        """Pairs closer than this matter: those under 2 r, and any closer than the best so far.

        At the first instant (no best yet) it is the covered radius, within which at
        least one pair lies, so that the start's closest pair is found.
        """
        if math.isinf(self.min_distance):
            return self._covered
        return max(2.0 * self.radius, self.min_distance)

    def _close_pairs(self, q, ids) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """(pairs as columns of q, their distances) of every pair closer than the target."""
        target = self._target()
        rows = self._row[ids]
        if self.instants == 0:
            # The first instant is the reference itself: A = I exactly, no residual.
            A, eps = np.eye(2), 0.0
        else:
            A, eps = self._affine_fit(rows, q)
        self.max_residual = max(self.max_residual, eps)
        sigma = float(np.linalg.svd(A, compute_uv=False)[-1]) if math.isfinite(eps) else 0.0
        reach = target + 2.0 * eps
        need = reach / sigma if sigma > 0.0 else math.inf
        cap = _CANDIDATES_PER_ROBOT * self._x0.shape[0]
        if math.isfinite(need) and need > self._covered:
            grown = need * _GROWTH
            estimate = max(self._ci.size, 1) * (grown / self._covered) ** 2
            if estimate <= cap:
                self._cover(grown)
        count = self._prefix(need) if need <= self._covered else cap + 1
        if count <= cap:
            self.affine_instants += 1
            return self._measure(q, rows, A, reach, count, target)
        self.tree_instants += 1
        from scipy.spatial import cKDTree

        pairs = cKDTree(q, balanced_tree=False).query_pairs(target, output_type="ndarray")
        pairs = pairs.astype(np.int64)
        dist = np.hypot(
            q[pairs[:, 0], 0] - q[pairs[:, 1], 0], q[pairs[:, 0], 1] - q[pairs[:, 1], 1]
        )
        close = dist < target
        return pairs[close], dist[close]

    def _measure(self, q, rows, A, reach, count, target):
        """Pairs among the first ``count`` candidates with ||A d0|| < reach, measured exactly."""
        # Round-off of ||A d0|| itself: relative, and of the size of the start differences.
        bound2 = (reach * (1.0 + 1e-12) + 1e-15 * self._covered * float(np.abs(A).max())) ** 2
        a00, a01, a10, a11 = (float(v) for v in A.ravel())
        chunk = min(_CHUNK, max(count, 1))
        u, v = np.empty(chunk), np.empty(chunk)
        passed = []
        for lo in range(0, count, _CHUNK):
            hi = min(lo + _CHUNK, count)
            dx, dy = self._cdx[lo:hi], self._cdy[lo:hi]
            m = hi - lo
            uu, vv = u[:m], v[:m]
            np.multiply(dx, a00, out=uu)
            uu += a01 * dy
            np.multiply(dx, a10, out=vv)
            vv += a11 * dy
            uu *= uu
            vv *= vv
            uu += vv
            hit = np.flatnonzero(uu < bound2)
            if hit.size:
                passed.append(hit + lo)
        self.scanned_pairs += count
        hit = np.concatenate(passed) if passed else np.zeros(0, dtype=np.int64)
        a, b = self._ci[hit].astype(np.int64), self._cj[hit].astype(np.int64)
        if rows.size != self._x0.shape[0] or not self._fit["identity"]:
            col = np.full(self._x0.shape[0], -1, dtype=np.int64)
            col[rows] = np.arange(rows.size)
            a, b = col[a], col[b]
            working = (a >= 0) & (b >= 0)
            a, b = a[working], b[working]
        self.measured_pairs += a.size
        dist = np.hypot(q[a, 0] - q[b, 0], q[a, 1] - q[b, 1])
        close = dist < target
        return np.column_stack([a[close], b[close]]), dist[close]

    def _fit_basis(self, rows: NDArray[np.int64]) -> dict[str, Any]:
        """The first positions of ``rows``, centred, and the inverse of their Gram matrix."""
        x0 = self._x0[rows]
        m0 = x0.mean(axis=0)
        X0x = np.ascontiguousarray(x0[:, 0] - m0[0])
        X0y = np.ascontiguousarray(x0[:, 1] - m0[1])
        gram = np.array([[X0x @ X0x, X0x @ X0y], [X0x @ X0y, X0y @ X0y]])
        singular = not np.all(np.isfinite(gram)) or np.linalg.det(gram) <= 1e-300
        return {
            "rows": rows,
            "identity": rows.size == self._x0.shape[0]
            and bool(np.all(rows == np.arange(rows.size))),
            "X0x": X0x,
            "X0y": X0y,
            "gram_inv": None if singular else np.linalg.inv(gram),
            "scale": float(np.max(np.abs(x0))),
            "buffers": (np.empty(rows.size), np.empty(rows.size), np.empty(rows.size)),
        }

    def _affine_fit(self, rows, q) -> tuple[NDArray[np.float64], float]:
        """(A, largest residual eps) of the least-squares affine map x0[rows] -> q."""
        fit = self._fit
        if fit["rows"].size != rows.size or not np.array_equal(fit["rows"], rows):
            fit = self._fit = self._fit_basis(rows)  # robots failed: refit on those left
        if fit["gram_inv"] is None or not np.all(np.isfinite(q)):
            return np.eye(2), math.inf
        X0x, X0y = fit["X0x"], fit["X0y"]
        rx, ry, tmp = fit["buffers"]
        np.copyto(rx, q[:, 0])
        np.copyto(ry, q[:, 1])
        mx, my = rx.mean(), ry.mean()
        # Sum of X0 (q - m) = sum of X0 q, since X0 is centred: Xt ~ X0 A^T.
        cross = np.array([[X0x @ rx, X0y @ rx], [X0x @ ry, X0y @ ry]])
        A = cross @ fit["gram_inv"]
        rx -= mx
        np.multiply(X0x, A[0, 0], out=tmp)
        rx -= tmp
        np.multiply(X0y, A[0, 1], out=tmp)
        rx -= tmp
        ry -= my
        np.multiply(X0x, A[1, 0], out=tmp)
        ry -= tmp
        np.multiply(X0y, A[1, 1], out=tmp)
        ry -= tmp
        rx *= rx
        ry *= ry
        rx += ry
        eps = math.sqrt(float(rx.max()))
        # Round-off of the fit itself, relative to the size of the positions.
        eps += 1e-12 * (float(np.abs(q).max()) + fit["scale"])
        return A, eps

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
            f"{self.affine_instants} by the affine map of law (41) ({self.candidate_count} "
            f"candidate pairs within {self._covered:.3g} at the start, largest residual "
            f"{self.max_residual:.2g}), {self.tree_instants} by a KD-tree of the positions"
        )
