# [BK04] Section VII-A2, Fig. 3 with unicycles: the 10 robots of paper-tunnel-rectangle.yaml
# pass the tunnel of Fig. 2 as unicycles (v, omega), like the Robotarium's GRITSbots.
# Law (41) moves the point lookahead = 0.1 ahead of each robot; the map
# [v, omega] = [[cos, sin], [-sin / l, cos / l]] u_p turns its velocity into the wheels'
# commands (controller.unicycle). The positions of robots.initial are those points; each
# body (radius 0.05) starts 0.1 behind its point, with a heading drawn from robots.seed.
# The planner keeps discs of radius r + l = 0.15 around the points in free space, which
# holds every body, and bounds each point's speed by min(max_speed, max_turn_rate x
# lookahead) = min(15, 150 x 0.1) = 15, which bounds |v| <= 15 and |omega| <= 150.
# With r + l = 0.15 the group still fits the tunnel with its bodies apart (the planner's
# diagnosis says r + l <= 0.151 for this start spacing, 0.898). planner.min_area_ratio
# = 0.35 (0.5 for the point robots of paper-tunnel-rectangle): the group is a little
# thinner in the tunnel, whose usable height is 5 - 2 (r + l) = 4.7.
name: paper-tunnel-unicycle
robots:
  count: 10
  seed: 1
  dynamics: unicycle
  radius: 0.05
  lookahead: 0.1
  max_speed: 15
  max_turn_rate: 150
  initial:
    # The start of paper-tunnel-rectangle (seed 1 of N([-5, 12], [[16, 4], [4, 9]])),
    # with robots 7 and 9 moved so that every two points are at least 0.898 apart.
    positions:
      - [-7.24, 13.4]
      - [-4.83, 8.24]
      - [-8.97, 11.51]
      - [-3.58, 14.35]
      - [-6.73, 12.08]
      - [-5.71, 13.28]
      - [-1.99, 12.89]
      - [-4.2, 15.0]
      - [-4.83, 11.22]
      - [-1.71, 12.0]
abstraction:
  region: rectangle
world:
  bounds: [-25, -5, 70, 45]
  obstacles:
    - [[14, -5], [34, -5], [34, 20.5], [14, 20.5]]     # wall below the tunnel
    - [[14, 25.5], [34, 25.5], [34, 45], [14, 45]]     # wall above the tunnel
  corridor:
    - [[-25, -5], [14, -5], [14, 45], [-25, 45]]       # left room
    - [[-10, 20.5], [62, 20.5], [62, 25.5], [-10, 25.5]]   # strip through the tunnel
    - [[34, -5], [70, -5], [70, 45], [34, 45]]         # right room
goal:
  mu: [50, 23]
  s: [20, 20]
time:
  horizon: 10
objective: {energy: 1.0, time: 0.0}
planner:
  min_area_ratio: 0.35
