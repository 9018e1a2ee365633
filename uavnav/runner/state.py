"""The state of one run, in one object (:class:`RunState`), and what a run hands out: the live view's
:class:`Progress` after every step and the :class:`RunResult` the report is built from.

Everything the loop changes while it runs is here; the collaborators that do not change (world, known
map, tracker, planner, vehicle) are in :class:`uavnav.runner.context.RunContext`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.mission import Mission
from uavnav.runner.options import FlightMode, Phase
from uavnav.runner.pathing import PlannedPath
from uavnav.runner.referee import Referee
from uavnav.world import World

log = logging.getLogger("uavnav.runner.loop")


@dataclass(frozen=True)
class Progress:
    """What the live view shows after each step."""

    time_s: float
    phase: str
    uav_enu_m: np.ndarray
    captured: int
    targets: int
    tracks: int
    pursuing: int | None
    replans: int
    uploads: int
    message: str
    budget_s: float = math.inf            # the scenario's time budget (world seconds)
    mission_item: int = -1                # the uploaded mission's current item (MISSION_CURRENT seq) ...
    mission_items: int = 0                # ... of this many; 0 when none is flown


@dataclass
class RunResult:
    """Everything the report needs (see uavnav.runner.report)."""

    status: str                   # a RunStatus
    message: str
    world: World
    referee: Referee
    estimates_at_capture: dict[str, np.ndarray]
    track_at_capture: dict[str, int]
    given_up: dict[str, str]      # track id (as text) -> reason
    stats: dict[str, Any]
    true_tracks: dict[str, np.ndarray]
    est_tracks: dict[int, np.ndarray]
    last_mission: Mission | None
    events: list[tuple[float, str, str]]
    sim_time_s: float
    wall_time_s: float

    @property
    def all_captured(self) -> bool:
        return len(self.referee.captures) == len(self.world.targets)


@dataclass
class Pursuit:
    """The chase of one track."""

    track_id: int
    path: PlannedPath | None = None
    mode: FlightMode = FlightMode.NONE
    wp_index: int = 0
    goal_enu_m: np.ndarray | None = None
    last_plan_s: float = -math.inf
    last_goto_enu_m: np.ndarray | None = None
    failures: int = 0
    started_s: float = 0.0


@dataclass
class Stats:
    plans: int = 0
    plan_failures: int = 0
    replans: int = 0
    uploads: int = 0
    upload_items: int = 0
    upload_wall_s: float = 0.0
    upload_world_s: float = 0.0       # world time the uploads took (measured, or modelled in lockstep)
    repositions: int = 0
    watchdog_brakes: int = 0          # brakes by the watchdog: the loop fell silent during a mission
    monitor_refusals: int = 0         # GUIDED targets the safety monitor replaced by a safe stop
    monitor_waits: int = 0            # missions started only once the vehicle was at rest
    monitor_rejects: int = 0          # missions not started at all (planned again)
    monitor_replans: int = 0          # flying missions a newly learnt cell made unsafe
    planned_length_m: float = 0.0
    fro_appeared: int = 0
    planned_turns: int = 0
    plan_wall_s: float = 0.0
    plan_world_s: float = 0.0         # world time the plans took (measured, or modelled in lockstep)
    replan_reasons: dict[str, int] = field(default_factory=dict)

    def replan(self, reason: str) -> None:
        self.replans += 1
        self.replan_reasons[reason] = self.replan_reasons.get(reason, 0) + 1


@dataclass
class SearchState:
    """Where the sweep is: its lane points, the next one, the path flown."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sweeps: int = 0                         # full sweeps flown
    next: int = 0
    active: bool = False
    retry_s: float = math.inf
    path: np.ndarray | None = None


@dataclass
class FlightState:
    """What was last commanded and how long commands take (measured as they go)."""

    guided_enu_m: np.ndarray | None = None                 # the last GUIDED target, while it is flown
    handover: bool = False          # flying on to a hand-over start (flight.Flight.start_point)
    mission_end_enu_m: np.ndarray | None = None
    mission_started_s: float = -np.inf                     # world time the last mission was started
    plan_s_ema: float = 0.5                    # world seconds a plan takes (runner.latency)
    upload_s_per_item: float = 0.02            # world seconds per uploaded item; refined by every upload
    command_lag_s: float = 0.0      # world seconds from the report a reposition was decided on to its
                                    # being sent and acknowledged (flight.Flight.goto); 0 in lockstep
    flown_enu_m: np.ndarray | None = None   # the mission uploaded last, as flown (climbs split) ...
    flown_holds: np.ndarray | None = None   # ... and whether it holds at each point after the first
    takeoff_alt_m: float = 0.0      # ... its takeoff item's altitude (where its first leg begins)
    pending_start: bool = False     # uploaded, to start once the monitor clears it (flight.try_start)
    rechecked_s: float = -np.inf    # when the flying mission was last judged (flying_mission_unsafe)
    mission_refused: bool = False   # uploaded, never cleared: the phase plans again
    refused_event_s: float = -np.inf       # last "monitor" event (one in a while, not one per step)


@dataclass
class RunState:
    """The mutable state of one run (see the module docstring)."""

    t: float = 0.0                                    # world seconds since the run's first report
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))   # the newest report, ENU m
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))   # ... its velocity, ENU m/s
    t_boot0: float = 0.0                              # the vehicle's time_boot_s at t = 0
    origin: GeoOrigin | None = None                   # set when the vehicle is anchored
    home: GeoOrigin | None = None
    phase: Phase = Phase.SEARCH
    pursuit: Pursuit | None = None
    search: SearchState = field(default_factory=SearchState)
    flight: FlightState = field(default_factory=FlightState)
    stats: Stats = field(default_factory=Stats)
    events: list[tuple[float, str, str]] = field(default_factory=list)
    captured_tracks: dict[int, str] = field(default_factory=dict)     # track id -> target id
    given_up: dict[int, str] = field(default_factory=dict)            # track id -> reason
    banned: set[int] = field(default_factory=set)     # never chased again (reached, unreachable)
    dropped: dict[int, int] = field(default_factory=dict)             # lost tracks -> hits when dropped
    captured_filters: dict[str, Any] = field(default_factory=dict)    # target id -> its track's filter
    captured_places: list[np.ndarray] = field(default_factory=list)
    estimates_at_capture: dict[str, np.ndarray] = field(default_factory=dict)
    track_at_capture: dict[str, int] = field(default_factory=dict)
    est_tracks: dict[int, list[np.ndarray]] = field(default_factory=dict)
    last_mission: Mission | None = None
    moved_from: np.ndarray = field(default_factory=lambda: np.zeros(3))   # where and when the UAV last
    moved_t: float = 0.0                                                  # got stall_move_m on
    step_s: float = 0.25                              # world seconds between steps (measured)
    report_dt_s: float = 0.1                          # ... and between position reports
    pending_new: list[np.ndarray] = field(default_factory=list)   # new cells not yet checked vs paths
    unsensed: list[tuple[float, np.ndarray]] = field(default_factory=list)   # reports since sensing
    sensed_at_enu_m: np.ndarray | None = None         # where the sensor looked last

    def event(self, kind: str, text: str) -> None:
        self.events.append((round(self.t, 2), kind, text))
        log.info("t=%.1f %s: %s", self.t, kind, text)
