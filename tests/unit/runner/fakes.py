"""A small in-process kinematic vehicle for the loop's unit tests (the integration tests fly the mock).

It implements uavnav.runner.vehicle.VehicleIO with a deterministic clock (lockstep): simulated time
advances by ``dt_s`` each time the runner waits for a report, and by what it spends planning and
uploading, so a test is exactly repeatable and needs no network.
Missions are flown item by item (takeoff, waypoints, loiter, RTL) at the commanded speed; GUIDED goes
straight to the last reposition target.
"""

from __future__ import annotations

import numpy as np

from uavnav.errors import LinkError, LinkTimeout
from uavnav.geo import GeoOrigin
from uavnav.runner.vehicle import Telemetry, UploadStats

NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_RTL, NAV_TAKEOFF = 16, 17, 20, 22


class FakeVehicle:
    def __init__(self, home: GeoOrigin, *, speed_m_s: float = 8.0, climb_m_s: float = 3.0,
                 dt_s: float = 0.1, die_at_s: float | None = None) -> None:
        self.home = home
        self.speed = speed_m_s
        self.climb = climb_m_s
        self.dt = dt_s
        self.t = 5.0                      # boot time of the first report
        self.pos = np.zeros(3)            # ENU from home
        self.armed = False
        self.mode = "STABILIZE"
        self.target: np.ndarray | None = None
        self.items: list = []
        self.current = -1
        self.die_at_s = die_at_s
        self.uploads: list[list] = []
        self.gotos = 0
        self.params: dict[str, float] = {"RTL_ALT": 1500.0}
        self.fence: list = []
        self._pending: list[Telemetry] = [self._report()]

    @property
    def speedup(self) -> float:
        return 1.0

    @property
    def lockstep(self) -> bool:
        return True

    def spend(self, world_s: float) -> None:
        for _ in range(round(world_s / self.dt)):
            self._advance()
            self._pending.append(self._report())

    # --- VehicleIO ---------------------------------------------------------------------------------
    def latest(self) -> Telemetry:
        return self._report()

    def drain(self):
        out, self._pending = self._pending, []
        return out

    def wait_newer(self, time_boot_s: float, timeout_wall_s: float) -> Telemetry:
        self._alive()
        self._advance()
        rep = self._report()
        self._pending.append(rep)
        return rep

    def arm_and_takeoff(self, alt_m: float) -> None:
        self._alive()
        self.armed, self.mode = True, "GUIDED"
        self.target = np.array([self.pos[0], self.pos[1], alt_m])

    def upload_mission(self, mission) -> UploadStats:
        self._alive()
        items = [it for it in mission.items if it.mission_type == 0]
        self.items = items
        self.uploads.append(items)
        self.current = -1
        return UploadStats(len(items), 0.001)

    def install_fence(self, fence, params) -> list[str]:
        self._alive()
        self.fence = list(fence.fence_items)
        return self.set_params(params)

    def param(self, name: str) -> float | None:
        return self.params.get(name)

    def set_params(self, params) -> list[str]:
        self.params.update({name: value for name, value, _ in params})
        return []

    def start_mission(self) -> None:
        self._alive()
        self.mode = "AUTO"
        self.current = 1 if self.items and self.items[0].command == NAV_WAYPOINT else 0   # skip AP home
        self._aim_current()

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> None:
        self._alive()
        self.mode = "GUIDED"
        self.gotos += 1
        e, n, _ = self.home.to_enu(np.array([lat_deg, lon_deg, self.home.alt_m]))
        self.target = np.array([float(e), float(n), rel_alt_m])

    def mission_current(self) -> tuple[int, int]:
        return (self.current, len(self.items)) if self.mode == "AUTO" else (-1, 0)

    def return_to_launch(self) -> None:
        self._alive()
        self.mode = "RTL"
        self.target = np.array([0.0, 0.0, self.pos[2]])

    def hold(self) -> None:
        self._alive()
        self.mode = "LOITER"
        self.target = self.pos.copy()

    def land(self) -> None:
        self._alive()
        self.mode = "LAND"
        self.target = np.array([self.pos[0], self.pos[1], 0.0])

    def close(self) -> None:
        pass

    # --- the model ---------------------------------------------------------------------------------
    def _alive(self) -> None:
        if self.die_at_s is not None and self.t >= self.die_at_s:
            raise LinkTimeout("fake vehicle: no heartbeat")

    def _item_enu(self, it) -> np.ndarray:
        e, n, _ = self.home.to_enu(np.array([it.x / 1e7, it.y / 1e7, self.home.alt_m]))
        return np.array([float(e), float(n), it.z])

    def _aim_current(self) -> None:
        while 0 <= self.current < len(self.items):
            it = self.items[self.current]
            if it.command == NAV_TAKEOFF:
                self.target = np.array([self.pos[0], self.pos[1], max(self.pos[2], it.z)])
                return
            if it.command in (NAV_WAYPOINT, NAV_LOITER_UNLIM):
                self.target = self._item_enu(it)
                return
            if it.command == NAV_RTL:
                self.target = np.array([0.0, 0.0, self.pos[2]])
                return
            self.current += 1

    def _advance(self) -> None:
        self.t += self.dt
        if self.die_at_s is not None and self.t >= self.die_at_s:
            raise LinkError("fake vehicle: link lost")
        if self.target is None or not self.armed:
            return
        d = self.target - self.pos
        horiz = np.linalg.norm(d[:2])
        step_h = min(horiz, self.speed * self.dt)
        if horiz > 1e-9:
            self.pos[:2] += d[:2] / horiz * step_h
        self.pos[2] += np.clip(d[2], -self.climb * self.dt, self.climb * self.dt)
        if self.mode == "AUTO" and 0 <= self.current < len(self.items):
            it = self.items[self.current]
            if it.command != NAV_LOITER_UNLIM and np.linalg.norm(self.target - self.pos) < 1.0:
                self.current = min(self.current + 1, len(self.items) - 1)
                self._aim_current()

    def _report(self) -> Telemetry:
        lat, lon, h = self.home.to_geodetic(self.pos)
        return Telemetry(self.t, float(lat), float(lon), float(h), float(self.pos[2]), self.armed, self.mode)
