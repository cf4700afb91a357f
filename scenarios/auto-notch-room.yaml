# A room whose free space is not convex, corridor left out (automatic corridor): the
# group starts inside the notch of a U-shaped obstacle (open to the left) and must get
# out of it and round the obstacle to the goal on the far side.
name: auto-notch-room
robots:
  count: 40
  seed: 5
  radius: 0.2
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
planner:
  # Density limit: the 40 robot discs (radius 0.2) cannot be packed tighter than the
  # hexagonal packing (density pi / (2 sqrt 3) = 0.9069), and the concentration ellipse
  # (22) holds p = 0.99 of them: its area must stay at least
  # p N pi r^2 / 0.9069 = 0.99 * 40 * pi * 0.04 / 0.9069 = 5.49. The sampled start,
  # robots 0.5 apart (robots.spacing, default 2.5 r), has s = 2.92, 1.75 and the ellipse
  # area pi c sqrt(s1 s2) = 65.45 (c = 9.2103), so the ratio is 5.49 / 65.45 = 0.0838,
  # rounded up to 0.084.
  min_area_ratio: 0.084
