"""Run a plan through a Robotarium-style control loop: get_poses, set_velocities, step.

The bundled unicycle tunnel ([BK04] Fig. 3 with 10 unicycles) is planned in its own
units, then scaled into the Robotarium's arena (3.2 x 2 m, robots at most 0.2 m/s and
3.64 rad/s, a step of 0.033 s) and tracked by :class:`controller.Tracker` from inside
the user's loop, which is what a Robotarium script looks like::

    poses = robotarium.get_poses()            # 3 x N: x, y, heading of each robot
    commands = tracker.step(t, poses)         # 2 x N: v, omega ((43), (41) and (*))
    robotarium.set_velocities(ids, commands)
    robotarium.step()

``Arena`` below stands in for the Robotarium's simulator: the same calls, arena and
limits (commands clipped, poses advanced by an Euler step of 0.033 s, headings wrapped);
on the Robotarium, replace it with ``rps.robotarium.Robotarium``.

Scaling: lengths by k (the scenario's world fits the arena), variances by k^2, time by
tau, chosen so that the plan's speed bound for the points, min(max_speed, max_turn_rate
l) in the scenario, becomes the arena's, min(0.2 m/s, 3.64 rad/s x k l): then neither
v nor omega needs clipping. The bodies are the scenario's scaled (a GRITSbot's 55 mm
radius would not fit this tunnel at this scale).

Run from the repository root: ``python examples/robotarium_loop.py``.
"""

import math

import numpy as np
import shapely

import controller
import planner
from controller.state import MU, S

ARENA = (-1.6, -1.0, 1.6, 1.0)  # xmin, ymin, xmax, ymax, metres
TIME_STEP = 0.033  # seconds
MAX_LINEAR_VELOCITY = 0.2  # m/s
MAX_ANGULAR_VELOCITY = 3.64  # rad/s (the GRITSbots' wheels at 0.2 m/s)


class Arena:
    """A stand-in for the Robotarium's simulator: its calls, arena, limits and step."""

    def __init__(self, poses):
        self.poses = np.array(poses, dtype=float)  # 3 x N
        self.velocities = np.zeros((2, self.poses.shape[1]))
        self.clipped = 0  # commands the limits clipped

    def get_poses(self):
        return self.poses.copy()

    def set_velocities(self, ids, velocities):
        commands = np.array(velocities, dtype=float)
        limits = np.array([[MAX_LINEAR_VELOCITY], [MAX_ANGULAR_VELOCITY]])
        self.clipped += int(np.count_nonzero(np.abs(commands) > limits))
        self.velocities[:, ids] = np.clip(commands, -limits, limits)

    def step(self):
        x, y, heading = self.poses
        v, omega = self.velocities
        self.poses = np.array(
            [x + TIME_STEP * v * np.cos(heading), y + TIME_STEP * v * np.sin(heading),
             np.arctan2(np.sin(heading + TIME_STEP * omega), np.cos(heading + TIME_STEP * omega))]
        )  # fmt: skip


class ScaledPlan:
    """The plan in arena units: a -> (k (mu - c) + c', theta, k^2 s), time t -> tau t."""

    def __init__(self, plan, scale, shift, time_scale):
        self.plan, self.scale, self.shift, self.time_scale = plan, scale, shift, time_scale
        self.duration = time_scale * plan.duration

    def to_arena(self, a, rate=False):
        a = np.array(a, dtype=float)
        a[MU] *= self.scale
        a[S] *= self.scale**2
        if rate:
            return a / self.time_scale
        a[MU] += self.shift
        return a

    def sample(self, t):
        a, a_dot = self.plan.sample(t / self.time_scale)
        return self.to_arena(a), self.to_arena(a_dot, rate=True)


scenario = planner.load_scenario("paper-tunnel-unicycle")
plan = planner.plan(scenario)
print(f"plan: {plan.status}, duration {plan.duration:.3g} s")
if not plan.success:
    raise SystemExit(f"no verified plan: {plan.diagnosis}")

# Lengths: the scenario's world into the arena, centred.
xmin, ymin, xmax, ymax = scenario.world.bounds
k = min((ARENA[2] - ARENA[0]) / (xmax - xmin), (ARENA[3] - ARENA[1]) / (ymax - ymin))
shift = np.array([(ARENA[0] + ARENA[2]) / 2, (ARENA[1] + ARENA[3]) / 2])
shift -= k * np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
robot = controller.Unicycle(
    lookahead=k * scenario.robots.lookahead,
    max_speed=MAX_LINEAR_VELOCITY,
    max_turn_rate=MAX_ANGULAR_VELOCITY,
)
# Time: the plan's point speed bound (scenario units / s) onto the arena's (m / s).
time_scale = k * scenario.robots.point_speed_limit() / robot.point_speed_limit()
reference = ScaledPlan(plan, k, shift, time_scale)
body_radius = k * scenario.robots.radius
print(
    f"arena: lengths x {k:.4g}, time x {time_scale:.3g} ({reference.duration:.0f} s), "
    f"lookahead {robot.lookahead * 1e3:.3g} mm, body radius {body_radius * 1e3:.3g} mm"
)

start = scenario.initial_poses()  # the bodies: x, y, heading
start[:, :2] = k * start[:, :2] + shift
robotarium = Arena(start.T)
ids = np.arange(start.shape[0])
tracker = controller.Tracker(
    reference, scenario.simulation.gains, dynamics=robot, dt=TIME_STEP, layout="robotarium"
)

# Free space in arena units, eroded by the bodies' radius: a body is in free space when
# its centre is in the eroded set.
world = shapely.box(*scenario.world.bounds).difference(
    shapely.union_all(scenario.obstacle_polygons())
)
free = shapely.affinity.affine_transform(world, [k, 0, 0, k, *shift])
body_free = free.buffer(-body_radius)
shapely.prepare(body_free)

steps = math.ceil(reference.duration / TIME_STEP)
worst_error, outside = 0.0, 0
for step in range(steps + 1):
    t = step * TIME_STEP
    poses = robotarium.get_poses()
    outside += int(np.count_nonzero(~shapely.contains_xy(body_free, poses[0], poses[1])))
    if step < steps:
        robotarium.set_velocities(ids, tracker.step(t, poses))
    # The tracking error of phi of the points, against the reference the tracker used.
    points = robot.control_points(poses.T)
    a_ref = tracker.sample(t)[0]
    a = controller.nearest_description(controller.abstract_state(points), a_ref)
    error = np.abs(a - a_ref) / [k, k, 1.0, k * k, k * k]  # in scenario units
    worst_error = max(worst_error, float(error.max()))
    if step < steps:
        robotarium.step()

goal = k * np.array(scenario.goal.mu) + shift
centroid = points.mean(axis=0)
print(f"loop: {steps} steps of {TIME_STEP} s, {robotarium.clipped} commands clipped by the limits")
print(f"bodies outside free space: {outside} robot-steps of {(steps + 1) * ids.size}")
print(f"largest tracking error (scenario units): {worst_error:.3g}")
print(
    f"final centroid ({centroid[0]:.3f}, {centroid[1]:.3f}) m, "
    f"goal ({goal[0]:.3f}, {goal[1]:.3f}) m"
)
