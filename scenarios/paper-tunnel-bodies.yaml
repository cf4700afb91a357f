# [BK04] Section VII-A1, Fig. 2, with robots that exist: the paper tunnel of
# paper-tunnel-ellipse.yaml (100 robots, the concentration ellipse (22) with p = 0.99,
# a tunnel 5 high between x = 14 and x = 34) for robots of radius 0.05 started at least
# 0.8 apart, moving no faster than 8.
# No density limit: the bodies are the limit. Under law (41) every pair keeps at least
# sigma_min(A(t)) times its start distance (Remark 6), so the plan keeps
# sigma_min(A) >= 2 r / d0 = 0.1 / 0.8 and the group cannot collapse into the tunnel.
# The top speed bounds every robot inside the ellipse along the whole plan.
# For the fastest pass, set time.horizon: free and objective: {energy: 0, time: 1}.
name: paper-tunnel-bodies
robots:
  count: 100
  seed: 1
  radius: 0.05
  spacing: 0.8
  max_speed: 8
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
  horizon: 15
objective: {energy: 1.0, time: 0.0}
