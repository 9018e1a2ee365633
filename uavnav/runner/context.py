"""What one run works with and does not change: the scenario and its world, the known map and its
margins, the sensor, the tracker, the referee, the planner, the vehicle and the options."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.runner.margins import Margins
from uavnav.runner.options import RunOptions
from uavnav.runner.pathing import PathPlanner
from uavnav.runner.referee import Referee
from uavnav.runner.safety import SafetyMonitor
from uavnav.runner.vehicle import VehicleIO
from uavnav.tracking import Tracker
from uavnav.world import Scenario, World
from uavnav.world.grid import GridSpec
from uavnav.world.scenario import UavSpec
from uavnav.world.sensing import KnownMap, SensorModel


@dataclass
class RunContext:
    scenario: Scenario
    opt: RunOptions
    vehicle: VehicleIO
    seed: int
    world: World
    grid: GridSpec
    uav: UavSpec
    known: KnownMap
    margins: Margins
    sensor: SensorModel
    rng: np.random.Generator
    tracker: Tracker
    referee: Referee
    planner: PathPlanner
    monitor: SafetyMonitor

    @classmethod
    def build(cls, scenario: Scenario, vehicle: VehicleIO, opt: RunOptions) -> RunContext:
        from uavnav.planning.api import scenario_params

        seed = scenario.seed if opt.seed is None else opt.seed
        world = scenario.build_world(seed)
        uav = scenario.uav
        known = KnownMap.from_world(world)
        margins = Margins(known, world.grid, uav.safety_margin_m, opt.tracking_allowance_m)
        referee = Referee(world, uav.capture_radius_m, uav.sensor_radius_m, prior=known.prior.copy())
        planner = PathPlanner(world.grid, opt.algorithm or scenario.planner.algorithm, seed,
                              scenario_params(scenario), margin_m=margins.clear_m,
                              min_margin_m=uav.safety_margin_m,
                              goal_shift_m=max(0.8 * uav.capture_radius_m, world.grid.cell_size_m))
        monitor = SafetyMonitor(known, world.grid, uav.safety_margin_m, buffer_m=opt.monitor_buffer_m,
                                accel_m_s2=opt.brake_a_m_s2, speed_m_s=uav.speed_m_s,
                                accept_m=opt.corner_radius_m, min_alt_m=opt.min_goal_alt_m,
                                corner_share=0.5 if opt.flavour == "px4" else 0.0)
        return cls(scenario, opt, vehicle, seed, world, world.grid, uav, known, margins,
                   SensorModel.from_uav(uav), np.random.default_rng([seed, 1]),
                   Tracker.default(max(uav.sensor_noise_sigma_m, 0.05)), referee, planner, monitor)
