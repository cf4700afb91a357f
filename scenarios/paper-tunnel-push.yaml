# Issue 14: the paper tunnel of [BK04] Fig. 2 (scenario paper-tunnel-ellipse), where a
# fifth of the robots are knocked 5 units sideways (+y) at t = 2.25 s, when the front of
# the group's ellipse reaches the tunnel's mouth (x = 14). The loop replans every second
# and right after the push, from the observed a = phi(q) and its rate. Without
# replanning (simulation.replan left out, same seed) the tracker drags the spread group
# into the tunnel and the report shows robots leaving free space.
name: paper-tunnel-push
robots:
  count: 100
  seed: 1
  initial:
    normal: {mean: [-5, 12], cov: [[16, 4], [4, 9]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [-25, -5, 70, 45]
  obstacles:
    - [[14, -5], [34, -5], [34, 20.5], [14, 20.5]]     # wall below the tunnel
    - [[14, 25.5], [34, 25.5], [34, 45], [14, 45]]     # wall above the tunnel
  corridor:
    - [[-25, -5], [14, -5], [14, 45], [-25, 45]]       # left room
    - [[-10, 20.5], [62, 20.5], [62, 25.5], [-10, 25.5]]   # strip through the tunnel
    - [[34, -5], [70, -5], [70, 45], [34, 45]]         # right room
goal:
  mu: [50, 23]
  s: [20, 20]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner:
  min_area_ratio: 0.25
simulation:
  replan: {every: 1.0}
disturbances:
  - {at: 2.25, push: [0, 5], robots: 0.2, seed: 3}
