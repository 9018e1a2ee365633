"""COMMAND_LONG / COMMAND_INT with COMMAND_ACK, as a state machine (MAVLink command protocol).

The GCS sends the command and waits ``command_timeout_s`` for a COMMAND_ACK with the same command id;
on a timeout it resends with ``confirmation`` incremented (so the vehicle can tell a resend from a new
command), at most ``retries`` times. ``MAV_RESULT_IN_PROGRESS`` means "accepted, still working": wait
longer without resending, for the final ACK.
"""

from __future__ import annotations

import math
from typing import Any

from uavnav.errors import LinkTimeout
from uavnav.link.connection import MAV
from uavnav.link.machine import Machine

MAV_RESULT_NAMES = {
    0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
    5: "IN_PROGRESS", 6: "CANCELLED", 7: "COMMAND_LONG_ONLY", 8: "COMMAND_INT_ONLY",
    9: "COMMAND_UNSUPPORTED_MAV_FRAME",
}


def mav_result_name(result: int) -> str:
    return "MAV_RESULT_" + MAV_RESULT_NAMES.get(result, f"UNKNOWN_{result}")


class CommandMachine(Machine):
    """One command; ``result()`` is the final MAV_RESULT (the caller decides what a refusal means)."""

    MESSAGE_TYPES = frozenset({"COMMAND_ACK"})
    IN_PROGRESS_WAIT_FACTOR = 5  # how many command timeouts to wait for the final ack after IN_PROGRESS

    def __init__(self, send: Any, command: int, params: tuple[float, ...] = (), *, use_int: bool = False,
                 frame: int = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, **kw: Any) -> None:
        super().__init__(send, **kw)
        if len(params) > 7:
            raise ValueError("a command has at most 7 params")
        self.command = command
        self.params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        self.use_int = use_int
        self.frame = frame
        self.confirmation = 0
        self.in_progress = False
        self.progress_percent: int | None = None

    def _message(self) -> Any:
        p = self.params
        if self.use_int:
            # COMMAND_INT carries params 5/6 as degE7 integers: positions without float32 loss
            x = 0 if math.isnan(p[4]) else round(p[4] * 1e7)
            y = 0 if math.isnan(p[5]) else round(p[5] * 1e7)
            return MAV.MAVLink_command_int_message(
                self.target_system, self.target_component, self.frame, self.command, 0, 0,
                p[0], p[1], p[2], p[3], x, y, p[6])
        return MAV.MAVLink_command_long_message(
            self.target_system, self.target_component, self.command, self.confirmation, *p)

    def start(self, now: float) -> None:
        self._send(self._message())
        self._sent_fresh(now)
        self._arm(now, self.config.command_timeout_s, adaptive=False)  # vehicles take time to act

    def handle(self, msg: Any, now: float) -> None:
        if msg.get_type() != "COMMAND_ACK" or msg.command != self.command:
            return
        if msg.get_srcSystem() != self.target_system:
            return
        if getattr(msg, "target_system", 0) not in (0, self.own_system):
            return
        if msg.result == MAV.MAV_RESULT_IN_PROGRESS:
            self.in_progress = True
            self.progress_percent = getattr(msg, "progress", None)
            self._waited_s = 0.0
            self._arm(now, self.config.command_timeout_s * self.IN_PROGRESS_WAIT_FACTOR, adaptive=False)
            return
        self._finish(int(msg.result))

    def _on_timeout(self, now: float) -> None:
        if self.in_progress:  # no resend of a command being executed; it would start it again
            self._give_up(now)
            return
        self.confirmation = min(self.confirmation + 1, 255)
        self._send(self._message())
        self._arm(now, self.config.command_timeout_s, adaptive=False)

    def _give_up(self, now: float) -> None:
        what = "final COMMAND_ACK after IN_PROGRESS" if self.in_progress else "COMMAND_ACK"
        self._fail(LinkTimeout(f"no {what} for command {self.command} from system {self.target_system} "
                               f"on {self.link_name} after {self.config.retries} retries"))
