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
    normal: {mean: [10, 20], cov: [[2, 0], [0, 2]]}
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
