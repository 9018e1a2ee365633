"""VehicleIO over uavnav.link: any MAVLink autopilot (the bundled mock, PX4 or ArduPilot SITL, hardware).

The link's Vehicle keeps the latest state; the runner needs every position report (the referee judges
captures and safety on each), so this adapter subscribes to GLOBAL_POSITION_INT itself and buffers them.
It also watches HEARTBEAT: no heartbeat for ``heartbeat_timeout_s`` (wall) means the link is lost, and
every call then raises LinkError instead of waiting.

With ``lockstep`` (the bundled mock started with ``--lockstep``) the vehicle's clock stands still until
this adapter steps it: a wait for a newer report sends SIM_STEP (``MAV_CMD_USER_1``, param1 = the
simulated time to run to, ``lockstep_step_s`` on) and returns once its ACK is in; the reports of those
steps arrive before the ACK on the same link, and the receive thread handles messages in order, so
they are all buffered by then. :meth:`LinkVehicle.spend` steps the modelled time of a plan or upload.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mav

from uavnav.errors import CommandRejected, LinkError, LinkTimeout, MissionError, MissionRejected
from uavnav.link.vehicle import Vehicle
from uavnav.mission import Mission
from uavnav.mission.mission import Flavour
from uavnav.runner.vehicle import Telemetry, UploadStats

log = logging.getLogger(__name__)

MAV_CMD_SIM_STEP = mav.MAV_CMD_USER_1   # the bundled mock's lockstep command (sitl_mock.server)

QUIET_STREAMS = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                 mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
"""Streams the runner never reads, switched off on connect (``quiet_streams``). PX4 sends each of them on
its GCS link at ~25 Hz of its own clock: at speed-up 10 with the rest about 1,600 messages per wall
second, more than the receive thread decodes on a busy machine, so the socket dropped what matters
(two in three position reports, MISSION_ACKs, requested mission items) and its decoding starved the loop.
"""


class LinkVehicle:
    """:class:`~uavnav.runner.vehicle.VehicleIO` on a connected :class:`uavnav.link.vehicle.Vehicle`."""

    def __init__(self, vehicle: Vehicle, *, speedup: float = 1.0, speed_m_s: float | None = None,
                 heartbeat_timeout_s: float = 3.0, position_rate_hz: float = 10.0,
                 ready_timeout_s: float = 120.0, quiet_streams: bool = True, lockstep: bool = False,
                 lockstep_step_s: float = 0.25, peer_alive: Callable[[], bool] | None = None) -> None:
        self.v = vehicle
        self._speedup = 1.0 if lockstep else float(speedup)
        self._lockstep = lockstep
        self.lockstep_step_s = lockstep_step_s
        self._sim_s = 0.0                      # lockstep: the simulated time stepped to so far
        self._peer_alive = peer_alive          # e.g. "the bundled mock's process still runs"
        self.speed_m_s = speed_m_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        # wall seconds for a GPS fix, a home and the pre-arm checks: a receiver's cold start takes
        # 30-60 s outdoors, and the real PX4 SITL at speed-up 10 on a loaded machine missed 30 s
        self.ready_timeout_s = ready_timeout_s
        self.takeoff_retry_s = 0.5
        self.start_retry_wall_s = 3.0
        self._cond = threading.Condition()
        self._buf: deque[Telemetry] = deque(maxlen=100_000)
        self._last: Telemetry | None = None
        self._last_hb = time.monotonic()
        if lockstep and vehicle.requests is not None:
            # every stream asked for while the clock stands at 0, so their phases do not depend on
            # when the request thread got round to them
            vehicle.requests.first_round.wait(ready_timeout_s)
        sysid = vehicle.identity.system_id
        self._step_ack: tuple[int, int] | None = None    # (result, time_boot_ms) of the last SIM_STEP ACK
        self._sub = vehicle.conn.subscribe(lambda m: self._on(m, sysid),
                                           ("GLOBAL_POSITION_INT", "HEARTBEAT", "COMMAND_ACK"))
        try:   # ask for position reports often; the vehicle caps the rate as it likes
            vehicle.command_result(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                   1e6 / position_rate_hz)
            if quiet_streams:
                for msg_id in QUIET_STREAMS:
                    vehicle.command_result(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1)
        except LinkTimeout:
            log.info("no answer to SET_MESSAGE_INTERVAL; using the vehicle's default streams")

    @classmethod
    def connect(cls, url: str, *, speedup: float = 1.0, speed_m_s: float | None = None,
                timeout_s: float = 10.0, **kw: Any) -> LinkVehicle:
        # the loop computes while the vehicle streams: its receive thread must not wait on it (pump.py)
        return cls(Vehicle.connect(url, timeout_s=timeout_s, pump=True), speedup=speedup,
                   speed_m_s=speed_m_s, **kw)

    # -- receive thread ------------------------------------------------------------------------------
    def _on(self, msg: Any, sysid: int) -> None:
        if msg.get_srcSystem() != sysid:
            return
        with self._cond:
            if msg.get_type() == "HEARTBEAT":
                self._last_hb = time.monotonic()
                return
            if msg.get_type() == "COMMAND_ACK":
                if msg.command == MAV_CMD_SIM_STEP:
                    self._step_ack = (msg.result, msg.result_param2)
                    self._cond.notify_all()
                return
            tel = Telemetry(msg.time_boot_ms / 1000.0, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0,
                            msg.relative_alt / 1000.0, self.v.telemetry.armed, self.v.mode or "",
                            (msg.vy / 100.0, msg.vx / 100.0, -msg.vz / 100.0))
            if self._last is not None and tel.time_boot_s < self._last.time_boot_s - 5.0:
                log.warning("vehicle clock went back from %.1f to %.1f s (reboot?)", self._last.time_boot_s,
                            tel.time_boot_s)
            self._last = tel
            self._buf.append(tel)
            self._cond.notify_all()

    def _check_alive(self) -> None:
        if self.v.conn.closed:
            raise LinkError(f"connection {self.v.conn.url} closed")
        if self._peer_alive is not None and not self._peer_alive():
            raise LinkError("the vehicle's process has exited")
        age = time.monotonic() - self._last_hb
        if age > self.heartbeat_timeout_s:
            raise LinkError(f"no HEARTBEAT from the vehicle for {age:.1f} s "
                            f"(limit {self.heartbeat_timeout_s} s)")

    # -- VehicleIO -----------------------------------------------------------------------------------
    @property
    def speedup(self) -> float:
        return self._speedup

    @property
    def lockstep(self) -> bool:
        return self._lockstep

    def _now_s(self) -> float:
        with self._cond:
            last = self._last.time_boot_s if self._last is not None else 0.0
        return max(self._sim_s, last)

    def _step_to(self, time_boot_s: float, *, resend_wall_s: float = 0.5) -> None:
        """Lockstep: let the vehicle run to ``time_boot_s`` (its clock) and wait for the ACK.

        Sent as a bare COMMAND_LONG and answered on this adapter's own subscription (one thread
        hand-off: 0.7 ms a step on 127.0.0.1, against 9 ms through the link's command machine on a
        loaded machine); resent when no ACK comes within ``resend_wall_s`` (the target is absolute,
        so a resent step does not step twice).
        """
        target_ms = round(time_boot_s * 1000.0)
        ident = self.v.identity
        msg = mav.MAVLink_command_long_message(ident.system_id, ident.component_id, MAV_CMD_SIM_STEP, 0,
                                               float(time_boot_s), 0, 0, 0, 0, 0, 0)
        deadline = time.monotonic() + self.heartbeat_timeout_s
        while True:
            self._check_alive()
            with self._cond:
                self._step_ack = None
            self.v.conn.send(msg)
            resend = time.monotonic() + resend_wall_s
            with self._cond:
                while self._step_ack is None and time.monotonic() < resend:
                    self._cond.wait(resend - time.monotonic())
                ack = self._step_ack
            if ack is not None:
                result, boot_ms = ack
                if result != mav.MAV_RESULT_ACCEPTED:
                    raise LinkError(f"the vehicle refused SIM_STEP to {time_boot_s:.2f} s (MAV_RESULT "
                                    f"{result}): is it the bundled mock started with --lockstep?")
                if boot_ms >= target_ms - 1:      # not the late ACK of an earlier step
                    break
            if time.monotonic() > deadline:
                raise LinkTimeout(f"no answer to SIM_STEP within {self.heartbeat_timeout_s:g} s")
        self._sim_s = max(self._sim_s, float(time_boot_s))

    def spend(self, world_s: float) -> None:
        if self._lockstep and world_s > 0:
            self._step_to(self._now_s() + world_s)

    def _pause(self, world_s: float) -> None:
        """Wait ``world_s`` of the vehicle's time (lockstep: step it; else sleep that long in wall time)."""
        if self._lockstep:
            self._step_to(self._now_s() + world_s)
        else:
            time.sleep(world_s)

    def latest(self) -> Telemetry:
        self._check_alive()
        with self._cond:
            if self._last is None:
                raise LinkTimeout("no GLOBAL_POSITION_INT received yet")
            return self._last

    def drain(self) -> Sequence[Telemetry]:
        with self._cond:
            out = list(self._buf)
            self._buf.clear()
        return out

    def wait_newer(self, time_boot_s: float, timeout_wall_s: float) -> Telemetry:
        deadline = time.monotonic() + timeout_wall_s
        while self._lockstep:
            with self._cond:
                if self._last is not None and self._last.time_boot_s > time_boot_s:
                    return self._last
            if time.monotonic() > deadline:
                raise LinkTimeout(f"no position report from the vehicle for {timeout_wall_s:g} s")
            self._step_to(max(self._now_s(), time_boot_s) + self.lockstep_step_s)
        with self._cond:
            while self._last is None or self._last.time_boot_s <= time_boot_s:
                self._check_alive()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LinkTimeout(f"no position report from the vehicle for {timeout_wall_s:g} s")
                self._cond.wait(min(remaining, 0.25))
            return self._last

    def arm_and_takeoff(self, alt_m: float) -> None:
        self._check_alive()
        deadline = time.monotonic() + self.ready_timeout_s
        while True:     # lockstep: the GPS fix and the home come with simulated time, so step to them
            try:
                self.v.wait_ready(0.05 if self._lockstep else self.ready_timeout_s)
                break
            except LinkTimeout:
                if not self._lockstep or time.monotonic() > deadline:
                    raise
                self._pause(self.lockstep_step_s)
        while True:
            try:
                self.v.takeoff(alt_m, wait=False)
                return
            except CommandRejected as exc:
                # ArduCopter has a fix and a home seconds before its EKF has a position estimate
                # ("PreArm: Need Position Estimate"): ask again until it is ready, within the bound
                if time.monotonic() + self.takeoff_retry_s > deadline:
                    raise
                log.info("takeoff refused (%s); asking again in %.1f s", exc, self.takeoff_retry_s)
                self._pause(self.takeoff_retry_s)
                self._check_alive()

    # a vehicle that answers a transfer with the generic error holds its old mission: the same upload is
    # tried again this often. The real PX4 at speed-up 10 times a transfer out after 5 s of its clock
    # (0.5 s of wall time): on a loaded machine it drops the transfer, answers the items still coming
    # with "IGN MISSION_ITEM: No transfer" and MAV_MISSION_ERROR, and a fresh transfer goes through
    TRANSIENT_REJECT_TRIES = 5

    def upload_mission(self, mission: Mission) -> UploadStats:
        self._check_alive()
        t0 = time.monotonic()
        for attempt in range(1, self.TRANSIENT_REJECT_TRIES + 1):
            try:
                rep = self.v.upload_mission(mission, verify=True)
                break
            except MissionRejected as exc:
                if exc.result != mav.MAV_MISSION_ERROR or attempt == self.TRANSIENT_REJECT_TRIES:
                    raise
                log.warning("upload answered %s; trying again (%d/%d)", exc, attempt,
                            self.TRANSIENT_REJECT_TRIES)
        if not rep.verified:
            raise MissionError("the vehicle does not hold the mission that was sent (read-back differs)")
        return UploadStats(sum(rep.counts.values()), time.monotonic() - t0)

    def install_fence(self, fence: Mission, params: Sequence[tuple[str, float, bool]]) -> list[str]:
        from uavnav.mission.items import MISSION_TYPE_FENCE

        self._check_alive()
        rep = self.v.upload_mission(fence, verify=True, mission_types=[MISSION_TYPE_FENCE])
        if not rep.verified:
            raise MissionError("the vehicle does not hold the fence that was sent (read-back differs)")
        return self.set_params(params)

    def param(self, name: str) -> float | None:
        from uavnav.link.params import get_param

        self._check_alive()
        try:
            return get_param(self.v, name)
        except LinkTimeout:
            return None

    def set_params(self, params: Sequence[tuple[str, float, bool]]) -> list[str]:
        from uavnav.link.params import set_param

        self._check_alive()
        refused = []
        for name, value, integer in params:
            try:
                got = set_param(self.v, name, value, integer=integer)
            except LinkTimeout:
                refused.append(f"{name} (no answer)")
                continue
            if abs(got - value) > 1e-3 * max(1.0, abs(value)):
                refused.append(f"{name} (holds {got:g}, not {value:g})")
        return refused

    def start_mission(self) -> None:
        """Start the mission just uploaded; a start refused for now (PX4 before its navigator has checked
        the new mission) is asked again for up to ``start_retry_wall_s``."""
        self._check_alive()
        self.v.start_mission(retry_s=self.start_retry_wall_s, pause=self._pause)

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> None:
        self._check_alive()
        if self.v.flavour == Flavour.PX4:
            self.v.reposition(lat_deg, lon_deg, rel_alt_m, speed_m_s=self.speed_m_s, method="command")
            return
        entering = (self.v.mode or "") != "GUIDED"
        # entering GUIDED resets the guided speed to the vehicle's default: set ours again then
        self.v.reposition(lat_deg, lon_deg, rel_alt_m, speed_m_s=self.speed_m_s if entering else None)

    def mission_current(self) -> tuple[int, int]:
        p = self.v.mission_progress()
        return (p.current_seq, p.total or 0)

    def return_to_launch(self) -> None:
        self._check_alive()
        self.v.return_to_launch()

    def hold(self) -> None:
        self._check_alive()
        self.v.set_mode("HOLD")

    def land(self) -> None:
        self._check_alive()
        self.v.land()

    def close(self) -> None:
        self._sub.close()
        self.v.close()
