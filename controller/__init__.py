"""Robot-level side of swarmplan: the abstraction of [BK04] and its control laws.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Transactions on Robotics 20(5):865-875, 2004.

This package never imports :mod:`planner`; anything with ``sample(t) -> (a, a_dot)``
can serve it as a reference.
"""

# ruff: noqa: F405  (__all__ names the lazily imported names, resolved by __getattr__)

import importlib
from typing import Any

from controller import state
from controller._deprecation import CENTROID_SPREAD_RENAMES, deprecated_names
from controller.state import *  # noqa: F403  (the names of controller.state.__all__)

#: The module each public name outside controller.state is imported from, on first use
#: (PEP 562): ``import controller`` loads numpy only, not shapely or the simulator.
_SOURCES = {
    "E1": "controller.abstraction",
    "E2": "controller.abstraction",
    "E3": "controller.abstraction",
    "Ensemble": "controller.ensemble",
    "Failure": "controller.tracking",
    "Gains": "controller.laws",
    "H_matrices": "controller.abstraction",
    "Region": "controller.regions",
    "RegionKind": "controller.regions",
    "Rollout": "controller.tracking",
    "Simulation": "controller.simulator",
    "Tracker": "controller.tracker",
    "TrackingOptions": "controller.tracking",
    "SingleIntegrator": "controller.unicycle",
    "Unicycle": "controller.unicycle",
    "UnicycleEnsemble": "controller.unicycle_ensemble",
    "abstract_state": "controller.abstraction",
    "advance_poses": "controller.unicycle",
    "abstract_state_centroid_spread": "controller.abstraction",
    "affine_rate": "controller.laws",
    "affine_rate_centroid_spread": "controller.laws",
    "concentration_constant": "controller.regions",
    "control_directions": "controller.abstraction",
    "covariance": "controller.abstraction",
    "differential": "controller.abstraction",
    "ellipse_semi_axes": "controller.regions",
    "rectangle_half_sides": "controller.regions",
    "region_of": "controller.regions",
    "robot_velocities": "controller.laws",
    "robot_velocities_centroid_spread": "controller.laws",
    "simulate": "controller.simulator",
    "stabilizing_control": "controller.laws",
    "stabilizing_policy": "controller.simulator",
    "track": "controller.tracking",
    "tracking_control": "controller.laws",
    "unicycle_commands": "controller.unicycle",
    "exact_ensemble": "controller.exact_record",
    "load_ensemble": "controller.exact_record",
}

# The state's names and symmetry are listed once, in controller.state.__all__.

__all__ = [
    *state.__all__,
    "E1",
    "E2",
    "E3",
    "Ensemble",
    "Failure",
    "Gains",
    "H_matrices",
    "Region",
    "RegionKind",
    "Rollout",
    "Simulation",
    "SingleIntegrator",
    "Tracker",
    "TrackingOptions",
    "Unicycle",
    "UnicycleEnsemble",
    "abstract_state",
    "abstract_state_centroid_spread",
    "advance_poses",
    "affine_rate",
    "affine_rate_centroid_spread",
    "concentration_constant",
    "control_directions",
    "covariance",
    "differential",
    "ellipse_semi_axes",
    "exact_ensemble",
    "load_ensemble",
    "rectangle_half_sides",
    "region_of",
    "robot_velocities",
    "robot_velocities_centroid_spread",
    "simulate",
    "stabilizing_control",
    "stabilizing_policy",
    "track",
    "tracking_control",
    "unicycle_commands",
]

# The names of the (mu, s) abstraction before it was renamed (issue 12): deprecated
# aliases for one release, each warning when looked up.
_deprecated = deprecated_names(
    __name__, "abstract_state_3d", "affine_rate_3d", "robot_velocities_3d"
)


def __getattr__(name: str) -> Any:
    """Import a public name (or a submodule) on first use and keep it."""
    source = _SOURCES.get(name)
    if source is None and name in CENTROID_SPREAD_RENAMES:
        return _deprecated(name)  # warns, then gives the renamed function
    if source is None:
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(source), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, with the public ones not imported yet."""
    return sorted(set(globals()) | set(__all__))
