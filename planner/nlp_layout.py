"""Named blocks of a flat vector: the layout of the NLP's variables and parameters.

An NLP sees one vector of variables z and one of parameters p. A :class:`Layout` names
consecutive blocks of such a vector, each a matrix of a given shape stored
column-major (CasADi's order, so that ``casadi.reshape`` and numpy's ``order="F"``
agree), and converts in both directions:

>>> layout = Layout.of(("durations", 2), ("states", (3, 2)), ("radius", 1))
>>> layout.size
9
>>> layout.slice("states")
slice(2, 8, None)
>>> z = layout.pack(durations=[1.0, 2.0], states=np.arange(6.0).reshape(3, 2), radius=0.5)
>>> z[layout.slice("states")]  # column-major: the first column, then the second
array([0., 2., 4., 1., 3., 5.])
>>> layout.unpack(z)["states"][:, 1]
array([1., 3., 5.])

Adding a block is one entry in the list the layout is built from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Layout"]


@dataclass(frozen=True)
class Layout:
    """Consecutive named blocks of a flat vector, each a column-major matrix.

    Attributes
    ----------
    entries : tuple of (str, tuple of int)
        (name, shape) of each block in order; a shape is (rows,) or (rows, cols).
    """

    entries: tuple[tuple[str, tuple[int, ...]], ...]
    _slices: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        slices: dict[str, slice] = {}
        start = 0
        for name, shape in self.entries:
            if name in slices:
                raise ValueError(f"layout: block {name!r} is named twice")
            if len(shape) not in (1, 2) or min(shape) < 0:
                raise ValueError(
                    f"layout: block {name!r} needs a shape (n,) or (n, m), got {shape}"
                )
            size = math.prod(shape)
            slices[name] = slice(start, start + size)
            start += size
        object.__setattr__(self, "_slices", slices)

    @classmethod
    def of(cls, *entries: tuple[str, int | tuple[int, ...]]) -> Layout:
        """The layout of the blocks ``(name, size)`` or ``(name, (rows, cols))``, in order."""
        return cls(
            tuple(
                (name, (int(shape),) if np.ndim(shape) == 0 else tuple(int(n) for n in shape))
                for name, shape in entries
            )
        )

    @property
    def size(self) -> int:
        """Length of the whole vector."""
        return max((s.stop for s in self._slices.values()), default=0)

    @property
    def names(self) -> tuple[str, ...]:
        """Block names in order."""
        return tuple(name for name, _ in self.entries)

    def slice(self, name: str) -> slice:
        """Position of block ``name`` in the vector."""
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"layout: no block {name!r}; blocks are {list(self._slices)}") from None

    def shape(self, name: str) -> tuple[int, ...]:
        """Shape of block ``name``."""
        self.slice(name)
        return dict(self.entries)[name]

    def pack(self, **parts: ArrayLike) -> NDArray[np.float64]:
        """The vector from one array per block (each of the block's shape or flat, column-major).

        Raises
        ------
        ValueError
            If a block is missing, unknown, or of the wrong size.
        """
        missing = [name for name in self.names if name not in parts]
        unknown = [name for name in parts if name not in self._slices]
        if missing or unknown:
            raise ValueError(f"layout.pack: missing blocks {missing}, unknown blocks {unknown}")
        out = np.empty(self.size)
        for name, shape in self.entries:
            value = np.asarray(parts[name], dtype=float)
            if value.size != math.prod(shape):
                raise ValueError(
                    f"layout.pack: block {name!r} expects {math.prod(shape)} values "
                    f"(shape {shape}), got shape {value.shape}"
                )
            out[self._slices[name]] = value.ravel(order="F")
        return out

    def unpack(self, vector: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """One array of the block's shape per block, copied from a numeric vector."""
        vector = np.asarray(vector, dtype=float).ravel()
        if vector.size != self.size:
            raise ValueError(f"layout.unpack: expected {self.size} values, got {vector.size}")
        return {
            name: vector[self._slices[name]].reshape(shape, order="F").copy()
            for name, shape in self.entries
        }

    def symbols(self, vector: Any) -> dict[str, Any]:
        """One CasADi expression of the block's shape per block, from a symbolic vector.

        A block of shape (1,) comes back as a scalar expression, (n,) as a column,
        (n, m) reshaped column-major.
        """
        out = {}
        for name, shape in self.entries:
            s = self._slices[name]
            if shape == (1,):
                out[name] = vector[s.start]
            elif len(shape) == 1 or shape[1] == 1:
                out[name] = vector[s.start : s.stop]
            else:
                out[name] = casadi.reshape(vector[s.start : s.stop], shape[0], shape[1])
        return out
