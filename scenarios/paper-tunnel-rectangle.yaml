# [BK04] Section VII-A2, Fig. 3: N = 10 robots through the tunnel of Fig. 2, abstracted by
# the spanning rectangle (21), which holds every robot whatever their distribution.
# Half sides h_k = sqrt((N - 1) s_k): the paper gathers at s = (11.1111, 0.36), sides
# 20 x 3.6, thin enough for the tunnel of height 5; the final s1 = s2 = 20 is a square
# of half side sqrt(9 * 20) = 13.4 around [50, 23], inside the right room (x >= 34).
# Real groups cannot be compressed without limit: planner.min_area_ratio = 0.5 keeps the
# rectangle's area at least half the start's (the paper's gather rectangle 20 x 3.6 has
# about 0.49 of this start's area), so the group passes the tunnel elongated instead of
# shrinking to a small square.
name: paper-tunnel-rectangle
robots:
  count: 10
  seed: 1
  initial:
    normal: {mean: [-5, 12], cov: [[16, 4], [4, 9]]}
abstraction:
  region: rectangle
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
  min_area_ratio: 0.5
