# [BK04] Section VII-A1, Fig. 2: 100 normally distributed robots gather in front of a
# tunnel, pass through it and spread out, abstracted by the concentration ellipse (22)
# with p = 0.99 (c = 9.2103). The paper gives only the ellipse positions: gather at
# [3, 23] with semi-axes 10 x 1.8, pass to [50, 23], spread to s1 = s2 = 20 (a circle of
# radius sqrt(c 20) = 13.6). The world below is made consistent with them: a tunnel of
# height 5 centred on y = 23 between x = 14 and x = 34.
# Real groups cannot be compressed without limit: planner.min_area_ratio = 0.25 keeps the
# ellipse's area at least a quarter of the start's (the paper's gather ellipse, 10 x 1.8,
# has about 0.2 of this start's area), so the group passes the tunnel elongated (about
# 9.9 x 2.2, s1 / s2 near 20) instead of shrinking to a small disc.
#
# auto-paper-tunnel: the same scenario with world.corridor left out; swarmplan finds the
# convex cells and the route itself (planner.corridor). The plan's cost must stay within
# 5% of the hand-made corridor's (tests/test_corridor.py, which also checks that this
# file equals paper-tunnel-ellipse.yaml but for the name and the corridor).
name: auto-paper-tunnel
robots:
  count: 100
  seed: 1
  radius: 0.0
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
goal:
  mu: [50, 23]
  s: [20, 20]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner:
  min_area_ratio: 0.25
