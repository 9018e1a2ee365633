"""The world model: grid, obstacles, targets, sensing, resolution pyramid, scenario files.

Main entry points: :func:`load_scenario` -> :class:`Scenario`; :meth:`Scenario.build_world` ->
:class:`World` (mutable truth, advanced by ``World.step``).
"""

from uavnav.world.grid import GridSpec
from uavnav.world.pyramid import IncrementalPyramid, build_pyramid, coarsen
from uavnav.world.scenario import PlannerSpec, Scenario, UavSpec, load_scenario, parse_scenario
from uavnav.world.state import TargetState, World, WorldChange

__all__ = [
    "GridSpec", "IncrementalPyramid", "PlannerSpec", "Scenario", "TargetState", "UavSpec", "World",
    "WorldChange", "build_pyramid", "coarsen", "load_scenario", "parse_scenario",
]
