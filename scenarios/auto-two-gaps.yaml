# Two gaps in a wall, corridor left out (automatic corridor). The straight way runs
# through a gap 1.5 wide at y = 20: wide enough for the robot centres of a squeezed
# group, too narrow once the body radius 0.5 is added (the thinnest allowed region is
# about 1.9 wide with it). The long way goes up through a gap 8 wide at y = 30..38;
# the route must take it.
name: auto-two-gaps
robots:
  count: 30
  seed: 3
  radius: 0.5
  initial:
    normal: {mean: [10, 20], cov: [[4, 0], [0, 4]]}
  # Bodies may touch at the start (2 r). With cov 2 I, 30 robots 1.25 apart (the default
  # 2.5 r) did not fit; with 4 I and 2.5 r the start spread past world.bounds.
  spacing: 1.0
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 60, 40]
  obstacles:
    - [[28, 0], [32, 0], [32, 19.25], [28, 19.25]]       # wall below the narrow gap
    - [[28, 20.75], [32, 20.75], [32, 30], [28, 30]]     # wall between the gaps
    - [[28, 38], [32, 38], [32, 40], [28, 40]]           # wall above the wide gap
goal:
  mu: [50, 20]
  s: [2, 2]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner:
  # Density limit: the 30 robot discs (radius 0.5) cannot be packed tighter than the
  # hexagonal packing (density pi / (2 sqrt 3) = 0.9069), and the concentration ellipse
  # (22) holds p = 0.99 of them: its area must stay at least
  # p N pi r^2 / 0.9069 = 0.99 * 30 * pi * 0.25 / 0.9069 = 25.72. The sampled start
  # (s = 8.58, 6.17) has the ellipse area pi c sqrt(s1 s2) = 210.55 (c = 9.2103), so the
  # ratio is 25.72 / 210.55 = 0.1222, rounded up to 0.123. The limit only bounds the area:
  # the thinnest region is still 2 (sqrt(c s_min) + r) = 1.82 wide, more than the short
  # gap's 1.5, so the route still takes the long way through the gap 8 wide.
  min_area_ratio: 0.123
