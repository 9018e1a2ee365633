"""Garbage, truncated and bad-CRC frames, random valid-but-nonsensical messages, and MAVLink 2 signing:
the mock keeps its heartbeat, stays correct, and ignores what it must ignore."""

from __future__ import annotations

import random
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .gcs import GCS_COMPID, GCS_SYSID, Gcs, home_placeholder, offset, takeoff, wp

C = mavlink
SKIP_IN_FUZZ = {"BAD_DATA", "UNKNOWN"}


def _random_message(rng: random.Random):
    """A random message of a random type with random field values (NaNs, extremes, junk text)."""
    cls = rng.choice([c for c in mavlink.mavlink_map.values() if c.msgname not in SKIP_IN_FUZZ])
    args = []
    for name, ftype, alen in zip(cls.fieldnames, cls.fieldtypes, _array_lengths(cls), strict=True):
        args.append(_random_value(rng, ftype, alen, name))
    return cls(*args)


def _array_lengths(cls) -> list[int]:
    order = {n: i for i, n in enumerate(cls.ordered_fieldnames)}
    return [cls.array_lengths[order[n]] for n in cls.fieldnames]


def _random_value(rng: random.Random, ftype: str, alen: int, name: str):
    def one():
        if ftype == "float" or ftype == "double":
            return rng.choice([0.0, -1.0, 1e9, -1e9, float("nan"), float("inf"), rng.uniform(-1e4, 1e4)])
        if ftype == "char":
            return bytes(rng.randrange(32, 127) for _ in range(max(alen, 1)))
        bits = int("".join(ch for ch in ftype if ch.isdigit()) or 8)
        if ftype.startswith("u"):
            return rng.randrange(0, 2**bits)
        return rng.randrange(-(2 ** (bits - 1)), 2 ** (bits - 1))

    if name in ("target_system",):
        return rng.choice([0, 1, 1, 7])
    if ftype == "char":
        return one()
    if alen:
        return [one() for _ in range(alen)]
    return one()


def _good_mission(ap: bool) -> list[tuple]:
    return ([home_placeholder()] if ap else []) + [takeoff(10), wp(*offset(30, 0), 10)]


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_fuzz_then_still_heartbeats_and_accepts_a_mission(sitl_mock, flavor):
    mock = sitl_mock(flavor=flavor, speedup=10, gps_delay_s=0.2, upload_timeout_s=0.5)
    port = int(mock.url.rsplit(":", 1)[1])
    rng = random.Random(1234)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None
    sent = {"garbage": 0, "truncated": 0, "bad_crc": 0, "random": 0}
    heartbeats = 0
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        kind = rng.choice(list(sent))
        if kind == "garbage":
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            if rng.random() < 0.3:
                data = b"\xfd" + data  # looks like a frame start
        else:
            msg = _random_message(rng)
            try:
                data = bytearray(msg.pack(mav))
            except Exception:  # a random value that does not fit its wire type: try another
                continue
            if kind == "truncated":
                data = data[: rng.randrange(1, len(data))]
            elif kind == "bad_crc":
                data[-1] ^= 0xFF
        sock.sendto(bytes(data), ("127.0.0.1", port))
        sent[kind] += 1
        if sent[kind] % 50 == 0:
            heartbeats += gcs.recv("HEARTBEAT", timeout=0.02) is not None
    assert min(sent.values()) > 100
    time.sleep(0.6)  # let any upload a random MISSION_COUNT opened time out
    gcs.drain(0.2)
    assert gcs.wait_heartbeat(timeout=3) is not None and mock.alive()
    ap = flavor == "ardupilot"
    # random messages may have changed modes or parameters; the vehicle still takes a mission
    ack, _ = gcs.upload(_good_mission(ap))
    assert ack is not None and ack.type == C.MAV_MISSION_ACCEPTED
    assert len(gcs.download()) == len(_good_mission(ap))
    gcs.close()
    sock.close()
    assert mock.stop() == 0
    assert mock.stats["errors"] == 0  # no handler raised on any input
    assert sum(link["bad_frames"] for link in mock.stats["links"]) > 100


KEY_HEX = "42" * 32


def _signed_gcs(url: str, key: bytes | None, sysid: int) -> Gcs:
    gcs = Gcs(url, sysid=sysid)
    # pymavlink replaces its codec when it first hears MAVLink 2, dropping any signing setup: hear first
    assert gcs.wait_heartbeat() is not None
    if key is not None:
        # hear the vehicle even when our key is wrong; only our outgoing signature matters here
        gcs.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True)
    return gcs


def test_signing_ignores_unsigned_and_wrongly_signed_writes(sitl_mock):
    mock = sitl_mock(flavor="px4", speedup=20, gps_delay_s=0.2, signing_key=KEY_HEX)
    unsigned = _signed_gcs(mock.gcs_url, None, 200)
    wrong = _signed_gcs(mock.gcs_url, bytes.fromhex("17" * 32), 201)
    right = _signed_gcs(mock.gcs_url, bytes.fromhex(KEY_HEX), 202)
    for g in (unsigned, wrong, right):
        hb = g.wait_heartbeat()
        assert hb is not None  # everyone hears the vehicle
    right.wait_heartbeat()
    assert right.recv("HEARTBEAT").get_signed()  # pymavlink verified our signature with the key
    for g in (unsigned, wrong):
        assert g.command(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout=0.5) is None
        g.mav.mission_count_send(1, 1, 2, 0)
        assert g.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], timeout=0.4) is None
        g.mav.mission_request_list_send(1, 1, 0)  # reads too: PX4 takes only RADIO_STATUS & co. unsigned
        assert g.recv("MISSION_COUNT", timeout=0.4) is None
    ack = right.command(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == C.MAV_RESULT_ACCEPTED
    assert right.wait_gps_home() is not None
    assert right.upload(_good_mission(False))[0].type == C.MAV_MISSION_ACCEPTED
    for g in (unsigned, wrong, right):
        g.close()
