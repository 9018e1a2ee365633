"""Clear and set-current (GCS side), as state machines.

- clear: MISSION_CLEAR_ALL → MISSION_ACK, for one mission type or all (255).
- set current: MAV_CMD_DO_SET_MISSION_CURRENT (COMMAND_LONG); if UNSUPPORTED, the deprecated
  MISSION_SET_CURRENT, confirmed by MISSION_CURRENT.
"""

from __future__ import annotations

from typing import Any

from uavnav.errors import CommandRejected, LinkTimeout, MissionError, MissionRejected
from uavnav.link.command import CommandMachine
from uavnav.link.connection import MAV
from uavnav.link.machine import Machine
from uavnav.link.wire import ACCEPTED, INVALID_SEQUENCE, mission_type_of, opaque_id_of
from uavnav.mission.items import MISSION_TYPE_MISSION


class ClearMachine(Machine):
    """MISSION_CLEAR_ALL → MISSION_ACK for one mission type (or MAV_MISSION_TYPE_ALL = 255)."""

    MESSAGE_TYPES = frozenset({"MISSION_ACK"})

    def __init__(self, send: Any, *, mission_type: int = MISSION_TYPE_MISSION, **kw: Any) -> None:
        super().__init__(send, **kw)
        self.mission_type = mission_type

    def _message(self) -> Any:
        return MAV.MAVLink_mission_clear_all_message(self.target_system, self.target_component,
                                                     self.mission_type)

    def start(self, now: float) -> None:
        self._send(self._message())
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)

    def handle(self, msg: Any, now: float) -> None:
        if not self._is_from_target(msg) or mission_type_of(msg) != self.mission_type:
            return
        result = int(msg.type)
        if result == ACCEPTED:
            self._answered(now)
            self._finish(opaque_id_of(msg))
        elif result != INVALID_SEQUENCE:
            self._fail(MissionRejected(result, None))

    def _on_timeout(self, now: float) -> None:
        self._send(self._message())
        self._arm(now, self.config.timeout_s)

    def _give_up(self, now: float) -> None:
        self._fail(LinkTimeout(f"no MISSION_ACK for MISSION_CLEAR_ALL from system {self.target_system} on "
                               f"{self.link_name} after {self.config.retries} retries"))


# ---------------------------------------------------------------------------- set current
class SetCurrentMachine(Machine):
    """MAV_CMD_DO_SET_MISSION_CURRENT; on UNSUPPORTED the legacy MISSION_SET_CURRENT → MISSION_CURRENT."""

    MESSAGE_TYPES = frozenset({"COMMAND_ACK", "MISSION_CURRENT"})

    def __init__(self, send: Any, seq: int, *, reset_jumps: bool = False, **kw: Any) -> None:
        super().__init__(send, **kw)
        if seq < 0:
            raise MissionError(f"mission seq must be >= 0, got {seq}")
        self.seq = seq
        self.state = "idle"
        self.used_legacy = False
        self._kw = kw
        self._command = CommandMachine(send, MAV.MAV_CMD_DO_SET_MISSION_CURRENT,
                                       (float(seq), 1.0 if reset_jumps else 0.0), **kw)

    def _legacy_message(self) -> Any:
        return MAV.MAVLink_mission_set_current_message(self.target_system, self.target_component, self.seq)

    def start(self, now: float) -> None:
        self.state = "command"
        self._command.start(now)
        self.deadline = self._command.deadline

    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if self.state == "command" and mtype == "COMMAND_ACK":
            self._command.handle(msg, now)
            self.deadline = self._command.deadline
            if self._command.done:
                self._after_command(now)
        elif (self.state == "legacy" and mtype == "MISSION_CURRENT"
              and msg.get_srcSystem() == self.target_system and msg.seq == self.seq):
            self._finish(self.seq)

    def _after_command(self, now: float) -> None:
        if self._command.error is not None:
            self._fail(self._command.error)
            return
        result = self._command.result()
        if result == MAV.MAV_RESULT_ACCEPTED:
            self._finish(self.seq)
        elif result == MAV.MAV_RESULT_UNSUPPORTED:
            self.state, self.used_legacy = "legacy", True
            self._send(self._legacy_message())
            self._sent_fresh(now)
            self._arm(now, self.config.timeout_s)
        else:
            self._fail(CommandRejected(MAV.MAV_CMD_DO_SET_MISSION_CURRENT, result,
                                       f"vehicle refused to set the current mission item to {self.seq}: "
                                       f"MAV_RESULT {result}"))

    def poll(self, now: float) -> None:
        if self.state == "command":
            self._command.poll(now)
            self.deadline = self._command.deadline
            if self._command.done:
                self._after_command(now)
        else:
            super().poll(now)

    def _on_timeout(self, now: float) -> None:
        self._send(self._legacy_message())
        self._arm(now, self.config.timeout_s)

    def _give_up(self, now: float) -> None:
        self._fail(LinkTimeout(f"MISSION_SET_CURRENT({self.seq}): no MISSION_CURRENT with that seq from "
                               f"system {self.target_system} on {self.link_name}"))
