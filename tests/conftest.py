"""Shared test configuration: hypothesis profiles and strategies for robot ensembles.

Profiles (select with the environment variable ``HYPOTHESIS_PROFILE``):

- ``ci``: more examples, the default when the variable ``CI`` is set;
- ``dev``: fewer examples for a quick local run, the default otherwise.

The strategies draw real values (counts, coordinates, poses, rates) so that hypothesis
can shrink a failure to a small ensemble. Test modules import them with
``from conftest import ...`` (pytest puts ``tests/`` on ``sys.path``).
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

__all__ = [
    "abstract_rates",
    "ensemble_with_state",
    "ensembles",
    "relative_gap",
    "rotation",
    "shape_ok",
    "states",
]

settings.register_profile(
    "ci",
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile(
    "dev",
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
_DEFAULT_PROFILE = "ci" if os.environ.get("CI") else "dev"
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or _DEFAULT_PROFILE)


def rotation(angle: float) -> np.ndarray:
    """R(angle) as in [BK04] (23)-(24): [[cos, -sin], [sin, cos]], shape (2, 2)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def relative_gap(q: np.ndarray) -> tuple[float, float]:
    """(s2 / s1, (s1 - s2) / (s1 + s2)) of the sample covariance (19) of q, shape (N, 2).

    Computed from the eigenvalues with numpy, independently of :mod:`controller`.
    """
    d = q - q.mean(axis=0)
    lam = np.linalg.eigvalsh(d.T @ d / (len(q) - 1))
    s2, s1 = float(lam[0]), float(lam[1])
    if s1 <= 0.0:
        return 0.0, 0.0
    return s2 / s1, (s1 - s2) / (s1 + s2)


def shape_ok(q: np.ndarray, *, min_aspect: float = 1e-3, min_gap: float = 0.0) -> bool:
    """True when the ensemble is far from collinear (Remark 4) and, if asked, from s1 = s2."""
    aspect, gap = relative_gap(q)
    return aspect >= min_aspect and gap >= min_gap


_unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def ensembles(
    draw: st.DrawFn,
    *,
    min_n: int = 3,
    max_n: int = 40,
    max_scale: float = 100.0,
    max_offset: float = 100.0,
) -> np.ndarray:
    """Robot positions q of shape (N, 2): drawn points in a box of drawn size and place.

    Degenerate draws are not filtered here; tests ``assume(shape_ok(q, ...))``.
    """
    n = draw(st.integers(min_n, max_n))
    points = draw(st.lists(st.tuples(_unit, _unit), min_size=n, max_size=n))
    scale = draw(st.floats(1e-2, max_scale))
    aspect = draw(st.floats(0.05, 1.0))
    offset = np.array(
        [draw(st.floats(-max_offset, max_offset)), draw(st.floats(-max_offset, max_offset))]
    )
    q = np.asarray(points, dtype=float) * np.array([scale, scale * aspect])
    return q @ rotation(draw(st.floats(-math.pi, math.pi))).T + offset


@st.composite
def states(
    draw: st.DrawFn,
    *,
    min_gap: float = 0.0,
    max_offset: float = 100.0,
    theta_range: float = 4.0 * math.pi,
) -> np.ndarray:
    """An abstract state (mu_x, mu_y, theta, s1, s2) of shape (5,), any description.

    theta is drawn unwrapped in [-theta_range, theta_range]; s1 < s2 is allowed.
    ``min_gap`` bounds |s1 - s2| / (s1 + s2) from below.
    """
    mu = [draw(st.floats(-max_offset, max_offset)) for _ in range(2)]
    theta = draw(st.floats(-theta_range, theta_range))
    s1 = draw(st.floats(1e-2, 1e3))
    ratio = draw(st.floats(1e-3, 1.0))
    s2 = s1 * ratio
    if draw(st.booleans()):
        s1, s2 = s2, s1
    if abs(s1 - s2) < min_gap * (s1 + s2):
        # Push the shape away from the circle: widen the larger variance.
        big = (1.0 + min_gap) / (1.0 - min_gap) * min(s1, s2) * 1.01
        s1, s2 = (big, s2) if s1 >= s2 else (s1, big)
    return np.array([mu[0], mu[1], theta, s1, s2])


@st.composite
def abstract_rates(draw: st.DrawFn, *, scale: float = 10.0) -> np.ndarray:
    """An abstract velocity a_dot = (mu_x', mu_y', theta', s1', s2'), shape (5,)."""
    return np.array([draw(st.floats(-scale, scale)) for _ in range(5)])


def ensemble_with_state(a: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """N robots whose abstract state is exactly ``a`` (up to rounding), shape (N, 2).

    Whitened standard normal points r_i (zero mean, sample covariance I) mapped by
    q_i = mu + R(theta) diag(sqrt(s1), sqrt(s2)) r_i, so that (15), (18), (19) give a.
    """
    z = rng.standard_normal((n, 2))
    z -= z.mean(axis=0)
    cov = z.T @ z / (n - 1)
    w = np.linalg.cholesky(np.linalg.inv(cov))  # z w has identity sample covariance
    z = z @ w
    scale = np.diag(np.sqrt(a[3:5]))
    return a[:2] + z @ scale @ rotation(a[2]).T
