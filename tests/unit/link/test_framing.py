"""The hot-path framing (uavnav/link/framing.py) agrees byte for byte and field for field with
pymavlink, cuts frames out of any split of a stream, and leaves signed / foreign frames to pymavlink."""

from __future__ import annotations

import math
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from uavnav.link.framing import FAST_MESSAGES, FrameReader, encode, fast_decode, fast_encodable


class _Sink:
    def write(self, b: bytes) -> None:
        pass


def _sample(cls, rng: random.Random):
    """An instance of ``cls`` with random values in each field's range (zeros at the end sometimes, so
    MAVLink 2's trailing-zero truncation is exercised)."""
    args = []
    for ftype in cls.fieldtypes:
        if ftype in ("float", "double"):
            v = rng.choice([0.0, 1.5, -3.25, float("nan"), rng.uniform(-1e6, 1e6)])
        else:
            bits = int("".join(c for c in ftype if c.isdigit()) or 8)
            signed = not ftype.startswith("uint") and ftype != "char"
            lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
            v = rng.choice([0, lo, hi, rng.randint(lo, hi)])
        args.append(v)
    return cls(*args)


def _fields(msg):
    out = []
    for f in msg.fieldnames:
        v = getattr(msg, f)
        out.append("nan" if isinstance(v, float) and math.isnan(v) else v)
    return out


@pytest.mark.parametrize("cls", FAST_MESSAGES, ids=lambda c: c.msgname)
def test_encode_and_decode_agree_with_pymavlink(cls) -> None:
    rng = random.Random(cls.id)
    for k in range(40):
        msg = _sample(cls, rng)
        enc = mav.MAVLink(_Sink(), srcSystem=7, srcComponent=1)
        enc.seq = k
        ref_frame = bytes(msg.pack(enc))
        assert fast_encodable(msg)
        assert encode(msg, k, 7, 1) == ref_frame
        ref = mav.MAVLink(_Sink(), 255, 190).parse_buffer(ref_frame)[0]
        got = fast_decode(ref_frame)
        assert got is not None and got.get_type() == ref.get_type()
        assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (7, 1, k)
        assert _fields(got) == _fields(ref)
        assert bytes(got.get_msgbuf()) == ref_frame
        assert vars(got.get_header()) == vars(ref.get_header())
        assert str(got) == str(ref) and got.to_dict().keys() == ref.to_dict().keys()


def test_fast_decode_leaves_everything_else_to_pymavlink() -> None:
    enc = mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    frame = bytearray(mav.MAVLink_mission_request_int_message(255, 190, 3, 0).pack(enc))
    bad = bytearray(frame)
    bad[-1] ^= 0xFF  # CRC
    two = bytes(frame) * 2
    other = bytes(mav.MAVLink_statustext_message(6, b"hello").pack(enc))
    signer = mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    signer.signing.secret_key, signer.signing.sign_outgoing = b"k" * 32, True
    signed = bytes(mav.MAVLink_mission_request_int_message(255, 190, 3, 0).pack(signer))
    assert [fast_decode(bytes(f)) for f in (bad, two, other, b"", b"\xfd")] == [None] * 5
    # a signed frame decodes (its signature is the caller's to check first: signing.SignatureVerifier)
    got = fast_decode(signed)
    assert got is not None and got.seq == 3 and got.get_signed() and got.get_header().incompat_flags == 1
    assert not fast_encodable(mav.MAVLink_statustext_message(6, b"x"))


def _stream(enc) -> tuple[bytes, list[tuple[str, int]]]:
    """Frames of fast and pymavlink-only types with garbage between some of them."""
    parts, expect = [], []
    for seq in range(30):
        if seq % 7 == 3:
            m = mav.MAVLink_statustext_message(6, f"text {seq}".encode())
        elif seq % 5 == 0:
            m = mav.MAVLink_mission_item_int_message(255, 190, seq, 6, 16, 0, 1, 1.0, 2.0, 3.0, 4.0,
                                                      473977420, 85455940, 20.0, 0)
        else:
            m = mav.MAVLink_mission_request_int_message(255, 190, seq, 0)
        if seq % 4 == 2:
            parts.append(b"\x00\x13\xfd\x02")  # noise, with a stray magic byte in it
        parts.append(bytes(m.pack(enc)))
        expect.append((m.get_type(), seq))
    return b"".join(parts), expect


def _key(msg):
    if msg.get_type() == "STATUSTEXT":
        return ("STATUSTEXT", int(msg.text.split()[1]))
    return (msg.get_type(), msg.seq)


@pytest.mark.parametrize("chunk", [1, 3, 17, 64, 100000])
def test_reader_cuts_frames_from_any_split_of_a_stream(chunk: int) -> None:
    data, expect = _stream(mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1))
    reader = FrameReader(mav.MAVLink(_Sink(), 255, 190))
    got = []
    for i in range(0, len(data), chunk):
        got += reader.feed(data[i:i + chunk])
    assert [_key(m) for m in got] == expect
    assert reader.skipped_bytes > 0  # the noise


@pytest.mark.parametrize("chunk", [1, 17, 100000])
def test_reader_decodes_only_the_wanted_ids_and_stays_in_sync(chunk: int) -> None:
    data, expect = _stream(mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1))
    reader = FrameReader(mav.MAVLink(_Sink(), 255, 190))
    reader.wanted = frozenset({mav.MAVLINK_MSG_ID_MISSION_ITEM_INT, mav.MAVLINK_MSG_ID_STATUSTEXT})
    got = []
    for i in range(0, len(data), chunk):
        got += reader.feed(data[i:i + chunk])
    assert [_key(m) for m in got] == [k for k in expect if k[0] != "MISSION_REQUEST_INT"]
    assert reader.unwanted_frames == sum(k[0] == "MISSION_REQUEST_INT" for k in expect)


def test_reader_with_signing_checks_every_frame_through_pymavlink() -> None:
    key = b"s" * 32
    signer = mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    signer.signing.secret_key, signer.signing.sign_outgoing = key, True
    signer.signing.timestamp = 1
    good = bytes(mav.MAVLink_mission_request_int_message(255, 190, 5, 0).pack(signer))
    unsigned = bytes(mav.MAVLink_mission_request_int_message(255, 190, 6, 0).pack(
        mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)))
    rx = mav.MAVLink(_Sink(), 255, 190)
    rx.signing.secret_key = key
    reader = FrameReader(rx, fast=False)
    got = reader.feed(good + unsigned)
    assert [m.seq for m in got] == [5]  # the unsigned one is refused by pymavlink's signing check


def test_reader_on_datagrams_drops_noise_at_once() -> None:
    enc = mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    frame = bytes(mav.MAVLink_mission_ack_message(255, 190, 0, 0).pack(enc))
    reader = FrameReader(mav.MAVLink(_Sink(), 255, 190))
    assert reader.feed(b"\xfd\xff\x00", datagram=True) == []  # claims 267 bytes: noise in a datagram
    assert [m.get_type() for m in reader.feed(frame, datagram=True)] == ["MISSION_ACK"]
