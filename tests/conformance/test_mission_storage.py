"""What each autopilot stores: the corpus uploaded with ``uavnav upload``, read back independently.

The same session runs on the mock and on the real firmware of each flavour (``ardupilot_vehicle`` /
``px4_vehicle``): upload a corpus file (every command the storage table knows, both file formats, fence
and rally) with the project's own CLI, which must exit 0 (its verify passes), then read every list back
with raw pymavlink and require it to equal the file's items put through uavnav.mission.storage — the
table must predict the firmware exactly. An over-capacity upload is refused and leaves the mission, and
the items the table says a firmware refuses are refused with that firmware's MISSION_ACK.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from tests.data.missions.corpus import HERE as CORPUS
from tests.data.missions.corpus import HOMES
from uavnav.mission import Flavour, Mission, convert_flavour, load_mission
from uavnav.mission.formats.wpl import write_wpl
from uavnav.mission.items import (
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
    canonical_frame,
)
from uavnav.mission.mission import home_item
from uavnav.mission.storage import refusal, stored_item

from .sessions import raw_upload, read_back

pytestmark = pytest.mark.integration

M = mavutil.mavlink
CAPACITY = {Flavour.ARDUPILOT: 650, Flavour.PX4: 10000}  # the real firmwares' mission capacity


def _key(it: MissionItem) -> tuple[Any, ...]:
    """What must be equal: every field, frames in plain form, floats with NaN == NaN."""
    def f(v: float) -> Any:
        return "nan" if math.isnan(v) else v
    return (it.seq, it.mission_type, it.command, canonical_frame(it.frame), it.autocontinue,
            f(it.param1), f(it.param2), f(it.param3), f(it.param4), it.x, it.y, f(it.z))


def _expect_stored(sent: tuple[MissionItem, ...], got: list[MissionItem], flavour: Flavour) -> None:
    assert len(got) == len(sent)
    start = 0
    if flavour.reserves_home and sent and sent[0].mission_type == MISSION_TYPE_MISSION:
        # ArduPilot answers seq 0 with its own home, an absolute NAV_WAYPOINT
        assert (got[0].command, got[0].frame) == (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL)
        start = 1
    wrong = [(_key(stored_item(s, flavour)), _key(g)) for s, g in zip(sent[start:], got[start:], strict=True)
             if _key(stored_item(s, flavour)) != _key(g)]
    assert wrong == [], "predicted != read back:\n" + "\n".join(f"{a}\n{b}" for a, b in wrong)


def _upload(target: Any, path: Path, *extra: str) -> Any:
    return target.run(["uavnav", "upload", str(path), "--connect", target.url, "--wait-ready", "90", *extra],
                      timeout_s=180)


def _vehicle_mission(path: Path, flavour: Flavour) -> Mission:
    return convert_flavour(load_mission(path), flavour, default_home=HOMES[flavour])


# ------------------------------------------------------------------------------ the session
def _session(target: Any, flavour: Flavour, tmp_path: Path) -> None:
    sysid = target.sysid
    # .waypoints: the mission list
    wpl = CORPUS / f"{flavour}_commands.waypoints"
    r = _upload(target, wpl)
    assert r.returncode == 0, r.stdout + r.stderr
    sent = _vehicle_mission(wpl, flavour)
    _expect_stored(sent.items, target.call(read_back, target.url, sysid, MISSION_TYPE_MISSION), flavour)

    # .plan: mission, fence and rally
    plan = CORPUS / f"{flavour}_commands.plan"
    r = _upload(target, plan, "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    # PX4's plan id is a CRC of the items it received, and uavnav computes the same one: every list is
    # then verified by it (ArduPilot: by read-back); the independent read-backs below are the judge
    by_plan_id = json.loads(r.stdout)["verified_by_plan_id"]
    assert by_plan_id == (["mission", "fence", "rally"] if flavour is Flavour.PX4 else []), r.stdout
    sent = _vehicle_mission(plan, flavour)
    for mtype in (MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY):
        _expect_stored(sent.items_of(mtype), target.call(read_back, target.url, sysid, mtype), flavour)

    # one item over the capacity: refused, and the mission from the .plan stays
    home = HOMES[flavour]
    base = sent.items[1] if flavour.reserves_home else sent.items[0]
    n = CAPACITY[flavour] + 1
    items = [home_item(home)] if flavour.reserves_home else []
    items += [MissionItem(seq=len(items) + k, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                          command=M.MAV_CMD_NAV_WAYPOINT, x=base.x, y=base.y, z=10.0 + k % 50)
              for k in range(n - len(items))]
    big = tmp_path / "over_capacity.waypoints"
    write_wpl(Mission(items=tuple(items), flavour=flavour, home=home), big)
    r = _upload(target, big, "--mission-type", "mission")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "NO_SPACE" in r.stdout + r.stderr
    _expect_stored(sent.items, target.call(read_back, target.url, sysid, MISSION_TYPE_MISSION), flavour)


def test_ardupilot_stores_the_corpus_as_the_table_says(ardupilot_vehicle: Any, tmp_path: Path) -> None:
    _session(ardupilot_vehicle, Flavour.ARDUPILOT, tmp_path)


def test_px4_stores_the_corpus_as_the_table_says(px4_vehicle: Any, tmp_path: Path) -> None:
    _session(px4_vehicle, Flavour.PX4, tmp_path)


# ------------------------------------------------------------------------------ what each one refuses
NAN = math.nan
REL, MIS = M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_MISSION
REFUSED: dict[Flavour, list[tuple[int, int, int, tuple[float, float, float, float], float, int]]] = {
    # (mission_type, command, frame, params, z, the firmware's MISSION_ACK)
    Flavour.ARDUPILOT: [
        (0, M.MAV_CMD_NAV_WAYPOINT, REL, (NAN, 0, 0, 0), 20.0, M.MAV_MISSION_INVALID_PARAM1),
        (0, M.MAV_CMD_DO_CHANGE_SPEED, MIS, (1, 5, -1, NAN), 0.0, M.MAV_MISSION_INVALID_PARAM4),
        (0, M.MAV_CMD_NAV_WAYPOINT, REL, (0, 0, 0, 0), 90000.0, M.MAV_MISSION_INVALID_PARAM7),
        (0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, REL, (50, 0, 0, 0), 0.0, M.MAV_MISSION_UNSUPPORTED),
        (1, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, REL, (300, 0, 0, 0), 0.0,
         M.MAV_MISSION_INVALID_PARAM1),
        (2, M.MAV_CMD_NAV_RALLY_POINT, REL, (0, 0, 0, 0), 40000.0, M.MAV_MISSION_INVALID_PARAM7),
    ],
    Flavour.PX4: [
        (0, M.MAV_CMD_CONDITION_YAW, MIS, (90, 0, 1, 0), 0.0, M.MAV_MISSION_UNSUPPORTED),
        (0, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, REL, (0, 0, 0, 0), 0.0, M.MAV_MISSION_UNSUPPORTED),
        (0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, (0, 0, 0, 0), 20.0,
         M.MAV_MISSION_UNSUPPORTED_FRAME),
        (0, M.MAV_CMD_DO_SET_ROI, REL, (1, 0, 0, 0), 20.0, M.MAV_MISSION_INVALID_PARAM1),
        (0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, REL, (50, 0, 0, 0), 0.0, M.MAV_MISSION_ERROR),
        (1, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, REL, (2, 0, 0, 0), 0.0, M.MAV_MISSION_ERROR),
    ],
}


def _refusals(target: Any, flavour: Flavour) -> None:
    home = HOMES[flavour]
    x, y = round(home.lat_deg * 1e7) + 1000, round(home.lon_deg * 1e7) + 1000
    got, want = [], []
    for mtype, command, frame, p, z, ack in REFUSED[flavour]:
        bad = MissionItem(seq=0, frame=frame, command=command, param1=p[0], param2=p[1], param3=p[2],
                          param4=p[3], x=x, y=y, z=z, mission_type=mtype)
        assert refusal(bad, flavour) is not None, bad  # the table knows it is refused
        items = [bad]
        if mtype == MISSION_TYPE_MISSION and flavour.reserves_home:
            items = [home_item(home), replace(bad, seq=1)]
        got.append(target.call(raw_upload, target.url, target.sysid, items, mtype))
        want.append(ack)
    assert got == want


def test_ardupilot_refuses_what_the_table_says(ardupilot_vehicle: Any) -> None:
    _refusals(ardupilot_vehicle, Flavour.ARDUPILOT)


def test_px4_refuses_what_the_table_says(px4_vehicle: Any) -> None:
    _refusals(px4_vehicle, Flavour.PX4)
