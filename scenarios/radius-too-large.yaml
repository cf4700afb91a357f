# Meant to fail: the tunnel of the paper scenarios is 5 high, but these robots have a
# body radius of 2.6, so even a group squeezed onto a line would need 5.2. The planner
# must end "infeasible" with a diagnosis naming the cell through the tunnel. (The goal
# sits at x = 52 so that the grown goal circle, radius 13.6 + 2.6, fits the right room.)
name: radius-too-large
robots:
  count: 20
  seed: 1
  radius: 2.6
  initial:
    normal: {mean: [-5, 12], cov: [[16, 4], [4, 9]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [-25, -5, 70, 45]
  obstacles:
    - [[14, -5], [34, -5], [34, 20.5], [14, 20.5]]
    - [[14, 25.5], [34, 25.5], [34, 45], [14, 45]]
  corridor:
    - [[-25, -5], [14, -5], [14, 45], [-25, 45]]
    - [[-10, 20.5], [62, 20.5], [62, 25.5], [-10, 25.5]]
    - [[34, -5], [70, -5], [70, 45], [34, 45]]
goal:
  mu: [52, 23]
  s: [20, 20]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
