# A room whose free space is not convex, corridor left out (automatic corridor): the
# group starts inside the notch of a U-shaped obstacle (open to the left) and must get
# out of it and round the obstacle to the goal on the far side.
name: auto-notch-room
robots:
  count: 40
  seed: 5
  radius: 0.2
  # Bodies 0.6 apart at the start, so the plan may compress pairs to 0.4 / 0.6 (2 r).
  spacing: 0.6
  initial:
    normal: {mean: [29, 25], cov: [[2, 0], [0, 2]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 65, 50]
  obstacles:
    # U-shaped obstacle: outer box 20..45 x 10..40, notch 20..38 x 18..32 open at x = 20.
    - [[20, 10], [45, 10], [45, 40], [20, 40], [20, 32], [38, 32], [38, 18], [20, 18]]
goal:
  mu: [55, 25]
  s: [2, 2]
time:
  horizon: 12
objective: {energy: 1.0, time: 0.0}
