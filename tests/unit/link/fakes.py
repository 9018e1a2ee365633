"""An in-process vehicle-side mission server and a discrete-event lossy link, for the state-machine tests.

Every message crosses a real MAVLink 2 encode / parse (pymavlink), so headers, source ids, truncated
extension bytes and signing-free framing are as on a socket. Time is simulated: a test of a 30 % loss
upload runs in milliseconds and its timing assertions are about *protocol* time, never wall time.
The fake follows the MAVLink mission spec and the ArduPilot / PX4 behaviours in MAVLINK_NOTES.md; it is
deliberately independent of sitl_mock so the two check each other.
"""

from __future__ import annotations

import binascii
import heapq
import itertools
import random
import struct
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.generator.mavcrc import x25crc

from uavnav.link.machine import Machine
from uavnav.mission.items import MissionItem, from_message, to_message

GCS_SYS, GCS_COMP = 255, 190
VEH_SYS, VEH_COMP = 1, 1


def _px4_crc(msg: Any, crc: int) -> int:
    """PX4's plan id one item further: uint8 frame, uint16 command, uint8 autocontinue, then param1-4,
    x, y, z as float32 (an int x / y as its bits), CRC-32 with no pre- or post-inversion."""
    xy = struct.pack("<ii" if msg.get_type() == "MISSION_ITEM_INT" else "<ff", msg.x, msg.y)
    data = (struct.pack("<BHB", msg.frame, msg.command, msg.autocontinue)
            + struct.pack("<4f", msg.param1, msg.param2, msg.param3, msg.param4) + xy
            + struct.pack("<f", msg.z))
    return ~binascii.crc32(data, ~crc & 0xFFFFFFFF) & 0xFFFFFFFF


class _Sink:
    def write(self, buf: bytes) -> None:  # pymavlink's MAVLink.send writes here; we pack ourselves
        pass


def with_u32_extension(frame: bytes, offset: int, value: int, crc_extra: int) -> bytes:
    """Re-frame a MAVLink 2 packet with a uint32 extension field at payload ``offset`` (e.g. opaque_id)."""
    assert frame[0] == 0xFD
    plen = frame[1]
    payload = bytearray(frame[10:10 + plen]).ljust(offset, b"\0")
    payload[offset:offset + 4] = struct.pack("<I", value)
    while payload and payload[-1] == 0:  # MAVLink 2 truncates trailing zeros
        payload.pop()
    header = bytearray(frame[:10])
    header[1] = len(payload)
    crc = x25crc(bytes(header[1:]) + bytes(payload))
    crc.accumulate(bytes([crc_extra]))
    return bytes(header) + bytes(payload) + struct.pack("<H", crc.crc)


@dataclass
class LinkFaults:
    """Per-direction fault rates, seeded."""

    drop: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0           # probability of an extra delay (which reorders)
    delay_s: float = 0.02
    latency_s: float = 0.001
    stall: float = 0.0           # chance per message that the sender stalls (a busy, descheduled process)
    stall_s: float = 0.03        # for up to this long: what it sends meanwhile leaves, in order, at the end


@dataclass
class Stats:
    sent: dict[str, int] = field(default_factory=dict)

    def count(self, mtype: str) -> None:
        self.sent[mtype] = self.sent.get(mtype, 0) + 1


class FakeVehicle:
    """The vehicle side of the mission microservice (mission, fence, rally) and two commands."""

    def __init__(self, sim: Sim, *, flavour: str = "px4", capacity: int = 1000, ready: bool = True,
                 legacy_requests: bool | None = None, reject_with: int | None = None,
                 reject_at_seq: int | None = None, supports_set_current_cmd: bool = True,
                 reack_after_done: bool = True, item_timeout_s: float = 0.25, retries: int = 5,
                 strict_downloads: bool = False, protocol_timeout_s: float | None = None,
                 px4_plan_ids: bool = False) -> None:
        self.sim = sim
        # ``px4_plan_ids``: an accepted plan's opaque_id is PX4's CRC of the items as received (computed
        # its own way: neither uavnav's nor sitl_mock's code); otherwise a counter that changes on every
        # upload
        self.px4_plan_ids = px4_plan_ids
        self._crc = 0
        # PX4's upload timeout (mavlink_mission.cpp, MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT): it asks
        # again every ``item_timeout_s`` for as long as it takes, and after this long without an item
        # drops the transfer with a STATUSTEXT and no ACK; items then draw ERROR ("No transfer")
        self.protocol_timeout_s = protocol_timeout_s
        self.last_item_at = 0.0
        self.dropped_uploads = 0
        # PX4's download rule (handle_mission_request_both): only the next seq or the last one again,
        # anything else aborts the download (MISSION_ACK ERROR and a STATUSTEXT)
        self.strict_downloads = strict_downloads
        self.download_next: int | None = None
        self.aborted_downloads = 0
        self.flavour = flavour
        self.capacity = capacity
        self.ready = ready
        self.legacy_requests = flavour == "ardupilot" if legacy_requests is None else legacy_requests
        self.reject_with = reject_with
        self.reject_at_seq = reject_at_seq
        self.supports_set_current_cmd = supports_set_current_cmd
        self.reack_after_done = reack_after_done
        self.busy = False
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self.stored: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self.opaque: dict[int, int] = {0: 0, 1: 0, 2: 0}
        self.current_seq = 0
        self.rx = Stats()
        # upload state
        self.receiving: int | None = None  # mission_type being received
        self.expected = 0
        self.count = 0
        self.buffer: list[MissionItem] = []
        self.deadline: float | None = None
        self.retries_left = retries
        self.last_done: tuple[int, int] | None = None  # (mission_type, count) of the last completed upload

    # -- outgoing
    def send(self, msg: Any, raw_extension: tuple[int, int] | None = None) -> None:
        self.sim.to_gcs(msg, raw_extension)

    def _ack(self, result: int, mission_type: int, opaque: int = 0) -> None:
        msg = mav.MAVLink_mission_ack_message(GCS_SYS, GCS_COMP, result, mission_type)
        self.send(msg, (4, opaque) if opaque else None)

    def _request(self, seq: int, mission_type: int) -> None:
        cls = mav.MAVLink_mission_request_message if self.legacy_requests else \
            mav.MAVLink_mission_request_int_message
        self.send(cls(GCS_SYS, GCS_COMP, seq, mission_type))

    # -- incoming
    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        self.rx.count(mtype)
        mt = getattr(msg, "mission_type", 0)
        if mtype == "MISSION_COUNT":
            self._on_count(msg.count, mt, now)
        elif mtype == "MISSION_ITEM_INT":
            self._on_item(msg, now)
        elif mtype == "MISSION_REQUEST_LIST":
            # another GCS's transfer in progress, or (ArduPilot) an upload of this type being received
            if self.busy or (self.flavour == "ardupilot" and self.receiving == mt):
                self._ack(mav.MAV_MISSION_DENIED, mt)
                return
            n = len(self.stored[mt])
            self.download_next = 0
            out = mav.MAVLink_mission_count_message(GCS_SYS, GCS_COMP, n, mt)
            self.send(out, (5, self.opaque[mt]) if self.opaque[mt] else None)
        elif mtype == "MISSION_REQUEST_INT":
            items = self.stored[mt]
            if self.strict_downloads:
                if self.download_next is None:
                    return  # no download in progress: PX4 ignores it
                if msg.seq == self.download_next:
                    self.download_next += 1
                elif msg.seq != self.download_next - 1:
                    self.download_next = None
                    self.aborted_downloads += 1
                    self._ack(mav.MAV_MISSION_ERROR, mt)
                    self.send(mav.MAVLink_statustext_message(
                        mav.MAV_SEVERITY_CRITICAL, b"WPM: REJ. CMD: Req. WP was unexpected", 0, 0))
                    return
            if msg.seq < len(items):
                self.send(to_message(items[msg.seq], GCS_SYS, GCS_COMP))
            else:
                self._ack(mav.MAV_MISSION_INVALID_SEQUENCE, mt)
        elif (mtype == "MISSION_ACK" and self.receiving == mt
              and msg.type == mav.MAV_MISSION_OPERATION_CANCELLED):
            self.receiving, self.deadline = None, None  # the GCS gave up this upload
        elif mtype == "MISSION_CLEAR_ALL":
            if self.reject_with is not None:
                self._ack(self.reject_with, mt)
                return
            self.stored[mt] = []
            self.opaque[mt] = 0
            self._ack(mav.MAV_MISSION_ACCEPTED, mt)
        elif mtype == "COMMAND_LONG" and msg.command == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not self.supports_set_current_cmd:
                self.send(mav.MAVLink_command_ack_message(msg.command, mav.MAV_RESULT_UNSUPPORTED, 0, 0,
                                                          GCS_SYS, GCS_COMP))
                return
            self.current_seq = int(msg.param1)
            self.send(mav.MAVLink_command_ack_message(msg.command, mav.MAV_RESULT_ACCEPTED, 0, 0,
                                                      GCS_SYS, GCS_COMP))
            self.send(mav.MAVLink_mission_current_message(self.current_seq, len(self.stored[0]), 0, 0))
        elif mtype == "MISSION_SET_CURRENT":
            self.current_seq = msg.seq
            self.send(mav.MAVLink_mission_current_message(self.current_seq, len(self.stored[0]), 0, 0))

    def _on_count(self, count: int, mt: int, now: float) -> None:
        if self.receiving is not None and (self.receiving != mt or count != self.count):
            self._ack(mav.MAV_MISSION_DENIED, mt)
            return
        if not self.ready and count > 0:  # ArduPilot before home: the ACK, then the reason (seen)
            self._ack(mav.MAV_MISSION_NO_SPACE, mt)
            self.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_WARNING,
                                                     b"Only 0 items are supported", 0, 0))
            return
        if count > self.capacity:
            self._ack(mav.MAV_MISSION_NO_SPACE, mt)
            if self.flavour == "ardupilot":
                self.send(mav.MAVLink_statustext_message(
                    mav.MAV_SEVERITY_WARNING, f"Only {self.capacity} items are supported".encode(), 0, 0))
            return
        if self.reject_with is not None and self.reject_at_seq is None:
            self._ack(self.reject_with, mt)
            return
        if count == 0:
            self.stored[mt] = []
            self.opaque[mt] = 0
            self._ack(mav.MAV_MISSION_ACCEPTED, mt)
            return
        self.receiving, self.count, self.expected, self.buffer, self._crc = mt, count, 0, [], 0
        self.retries_left = self.retries
        self.last_item_at = now
        self._request(0, mt)
        self.deadline = now + self.item_timeout_s

    def _on_item(self, msg: Any, now: float) -> None:
        mt = getattr(msg, "mission_type", 0)
        if self.receiving is None or self.receiving != mt:
            if self.reack_after_done and self.last_done == (mt, msg.seq + 1):
                self._ack(mav.MAV_MISSION_ACCEPTED, mt, self.opaque[mt])  # our ACK was lost: say it again
            elif self.flavour == "px4":
                self._ack(mav.MAV_MISSION_ERROR, mt)  # PX4: "IGN MISSION_ITEM: No transfer"
            return
        if msg.seq != self.expected:
            if self.flavour == "ardupilot":
                self._ack(mav.MAV_MISSION_INVALID_SEQUENCE, mt)  # and carry on, as ArduPilot does
            # PX4 ignores it; its retry timer re-requests the expected item
            return
        if self.reject_with is not None and self.reject_at_seq == msg.seq:
            self.receiving, self.deadline = None, None
            self._ack(self.reject_with, mt)
            return
        self.buffer.append(from_message(msg))
        self._crc = _px4_crc(msg, self._crc)
        self.expected += 1
        self.retries_left = self.retries
        self.last_item_at = now
        if self.expected == self.count:
            self.stored[mt] = self.buffer
            self.opaque[mt] = (self._crc if self.px4_plan_ids else
                               (self.opaque[mt] + 0x1001) & 0xFFFFFFFF or 1)
            self.receiving, self.deadline = None, None
            self.last_done = (mt, self.count)
            self._ack(mav.MAV_MISSION_ACCEPTED, mt, self.opaque[mt])
        else:
            self._request(self.expected, mt)
            self.deadline = now + self.item_timeout_s

    def poll(self, now: float) -> None:
        if self.deadline is None or now < self.deadline or self.receiving is None:
            return
        if self.protocol_timeout_s is not None:
            if now - self.last_item_at > self.protocol_timeout_s:
                self.receiving, self.deadline = None, None
                self.dropped_uploads += 1
                self.send(mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL, b"Operation timeout",
                                                         0, 0))
                return
            self._request(self.expected, self.receiving)
            self.deadline = now + self.item_timeout_s
            return
        if self.retries_left <= 0:
            mt, self.receiving, self.deadline = self.receiving, None, None
            self._ack(mav.MAV_MISSION_OPERATION_CANCELLED, mt)  # the stored mission stays as it was
            return
        self.retries_left -= 1
        self._request(self.expected, self.receiving)
        self.deadline = now + self.item_timeout_s


class Sim:
    """GCS machine <-> FakeVehicle over a simulated lossy link with a simulated clock."""

    def __init__(self, *, seed: int = 0, up: LinkFaults | None = None,
                 down: LinkFaults | None = None) -> None:
        self.now = 0.0
        self.rng = random.Random(seed)
        self.up = up or LinkFaults()      # GCS -> vehicle
        self.down = down or LinkFaults()  # vehicle -> GCS
        self._events: list[tuple[float, int, str, Any]] = []  # (a queued message: not bytes)
        self._tick = itertools.count()
        self._gcs_enc = mav.MAVLink(_Sink(), GCS_SYS, GCS_COMP)
        self._veh_enc = mav.MAVLink(_Sink(), VEH_SYS, VEH_COMP)
        self._gcs_dec = mav.MAVLink(_Sink(), GCS_SYS, GCS_COMP)
        self._veh_dec = mav.MAVLink(_Sink(), VEH_SYS, VEH_COMP)
        self.vehicle = FakeVehicle(self)
        self.gcs_rx = Stats()
        self.gcs_tx = Stats()
        self._stalled_until = {"vehicle": 0.0, "gcs": 0.0}  # by destination
        self.stalls = {"vehicle": 0, "gcs": 0}
        self.drop_up: set[tuple[str, int]] = set()  # (message type, occurrence) to drop deterministically
        self.drop_down: set[tuple[str, int]] = set()
        self.datagrams_up = 0  # what the GCS sent, counted in datagrams (send_many: one per batch)
        self.inject_to_gcs: list[tuple[float, Any]] = []
        self.machine: Machine | None = None
        # the vehicle takes this long per message it handles (a queue: a datagram of several items is
        # worked through one by one), as a busy autopilot loop does
        self.vehicle_message_s = 0.0
        self._vehicle_busy_until = 0.0
        # hand the machine the frames it takes raw (Machine.raw_handlers), as MavConnection does
        self.raw = False
        self.raw_taken = 0

    # -- the sender handed to the machine
    def gcs_send(self, msg: Any) -> None:
        mtype = msg.get_type()
        self.gcs_tx.count(mtype)
        self.datagrams_up += 1
        if (mtype, self.gcs_tx.sent[mtype]) in self.drop_up:
            return
        self._schedule("vehicle", bytes(msg.pack(self._gcs_enc)), self.up)

    def gcs_send_many(self, msgs: list[Any]) -> None:
        """Several messages in one datagram (MavConnection.send_many): lost, delayed and duplicated
        together, and the vehicle reads them in order."""
        frames = b""
        for msg in msgs:
            mtype = msg.get_type()
            self.gcs_tx.count(mtype)
            if (mtype, self.gcs_tx.sent[mtype]) not in self.drop_up:
                frames += bytes(msg.pack(self._gcs_enc))
        self.datagrams_up += 1
        if frames:
            self._schedule("vehicle", frames, self.up)

    def to_gcs(self, msg: Any, raw_extension: tuple[int, int] | None = None) -> None:
        mtype = msg.get_type()
        self.gcs_rx.count(mtype)
        frame = bytes(msg.pack(self._veh_enc))
        if raw_extension is not None:
            frame = with_u32_extension(frame, raw_extension[0], raw_extension[1], msg.crc_extra)
        if (mtype, self.gcs_rx.sent[mtype]) in self.drop_down:
            return
        self._schedule("gcs", frame, self.down)

    def _schedule(self, dest: str, frame: bytes, faults: LinkFaults) -> None:
        if self.rng.random() < faults.drop:
            return
        copies = 2 if self.rng.random() < faults.duplicate else 1
        # a stall delays every message of that direction until it ends (unlike ``delay``, which delays
        # one message on its own): a resend sent meanwhile is answered together with its original
        if faults.stall and self.now >= self._stalled_until[dest] and self.rng.random() < faults.stall:
            self._stalled_until[dest] = self.now + self.rng.uniform(0.5, 1.0) * faults.stall_s
            self.stalls[dest] += 1
        for _ in range(copies):
            t = max(self.now, self._stalled_until[dest]) + faults.latency_s
            if self.rng.random() < faults.delay:
                t += self.rng.uniform(0, faults.delay_s)
            heapq.heappush(self._events, (t, next(self._tick), dest, frame))

    def _decode(self, decoder: Any, frame: bytes) -> Any:
        msgs = decoder.parse_buffer(frame)
        assert msgs and len(msgs) == 1, msgs
        return msgs[0]

    def run(self, machine: Machine, *, max_time_s: float = 600.0) -> Any:
        """Run the machine to completion; returns ``machine.result()`` (raising its error)."""
        self.machine = machine
        machine.start(self.now)
        injections = sorted(self.inject_to_gcs, key=lambda p: p[0])
        while not machine.done:
            candidates = [t for t in (machine.deadline, self.vehicle.deadline) if t is not None]
            if self._events:
                candidates.append(self._events[0][0])
            if injections:
                candidates.append(injections[0][0])
            assert candidates, "deadlock: nothing scheduled and the machine is not done"
            self.now = max(self.now, min(candidates))
            assert self.now < max_time_s, "simulated transfer ran away"
            if injections and injections[0][0] <= self.now:
                _, msg = injections.pop(0)
                machine.handle(self._decode(self._gcs_dec, bytes(msg.pack(self._veh_enc))), self.now)
                continue
            if self._events and self._events[0][0] <= self.now:
                _, _, dest, frame = heapq.heappop(self._events)
                if dest == "vehicle":
                    for msg in self._veh_dec.parse_buffer(frame) or []:  # (a datagram may hold several)
                        if self.vehicle_message_s:
                            self._vehicle_busy_until = (max(self.now, self._vehicle_busy_until)
                                                        + self.vehicle_message_s)
                            heapq.heappush(self._events, (self._vehicle_busy_until, next(self._tick),
                                                          "vehicle-queue", msg))
                        else:
                            self.vehicle.handle(msg, self.now)
                elif dest == "vehicle-queue":
                    self.vehicle.handle(frame, self.now)
                else:
                    name = mav.mavlink_map[frame[7] | frame[8] << 8 | frame[9] << 16].msgname
                    raw = machine.raw_handlers().get(name) if self.raw else None
                    if raw is not None and raw(frame, self.now):
                        self.raw_taken += 1
                    else:
                        machine.handle(self._decode(self._gcs_dec, frame), self.now)
                continue
            self.vehicle.poll(self.now)
            machine.poll(self.now)
        return machine.result()

    def kw(self, **config: Any) -> dict[str, Any]:
        from uavnav.link.machine import TransferConfig

        return {"target_system": VEH_SYS, "target_component": VEH_COMP, "own_system": GCS_SYS,
                "own_component": GCS_COMP, "config": TransferConfig(**config), "link_name": "sim"}


def waypoints(n: int, *, mission_type: int = 0) -> list[MissionItem]:
    """n distinct NAV_WAYPOINT items (seq 0..n-1) near Zurich, with params that survive float32."""
    return [MissionItem(seq=i, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=mav.MAV_CMD_NAV_WAYPOINT,
                        param1=float(i % 5), param2=2.0, x=473977418 + 37 * i, y=85455939 - 53 * i,
                        z=10.0 + 0.5 * i, mission_type=mission_type) for i in range(n)]
