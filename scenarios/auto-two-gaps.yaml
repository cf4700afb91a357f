# Two gaps in a wall, corridor left out (automatic corridor). The straight way runs
# through a gap 1.5 wide at y = 20: wide enough for the robot centres of a squeezed
# group, too narrow once the body radius 0.5 is added (the thinnest allowed region is
# about 1.9 wide with it). The long way goes up through a gap 8 wide at y = 30..38;
# the route must take it.
name: auto-two-gaps
robots:
  count: 7
  radius: 0.5
  # Seven bodies on a hexagon 3 apart (s1 = s2 = 4.5): the plan keeps every pair
  # 2 r = 1 apart, so the group may shrink to sigma_min(A) = 1/3 of its spacing; the
  # 8-wide gap needs 0.54 (s <= 1.33), the 1.5-wide one is too narrow for any body.
  initial:
    positions: [[10, 20], [13, 20], [11.5, 22.5981], [8.5, 22.5981], [7, 20], [8.5, 17.4019], [11.5, 17.4019]]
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
