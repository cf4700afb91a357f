# A maze with two bars, corridor left out (automatic corridor): from the bottom left the
# group goes right, up through the gap at the right end of the lower bar, left, up
# through the gap at the left end of the upper bar, and right to the goal: four turns.
name: auto-maze
robots:
  count: 40
  seed: 4
  radius: 0.2
  # Bodies 0.6 apart at the start: the plan keeps every pair 2 r = 0.4 apart, so the group
  # may shrink to sigma_min(A) = 0.4 / 0.6 of its start spacing, enough for the goal s = 2.
  spacing: 0.6
  initial:
    normal: {mean: [10, 9], cov: [[2, 0], [0, 2]]}
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [0, 0, 60, 60]
  obstacles:
    - [[0, 18], [44, 18], [44, 22], [0, 22]]     # lower bar, open at the right
    - [[16, 38], [60, 38], [60, 42], [16, 42]]   # upper bar, open at the left
goal:
  mu: [45, 51]
  s: [2, 2]
time:
  horizon: 12
objective: {energy: 1.0, time: 0.0}
