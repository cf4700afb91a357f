"""Deprecated names kept for one release, through a module-level ``__getattr__`` (PEP 562).

The old name resolves to the very same function as the new one (so the simulator's
tables keyed by function still recognise it) and warns with a ``DeprecationWarning``
when it is looked up: ``from controller import abstract_state_3d`` warns at the import.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["CENTROID_SPREAD_RENAMES", "deprecated_names"]

#: The planar (mu, s) abstraction of [BK04] Section VI, (50)-(53): the paper calls it "a
#: simpler three-dimensional (3-D) abstraction" (three numbers), which read as 3-D space.
CENTROID_SPREAD_RENAMES = {
    "abstract_state_3d": "abstract_state_centroid_spread",
    "affine_rate_3d": "affine_rate_centroid_spread",
    "robot_velocities_3d": "robot_velocities_centroid_spread",
    "group_step_3d": "group_step_centroid_spread",
}


def deprecated_names(module: str, *old: str) -> Callable[[str], Any]:
    """A module ``__getattr__`` serving the old names ``old`` with a DeprecationWarning.

    Parameters
    ----------
    module : str
        The module's ``__name__``.
    *old : str
        Old names, keys of :data:`CENTROID_SPREAD_RENAMES`, whose new names the module
        defines.

    Returns
    -------
    callable
        ``__getattr__(name)``, to be bound in the module's namespace.
    """

    renames = {name: CENTROID_SPREAD_RENAMES[name] for name in old}

    def __getattr__(name: str) -> Any:
        new = renames.get(name)
        if new is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(
            f"{module}.{name} is deprecated and will be removed in the next release: use "
            f"{module}.{new} (the planar centroid-and-spread abstraction (mu, s) of [BK04] "
            "Section VI, not 3-D space)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(sys.modules[module], new)

    return __getattr__
