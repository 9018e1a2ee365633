"""The loop's knobs (:class:`RunOptions`, every threshold with its unit and why it has its value) and its
named states: the phase of a run, how a pursuit path is flown, and how a run ended."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from uavnav.runner.latency import LatencyModel


class Phase(StrEnum):
    """What the loop is doing (the conductor dispatches a step on it)."""

    SEARCH = "search"
    PURSUE = "pursue"
    RTL = "rtl"
    DONE = "done"


class FlightMode(StrEnum):
    """How the current pursuit path is flown."""

    NONE = "none"          # no path (braked, waiting to replan)
    AUTO = "auto"          # an uploaded mission
    GUIDED = "guided"      # a path followed by GUIDED repositions
    DIRECT = "direct"      # short GUIDED steps straight at the intercept (in line of sight)


class RunStatus(StrEnum):
    """How a run ended (report.json ``status``); exit code 0 only for COMPLETED."""

    COMPLETED = "completed"
    TIME_BUDGET_SPENT = "time_budget_spent"
    LINK_LOST = "link_lost"
    ERROR = "error"                        # a mission transfer failed, or an internal error
    INTERRUPTED = "interrupted"            # Ctrl-C or SIGTERM
    UNSAFE = "unsafe"                      # the flown track broke the safety margin


class AbortAction(StrEnum):
    """What a run that is stopped early (interrupted, link lost, error) commands the vehicle to do."""

    HOLD = "hold"
    RTL = "rtl"
    LAND = "land"


# The deceleration each firmware brakes a reposition with, as flown: ArduCopter its WPNAV_ACCEL
# (2.5 m/s², measured 2.4); PX4 much less than its MPC_ACC_HOR (3): repositioned 2 m ahead at 3 and
# 5 m/s it came to rest 3.3 and 7.6 m on at speed-up 1 (1.5-1.6 m/s²), where 2.5 m/s² had put the
# stop point 3 m short of where it stopped (docs/autopilots.md, "Braking").
BRAKE_ACCEL_M_S2 = {"ardupilot": 2.5, "px4": 1.6}


@dataclass(frozen=True)
class RunOptions:
    """Knobs of the loop (defaults suit the shipped scenario on the bundled mock).

    Units are in the names; "world" seconds are the vehicle's clock, "wall" seconds the machine's.
    """

    algorithm: str | None = None            # None: the scenario's planner.algorithm
    seed: int | None = None                 # None: the scenario's seed
    flavour: str = "ardupilot"
    on_abort: AbortAction = AbortAction.RTL     # safe state when stopped early (uavnav run --on-abort)
    # -- the conductor -----------------------------------------------------------------------------
    tick_s: float = 0.25                    # least world time between two sense/track/decide steps
    link_timeout_wall_s: float = 5.0        # a wait for a report longer than this ends the run
    takeoff_timeout_s: float = 60.0         # world seconds from take-off to 90 % of its altitude
    watchdog_s: float = 5.0                 # world seconds without a step, flying a mission, before the
                                            # watchdog brakes the vehicle (runner.watchdog; 0: never). Not
                                            # less: on the real PX4 at speed-up 10, 5 % of a quiet run's
                                            # steps come >= 3.3 s apart (a step that plans), and at 2 s its
                                            # straight brakes broke the margin at a path's corner
    track_sense_spacing_m: float = 10.0     # between two steps the world is advanced and sensed along
                                            # the reported track at points this far apart (well inside
                                            # the sensor's range, so its view sweeps the corridor)
    # -- search ------------------------------------------------------------------------------------
    lane_pass_m: float = 6.0                # a lane point this close is passed (a lawnmower corner)
    search_retry_s: float = 5.0             # world seconds before a failed sweep plan is tried again
    stall_s: float = 20.0                   # a sweep that gets the UAV nowhere for this long is flown anew
    stall_move_m: float = 3.0               # ... "nowhere": not this far from where it last was
    # -- pursuit -----------------------------------------------------------------------------------
    replan_min_interval_s: float = 2.0      # world seconds between replans for a moved intercept (a blocked
                                            # path or a lost line of sight replans at once): a track's
                                            # noise moves the intercept every scan
    intercept_shift_fraction: float = 0.2   # replan when the intercept moves > this × distance to go ...
    intercept_shift_min_m: float = 8.0      # ... and more than this
    direct_range_m: float = 45.0            # GUIDED straight at the intercept when in line of sight
    max_plan_failures: int = 3              # failed plans per target, then it is given up as unreachable
                                            # (one failure can be a cube seen mid-plan)
    intercept_horizon_s: float = 300.0      # world seconds ahead an intercept is searched for (beyond it the
                                            # forecast of a manoeuvring target means nothing)
    max_pursuit_s: float = 180.0            # world seconds on one track before it is dropped
    reached_fraction: float = 0.75          # at a track nearer than this × capture radius and no capture:
                                            # a captured target seen again, or a false track
    lost_search_m: float = 10.0             # a coasting track whose forecast is this close (or
    lost_search_radii: float = 3.0          # this many capture radii) and not seen there is dropped as lost
    aim_radius_fraction: float = 0.8        # closing in directly, aim within this × capture radius of the
                                            # intercept (inside the capture radius, short of the target)
    captured_place_radii: float = 2.0       # a track within this many capture radii of where a capture
                                            # happened may be that (static) target: chased last
    capture_match_radii: float = 3.0        # a capture is put down to the confirmed track nearest the UAV
    capture_match_sigmas: float = 3.0       # if it is within this many capture radii + sensor sigmas +
    capture_match_slack_m: float = 5.0      # this (else no track is marked captured)
    captured_gate_p: float = 0.999          # chi² gate (3 dof) of "could be a captured target"
    # -- flying ------------------------------------------------------------------------------------
    waypoint_accept_m: float = 1.0          # GUIDED path following: next waypoint when this close (a
                                            # larger radius cuts corners into the safety margin)
    mission_accept_m: float = 1.0           # NAV_WAYPOINT acceptance radius of uploaded missions
    mission_end_m: float = 5.0              # a mission is finished at its last item within this (or 2 ×
                                            # waypoint_accept_m) of its end
    upload_fraction: float = 0.15           # upload only if it takes < this share of the time to go
    upload_min_time_to_go_s: float = 15.0   # pursuit paths shorter than this are flown by GUIDED
    goto_resend_m: float = 0.5              # a GUIDED target this close to the last one is not re-sent
    min_goal_alt_m: float = 1.0             # never aim lower above the ground
    world_slack_cells: float = 2.0          # a track this far outside the grid is still "in the world"
                                            # (noise near the edge); farther, its filter diverged
    carrot_h_m: float = 12.0                # GUIDED steps: at most this far ahead horizontally ...
    carrot_v_m: float = 3.0                 # ... and vertically
    ceiling_margin_m: float = 9.0           # paths stay below max(search alt, UAV, goal) + this
    # -- clearance and braking ---------------------------------------------------------------------
    tracking_allowance_m: float = 1.0       # how far the vehicle may stray from a straight leg: added
                                            # to the safety margin for the planning map, band-edge
                                            # goals and mission corners (the clearance)
    brake_accel_m_s2: float | None = None   # the deceleration the vehicle stops with; None: its
                                            # flavour's (BRAKE_ACCEL_M_S2). New paths start where it
                                            # comes to rest, not where it is
    command_lag_first_s: float = 0.5        # on the vehicle's clock, the world seconds a reposition is
                                            # counted to take to act until one is measured
                                            # (flight.Flight.goto; 0.2-0.7 s on the real firmwares at
                                            # speed-up 10); in lockstep none passes
    rest_speed_m_s: float = 0.3             # slower than this it stops where it is
    fence: bool = True                      # a geofence on the autopilot too (runner.fence)
    monitor: bool = True                    # judge every command by its predicted track (runner.safety)
    monitor_recheck_s: float = 1.0          # the mission being flown is judged again at least this often
    monitor_buffer_m: float = 0.25          # ... which keeps the safety margin plus this (what the
                                            # track model does not know)
    handover_min_speed_m_s: float = 0.5     # slower than this a replan brakes instead of handing over
    handover_slack_m: float = 2.0           # added to the flight expected during a plan (hand-over)
    guided_straight_deg: float = 5.0        # flying GUIDED within this of its target, it stops there
    lead_in_straight_deg: float = 10.0      # a stop vertex with the next point this straight on is dropped
    hold_range_m: float = 20.0              # a block nearer than this, plus the flight during a plan,
                                            # stops the vehicle before replanning; a farther one is
                                            # replanned round while it flies on along the old path
    corner_radius_m: float = 2.0            # an autopilot turns for the next leg this far from a
                                            # waypoint (ArduCopter WPNAV_RADIUS; PX4 the item's radius)
    corner_hold_s: float = 1.0              # so missions stop (hold) at corners nearer an obstacle than
                                            # the clearance plus that radius (ArduPilot: whole seconds)
    corner_turn_deg: float = 20.0           # corners turning less than this never hold
    # -- lockstep ----------------------------------------------------------------------------------
    latency: LatencyModel = field(default_factory=LatencyModel)   # world time of plans and uploads

    @property
    def brake_a_m_s2(self) -> float:
        """The braking deceleration in force: the option's, else the flavour's."""
        if self.brake_accel_m_s2 is not None:
            return self.brake_accel_m_s2
        return BRAKE_ACCEL_M_S2.get(self.flavour, BRAKE_ACCEL_M_S2["ardupilot"])
