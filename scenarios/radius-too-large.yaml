# Meant to fail: the tunnel of the paper scenarios is 5 high, but these robots have a
# body radius of 2.6, so even a group squeezed onto a line would need 5.2. The planner
# must end "infeasible" with a diagnosis naming the cell through the tunnel. (The goal
# sits at x = 52 so that the grown goal circle, radius 13.6 + 2.6, fits the right room.)
name: radius-too-large
robots:
  count: 7
  radius: 2.6
  initial:
    # A hexagon of six round a centre, 6 apart: bodies 2.6 in radius keep a gap of 0.8.
    # (Sampled from the paper's normal start, 20 such robots do not fit the room left of
    # the tunnel 6.5 apart, the default spacing 2.5 r.)
    positions:
      - [-5, 12]
      - [1, 12]
      - [-2, 17.196]
      - [-8, 17.196]
      - [-11, 12]
      - [-8, 6.804]
      - [-2, 6.804]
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
