"""MAVLink 2 framing for the mission transfer's hot path: frames cut from a byte stream, and the
transfer's own messages decoded and encoded without pymavlink's generic parser.

Why: every item of an upload or download is one message in and one out, and pymavlink's generic
``parse_buffer`` / ``pack`` cost ~200 / ~60 µs of Python each on a loaded machine — several times the
vehicle's whole round trip on loopback (docs/link.md). The messages here have only numeric fields and
no arrays, so one ``struct`` call each way does; the CRC (with the message's CRC_EXTRA) is checked and
made by fastcrc, as pymavlink does. Everything else — signed frames, MAVLink 1, other messages — goes
to pymavlink unchanged, so signing, dialect coverage and error handling stay pymavlink's.
"""

from __future__ import annotations

import operator
import struct
from typing import Any

from fastcrc import crc16
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_crc = crc16.mcrf4xx
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sysid, compid, msgid (24 bit)
_V2, _V1 = 0xFD, 0xFE
_SIGNED = 0x01
SIGNATURE_LEN = 13

FAST_MESSAGES = tuple(
    getattr(mavlink2, f"MAVLink_{name}_message") for name in (
        "mission_request_int", "mission_request", "mission_item_int", "mission_item", "mission_ack",
        "mission_count", "mission_current", "mission_request_list", "mission_clear_all", "heartbeat",
        "command_ack", "command_long"))
_BY_ID: dict[int, Any] = {cls.id: cls for cls in FAST_MESSAGES}
for _cls in FAST_MESSAGES:  # the shortcut below is only right for flat numeric messages
    assert sum(_cls.lengths) == len(_cls.lengths) and "char" not in _cls.fieldtypes, _cls.msgname


def frame_length(buf: bytes | bytearray, start: int = 0) -> int | None:
    """Length of the frame starting at ``buf[start]`` (a magic byte), or None if its header is not all
    there yet."""
    n = len(buf) - start
    if buf[start] == _V2:
        if n < 3:
            return None
        return 12 + buf[start + 1] + (SIGNATURE_LEN if buf[start + 2] & _SIGNED else 0)
    if n < 2:
        return None
    return 8 + buf[start + 1]


def crc_ok(frame: bytes | bytearray) -> bool:
    """Whether a MAVLink 1 or 2 frame (signed or not) has a known message id and the right CRC."""
    if frame[0] == _V2:
        msg_id, end = frame[7] | frame[8] << 8 | frame[9] << 16, 10 + frame[1]
    else:
        msg_id, end = frame[5], 6 + frame[1]
    cls = mavlink2.mavlink_map.get(msg_id)
    if cls is None or len(frame) < end + 2:
        return False
    return _crc(bytes(frame[1:end]) + bytes((cls.crc_extra,))) == frame[end] | frame[end + 1] << 8


def fast_decode(frame: bytes) -> Any | None:
    """The pymavlink message for one complete MAVLink 2 frame of a FAST_MESSAGES type with a valid CRC;
    None for anything else (the caller then uses pymavlink). A signed frame's signature is not looked at
    here: the caller checks it first (signing.SignatureVerifier)."""
    n = len(frame)
    if n < 12 or frame[0] != _V2 or frame[2] & ~_SIGNED:
        return None
    signed = frame[2] & _SIGNED
    if n != 12 + frame[1] + (SIGNATURE_LEN if signed else 0):
        return None
    msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    spec = _DECODE.get(msg_id)
    if spec is None:
        return None
    cls, unpacker, size, names, extra = spec
    plen = frame[1]
    crc = frame[10 + plen] | frame[11 + plen] << 8
    if _crc(frame[1:10 + plen] + extra) != crc:
        return None
    payload = frame[10:10 + plen]
    header = _new_header()
    header.__dict__.update(msgId=msg_id, incompat_flags=signed, compat_flags=frame[3], mlen=plen,
                           seq=frame[4], srcSystem=frame[5], srcComponent=frame[6])
    # what the message class's __init__ would set, without its chain of calls (the hot path's largest cost)
    msg = cls.__new__(cls)
    msg.__dict__.update(_header=header, _payload=payload, _msgbuf=bytearray(frame), _crc=crc,
                        _fieldnames=cls.fieldnames, _type=cls.msgname, _signed=bool(signed),
                        _link_id=frame[-13] if signed else None,
                        _instances=None, _instance_field=cls.instance_field,
                        _instance_offset=cls.instance_offset)
    msg.__dict__.update(zip(names, unpacker.unpack(payload.ljust(size, b"\0")[:size]), strict=True))
    return msg


# MISSION_REQUEST_INT and the legacy MISSION_REQUEST (ArduPilot's) have the same fields in the same order
_REQUEST_FIELDS = struct.Struct("<HBBB")  # seq, target_system, target_component, mission_type (wire order)
_REQUESTS = (mavlink2.MAVLink_mission_request_int_message, mavlink2.MAVLink_mission_request_message)
_REQUEST_IDS = frozenset(cls.id.to_bytes(3, "little") for cls in _REQUESTS)
assert all(cls.ordered_fieldnames[:4] == ["seq", "target_system", "target_component", "mission_type"]
           for cls in _REQUESTS)


def mission_request_fields(frame: bytes) -> tuple[int, int, int, int, int, int] | None:
    """``(src_system, src_component, seq, target_system, target_component, mission_type)`` of an
    unsigned MAVLink 2 MISSION_REQUEST_INT or MISSION_REQUEST frame whose CRC :class:`FrameReader` has
    checked; None for any other frame. An upload's hot path: one ``struct`` call instead of a message
    object."""
    if len(frame) < 12 or frame[0] != _V2 or frame[2] or frame[7:10] not in _REQUEST_IDS:
        return None
    payload = frame[10:10 + frame[1]]
    if len(payload) < _REQUEST_FIELDS.size:  # (MAVLink 2 cuts trailing zero bytes)
        payload = payload.ljust(_REQUEST_FIELDS.size, b"\0")
    seq, tsys, tcomp, mtype = _REQUEST_FIELDS.unpack_from(payload)
    return frame[5], frame[6], seq, tsys, tcomp, mtype


class RawFrame:
    """A frame :meth:`FrameReader.feed` hands on undecoded, to the handler registered for its message id
    (``FrameReader.raw``); the handler returns False to have it decoded and dispatched as usual."""

    __slots__ = ("frame", "handler")

    def __init__(self, frame: bytes, handler: Any) -> None:
        self.frame = frame
        self.handler = handler


def _new_header() -> Any:
    return mavlink2.MAVLink_header.__new__(mavlink2.MAVLink_header)


# msg id -> (class, its struct, payload size, field names in wire order, CRC_EXTRA as a byte)
_DECODE: dict[int, tuple[Any, Any, int, tuple[str, ...], bytes]] = {
    cls.id: (cls, cls.unpacker, cls.unpacker.size, tuple(cls.ordered_fieldnames), bytes((cls.crc_extra,)))
    for cls in FAST_MESSAGES}


# class -> the getter of its fields in wire order (one C call instead of a getattr per field)
_FIELDS: dict[type, Any] = {cls: operator.attrgetter(*cls.ordered_fieldnames) for cls in FAST_MESSAGES}


def fast_encodable(msg: Any) -> bool:
    """True for a FAST_MESSAGES type, from this dialect or another with the same definition (e.g.
    ``common``, which uavnav.mission.items builds its messages from)."""
    cls = type(msg)
    ref = _BY_ID.get(getattr(cls, "id", -1))
    return ref is not None and (cls is ref or (cls.crc_extra == ref.crc_extra
                                                and cls.ordered_fieldnames == ref.ordered_fieldnames))


def encode(msg: Any, seq: int, src_system: int, src_component: int) -> bytes:
    """The unsigned MAVLink 2 frame pymavlink's ``pack`` makes for ``msg`` (a FAST_MESSAGES type):
    payload in wire order, trailing zero bytes cut (MAVLink 2), CRC with CRC_EXTRA."""
    cls = type(msg)
    fields = _FIELDS.get(cls)
    if fields is None:  # (another dialect's class of the same message: fast_encodable checked it)
        fields = _FIELDS[cls] = operator.attrgetter(*cls.ordered_fieldnames)
    payload = cls.unpacker.pack(*fields(msg))
    payload = payload.rstrip(b"\0") or b"\0"
    body = _HEADER.pack(_V2, len(payload), 0, 0, seq, src_system, src_component, cls.id & 0xFFFF,
                        cls.id >> 16) + payload
    return body + struct.pack("<H", _crc(body[1:] + bytes((cls.crc_extra,))))


class FrameReader:
    """Cuts MAVLink frames out of received bytes (TCP: a stream; UDP: datagrams) and decodes them: the
    FAST_MESSAGES here, everything else with ``mav`` (pymavlink: the whole dialect).

    With a ``verifier`` (signing on), a signed frame is decoded only once its signature and timestamp
    pass (signing.SignatureVerifier, not pymavlink's check), an unsigned one only if the verifier lets
    its id through; everything is then decoded by a key-less pymavlink parser, so pymavlink's own
    signature check (which stores a timestamp before verifying it) never runs.

    Bytes before a magic byte, and a candidate frame whose CRC is wrong or whose message id the dialect
    does not know, are skipped one byte at a time (re-synchronising as pymavlink's robust parser does).
    """

    def __init__(self, mav: Any, *, fast: bool = True, verifier: Any = None) -> None:
        self.mav = mav
        self.fast = fast
        self.verifier = verifier
        self._plain = mavlink2.MAVLink(None)  # decodes verified frames without a key (no second check)
        self._plain.robust_parsing = True
        self._buf = bytearray()
        self.skipped_bytes = 0
        self.refused_frames = 0  # well-formed frames pymavlink refused (signature)
        # message ids someone subscribed to (None: all). Unsigned frames of other ids are CRC-checked
        # and dropped undecoded: the real PX4 streams ~1,600 telemetry messages/s at speedup 10, and
        # pymavlink's ~200 µs decode of each one nobody reads kept the receive thread behind the socket
        self.wanted: frozenset[int] | None = None
        self.unwanted_frames = 0
        # message id -> handler of the raw frame (unsigned MAVLink 2, CRC checked): returned as a RawFrame
        # instead of a message, in order with the others (MavConnection.subscribe's ``raw``)
        self.raw: dict[int, Any] = {}

    def feed(self, data: bytes, *, datagram: bool = False) -> list[Any]:
        """The messages completed by ``data``. ``datagram``: ``data`` is one UDP datagram, which holds
        whole frames only, so a frame that does not fit is noise, not a frame still arriving."""
        buf = self._buf
        buf += data
        out: list[Any] = []
        i = 0
        n = len(buf)
        while i < n:
            b = buf[i]
            if b != _V2 and b != _V1:
                j = _next_magic(buf, i + 1)
                self.skipped_bytes += j - i
                i = j
                continue
            length = frame_length(buf, i)
            if length is None or i + length > n:
                if not datagram:
                    break  # wait for the rest
                self.skipped_bytes += 1
                i += 1
                continue
            frame = bytes(buf[i:i + length])
            v2 = frame[0] == _V2
            msg_id = frame[7] | frame[8] << 8 | frame[9] << 16 if v2 else frame[5]
            wanted = self.wanted
            verifier = self.verifier
            if (wanted is not None and msg_id not in wanted) or verifier is not None:
                # unwanted, or signing on: the CRC first (it says whether this is a frame at all)
                if not crc_ok(frame):
                    self.skipped_bytes += 1
                    i += 1
                    continue
                i += length
                if wanted is not None and msg_id not in wanted:
                    self.unwanted_frames += 1
                    continue
                signed = v2 and frame[2] & _SIGNED
                if not (verifier.check(frame) if signed else verifier.allow_unsigned(msg_id)):
                    self.refused_frames += 1
                    continue
                msg = fast_decode(frame) if self.fast else None
                if msg is None:
                    for m in self._plain.parse_buffer(frame) or []:
                        if m.get_type() != "BAD_DATA":
                            if signed:  # verified above; the key-less pymavlink parser says not
                                m._signed, m._link_id = True, frame[-13]
                            out.append(m)
                else:
                    out.append(msg)
                continue
            raw = self.raw.get(msg_id) if v2 and not frame[2] & _SIGNED else None
            if raw is not None and crc_ok(frame):
                out.append(RawFrame(frame, raw))
                i += length
                continue
            msg = fast_decode(frame) if self.fast else None
            if msg is not None:
                out.append(msg)
            elif crc_ok(frame):
                try:
                    out.extend(m for m in self.mav.parse_buffer(frame) or [] if m.get_type() != "BAD_DATA")
                except mavlink2.MAVError:  # e.g. a frame signed with another key
                    self.refused_frames += 1
            else:  # no frame after all (or one of a message we cannot check): look further on
                self.skipped_bytes += 1
                i += 1
                continue
            i += length
        del buf[:n if datagram else i]
        return out


    def decode(self, frame: bytes) -> Any | None:
        """The message in one whole frame whose CRC is checked (a RawFrame its handler declined)."""
        msg = fast_decode(frame) if self.fast else None
        if msg is not None:
            return msg
        try:
            return next((m for m in self.mav.parse_buffer(frame) or [] if m.get_type() != "BAD_DATA"), None)
        except mavlink2.MAVError:
            return None


def _next_magic(buf: bytearray, start: int) -> int:
    a, b = buf.find(_V2, start), buf.find(_V1, start)
    found = [x for x in (a, b) if x >= 0]
    return min(found) if found else len(buf)
