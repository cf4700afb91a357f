# A tunnel of width 5 through a wall between x = 40 and x = 60, at 35 degrees to the x
# axis. The group starts and ends as a long thin concentration ellipse (p = 0.99,
# semi-axes 10.5 x 1.9) lying along x, longer than the tunnel is wide at any angle but
# its own. The density limit planner.min_area_ratio = 0.8 keeps the region's area at
# least 0.8 of the start's: a disc of that area has radius about 4.5, wider than the
# tunnel, so the group cannot shrink to pass and must turn to the tunnel's 35 degrees
# (within about 10 degrees while its long axis spans the tunnel). The tunnel cell reaches
# 70 along its axis, about 20 into each room, so that the elongated ellipse fits the
# overlaps where the phases switch.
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
    # the tunnel axis through (50, 40) at 35 degrees, 70 long, 4.98 wide
    - [[22.7579, 17.8851], [80.0985, 58.0355], [77.2421, 62.1149], [19.9015, 21.9645]]
    - [[60, 0], [100, 0], [100, 80], [60, 80]]             # right room
goal:
  mu: [82, 55]
  theta: 0.0
  s: [12, 0.4]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner:
  min_area_ratio: 0.8
