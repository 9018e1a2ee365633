"""The closed search-and-capture loop over the whole stack: the conductor.

    connect → take off → SEARCH (search_phase: lawnmower mission) → a confirmed track → PURSUE
    (pursuit_phase: intercept, plan, fly, replan, close in) → capture (the referee) → next target, back
    to SEARCH when none is tracked → RTL when all are captured or the time budget is spent.

Each step of the loop is: ingest the vehicle's reports → sense (the world brought to the vehicle's time
along the reported track) → track → one step of the phase. The parts:

    options.py       RunOptions (every threshold, with its unit and reason), Phase, RunStatus
    state.py         RunState: everything that changes during a run, in one object
    context.py       RunContext: what does not (world, known map, tracker, referee, planner, vehicle)
    kinematics.py    pure functions: stop point, braking, lead-in, corner holds, carrot
    margins.py       the safety margin against the known map (planning map, blocks, line of sight)
    flight.py        commanding the vehicle: brake, start point, lead-in, missions, GUIDED
    sensing.py       reports in, world and known map forward, tracks out
    search_phase.py / pursuit_phase.py

World time is the vehicle's clock (``time_boot_ms`` of its position reports, from the first report of
the run), so the world and the vehicle stay in step at any speed-up. The vehicle's reports, not the
plan, are where the UAV is. Every wait is bounded; a dead link ends the run with status ``link_lost``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from uavnav.errors import CommandRejected, LinkError, MissionError
from uavnav.runner.context import RunContext
from uavnav.runner.flight import Flight, fmt_enu
from uavnav.runner.options import FlightMode, Phase, RunOptions, RunStatus
from uavnav.runner.pathing import PathPlanner
from uavnav.runner.pursuit_phase import PursuitPhase
from uavnav.runner.referee import Capture
from uavnav.runner.run_end import RunEnd
from uavnav.runner.search_phase import SearchPhase
from uavnav.runner.sensing import Senses
from uavnav.runner.state import Progress, RunResult, RunState
from uavnav.runner.vehicle import VehicleIO
from uavnav.runner.watchdog import Watchdog
from uavnav.world import Scenario

log = logging.getLogger(__name__)

__all__ = ["FlightMode", "Phase", "Progress", "RunOptions", "RunResult", "RunStatus", "SearchAndCapture"]


class SearchAndCapture(RunEnd):
    """One run of the loop on ``vehicle`` for ``scenario`` (see the module docstring)."""

    def __init__(self, scenario: Scenario, vehicle: VehicleIO, options: RunOptions | None = None, *,
                 progress: Callable[[Progress], None] | None = None) -> None:
        self.opt = options or RunOptions()
        self.ctx = RunContext.build(scenario, vehicle, self.opt)
        self.state = RunState(step_s=self.opt.tick_s)
        k = max(vehicle.speedup, 1.0)       # first guesses, learnt as the run goes (Flight.planned)
        self.state.flight.plan_s_ema, self.state.flight.upload_s_per_item = 0.5 * k, 0.02 * k
        if not vehicle.lockstep:
            self.state.flight.command_lag_s = self.opt.command_lag_first_s
        self.flight = Flight(self.ctx, self.state)
        self.senses = Senses(self.ctx, self.state, self.flight)
        self.search = SearchPhase(self.ctx, self.state, self.flight)
        self.pursuit = PursuitPhase(self.ctx, self.state, self.flight, self.search)
        self.watchdog = Watchdog(self.ctx, self.state, self.flight)
        self.progress = progress
        self._fence_ceiling_m: float | None = None     # the fence's ceiling once the vehicle took it
        self._wall0 = time.perf_counter()

    # the collaborators, for the session and the tests
    @property
    def vehicle(self) -> VehicleIO:
        return self.ctx.vehicle

    @property
    def seed(self) -> int:
        return self.ctx.seed

    @property
    def planner(self) -> PathPlanner:
        return self.ctx.planner

    def run(self) -> RunResult:
        """The whole run; never raises for what happens on the way (KeyboardInterrupt included: it is
        the INTERRUPTED status). A run that ends normally returns to launch; one stopped early
        commands ``on_abort`` (hold, RTL, land) and says what was done."""
        s = self.state
        try:
            try:
                status, message = self._run()
            finally:
                self.watchdog.stop()
        except KeyboardInterrupt:
            status, message = RunStatus.INTERRUPTED, f"interrupted at t = {s.t:.1f} s"
            s.event("interrupted", message)
        except CommandRejected as exc:        # the vehicle answered: a refusal, not a lost link
            status, message = RunStatus.ERROR, f"the vehicle refused: {exc}"
            s.event("refused", message)
        except LinkError as exc:
            status, message = RunStatus.LINK_LOST, f"link to the vehicle lost: {exc}"
            s.event("link", message)
        except MissionError as exc:
            status, message = RunStatus.ERROR, f"mission transfer failed: {exc}"
            s.event("error", message)
        except Exception as exc:        # a bug: the vehicle is still flying, so make it safe first
            log.exception("internal error in the loop")
            status, message = RunStatus.ERROR, f"internal error: {type(exc).__name__}: {exc}"
            s.event("error", message)
        if status in (RunStatus.COMPLETED, RunStatus.TIME_BUDGET_SPENT):
            message += self._finish("rtl")
            message += self._judge_margin()
            if self.ctx.referee.min_obstacle_m < self.ctx.uav.safety_margin_m:
                status = RunStatus.UNSAFE
        else:
            message += self._finish(str(self.opt.on_abort))
        return self._result(status, message)

    def _judge_margin(self) -> str:
        """'' when the flown track kept the safety margin, else what broke it (the status is UNSAFE)."""
        ref, margin = self.ctx.referee, self.ctx.uav.safety_margin_m
        if ref.min_obstacle_m >= margin:
            return ""
        at = ref.min_obstacle_at
        where = "" if at is None else f" at t = {at[0]:.1f} s, " + fmt_enu(at[1])
        text = f"margin broken: closest approach {ref.min_obstacle_m:.2f} m to an obstacle{where} " \
               f"(margin {margin:g} m; {ref.min_known_obstacle_m:.2f} m to those known >= {ref.react_s:g} s)"
        self.state.event("unsafe", text)
        return "; " + text

    def _run(self) -> tuple[RunStatus, str]:
        ctx, s = self.ctx, self.state
        first = self.vehicle.wait_newer(-1.0, self.opt.link_timeout_wall_s)
        s.t_boot0 = first.time_boot_s
        s.event("takeoff", f"arming and taking off to {ctx.uav.takeoff_alt_m:.1f} m")
        self.vehicle.arm_and_takeoff(ctx.uav.takeoff_alt_m)
        # anchored once the vehicle is ready: before its EKF has an origin, ArduCopter reports 0°, 0°
        # (the scenario was anchored in the Gulf of Guinea, 4,700 km from its home); and it sets home
        # again where it arms. The reports from before are on the ground and not judged.
        self.vehicle.drain()
        self.flight.anchor(self.vehicle.latest())
        self._ingest()
        self._wait_altitude(ctx.uav.takeoff_alt_m * 0.9)
        if self.opt.fence:
            self._install_fence()
        s.search.points = self.search.lawnmower()
        self.search.start()
        self.watchdog.stepped()
        self.watchdog.start()
        budget = ctx.scenario.time_budget_s
        targets = {g.id for g in ctx.world.targets}
        last_step = -math.inf
        while True:
            self._ingest()
            if s.t - last_step < self.opt.tick_s:
                self.vehicle.wait_newer(s.t_boot0 + s.t, self.opt.link_timeout_wall_s)
                continue
            if last_step > -math.inf:
                s.step_s = 0.8 * s.step_s + 0.2 * (s.t - last_step)
            last_step = s.t
            self._step()
            if ctx.referee.captures.keys() >= targets:
                return RunStatus.COMPLETED, f"all {len(targets)} targets captured at t = {s.t:.1f} s"
            if s.t >= budget:
                missing = sorted(targets - ctx.referee.captures.keys())
                return RunStatus.TIME_BUDGET_SPENT, (f"time budget of {budget:.0f} s spent with "
                                                     f"{len(missing)} target(s) not captured: "
                                                     f"{', '.join(missing)}")

    def _ingest(self) -> None:
        self.senses.ingest(self._on_capture)

    def _on_capture(self, cap: Capture) -> None:
        self.pursuit.on_capture(cap)

    def _step(self) -> None:
        """sense → track → one step of the phase."""
        s = self.state
        braked = self.watchdog.stepped()
        obs, _ = self.senses.sense()
        new = self.senses.take_new_cells()
        conf = self.senses.track(obs)
        if np.linalg.norm(s.pos - s.moved_from) > self.opt.stall_move_m or s.phase != Phase.SEARCH:
            s.moved_from, s.moved_t = s.pos.copy(), s.t
        if braked is not None:
            self._after_watchdog(braked)
        self.flight.try_start()
        if s.phase == Phase.SEARCH:
            self.search.pass_lanes()
            target = self.pursuit.choose_target(conf)
            if target is not None:
                self.pursuit.begin(target)
            else:
                self.search.step(new)
        elif s.phase == Phase.PURSUE and s.pursuit is not None:
            self.pursuit.step(new)
        self._report_progress()

    def _after_watchdog(self, braked: tuple[float, float]) -> None:
        """The watchdog braked the vehicle off its mission: plan again from where it stops."""
        s = self.state
        s.stats.watchdog_brakes += 1
        s.event("watchdog", f"no loop step for {braked[1]:.1f} s of flight: braked at t = {braked[0]:.1f} s; "
                "planning again")
        if s.phase == Phase.SEARCH and s.search.active:
            self.search.start()
        elif s.phase == Phase.PURSUE and s.pursuit is not None:
            self.pursuit.resume()

    def _wait_altitude(self, alt_m: float) -> None:
        s = self.state
        deadline = s.t + self.opt.takeoff_timeout_s
        while s.pos[2] < alt_m:
            if s.t > deadline:
                raise LinkError(f"the vehicle did not climb to {alt_m:.1f} m within "
                                f"{self.opt.takeoff_timeout_s:.0f} s of takeoff")
            self.vehicle.wait_newer(s.t_boot0 + s.t, self.opt.link_timeout_wall_s)
            self._ingest()
            self.senses.sense()

    def _report_progress(self) -> None:
        if self.progress is None:
            return
        s = self.state
        msg = s.events[-1][2] if s.events else ""
        cur, total = self.vehicle.mission_current()
        self.progress(Progress(s.t, s.phase, s.pos.copy(), len(self.ctx.referee.captures),
                               len(self.ctx.world.targets), len(self.ctx.tracker.confirmed()),
                               s.pursuit.track_id if s.pursuit else None, s.stats.replans,
                               s.stats.uploads, msg, self.ctx.scenario.time_budget_s, cur, total))

    def _result(self, status: str, message: str) -> RunResult:
        ctx, s = self.ctx, self.state
        true_tracks: dict[str, np.ndarray] = {}
        ts = np.array([t for t, _ in ctx.referee.flown]) if ctx.referee.flown else np.zeros(1)
        tt = np.linspace(0.0, float(ts.max()), 200)
        for g in ctx.world.targets:
            pts = [np.r_[t, g.position_enu_m(t)] for t in tt if g.present(t)]
            true_tracks[g.id] = np.array(pts).reshape(-1, 4)
        return RunResult(status, message, ctx.world, ctx.referee, s.estimates_at_capture,
                         s.track_at_capture, {str(k): v for k, v in s.given_up.items()},
                         vars(s.stats), true_tracks,
                         {k: np.array(v) for k, v in s.est_tracks.items()}, s.last_mission,
                         s.events, s.t, time.perf_counter() - self._wall0)
