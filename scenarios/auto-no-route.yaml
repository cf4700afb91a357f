# Meant to fail, corridor left out (automatic corridor): the only way through the wall
# is a gap 1.0 wide, but the robots have a body radius of 0.6, so even the thinnest
# allowed group region needs more than 1.2. swarmplan corridor and swarmplan plan exit 1
# with a diagnosis naming the gap's width, where it is and the width the group needs.
name: auto-no-route
robots:
  count: 30
  seed: 6
  radius: 0.6
  initial:
    normal: {mean: [8, 15], cov: [[3, 0], [0, 3]]}
  # Bodies may touch at the start (2 r): 30 robots of radius 0.6 need room; with
  # cov 2 I they did not fit 1.5 apart (the default 2.5 r), nor 1.2 apart.
  spacing: 1.2
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 40, 30]
  obstacles:
    - [[18, 0], [22, 0], [22, 14.5], [18, 14.5]]     # wall below the gap
    - [[18, 15.5], [22, 15.5], [22, 30], [18, 30]]   # wall above the gap
goal:
  mu: [32, 15]
  s: [2, 2]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
