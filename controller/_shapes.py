"""One check for the array shapes of the result dataclasses of this package."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["require_shape"]


def require_shape(owner: str, name: str, array: object, shape: Sequence[int | None]) -> None:
    """Raise ValueError naming ``owner.name`` unless ``array`` has ``shape``.

    Parameters
    ----------
    owner, name : str
        The class and the field, for the message (``Rollout.states``).
    array : array_like
        The value of the field.
    shape : sequence of int or None
        The expected shape; None matches any length on that axis.
    """
    got = np.shape(array)
    fits = len(got) == len(shape) and all(
        e is None or e == g for e, g in zip(shape, got, strict=True)
    )
    if not fits:
        wanted = "(" + ", ".join("any" if e is None else str(e) for e in shape) + ")"
        raise ValueError(f"{owner}.{name}: expected shape {wanted}, got {got}")
