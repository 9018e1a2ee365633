"""What people read about a mission: counts without ArduPilot's home slot, the wp-list table."""

from __future__ import annotations

from rich.console import Console

from tests.integration.link_helpers import mission_of
from uavnav.cli.listing import count_text, mission_summary, mission_table
from uavnav.mission import Mission, convert_flavour


def test_counts_leave_out_the_home_slot_and_pluralise() -> None:
    ap = mission_of(20, "ardupilot")            # 20 on the wire: home, takeoff, speed, 16 waypoints, RTL
    assert mission_summary(ap) == "19 mission items (takeoff, speed, 16 waypoints, RTL)"
    assert mission_summary(convert_flavour(ap, "px4")) == mission_summary(ap)
    assert mission_summary(Mission(items=(), flavour="ardupilot")) == "0 mission items (empty)"
    assert count_text(1, "mission item") == "1 mission item"
    assert count_text(0, "rally point") == "0 rally points"


def test_the_table_lists_every_item_with_units_and_marks_home() -> None:
    mission = mission_of(8, "ardupilot")
    console = Console(width=100, record=True)
    console.print(mission_table(mission, "vehicle: " + mission_summary(mission)))
    text = console.export_text()
    assert "home (slot 0)" in text and "lat (deg)" in text and "alt (m)" in text
    assert text.count("│ waypoint") == 4 and "│ RTL" in text and "│ takeoff" in text
    assert "20.0 rel" in text and "488.0 AMSL" in text  # altitudes say their frame
    assert "speed_m_s=8" in text and "hold_s=2 accept_m=2" in text  # params by name
