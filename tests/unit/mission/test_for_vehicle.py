"""``for_vehicle``: a mission as the target autopilot takes it (numbering and, for PX4, frames)."""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import common as mav

from tests.integration.link_helpers import mission_of
from uavnav.mission.mission import for_vehicle


def _as_ardupilot_answers(mission):
    """Every item without a position in frame 0, as ArduPilot answers a download."""
    return replace(mission, items=tuple(
        replace(it, frame=mav.MAV_FRAME_GLOBAL) if it.command in (178, 20) else it for it in mission.items))


def test_positionless_items_go_to_px4_in_the_mission_frame_whatever_the_source_flavour() -> None:
    for source in ("ardupilot", "px4"):
        m = for_vehicle(_as_ardupilot_answers(mission_of(8, source)), "px4")
        assert m.flavour == "px4" and m.items[0].command == mav.MAV_CMD_NAV_TAKEOFF
        frames = {it.command: it.frame for it in m.items}
        assert frames[178] == frames[20] == mav.MAV_FRAME_MISSION
        assert frames[16] == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT        # positions keep theirs


def test_towards_ardupilot_only_the_numbering_changes() -> None:
    px4 = _as_ardupilot_answers(mission_of(8, "px4"))
    m = for_vehicle(px4, "ardupilot")
    assert m.items[0].seq == 0 and [it.frame for it in m.items[1:]] == [it.frame for it in px4.items]


def test_a_deprecated_roi_with_a_location_keeps_its_global_frame() -> None:
    from uavnav.mission import Mission, MissionItem

    roi = MissionItem(seq=0, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=mav.MAV_CMD_DO_SET_ROI,
                      param1=3, x=473987420, y=85468940, z=6.5)
    assert for_vehicle(Mission(items=(roi,), flavour="px4"), "px4").items == (roi,)
