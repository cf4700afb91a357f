# Issue 14: a wall with two gaps, corridor left out (automatic). The straight way runs
# through the lower gap (y = 14..22); at t = 2 s an obstacle appears in it and closes it.
# The loop sees the map change, finds the route through it blocked and plans a new
# route from the observed state and rate, through the upper gap (y = 30..38).
name: auto-gap-closes
robots:
  count: 7
  radius: 0.3
  initial:
    positions: [[10, 18], [12, 18], [11, 19.732], [9, 19.732], [8, 18], [9, 16.268], [11, 16.268]]
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 60, 44]
  obstacles:
    - [[28, 0], [32, 0], [32, 14], [28, 14]]       # wall below the lower gap
    - [[28, 22], [32, 22], [32, 30], [28, 30]]     # wall between the gaps
    - [[28, 38], [32, 38], [32, 44], [28, 44]]     # wall above the upper gap
  events:
    - {at: 2.0, appears: [[28, 14], [32, 14], [32, 22], [28, 22]]}   # closes the lower gap
goal:
  mu: [50, 18]
  s: [2, 2]
time:
  horizon: 12
objective: {energy: 1.0, time: 0.0}
simulation:
  replan: {every: 2.0}
