"""The mission protocol's hard cases: wrong sequence, a second GCS, timeouts, retries, cancellation,
atomic replace, partial write, legacy messages."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .gcs import Gcs, home_placeholder, offset, takeoff, wp

C = mavlink


def _items(ap: bool, n: int, north0: float = 0.0) -> list[tuple]:
    out = [home_placeholder()] if ap else []
    out.append(takeoff(15))
    out += [wp(*offset(north0 + 10 * (i + 1), 5), 15) for i in range(n)]
    return out


def _ready(sitl_mock, flavor: str, **kw):
    mock = sitl_mock(flavor=flavor, speedup=20, gps_delay_s=0.3, **kw)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None and gcs.wait_gps_home() is not None
    return mock, gcs


def _first_request(gcs: Gcs, mission_type: int = 0, timeout: float = 2.0):
    return gcs.recv(
        ["MISSION_REQUEST", "MISSION_REQUEST_INT"], timeout, cond=lambda m: m.mission_type == mission_type
    )


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_wrong_sequence(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor)
    items = _items(ap, 3)
    gcs.mav.mission_count_send(1, 1, len(items), 0)
    req = _first_request(gcs)
    assert req.seq == 0
    gcs.send_item(2, items[2])  # not the one asked for
    if ap:  # ArduPilot acks INVALID_SEQUENCE and keeps the transfer open
        assert gcs.recv("MISSION_ACK").type == C.MAV_MISSION_INVALID_SEQUENCE
    else:  # PX4 ignores it and asks again after its retry interval
        again = _first_request(gcs)
        assert again is not None and again.seq == 0
    gcs.send_item(0, items[0])
    for seq in range(1, len(items)):
        req = _first_request(gcs)
        assert req is not None and req.seq == seq
        gcs.send_item(seq, items[seq])
    assert gcs.recv("MISSION_ACK").type == C.MAV_MISSION_ACCEPTED
    gcs.close()


@pytest.mark.parametrize(
    ("flavor", "busy"), [("ardupilot", C.MAV_MISSION_DENIED), ("px4", C.MAV_MISSION_ERROR)]
)
def test_second_gcs_during_upload_is_refused(sitl_mock, flavor, busy):
    mock, a = _ready(sitl_mock, flavor)
    b = Gcs(mock.gcs_url, sysid=254)
    assert b.wait_heartbeat() is not None
    items = _items(flavor == "ardupilot", 2)
    a.mav.mission_count_send(1, 1, len(items), 0)
    assert _first_request(a).seq == 0
    b.mav.mission_count_send(1, 1, 5, 0)
    ack = b.recv("MISSION_ACK")
    assert ack is not None and ack.type == busy and ack.target_system == 254
    if flavor == "ardupilot":  # and no downloads while an upload runs
        b.mav.mission_request_list_send(1, 1, 0)
        assert b.recv("MISSION_ACK").type == C.MAV_MISSION_DENIED
    for seq, it in enumerate(items):  # A is not disturbed
        if seq:
            assert _first_request(a).seq == seq
        a.send_item(seq, it)
    assert a.recv("MISSION_ACK", cond=lambda m: m.target_system == 255).type == C.MAV_MISSION_ACCEPTED
    a.close()
    b.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_vehicle_rerequests_then_times_out_and_keeps_old_mission(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor, upload_timeout_s=1.2, upload_retry_s=0.2)
    old = _items(ap, 2)
    assert gcs.upload(old)[0].type == C.MAV_MISSION_ACCEPTED
    new = _items(ap, 4, north0=200)
    gcs.mav.mission_count_send(1, 1, len(new), 0)
    assert _first_request(gcs).seq == 0
    gcs.send_item(0, new[0])
    assert _first_request(gcs).seq == 1
    gcs.send_item(1, new[1])
    # now go silent: the vehicle asks again for seq 2 (retries), then gives up
    repeats = []
    deadline = time.monotonic() + 2.5
    end = None
    while time.monotonic() < deadline:
        m = gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "STATUSTEXT"], 0.5)
        if m is None:
            continue
        if m.get_type().startswith("MISSION_REQUEST"):
            repeats.append(m.seq)
        elif m.get_type() == "MISSION_ACK" or "timeout" in getattr(m, "text", ""):
            end = m
            break
    assert len(repeats) >= 3 and set(repeats) == {2}
    assert end is not None
    if ap:  # ArduPilot acks OPERATION_CANCELLED; PX4 says "Operation timeout" and goes idle
        assert end.get_type() == "MISSION_ACK" and end.type == C.MAV_MISSION_OPERATION_CANCELLED
    else:
        assert end.get_type() == "STATUSTEXT"
    kept = gcs.download()
    assert len(kept) == len(old) and kept[-1].x == round(old[-1][6] * 1e7)
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_atomic_replace_after_gcs_cancels(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor)
    old = _items(ap, 3)
    assert gcs.upload(old)[0].type == C.MAV_MISSION_ACCEPTED
    new = _items(ap, 6, north0=500)
    gcs.mav.mission_count_send(1, 1, len(new), 0)
    for seq in range(4):  # half of the new plan arrives ...
        assert _first_request(gcs).seq == seq
        gcs.send_item(seq, new[seq])
    assert _first_request(gcs).seq == 4
    gcs.mav.mission_ack_send(1, 1, C.MAV_MISSION_OPERATION_CANCELLED, 0)  # ... then the GCS cancels
    kept = gcs.download()
    assert [(k.command, k.x, k.y) for k in kept[1:]] == [
        (o[1], round(o[6] * 1e7), round(o[7] * 1e7)) for o in old[1:]
    ]
    # and the vehicle is free for the next upload
    assert gcs.upload(new)[0].type == C.MAV_MISSION_ACCEPTED
    assert len(gcs.download()) == len(new)
    gcs.close()


def test_ardupilot_partial_write(sitl_mock):
    _, gcs = _ready(sitl_mock, "ardupilot")
    items = _items(True, 4)
    assert gcs.upload(items)[0].type == C.MAV_MISSION_ACCEPTED
    repl = {3: wp(*offset(-50, -50), 33), 4: wp(*offset(-60, -60), 34)}
    gcs.mav.mission_write_partial_list_send(1, 1, 3, 4, 0)
    for _ in range(2):
        req = _first_request(gcs)
        assert req.get_type() == "MISSION_REQUEST" and req.seq in repl
        gcs.send_item(req.seq, repl[req.seq])
    assert gcs.recv("MISSION_ACK").type == C.MAV_MISSION_ACCEPTED
    got = gcs.download()
    assert len(got) == len(items)
    assert [round(g.z) for g in got[1:]] == [15, 15, 33, 34, 15]
    gcs.mav.mission_write_partial_list_send(1, 1, 4, 2, 0)  # end before start
    assert gcs.recv("MISSION_ACK").type == C.MAV_MISSION_ERROR
    gcs.close()


def test_px4_ignores_partial_write(sitl_mock):
    _, gcs = _ready(sitl_mock, "px4")
    assert gcs.upload(_items(False, 2))[0].type == C.MAV_MISSION_ACCEPTED
    gcs.mav.mission_write_partial_list_send(1, 1, 1, 1, 0)
    assert gcs.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=0.6) is None
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_legacy_float_messages(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor)
    items = _items(ap, 2)
    ack, requests = gcs.upload(items, use_int=False)
    assert ack.type == C.MAV_MISSION_ACCEPTED
    if not ap:  # PX4 follows the GCS: float items -> it asks with MISSION_REQUEST from then on
        ack, requests = gcs.upload(items, use_int=False)
        assert set(requests) == {"MISSION_REQUEST"}
    got = gcs.download(use_int=False)  # MISSION_REQUEST is answered with a float MISSION_ITEM
    assert got is not None and {g.get_type() for g in got} == {"MISSION_ITEM"}
    assert got[-1].x == pytest.approx(items[-1][6], abs=1e-6)
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_download_out_of_range_and_unknown_type(sitl_mock, flavor):
    _, gcs = _ready(sitl_mock, flavor)
    gcs.mav.mission_request_list_send(1, 1, 0)
    count = gcs.recv("MISSION_COUNT").count
    gcs.mav.mission_request_int_send(1, 1, count + 5, 0)
    ack = gcs.recv("MISSION_ACK")
    assert ack.type == (C.MAV_MISSION_INVALID_SEQUENCE if flavor == "ardupilot" else C.MAV_MISSION_ERROR)
    gcs.mav.mission_count_send(1, 1, 2, 7)  # no such plan type
    assert gcs.recv("MISSION_ACK").type == C.MAV_MISSION_UNSUPPORTED
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_download_that_skips_ahead_or_goes_back(sitl_mock, flavor):
    """PX4 serves only the next seq or the last one again and aborts the download otherwise
    (handle_mission_request_both); ArduPilot answers any seq in range."""
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor)
    assert gcs.upload(_items(ap, 5))[0].type == C.MAV_MISSION_ACCEPTED

    def ask(seq: int):
        gcs.mav.mission_request_int_send(1, 1, seq, 0)
        return gcs.recv(["MISSION_ITEM_INT", "MISSION_ACK"], 1.0)

    gcs.mav.mission_request_list_send(1, 1, 0)
    assert gcs.recv("MISSION_COUNT").count == (7 if ap else 6)
    assert ask(0).seq == 0 and ask(1).seq == 1 and ask(1).seq == 1  # next, and the last one again
    got = ask(0)  # two back
    if ap:
        assert got.get_type() == "MISSION_ITEM_INT" and got.seq == 0
        assert ask(4).seq == 4  # ahead
    else:
        assert got.get_type() == "MISSION_ACK" and got.type == C.MAV_MISSION_ERROR
        assert ask(2) is None  # the download is over: later requests are ignored
        gcs.mav.mission_request_list_send(1, 1, 0)  # a new download starts at 0 again
        assert gcs.recv("MISSION_COUNT").count == 6
        assert ask(2).get_type() == "MISSION_ACK"  # skipping ahead aborts too
    gcs.close()
