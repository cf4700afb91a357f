"""Replanning in the loop (issue 14): the group recovers from pushes, failures and a changed map.

Above both :mod:`controller` (the robots, law (41), the tracking controller (43)) and
:mod:`planner` (the corridor, the plan, the report): neither imports this package.
:func:`run_replanning` tracks a plan through a scenario's ``disturbances`` and
``world.events``, re-solving it every ``simulation.replan.every`` seconds and after
each event; :func:`replanning_section` is what ``report.json`` records of it.
"""

from replanning.loop import ReplanRecord, ReplanRun, run_replanning

__all__ = ["ReplanRecord", "ReplanRun", "run_replanning"]
