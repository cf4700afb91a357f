"""A start formation whose robots keep a minimum distance: a hard-core sampler.

Robots with a body cannot start on top of each other. :func:`sample_hard_core` draws N
positions from the requested distribution (a normal N(mean, cov) or a uniform box),
finds the pairs closer than the spacing with a KD-tree (scipy's ``cKDTree``), redraws
one robot of each such pair from the same distribution, and repeats, checking only
the redrawn robots against the kept ones, for a bounded number of rounds. The first
draw is the plain sample of the same seed, so a formation without conflicts is
exactly the sample a point-robot scenario gets.

Redrawing thins the densest part of the distribution and pushes robots outwards, so
the formation is not an exact sample of the request: :class:`StartSample` records how
close it came (the error of its mean and covariance against the requested ones, next
to the same errors of the plain sample, and the fraction of robots redrawn).

:func:`packing_area` is the area N robots need at a spacing in the densest packing
(hexagonal), the rule the scenario uses to refuse a start that cannot fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = [
    "HEXAGONAL_CELL",
    "SpacingNotReached",
    "StartSample",
    "min_pair_distance",
    "packing_area",
    "sample_hard_core",
]

#: Area per robot of the hexagonal packing at unit spacing, sqrt(3) / 2: the densest
#: packing of discs in the plane (Thue), so N robots at least d apart need at least
#: N (sqrt(3) / 2) d^2 of area.
HEXAGONAL_CELL = math.sqrt(3.0) / 2.0

#: Rounds of redrawing before giving up.
MAX_ROUNDS = 200


class SpacingNotReached(RuntimeError):
    """The sampler ended its rounds with pairs still closer than the spacing.

    Attributes
    ----------
    conflicts : int
        Robots still too close to another after the last round.
    rounds : int
        Rounds run.
    """

    def __init__(self, message: str, conflicts: int, rounds: int) -> None:
        super().__init__(message)
        self.conflicts = conflicts
        self.rounds = rounds


@dataclass(frozen=True)
class StartSample:
    """How close the hard-core start came to the requested distribution.

    Errors are relative: the mean's is ||mean_sample - mean|| / sqrt(lambda_max(cov))
    (in units of the largest standard deviation), the covariance's is
    ||cov_sample - cov||_F / ||cov||_F.

    Attributes
    ----------
    spacing : float
        The smallest centre distance asked for, length units.
    min_distance : float
        The smallest centre distance of the formation, length units (inf for one robot).
    redrawn_fraction : float
        Fraction of the robots redrawn at least once, in [0, 1].
    rounds : int
        Rounds of redrawing run (0: the plain sample already kept the spacing).
    mean_error, cov_error : float
        Relative errors of the formation's mean and covariance.
    plain_mean_error, plain_cov_error : float
        The same errors of the plain sample of the same seed (the sampling error
        without any spacing), for comparison.
    """

    spacing: float
    min_distance: float
    redrawn_fraction: float
    rounds: int
    mean_error: float
    cov_error: float
    plain_mean_error: float
    plain_cov_error: float

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a JSON-ready mapping."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def packing_area(count: int, spacing: float) -> float:
    """The least area ``count`` robots at least ``spacing`` apart need, N (sqrt(3)/2) d^2."""
    return count * HEXAGONAL_CELL * spacing * spacing


def _tree(points: NDArray[np.float64]) -> cKDTree:
    """A KD-tree of ``points``; the unbalanced build is about twice as fast at 10^6."""
    from scipy.spatial import cKDTree  # loaded when a sample is drawn, not on import

    return cKDTree(points, balanced_tree=False)


def min_pair_distance(positions: NDArray[np.float64], *, at_least: float = 0.0) -> float:
    """The smallest distance between two of ``positions`` (shape (N, 2)), by a KD-tree.

    Finds the pairs within a radius, doubled until there are some (a pair query is
    several times faster than a nearest-neighbour query of every point at 10^6).

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
    at_least : float
        A known lower bound of the answer (the spacing of a hard-core sample), >= 0.

    Returns
    -------
    float
        inf for fewer than two points.
    """
    q = np.asarray(positions, dtype=float)
    if len(q) < 2:
        return math.inf
    tree = _tree(q)
    span = np.ptp(q, axis=0)
    typical = math.sqrt(max(float(span[0] * span[1]), float(max(span)) ** 2 * 1e-12) / len(q))
    radius = max(1.01 * at_least, 0.1 * typical, np.finfo(float).tiny)
    while True:
        pairs = tree.query_pairs(radius, output_type="ndarray")
        if len(pairs):
            return float(np.min(np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1)))
        radius *= 2.0


def _errors(
    q: NDArray[np.float64], mean: NDArray[np.float64], cov: NDArray[np.float64]
) -> tuple[float, float]:
    scale = math.sqrt(float(np.max(np.linalg.eigvalsh(cov))))
    mean_error = float(np.linalg.norm(q.mean(axis=0) - mean)) / scale
    cov_error = float(np.linalg.norm(np.cov(q, rowvar=False) - cov) / np.linalg.norm(cov))
    return mean_error, cov_error


def _conflicting_pairs(tree: cKDTree, q: NDArray[np.float64], spacing: float) -> NDArray:
    """Index pairs (i < j) of ``q`` strictly closer than ``spacing``, shape (m, 2)."""
    pairs = tree.query_pairs(spacing, output_type="ndarray")
    if len(pairs) == 0:
        return pairs
    d = np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1)
    return pairs[d < spacing]


def sample_hard_core(
    draw,
    count: int,
    spacing: float,
    mean: NDArray[np.float64],
    cov: NDArray[np.float64],
    *,
    max_rounds: int = MAX_ROUNDS,
) -> tuple[NDArray[np.float64], StartSample]:
    """``count`` positions from ``draw`` with every pair at least ``spacing`` apart.

    Parameters
    ----------
    draw : callable
        ``draw(k)`` returns k new positions, shape (k, 2), from the requested
        distribution (it carries its own seeded generator, so the result is
        deterministic).
    count : int
        N, the number of robots.
    spacing : float
        The smallest centre distance, length units, >= 0 (0: the plain sample).
    mean, cov : ndarray
        The requested distribution's mean (2,) and covariance (2, 2), for the errors.
    max_rounds : int
        Rounds of redrawing before giving up.

    Returns
    -------
    positions : ndarray, shape (N, 2)
    report : StartSample

    Raises
    ------
    SpacingNotReached
        If pairs are still closer than ``spacing`` after ``max_rounds`` rounds.
    """
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    q = np.asarray(draw(count), dtype=float)
    plain_errors = _errors(q, mean, cov)
    redrawn = np.zeros(count, dtype=bool)
    rounds = 0
    if spacing > 0.0:
        # Round 0: one robot of each conflicting pair (the later index) is redrawn; the
        # rest keep the spacing among themselves, since every pair lost a member.
        pending = np.unique(_conflicting_pairs(_tree(q), q, spacing)[:, 1])
        placed = np.ones(count, dtype=bool)
        placed[pending] = False
        kept_trees = [_tree(q[placed])]
        while len(pending) and rounds < max_rounds:
            rounds += 1
            redrawn[pending] = True
            fresh = np.asarray(draw(len(pending)), dtype=float)
            q[pending] = fresh
            clash = np.zeros(len(pending), dtype=bool)
            for tree in kept_trees:  # against the robots already placed
                d, _ = tree.query(fresh, k=1, distance_upper_bound=spacing)
                clash |= d < spacing
            among = _conflicting_pairs(_tree(fresh), fresh, spacing)
            clash[among[:, 1]] = True  # among the fresh ones: the later of each pair again
            # A fresh robot clashing only with one that is itself redrawn is redrawn too:
            # conservative, and it keeps every accepted robot clear of every other.
            if not clash.all():
                kept_trees.append(_tree(fresh[~clash]))
            placed[pending[~clash]] = True
            pending = pending[clash]
            if len(kept_trees) > 8:  # keep the queries cheap: merge the later, small trees
                later = np.concatenate([tree.data for tree in kept_trees[1:]])
                kept_trees = [kept_trees[0], _tree(later)]
        if len(pending):
            raise SpacingNotReached(
                f"after {rounds} rounds of redrawing, {len(pending)} "
                f"robot{'s are' if len(pending) > 1 else ' is'} still closer than {spacing:g} "
                "to another",
                conflicts=len(pending),
                rounds=rounds,
            )
    mean_error, cov_error = _errors(q, mean, cov)
    q.setflags(write=False)
    report = StartSample(
        spacing=float(spacing),
        min_distance=min_pair_distance(q, at_least=spacing),
        redrawn_fraction=float(np.mean(redrawn)),
        rounds=rounds,
        mean_error=mean_error,
        cov_error=cov_error,
        plain_mean_error=plain_errors[0],
        plain_cov_error=plain_errors[1],
    )
    return q, report
