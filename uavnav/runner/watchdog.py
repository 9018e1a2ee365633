"""The loop's watchdog: a vehicle flying a mission brakes when the loop falls silent.

A mission is checked against the known map when it is uploaded and again at every step; between two
steps the vehicle flies it unwatched. On a starved machine a step can come tens of seconds of flight
late: against the real PX4 at speed-up 10 with the machine at load average 11, the loop took in no
report for 17-125 s of world time at a stretch, and the vehicle flew on along a sweep into a cube the
loop had already seen (docs/autopilots.md). A GUIDED target bounds where the vehicle goes by itself
(it stops there); a mission does not. So a thread watches the newest report's time: when the vehicle
is flying a mission and the loop has not stepped for ``RunOptions.watchdog_s`` of world time, it
brakes the vehicle to its stop point (:meth:`Flight.brake`) when the straight line there keeps the
margin (else the checked mission is the safer way on), and the next step plans again from there
(:meth:`SearchAndCapture._step`). In lockstep the world waits for the loop, so it never fires.
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from uavnav.errors import UavnavError
from uavnav.runner.context import RunContext
from uavnav.runner.flight import Flight
from uavnav.runner.state import RunState

log = logging.getLogger(__name__)


class Watchdog:
    """Start with :meth:`start`, stop with :meth:`stop`; the loop calls :meth:`stepped` every step."""

    def __init__(self, ctx: RunContext, state: RunState, flight: Flight, *,
                 poll_wall_s: float = 0.02) -> None:
        self.ctx, self.s, self.flight = ctx, state, flight
        self.limit_s = ctx.opt.watchdog_s
        self.poll_wall_s = poll_wall_s
        self.fired: tuple[float, float] | None = None   # (world time, silence) of a brake not yet handled
        self._last_step_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="uavnav-watchdog", daemon=True)

    def start(self) -> None:
        if self.limit_s > 0 and not self.ctx.vehicle.lockstep:
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def stepped(self) -> tuple[float, float] | None:
        """A step begins: -> (world time, seconds without a step) of a brake since the last step (the
        loop plans again), or None."""
        self._last_step_s = self.s.t
        with self.flight.command_lock:
            fired, self.fired = self.fired, None
        return fired

    def _run(self) -> None:
        while not self._stop.wait(self.poll_wall_s):
            self.poll()

    def poll(self) -> bool:
        """One look (the thread's, every ``poll_wall_s``): brake if due; -> whether it braked."""
        s = self.s
        if self._last_step_s is None or self.fired is not None or s.flight.guided_enu_m is not None:
            return False                  # not started, already braked, or on a GUIDED target
        # watched since the last step began, or since the mission started (checked then; a step that
        # planned and uploaded it held the vehicle at its stop point meanwhile)
        last = max(self._last_step_s, s.flight.mission_started_s)
        now = self.ctx.vehicle.latest().time_boot_s - s.t_boot0
        if now - last < self.limit_s or not self.flight.command_lock.acquire(blocking=False):
            return False                  # not yet, or the loop is commanding the vehicle right now
        try:
            moved_on = max(self._last_step_s, s.flight.mission_started_s) != last
            if s.flight.guided_enu_m is not None or moved_on:
                return False              # the loop commanded or stepped meanwhile
            # the brake flies the straight line to the stop point, which nothing checked; near a corner
            # of the mission that line can cut into the margin, and the checked mission is the safer
            here, vel = self.flight.newest()
            stop = self.flight.stop_point(state=(here, vel), physical=True)
            if not self.ctx.margins.legs_keep_margin(np.vstack([here, stop])):
                return False
            self.flight.brake(learn_lag=False)
            self.fired = (now, now - last)
            log.warning("no loop step for %.1f s of world time: braked the vehicle", now - last)
            return True
        except UavnavError as exc:        # the loop finds a dead link itself
            log.warning("watchdog brake failed: %s", exc)
            return False
        finally:
            self.flight.command_lock.release()
