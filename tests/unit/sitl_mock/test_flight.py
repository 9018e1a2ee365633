"""Flying a whole mission in AUTO: takeoff, waypoints with hold, speed change, loiter time, DO_JUMP,
RTL - every item reported reached, in order, and the flight record agrees with the telemetry."""

from __future__ import annotations

import json
import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .gcs import LAT0, LON0, Gcs, home_placeholder, offset, takeoff, wp

C = mavlink
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _plan(ap: bool) -> tuple[list[tuple], list[int]]:
    base = 1 if ap else 0
    items = [home_placeholder()] if ap else []
    items += [
        takeoff(20),  # base
        wp(*offset(120, 0), 20, hold_s=3),  # base+1
        (C.MAV_FRAME_MISSION, C.MAV_CMD_DO_CHANGE_SPEED, 1, 4, -1, 0, 0, 0, 0),  # base+2
        wp(*offset(120, 120), 30),  # base+3
        (REL, C.MAV_CMD_NAV_LOITER_TIME, 4, 0, 0, 0, *offset(0, 120), 25),  # base+4
        (C.MAV_FRAME_MISSION, C.MAV_CMD_DO_JUMP, base + 1, 1, 0, 0, 0, 0, 0),  # base+5: once more
        # frame MISSION: PX4 refuses a positionless RTL in a global frame (UNSUPPORTED_FRAME)
        (C.MAV_FRAME_MISSION, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0),  # base+6
    ]
    loop = [base + 1, base + 2, base + 3, base + 4]
    return items, [base, *loop, *loop, base + 6]


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_mission_flies_to_its_end(sitl_mock, tmp_path, flavor):
    ap = flavor == "ardupilot"
    record = tmp_path / "flight.jsonl"
    mock = sitl_mock(flavor=flavor, speedup=200, gps_delay_s=0.5, record=record)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None and gcs.wait_gps_home() is not None
    items, expected = _plan(ap)
    assert gcs.upload(items)[0].type == C.MAV_MISSION_ACCEPTED
    if ap:  # ArduCopter: GUIDED, arm, then MISSION_START switches to AUTO
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
    assert gcs.command(C.MAV_CMD_MISSION_START).result == C.MAV_RESULT_ACCEPTED  # PX4 arms itself
    reached: list[int] = []
    max_speed = 0.0
    deadline = time.monotonic() + 20
    final = None
    while time.monotonic() < deadline:
        m = gcs.recv(["MISSION_ITEM_REACHED", "MISSION_CURRENT", "VFR_HUD"], timeout=2)
        if m is None:
            continue
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif m.get_type() == "VFR_HUD":
            max_speed = max(max_speed, m.groundspeed)
        elif m.mission_state == 5:  # MISSION_STATE_COMPLETE
            final = m
            break
    assert reached == expected
    assert final is not None and final.total == (len(items) - 1 if ap else len(items))
    assert max_speed <= (10.0 if ap else 5.0) + 0.05  # WPNAV_SPEED / MPC_XY_CRUISE
    hb = gcs.recv("HEARTBEAT", cond=lambda m: not m.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None  # landed at home and disarmed
    gcs.close()
    mock.stop()

    lines = [json.loads(x) for x in record.read_text().splitlines()]
    states = [x for x in lines if "event" not in x]
    events = [x for x in lines if x.get("event") == "item_reached"]
    assert [e["seq"] for e in events] == expected
    times = [s["t_s"] for s in states]
    assert times == sorted(times) and times[-1] > 60  # simulated seconds, well beyond the wall time
    top = max(s["alt_rel_m"] for s in states)
    assert 29.0 < top < 31.5  # the 30 m waypoint (RTL at 15 m stays below)
    hold_wp = offset(120, 0)
    near = [s for s in states if _dist_m(s, *hold_wp) < 2.0]
    assert near and max(s["t_s"] for s in near) - min(s["t_s"] for s in near) >= 3.0  # held 3 s there
    after_speed = [s for s in states if s["t_s"] > events[2]["t_s"] + 3 and s["t_s"] < events[3]["t_s"]]
    assert max(math.hypot(*s["vel_enu_m_s"][:2]) for s in after_speed) <= 4.05  # DO_CHANGE_SPEED 4 m/s
    assert states[-1]["armed"] is False and states[-1]["landed"] is True
    assert _dist_m(states[-1], LAT0, LON0) < 1.5


def _dist_m(state: dict, lat: float, lon: float) -> float:
    dn = (state["lat_deg"] - lat) * 111_320.0
    de = (state["lon_deg"] - lon) * 111_320.0 * math.cos(math.radians(lat))
    return math.hypot(dn, de)
