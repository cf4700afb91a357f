"""Abstract-level side of swarmplan: scenarios, corridors, verified collocation plans.

The public API, loaded on first use (so ``import planner`` stays light and the CLI's
``--version`` does not import CasADi)::

    from planner import load_scenario, plan
    scenario = load_scenario("paper-tunnel-ellipse")
    result = plan(scenario)          # a Plan; result.success, result.sample(t)

[BK04] C. Belta and V. Kumar, "Abstraction and Control for Groups of Robots",
IEEE Transactions on Robotics 20(5):865-875, 2004.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "Cell": "planner.problem",
    "GoalSpec": "planner.problem",
    "PlanningProblem": "planner.problem",
    "Scenario": "planner.scenario",
    "ScenarioError": "planner.scenario",
    "bundled_scenarios": "planner.scenario",
    "load_scenario": "planner.scenario",
    "PlannerOptions": "planner.options",
    "Plan": "planner.plan",
    "plan": "planner.solve",
    "Verification": "planner.verify",
    "verify_trajectory": "planner.verify",
    "atomic_output": "planner.output",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
