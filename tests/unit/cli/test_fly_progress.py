"""``fly``'s progress counts mission items 1..N on both numberings (issue 29: PX4 showed "of 101" after
"uploaded 102")."""

from __future__ import annotations

from uavnav.cli.fly_cmds import item_number


def test_px4_and_ardupilot_count_the_same_items() -> None:
    n = 102
    assert [item_number(s, 0, n) for s in (0, 1, 101)] == [1, 2, 102]        # PX4: seq 0..101
    assert [item_number(s, 1, n) for s in (0, 1, 102)] == [0, 1, 102]        # ArduPilot: seq 1..102
    assert item_number(500, 0, n) == n
