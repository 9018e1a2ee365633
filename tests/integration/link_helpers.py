"""Shared by the link integration tests: real missions from the builder, a mock + Vehicle pair."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from sitl_mock.process import MockProcess
from uavnav.link.machine import TransferConfig
from uavnav.link.vehicle import Vehicle
from uavnav.mission import FenceCircle, FencePolygon, HomePosition, Mission, MissionBuilder, RallyPoint

HOME = HomePosition(47.397742, 8.545594, 488.0)


def mission_of(n_items: int, flavour: str, *, home: HomePosition = HOME) -> Mission:
    """A real mission with exactly ``n_items`` items (ArduPilot: including its seq-0 home slot):
    takeoff, a speed change, waypoints with hold times on a lawnmower pattern, RTL."""
    b = MissionBuilder(home, flavour=flavour)
    fixed = 3 + (1 if flavour == "ardupilot" else 0)  # takeoff, speed, RTL (+ home slot)
    if n_items < fixed + 1:
        raise ValueError(f"need at least {fixed + 1} items")
    b.takeoff(home.lat_deg, home.lon_deg, 20.0)
    b.change_speed(8.0)
    for i in range(n_items - fixed):
        row, col = divmod(i, 25)
        b.waypoint(home.lat_deg + 0.00009 * row, home.lon_deg + 0.00013 * (col if row % 2 == 0 else 24 - col),
                   20.0 + (i % 7) * 0.25, hold_time_s=float(i % 3))
    b.return_to_launch()
    mission = b.build()
    assert len(mission.items) == n_items
    return mission


def fence_and_rally(mission: Mission, home: HomePosition = HOME) -> Mission:
    from dataclasses import replace

    from uavnav.mission.mission import fence_to_items, rally_to_items

    d = 0.002
    poly = FencePolygon(((home.lat_deg - d, home.lon_deg - d), (home.lat_deg - d, home.lon_deg + d),
                         (home.lat_deg + d, home.lon_deg + d), (home.lat_deg + d, home.lon_deg - d)))
    circle = FenceCircle(home.lat_deg + 0.0005, home.lon_deg, 15.0, inclusion=False)
    rally = [RallyPoint(home.lat_deg + 0.001, home.lon_deg, 30.0),
             RallyPoint(home.lat_deg, home.lon_deg + 0.001, 25.0)]
    return replace(mission, fence_items=fence_to_items([poly], [circle]), rally_items=rally_to_items(rally))


@contextlib.contextmanager
def vehicle_on_mock(flavor: str, *, config: TransferConfig | None = None, wait_ready: bool = True,
                    signing_key: str | None = None, **mock_kw: Any) -> Iterator[tuple[Vehicle, MockProcess]]:
    """Start a mock (stopped by PID afterwards) and connect a Vehicle to it."""
    mock = MockProcess(flavor=flavor, signing_key=signing_key, **mock_kw).start()
    try:
        vehicle = Vehicle.connect(mock.gcs_url, timeout_s=10, config=config, signing_key=signing_key)
        try:
            if wait_ready:
                vehicle.wait_ready(20)
            yield vehicle, mock
        finally:
            vehicle.close()
    finally:
        mock.stop()
