"""Abstract-level side of swarmplan: scenarios, corridors, verified collocation plans.

The public API::

    from planner import load_scenario, plan
    scenario = load_scenario("paper-tunnel-ellipse")
    result = plan(scenario)          # a Plan; result.success, result.sample(t)

The names are imported on first use (PEP 562): ``import planner`` loads neither
casadi, shapely, pydantic nor matplotlib, so ``swarmplan --version`` and the CLI's
argument checks start quickly.

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Transactions on Robotics 20(5):865-875, 2004.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: The module each public name is imported from, on first use.
_SOURCES = {
    "Cell": "planner.problem",
    "GoalSpec": "planner.problem",
    "Phase": "planner.plan_result",
    "Plan": "planner.plan_result",
    "PlannerOptions": "planner.options",
    "PlanningProblem": "planner.problem",
    "Scenario": "planner.scenario",
    "ScenarioError": "planner.scenario",
    "Verification": "planner.verify",
    "atomic_output": "planner.output",
    "bundled_scenarios": "planner.scenario",
    "export_run": "planner.export",
    "load_scenario": "planner.scenario",
    "scenario_from": "planner.scenario",
    # The function plan() of planner.pipeline (scenario -> corridor -> problems -> plan);
    # the result type Plan lives in planner.plan_result, so one name means one thing.
    "plan": "planner.pipeline",
    "replan": "planner.solve",
    "verify_trajectory": "planner.verify",
}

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
    "export_run",
    "load_scenario",
    "plan",
    "replan",
    "scenario_from",
    "verify_trajectory",
]


# The same PEP 562 hook as controller's, kept here on purpose: importing it from controller
# would run controller/__init__ (numpy), which ``import planner`` must not load.
def __getattr__(name: str) -> Any:
    """Import a public name (or a submodule) on first use and keep it."""
    source = _SOURCES.get(name)
    if source is None:
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(source), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, with the public ones not imported yet."""
    return sorted(set(globals()) | set(__all__))
