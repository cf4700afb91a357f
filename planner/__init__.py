"""Abstract-level side of swarmplan: scenarios, corridors, verified collocation plans.

The public API::

    from planner import load_scenario, plan
    scenario = load_scenario("paper-tunnel-ellipse")
    result = plan(scenario)          # a Plan; result.success, result.sample(t)

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Transactions on Robotics 20(5):865-875, 2004.
"""

from __future__ import annotations

__version__ = "0.1.0"

from planner.options import PlannerOptions
from planner.output import atomic_output
from planner.plan import Phase, Plan
from planner.problem import Cell, GoalSpec, PlanningProblem
from planner.scenario import Scenario, ScenarioError, bundled_scenarios, load_scenario

# Bound after the submodule planner.plan was imported (above): the name ``planner.plan``
# is the function plan() of planner.solve, not the module planner/plan.py (whose
# contents are Plan and Phase, re-exported above).
from planner.solve import plan, replan
from planner.verify import Verification, verify_trajectory

__all__ = [
    "Cell",
    "GoalSpec",
    "Phase",
    "Plan",
    "PlannerOptions",
    "PlanningProblem",
    "Scenario",
    "ScenarioError",
    "Verification",
    "__version__",
    "atomic_output",
    "bundled_scenarios",
    "load_scenario",
    "plan",
    "replan",
    "verify_trajectory",
]
