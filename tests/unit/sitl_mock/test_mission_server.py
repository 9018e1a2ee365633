"""Mission microservice, vehicle side, driven by a pymavlink GCS: upload / download / clear for
mission, fence and rally, both flavours, and the ack codes."""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.mission_server import MissionServer

from .gcs import Gcs, home_placeholder, offset, takeoff, wp

FENCE = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
RALLY = mavlink.MAV_CMD_NAV_RALLY_POINT
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
PLAIN = {REL: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL}


def _mission(ardupilot: bool, n_wp: int = 3) -> list[tuple]:
    items = [home_placeholder()] if ardupilot else []
    items.append(takeoff(20))
    items += [wp(*offset(30 * (i + 1), 10), 20) for i in range(n_wp)]
    return items


def _ready(sitl_mock, flavor: str, **kw):
    mock = sitl_mock(flavor=flavor, speedup=20, gps_delay_s=0.5, **kw)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None
    assert gcs.wait_gps_home() is not None
    return mock, gcs


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_upload_download_roundtrip_keeps_degE7(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _mock, gcs = _ready(sitl_mock, flavor)
    items = _mission(ap)
    ack, requests = gcs.upload(items)
    assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED
    # ArduPilot drives uploads with the legacy MISSION_REQUEST; PX4 asks a fresh link with it too, then
    # with MISSION_REQUEST_INT once the GCS has answered with MISSION_ITEM_INT (as the real PX4 SITL does)
    if ap:
        assert set(requests) == {"MISSION_REQUEST"}
    else:
        assert requests == ["MISSION_REQUEST"] + ["MISSION_REQUEST_INT"] * (len(items) - 1)
    assert len(requests) == len(items)
    got = gcs.download()
    assert got is not None and len(got) == len(items)
    for sent, it in zip(items[1:] if ap else items, got[1:] if ap else got, strict=True):
        assert it.command == sent[1] and it.frame in (sent[0], PLAIN[sent[0]])  # ArduPilot: plain frames
        if sent[1] == mavlink.MAV_CMD_NAV_WAYPOINT:
            assert it.x == round(sent[6] * 1e7) and it.y == round(sent[7] * 1e7)  # no float loss
        assert it.z == pytest.approx(sent[8])
    if ap:  # seq 0 is the vehicle's home, whatever was uploaded there
        assert got[0].x == round(47.397742 * 1e7) and got[0].z == pytest.approx(488.0)
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_fence_and_rally_are_separate_plans(sitl_mock, flavor):
    _mock, gcs = _ready(sitl_mock, flavor)
    fence = [
        (REL, FENCE, 4, 0, 0, 0, *offset(dn, de), 0) for dn, de in ((0, 0), (0, 100), (100, 100), (100, 0))
    ]
    rally = [(REL, RALLY, 0, 0, 0, 0, *offset(50, 50), 30)]
    assert gcs.upload(fence, mission_type=1)[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.upload(rally, mission_type=2)[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert len(gcs.download(mission_type=1)) == 4
    assert len(gcs.download(mission_type=2)) == 1
    ack = gcs.clear(mission_type=1)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 1
    assert gcs.download(mission_type=1) == []
    assert len(gcs.download(mission_type=2)) == 1  # clearing the fence left rally alone
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_clear_all_and_count_zero(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _mock, gcs = _ready(sitl_mock, flavor)
    assert gcs.upload(_mission(ap))[0].type == mavlink.MAV_MISSION_ACCEPTED
    gcs.mav.mission_clear_all_send(1, 1, mavlink.MAV_MISSION_TYPE_ALL)
    assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
    assert len(gcs.download()) == (1 if ap else 0)  # ArduPilot keeps home at 0
    assert gcs.upload(_mission(ap))[0].type == mavlink.MAV_MISSION_ACCEPTED
    ack, _ = gcs.upload([])  # MISSION_COUNT 0 clears too
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert len(gcs.download()) == (1 if ap else 0)
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_no_space_beyond_capacity(sitl_mock, flavor):
    _mock, gcs = _ready(sitl_mock, flavor, capacity=5)
    gcs.mav.mission_count_send(1, 1, 6, 0)
    ack = gcs.recv("MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_NO_SPACE
    gcs.close()


def test_ardupilot_no_space_before_home(sitl_mock):
    mock = sitl_mock(flavor="ardupilot", speedup=1, gps_delay_s=600)
    with Gcs(mock.gcs_url) as gcs:
        assert gcs.wait_heartbeat() is not None
        gcs.mav.mission_count_send(1, 1, 3, 0)
        ack = gcs.recv("MISSION_ACK")
        assert ack.type == mavlink.MAV_MISSION_NO_SPACE
        text = gcs.recv("STATUSTEXT", cond=lambda m: "items are supported" in m.text)
        assert text is not None and text.text.startswith("Only 0 items")


MIS = mavlink.MAV_FRAME_MISSION
# (item, answer) per flavour, in the order each firmware checks: ArduPilot checks NaN params first, then
# the command, then a location's lat/lon/alt and frame; PX4 the frame class, then the command, and
# never the position.
BAD_ITEMS = {
    "ardupilot": [
        ((REL, mavlink.MAV_CMD_DO_WINCH + 1, 0, 0, 0, 0, 47.4, 8.5, 20), mavlink.MAV_MISSION_UNSUPPORTED),
        (
            (mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 47.4, 8.5, 20),
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (
            (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 95.0, 8.5, 20),
            mavlink.MAV_MISSION_INVALID_PARAM5_X,
        ),
        (
            (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 47.4, 200.0, 20),
            mavlink.MAV_MISSION_INVALID_PARAM6_Y,
        ),
        (
            (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 47.4, 8.5, math.nan),
            mavlink.MAV_MISSION_INVALID_PARAM7,
        ),
        # sanity_check_params: NaN only where "unset" means something (param4 yaw of a waypoint)
        (
            (REL, mavlink.MAV_CMD_NAV_WAYPOINT, math.nan, 0, 0, 0, 47.4, 8.5, 20),
            mavlink.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            (MIS, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 5, -1, math.nan, 0, 0, 0),
            mavlink.MAV_MISSION_INVALID_PARAM4,
        ),
        ((MIS, mavlink.MAV_CMD_DO_JUMP, 0, 1, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_ERROR),  # jump to home
    ],
    "px4": [
        (
            (mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 47.4, 8.5, 20),
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        ((REL, mavlink.MAV_CMD_DO_WINCH, 0, 0, 0, 0, 47.4, 8.5, 20), mavlink.MAV_MISSION_UNSUPPORTED),
        ((MIS, mavlink.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED),
        # an item without a position must come in frame MISSION
        ((REL, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED),
        ((REL, mavlink.MAV_CMD_DO_SET_ROI, 1, 0, 0, 0, 47.4, 8.5, 20), mavlink.MAV_MISSION_INVALID_PARAM1),
        ((REL, FENCE, 4, 0, 0, 0, 47.4, 8.5, 0), mavlink.MAV_MISSION_ERROR),  # a fence item in the mission
    ],
}


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_bad_items_are_refused_and_previous_mission_kept(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _mock, gcs = _ready(sitl_mock, flavor)
    good = _mission(ap)
    assert gcs.upload(good)[0].type == mavlink.MAV_MISSION_ACCEPTED
    for item, code in BAD_ITEMS[flavor]:
        bad = _mission(ap, n_wp=5)
        bad[3] = item
        ack, _ = gcs.upload(bad)
        assert ack is not None and (item, ack.type) == (item, code)
        kept = gcs.download()
        assert len(kept) == len(good)  # atomic: not a mix of the two
        assert [k.x for k in kept[1:]] == [round(g[6] * 1e7) if g[1] == 16 else 0 for g in good[1:]]
    gcs.close()


def _ext_payload(m, fmt: str) -> tuple:
    """Decode a message's wire payload with the current common.xml layout (extensions included;
    MAVLink 2 trims trailing zero bytes, so pad first). Independent of the mock's own classes."""
    payload = bytes(m.get_msgbuf()[10:-2])
    size = struct.calcsize(fmt)
    return struct.unpack(fmt, payload.ljust(size, b"\0")[:size])


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_plan_ids_on_ack_count_and_current(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    _, gcs = _ready(sitl_mock, flavor)
    ack, _ = gcs.upload(_mission(ap))
    opaque = _ext_payload(ack, "<BBBBI")[4]
    assert opaque != 0
    gcs.mav.mission_request_list_send(1, 1, 0)
    count = gcs.recv("MISSION_COUNT")
    assert _ext_payload(count, "<HBBBI")[4] == opaque  # the GCS can skip re-downloading this plan
    cur = gcs.recv("MISSION_CURRENT")
    mission_id, fence_id, rally_id = _ext_payload(cur, "<HHBBIII")[4:]
    assert mission_id == opaque and fence_id == 0 and rally_id == 0
    # the count was all we wanted: end the download (PX4 answers MISSION_COUNT with ERROR, "Busy", while
    # a download is open)
    gcs.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)
    ack2, _ = gcs.upload(_mission(ap, n_wp=4))  # a different plan -> a different id
    assert _ext_payload(ack2, "<BBBBI")[4] not in (0, opaque)
    gcs.close()


def test_each_flavour_reads_back_what_its_firmware_stores(sitl_mock):
    items_ap = [
        home_placeholder(),
        takeoff(12.3456),
        wp(*offset(40, 0), 20.129, hold_s=2.7, radius_m=3.0),
        (MIS, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 5, -1, 0, 0, 0, 0),
        (REL, mavlink.MAV_CMD_NAV_LOITER_TIME, 10.9, 0, 0, 0, *offset(50, 0), 20),
        (REL, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, *offset(60, 0), 0),
        (MIS, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0),
    ]
    _, gcs = _ready(sitl_mock, "ardupilot")
    assert gcs.upload(items_ap)[0].type == mavlink.MAV_MISSION_ACCEPTED
    got = gcs.download()
    assert got[1].z == pytest.approx(12.34, abs=1e-5)  # whole centimetres, truncated
    assert (got[2].param1, got[2].param2) == (2.0, 0.0) and got[2].z == pytest.approx(20.12, abs=1e-5)
    assert got[2].x == round(offset(40, 0)[0] * 1e7)  # positions stay exact degE7
    assert got[3].frame == mavlink.MAV_FRAME_GLOBAL and (got[3].param1, got[3].param2, got[3].param3) == (
        1.0,
        5.0,
        -1.0,
    )
    assert (got[4].param1, got[4].param3) == (10.0, 1.0)  # whole seconds; the direction bit reads +1
    assert got[5].param4 == 1.0  # NaN yaw: only a direction bit is stored
    assert got[6].frame == mavlink.MAV_FRAME_GLOBAL  # RTL frame -> 0
    assert {g.autocontinue for g in got} == {1}
    gcs.close()
    _, gcs = _ready(sitl_mock, "px4")
    px4 = [takeoff(12.3456), *items_ap[2:]]
    px4[0] = (REL, mavlink.MAV_CMD_NAV_TAKEOFF, 15, 0, 0, 2.0, *px4[0][6:])
    assert gcs.upload(px4)[0].type == mavlink.MAV_MISSION_ACCEPTED
    got = gcs.download()
    assert got[0].param1 == 0.0  # a takeoff's pitch is not stored
    assert got[0].param4 == 1.9999998807907104  # yaw through float32 radians
    assert got[1].param1 == pytest.approx(2.7) and got[1].param2 == 3.0 and got[1].frame == REL
    assert math.isnan(got[1].param4) and math.isnan(got[4].param4)
    assert (got[3].param1, got[3].param3) == (pytest.approx(10.9), 0.0)
    assert got[2].frame == got[5].frame == MIS
    gcs.close()


def test_px4_answers_a_count_with_error_while_a_download_is_open_until_it_times_out(sitl_mock):
    # the real PX4 SITL: "WPM: IGN MISSION_COUNT: Busy" and MISSION_ACK ERROR to each MISSION_COUNT while
    # a download whose final ACK never came is open, then "Operation timeout" and uploads as usual
    _, gcs = _ready(sitl_mock, "px4")
    gcs.upload(_mission(False))
    gcs.mav.mission_request_list_send(1, 1, 0)
    gcs.recv("MISSION_COUNT")
    gcs.mav.mission_count_send(1, 1, 3, 0)
    assert gcs.recv("MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    time.sleep(MissionServer.PX4_SENDLIST_TIMEOUT_S + 0.3)
    gcs.mav.mission_count_send(1, 1, 3, 0)
    assert gcs.recv("MISSION_REQUEST_INT").seq == 0
    gcs.close()
