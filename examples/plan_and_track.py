"""Plan the paper's tunnel for 100 robots, track the plan, and print the report's line.

[BK04] Section VII-A1, Fig. 2: the concentration ellipse (22) with p = 0.99 is planned
through the tunnel by direct collocation, checked with shapely, then the robots follow
it under the tracking controller (43) and law (41) while every robot is checked
against free space and the planned ellipse.

Run from the repository root: ``python examples/plan_and_track.py``.
"""

import controller
import planner
from planner.report import ContainmentMonitor, build_report

scenario = planner.load_scenario("paper-tunnel-ellipse")
plan = planner.plan(scenario)
print(f"plan: {plan.status}, duration {plan.duration:.3g} s, cost {plan.cost['total']:.4g}")
if not plan.success:
    raise SystemExit(f"no verified plan: {plan.diagnosis}")

q0 = scenario.initial_positions()
monitor = ContainmentMonitor.for_plan(plan, q0.shape[0])
rollout = controller.track(plan, q0, scenario.simulation, monitor=monitor, monitor_every=1)
report = build_report(plan, rollout, monitor, scenario_name=scenario.name, stride_steps=1)
print(report.summary_line())
