"""Path planning: swarm planners (GSO, IWO, BBO, flat or hierarchical), A* and Lazy Theta*, smoothing.

Entry points: :func:`plan` (a grid, a start and a goal -> :class:`PlanResult`), :func:`plan_scenario`
(a scenario -> plan + smoothed path), :func:`smooth_path` (-> :class:`SmoothPath`) and :func:`replan`
(repair a plan after the map changed).
"""

from uavnav.planning.api import ALGORITHMS, PlanResult, PlanStatus, ScenarioPlan, plan, plan_scenario
from uavnav.planning.replan import replan
from uavnav.planning.smoothing import SmoothPath, smooth_path

__all__ = [
    "ALGORITHMS", "PlanResult", "PlanStatus", "ScenarioPlan", "SmoothPath", "plan", "plan_scenario", "replan",
    "smooth_path",
]
