# A maze with two bars, corridor left out (automatic corridor): from the bottom left the
# group goes right, up through the gap at the right end of the lower bar, left, up
# through the gap at the left end of the upper bar, and right to the goal: four turns.
name: auto-maze
robots:
  count: 40
  seed: 4
  radius: 0.2
  initial:
    normal: {mean: [10, 9], cov: [[2, 0], [0, 2]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 60, 60]
  obstacles:
    - [[0, 18], [44, 18], [44, 22], [0, 22]]     # lower bar, open at the right
    - [[16, 38], [60, 38], [60, 42], [16, 42]]   # upper bar, open at the left
goal:
  mu: [45, 51]
  s: [2, 2]
time:
  horizon: 12
objective: {energy: 1.0, time: 0.0}
planner:
  # Density limit: the 40 robot discs (radius 0.2) cannot be packed tighter than the
  # hexagonal packing (density pi / (2 sqrt 3) = 0.9069), and the concentration ellipse
  # (22) holds p = 0.99 of them: its area must stay at least
  # p N pi r^2 / 0.9069 = 0.99 * 40 * pi * 0.04 / 0.9069 = 5.49. The sampled start,
  # robots 0.5 apart (robots.spacing, default 2.5 r), has s = 3.30, 2.85 and the ellipse
  # area pi c sqrt(s1 s2) = 88.85 (c = 9.2103), so the ratio is 5.49 / 88.85 = 0.0618,
  # rounded up to 0.062. Without it the group shrank towards s_min on its way through
  # the maze.
  min_area_ratio: 0.062
