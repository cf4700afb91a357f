# [BK04] Section VII-B, Fig. 4: N = 30 robots on three concentric circles (10 on each,
# radii 1, 2, 3) expand about their fixed centroid until s = s1 + s2 = 400, here
# s1 = s2 = 200 (the shape-preserving law (53) of the 3-D abstraction (50) keeps s1 = s2
# for a round start). No obstacles; the world holds the final concentration ellipse,
# a circle of radius sqrt(c 200) = 42.9 for p = 0.99.
name: paper-expansion
robots:
  count: 30
  initial:
    positions:
      # radius 1, angles 0, 36, ..., 324 degrees
      - [1.0, 0.0]
      - [0.809017, 0.587785]
      - [0.309017, 0.951057]
      - [-0.309017, 0.951057]
      - [-0.809017, 0.587785]
      - [-1.0, 0.0]
      - [-0.809017, -0.587785]
      - [-0.309017, -0.951057]
      - [0.309017, -0.951057]
      - [0.809017, -0.587785]
      # radius 2, angles 18, 54, ..., 342 degrees
      - [1.902113, 0.618034]
      - [1.175571, 1.618034]
      - [0.0, 2.0]
      - [-1.175571, 1.618034]
      - [-1.902113, 0.618034]
      - [-1.902113, -0.618034]
      - [-1.175571, -1.618034]
      - [0.0, -2.0]
      - [1.175571, -1.618034]
      - [1.902113, -0.618034]
      # radius 3, angles 0, 36, ..., 324 degrees
      - [3.0, 0.0]
      - [2.427051, 1.763356]
      - [0.927051, 2.853170]
      - [-0.927051, 2.853170]
      - [-2.427051, 1.763356]
      - [-3.0, 0.0]
      - [-2.427051, -1.763356]
      - [-0.927051, -2.853170]
      - [0.927051, -2.853170]
      - [2.427051, -1.763356]
abstraction:
  region: ellipse
  probability: 0.99
world:
  bounds: [-60, -60, 60, 60]
  corridor:
    - [[-60, -60], [60, -60], [60, 60], [-60, 60]]
goal:
  mu: [0, 0]
  s: [200, 200]
time:
  horizon: 5
objective: {energy: 1.0, time: 0.0}
