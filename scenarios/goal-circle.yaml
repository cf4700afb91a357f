# A round goal (s1 = s2: a circle has no orientation, so theta is left free) behind a
# wall rising from the floor: the group climbs over it through the upper strip. The
# concentration ellipse with p = 0.95 (c = 5.99) ends as a circle of radius 4.9.
name: goal-circle
robots:
  count: 200
  seed: 4
  initial:
    normal: {mean: [12, 12], cov: [[4, 1], [1, 3]]}
abstraction:
  region: ellipse
  probability: 0.95
world:
  bounds: [0, 0, 60, 40]
  obstacles:
    - [[25, 0], [35, 0], [35, 25], [25, 25]]   # wall from the floor
  corridor:
    - [[0, 0], [25, 0], [25, 40], [0, 40]]     # left room
    - [[0, 25], [60, 25], [60, 40], [0, 40]]   # strip above the wall
    - [[35, 0], [60, 0], [60, 40], [35, 40]]   # right room
goal:
  mu: [48, 12]
  s: [4, 4]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
