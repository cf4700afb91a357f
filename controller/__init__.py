"""Robot-level side of swarmplan: the abstraction of [BK04] and its control laws.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Transactions on Robotics 20(5):865-875, 2004.

This package never imports :mod:`planner`; anything with ``sample(t) -> (a, a_dot)``
can serve it as a reference.
"""

from controller import state
from controller._deprecation import deprecated_names
from controller.abstraction import (
    E1,
    E2,
    E3,
    H_matrices,
    abstract_state,
    abstract_state_centroid_spread,
    control_directions,
    covariance,
    differential,
)
from controller.laws import (
    Gains,
    affine_rate,
    affine_rate_centroid_spread,
    robot_velocities,
    robot_velocities_centroid_spread,
    stabilizing_control,
    tracking_control,
)
from controller.regions import (
    Region,
    RegionKind,
    concentration_constant,
    ellipse_semi_axes,
    rectangle_half_sides,
    region_of,
)
from controller.simulator import Simulation, simulate, stabilizing_policy
from controller.state import *  # noqa: F403  (the names of controller.state.__all__)
from controller.tracking import Failure, Rollout, TrackingOptions, track

# The state's names and symmetry are listed once, in controller.state.__all__.

__all__ = [
    *state.__all__,
    "E1",
    "E2",
    "E3",
    "Failure",
    "Gains",
    "H_matrices",
    "Region",
    "RegionKind",
    "Rollout",
    "Simulation",
    "TrackingOptions",
    "abstract_state",
    "abstract_state_centroid_spread",
    "affine_rate",
    "affine_rate_centroid_spread",
    "concentration_constant",
    "control_directions",
    "covariance",
    "differential",
    "ellipse_semi_axes",
    "rectangle_half_sides",
    "region_of",
    "robot_velocities",
    "robot_velocities_centroid_spread",
    "simulate",
    "stabilizing_control",
    "stabilizing_policy",
    "track",
    "tracking_control",
]

# The names of the (mu, s) abstraction before it was renamed (issue 12): deprecated
# aliases for one release, each warning when looked up.
__getattr__ = deprecated_names(
    __name__, "abstract_state_3d", "affine_rate_3d", "robot_velocities_3d"
)
