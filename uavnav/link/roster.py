"""Who is on a link: the vehicles heard on it, by system id, and two vehicles that share one id.

Every autopilot HEARTBEAT (MAV_TYPE not a GCS, gimbal, ADS-B or companion; autopilot not INVALID) is
noted with where it came from: its *signature* is (source, component id, MAV_TYPE, MAV_AUTOPILOT),
the source being the UDP address it was sent from (None on TCP and serial, which have one peer).

Two vehicles with one system id are told apart from one vehicle that changed (a reboot onto a new UDP
port, a new airframe type) by *interleaving*: heartbeats of one id alternate between two signatures,
each heard within ``alive_s`` (A, B, A). A vehicle that moved stops sending the old signature; two
vehicles keep sending both. With 1 Hz heartbeats the third heartbeat comes within ~2 s, so a vehicle
counts as *confirmed* unique only ``confirm_s`` after its first heartbeat, and nothing may arm it
before. AUTOPILOT_VERSION answers with two different ``uid`` / ``uid2`` for one id are the same
evidence where the heartbeats cannot tell (two identical firmwares behind one router).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uavnav.errors import DuplicateSystemId, LinkTimeout
from uavnav.link.connection import VehicleIdentity

NOT_VEHICLES = frozenset({mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_GIMBAL, mavlink2.MAV_TYPE_ADSB,
                          mavlink2.MAV_TYPE_ONBOARD_CONTROLLER})
"""Heartbeats of these types are not vehicles (the same set MavConnection.wait_vehicle skips)."""

ALIVE_S = 3.0     # a signature heard this recently is still sending
CONFIRM_S = 2.2   # a vehicle heard this long without a second signature is one vehicle
UID_WINDOW_S = 60.0


@dataclass(frozen=True)
class Signature:
    """Where one heartbeat came from and what it said."""

    source: str | None
    component_id: int
    vehicle_type: int
    autopilot: int

    def describe(self) -> str:
        where = f"from {self.source}" if self.source else "on the link"
        return f"{where} ({autopilot_name(self.autopilot)} {type_name(self.vehicle_type)}, " \
               f"component {self.component_id})"


def autopilot_name(autopilot: int) -> str:
    return {mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", mavlink2.MAV_AUTOPILOT_PX4: "PX4"}.get(
        autopilot, f"autopilot {autopilot}")


def type_name(vehicle_type: int) -> str:
    entry = mavlink2.enums["MAV_TYPE"].get(vehicle_type)
    return entry.name.removeprefix("MAV_TYPE_").lower() if entry is not None else f"type {vehicle_type}"


class Roster:
    """The vehicles heard on one link (thread-safe; fed from the receive thread)."""

    def __init__(self, url: str, *, alive_s: float = ALIVE_S, confirm_s: float = CONFIRM_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.url = url
        self.alive_s = alive_s
        self.confirm_s = confirm_s
        self._clock = clock
        self._cond = threading.Condition()
        self._first_s: dict[int, float] = {}
        self._identity: dict[int, VehicleIdentity] = {}
        self._last: dict[int, Signature] = {}
        self._heard: dict[int, dict[Signature, float]] = {}
        self._uids: dict[int, dict[tuple[int, bytes], float]] = {}
        self.duplicates: dict[int, DuplicateSystemId] = {}

    # ------------------------------------------------------------------ fed by the link
    def heartbeat(self, system_id: int, component_id: int, vehicle_type: int, autopilot: int,
                  source: str | None = None) -> None:
        if vehicle_type in NOT_VEHICLES or autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
            return
        sig = Signature(source, component_id, vehicle_type, autopilot)
        now = self._clock()
        with self._cond:
            heard = self._heard.setdefault(system_id, {})
            last = self._last.get(system_id)
            before = heard.get(sig)
            if (last is not None and sig != last and before is not None and system_id not in self.duplicates
                    and now - before <= self.alive_s and now - heard[last] <= self.alive_s):
                evidence = ("their heartbeats alternate between two UDP source addresses"
                            if sig.source != last.source else "their heartbeats alternate between two kinds")
                self.duplicates[system_id] = DuplicateSystemId(
                    system_id, (last.describe(), sig.describe()), self.url, evidence)
            heard[sig] = now
            for old in [s for s, t in heard.items() if now - t > 4 * self.alive_s]:
                del heard[old]
            self._last[system_id] = sig
            self._identity[system_id] = VehicleIdentity(system_id, component_id, autopilot, vehicle_type)
            self._first_s.setdefault(system_id, now)
            self._cond.notify_all()

    def autopilot_version(self, system_id: int, uid: int, uid2: bytes) -> None:
        key = (int(uid), bytes(uid2))
        if not key[0] and not any(key[1]):
            return  # no unique id reported
        now = self._clock()
        with self._cond:
            uids = self._uids.setdefault(system_id, {})
            others = [k for k, t in uids.items() if k != key and now - t <= UID_WINDOW_S]
            if others and system_id not in self.duplicates:
                self.duplicates[system_id] = DuplicateSystemId(
                    system_id, (f"uid {_uid_text(others[0])}", f"uid {_uid_text(key)}"), self.url,
                    "two AUTOPILOT_VERSION answers with different unique ids")
            uids[key] = now
            self._cond.notify_all()

    # ------------------------------------------------------------------ asked by the ground station
    def systems(self) -> list[int]:
        with self._cond:
            return sorted(self._identity)

    def identity(self, system_id: int) -> VehicleIdentity | None:
        with self._cond:
            return self._identity.get(system_id)

    def check(self, system_id: int) -> None:
        """Raise :class:`DuplicateSystemId` if two vehicles were found answering as ``system_id``."""
        dup = self.duplicates.get(system_id)
        if dup is not None:
            raise dup

    def confirmed(self, system_id: int) -> bool:
        """Heard for ``confirm_s``, and with one signature only for ``alive_s``: a second source that
        began meanwhile is either a second vehicle (it interleaves) or the same one moved (the old one
        falls silent), and until it is clear which, the vehicle is not confirmed."""
        now = self._clock()
        with self._cond:
            first, last = self._first_s.get(system_id), self._last.get(system_id)
            if first is None or now - first < self.confirm_s:
                return False
            return all(sig == last or now - t > self.alive_s for sig, t in self._heard[system_id].items())

    def wait_confirmed(self, system_id: int, timeout_s: float | None = None) -> None:
        """Block until ``system_id`` has been heard for ``confirm_s`` with one signature; raise
        :class:`DuplicateSystemId` if a second vehicle showed up meanwhile."""
        deadline = self._clock() + (self.confirm_s + self.alive_s + 1.0 if timeout_s is None else timeout_s)
        with self._cond:
            while not self.confirmed(system_id):
                self.check(system_id)
                remaining = deadline - self._clock()
                if remaining <= 0:
                    raise LinkTimeout(f"system {system_id} on {self.url} not known to be one vehicle "
                                      f"within {timeout_s or self.confirm_s + self.alive_s + 1.0:g} s")
                self._cond.wait(min(remaining, 0.1))
            self.check(system_id)

    def wait(self, predicate: Callable[[Roster], bool], timeout_s: float) -> bool:
        """Block until ``predicate(self)`` holds (re-checked on every heartbeat and every 0.1 s)."""
        deadline = self._clock() + timeout_s
        with self._cond:
            while not predicate(self):
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.1))
            return True


def _uid_text(key: tuple[int, bytes]) -> str:
    uid, uid2 = key
    return f"{uid:#018x}" + (f"/{uid2.hex()}" if any(uid2) else "")
