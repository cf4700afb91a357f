# [BK04] Section VII-A2, Fig. 3 with unicycles: the 10 robots of paper-tunnel-rectangle.yaml
# pass the tunnel of Fig. 2 as unicycles (v, omega), like the Robotarium's GRITSbots.
# Law (41) moves the point lookahead = 0.2 ahead of each robot; the map
# [v, omega] = [[cos, sin], [-sin / l, cos / l]] u_p turns its velocity into the wheels'
# commands (controller.unicycle). The positions of robots.initial are those points; each
# body (radius 0.1) starts 0.2 behind its point, with a heading drawn from robots.seed.
# The planner keeps discs of radius r + l = 0.3 around the points in free space, which
# holds every body, and bounds each point's speed by min(max_speed, max_turn_rate x
# lookahead) = min(15, 75 x 0.2) = 15, which bounds |v| <= 15 and |omega| <= 75.
# The tunnel of height 5 leaves the rectangle 5 - 2 x 0.3 = 4.4: planner.min_area_ratio
# = 0.3 (not 0.5 as for point robots) lets the group be thin enough to pass.
name: paper-tunnel-unicycle
robots:
  count: 10
  seed: 1
  dynamics: unicycle
  radius: 0.1
  lookahead: 0.2
  max_speed: 15
  max_turn_rate: 75
  initial:
    normal: {mean: [-5, 12], cov: [[16, 4], [4, 9]]}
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
  min_area_ratio: 0.3
