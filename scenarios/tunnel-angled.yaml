# A tunnel of width 5 through a wall between x = 40 and x = 60, at 35 degrees to the x
# axis. The group starts and ends as a long thin concentration ellipse (p = 0.99,
# semi-axes 10.5 x 1.9) lying along x, longer than the tunnel is wide at any angle but
# its own: to pass, the ellipse must turn to the tunnel's 35 degrees, or shrink its long
# axis below the width of 5 (both are feasible; the planner picks the cheaper in energy).
name: tunnel-angled
robots:
  count: 100
  seed: 3
  initial:
    normal: {mean: [16, 22], cov: [[12, 0], [0, 0.4]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 100, 80]
  obstacles:
    - [[40, 0], [60, 0], [60, 43.9501], [40, 29.946]]      # wall below the tunnel
    - [[40, 36.0499], [60, 50.054], [60, 80], [40, 80]]    # wall above the tunnel
  corridor:
    - [[0, 0], [40, 0], [40, 80], [0, 80]]                 # left room
    # the tunnel axis through (50, 40) at 35 degrees, 50 long, 4.98 wide
    - [[30.9494, 23.6209], [71.907, 52.2997], [69.0506, 56.3791], [28.093, 27.7003]]
    - [[60, 0], [100, 0], [100, 80], [60, 80]]             # right room
goal:
  mu: [82, 55]
  theta: 0.0
  s: [12, 0.4]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
