"""The abstraction of [BK04] on random robots: phi, law (41), one step, and (mu, s).

phi maps N planar robots to a = (mu_x, mu_y, theta, s1, s2), (15), (28), (29). Law (41)
gives every robot the velocity that moves a at a chosen rate a_dot; one small step
checks that the measured rate of phi is the one commanded. The centroid-and-spread
abstraction (mu, s) of Section VI, (50), with its law (53), scales the figure and
keeps its orientation.

Run from the repository root: ``python examples/abstraction_basics.py``.
"""

import numpy as np

import controller

rng = np.random.default_rng(0)
q = rng.normal(size=(1000, 2)) @ np.array([[3.0, 0.0], [1.0, 1.0]])  # N = 1000 robots
a = controller.abstract_state(q)
print("phi(q) = (mu_x, mu_y, theta, s1, s2) =", np.array2string(a, precision=4))

a_dot = np.array([1.0, 0.5, 0.2, -0.3, 0.1])  # the commanded abstract velocity
u = controller.robot_velocities(q, a, a_dot)  # law (41), one velocity per robot
h = 1e-6
measured = (controller.abstract_state(q + h * u) - a) / h
error = np.max(np.abs(measured - a_dot))
print(f"law (41): phi's rate over one step of {h:g} s matches a_dot within {error:.1e}")

b = controller.abstract_state_centroid_spread(q)  # (mu_x, mu_y, s), s = s1 + s2
b_dot = np.array([0.0, 0.0, b[2]])  # grow s at rate s: the figure scales, mu stays
v = controller.robot_velocities_centroid_spread(q, b, b_dot)  # law (53)
step = controller.abstract_state_centroid_spread(q + h * v)
theta_change = abs(controller.abstract_state(q + h * v)[2] - a[2])
print(
    f"law (53): s' measured {(step[2] - b[2]) / h:.4f} for {b_dot[2]:.4f} commanded, "
    f"orientation changed by {theta_change:.1e} rad"
)
