# An L-shaped corridor 10 wide: a horizontal arm (y from 5 to 15) turns 90 degrees into a
# vertical arm (x from 40 to 50). The group starts stretched along x (semi-axes about
# 7.4 x 2.1) and must end stretched along y: at the corner, the square where the two
# arms overlap, the ellipse has to fit a 10 x 10 square while it turns. The density limit
# keeps at least 0.8 of the start's area (a group cannot be squeezed to a point), so the
# ellipse turns by passing through a near-circle (s1 = s2) in the corner square.
name: l-corridor
robots:
  count: 50
  seed: 2
  initial:
    normal: {mean: [10, 10], cov: [[6, 0], [0, 0.5]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 60, 60]
  obstacles:
    - [[0, 15], [40, 15], [40, 60], [0, 60]]   # block inside the bend
    - [[0, 0], [60, 0], [60, 5], [0, 5]]       # floor
    - [[50, 5], [60, 5], [60, 60], [50, 60]]   # outer wall of the vertical arm
  corridor:
    - [[0, 5], [50, 5], [50, 15], [0, 15]]     # horizontal arm
    - [[40, 5], [50, 5], [50, 60], [40, 60]]   # vertical arm
goal:
  mu: [45, 48]
  theta: 1.5707963267948966
  s: [6, 0.5]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner: {min_area_ratio: 0.8}
