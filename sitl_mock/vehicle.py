"""The simulated multicopter: its state, modes and the flight logic of each behaviour (hold, guided,
takeoff, RTL, land), on the flight model (``sitl_mock.flight``), with the mission executor
(``sitl_mock.executor``) flying AUTO.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .executor import MissionExecutor
from .flavors import PX4_AUTO, PX4_AUTO_LOITER, Behaviour, Flavor, px4_mode
from .flight import GRAVITY, RELATIVE_FRAMES, FlightModel, Home
from .items import WireItem
from .params import ParamTable

LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


class Vehicle(FlightModel):
    """State and flight logic. ``events(kind, **data)`` reports what a GCS should hear about:
    ``item_reached(seq)``, ``current_changed(seq)``, ``mode_changed``, ``armed_changed``, ``text``."""

    def __init__(
        self,
        flavor: Flavor,
        params: ParamTable,
        home: Home,
        events: Callable[..., None] | None = None,
        gps_fix_delay_s: float = 2.0,
    ) -> None:
        super().__init__(flavor, params, home)
        self.events = events or (lambda kind, **kw: None)
        self.gps_fix_delay_s = gps_fix_delay_s
        self.sim_s = 0.0
        self.armed = False
        self.landed = True
        self.gps_fix = False
        self.home: Home | None = None
        self.target: tuple[float, float, float] | None = None  # hold / guided target (ENU)
        self.target_origin: tuple[float, float, float] | None = None  # where a GUIDED leg began
        self.rtl_phase = "climb"
        self._rtl_alt_m = 0.0
        self.land_target: tuple[float, float] | None = None
        self.battery_pct = 100.0
        self.last_setpoint_sim_s = -math.inf
        self.mission = MissionExecutor(self)

    # ------------------------------------------------------------ the mission (the executor's)
    @property
    def items(self) -> list[WireItem]:
        return self.mission.items

    @property
    def seq(self) -> int:
        return self.mission.seq

    @property
    def first_seq(self) -> int:
        return self.mission.first_seq

    @property
    def item_phase(self) -> str:
        return self.mission.item_phase

    @property
    def jump_counts(self) -> dict[int, int]:
        return self.mission.jump_counts

    @jump_counts.setter
    def jump_counts(self, counts: dict[int, int]) -> None:
        self.mission.jump_counts = counts

    def load_mission(self, items: list[WireItem]) -> None:
        self.mission.load_mission(items)

    def set_current(self, seq: int, reset_jumps: bool = False) -> bool:
        return self.mission.set_current(seq, reset_jumps)

    def mission_state(self) -> int:
        return self.mission.mission_state()

    # ------------------------------------------------------------ state and modes
    def landed_state(self) -> int:
        if self.landed:
            return LANDED_ON_GROUND
        if self.behaviour in (Behaviour.LAND,) or (
            self.behaviour is Behaviour.RTL and self.rtl_phase == "land"
        ):
            return LANDED_LANDING
        if self.vu > 0.3 and self.u < 3.0:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    def set_mode(self, custom_mode: int) -> None:
        if custom_mode == self.custom_mode:
            return
        self.custom_mode = custom_mode
        b = self.behaviour
        if b in (Behaviour.HOLD, Behaviour.GUIDED):
            self.target, self.target_origin = self.brake_point(), None
            self.target_speed_m_s = None
        elif b is Behaviour.RTL:
            self.rtl_phase = "climb"
        elif b is Behaviour.LAND:
            self.land_target = (self.e, self.n)
        elif b is Behaviour.AUTO:
            self.mission.on_auto()  # a complete mission stays complete until the current item is set
        self.events("mode_changed", mode=custom_mode)

    def arm(self) -> None:
        self.armed = True
        self.events("armed_changed", armed=True)

    def disarm(self) -> None:
        self.armed = False
        self.ve = self.vn = self.vu = 0.0
        self.events("armed_changed", armed=False)

    def takeoff(self, alt_rel_m: float) -> None:
        self.landed = False
        self.target, self.target_origin = (self.e, self.n, alt_rel_m), None

    def goto(self, target: tuple[float, float, float]) -> None:
        """A GUIDED position target: flown along the segment from here to it."""
        self.target, self.target_origin = target, (self.e, self.n, self.u)

    # ------------------------------------------------------------ behaviours
    def hold_here(self, dt: float) -> None:
        if self.target is None:
            self.target, self.target_origin = (self.e, self.n, self.u), None
        if self.target_origin is None:
            self.fly_to(*self.target, self.cruise_m_s(), dt)
        else:
            self.fly_track(self.target_origin, self.target, self.cruise_m_s(), dt)

    def step_rtl(self, dt: float) -> bool:
        """Climb to the RTL altitude (or stay higher), fly home, land. True once landed."""
        if self.rtl_phase == "climb":
            self._rtl_alt_m = max(self.rtl_alt_m(), self.u)
            self.rtl_phase = "rise"
        if self.rtl_phase == "rise":
            self.fly_to(self.e, self.n, self._rtl_alt_m, self.cruise_m_s(), dt)
            if self.u >= self._rtl_alt_m - 0.5:
                self.rtl_phase = "return"
            return False
        if self.rtl_phase == "return":
            self.fly_to(0.0, 0.0, self._rtl_alt_m, self.cruise_m_s(), dt)
            if math.hypot(self.e, self.n) < 1.0:
                self.rtl_phase = "land"
                self.land_target = (0.0, 0.0)
            return False
        return self.step_land(dt)

    def step_land(self, dt: float) -> bool:
        le, ln = self.land_target if self.land_target is not None else (self.e, self.n)
        # descend fast high up, at the landing speed for the last 10 m (both firmwares do)
        rate = self.descent_m_s() if self.u > 10.0 else self.land_speed_m_s()
        self.fly_to(le, ln, -1.0, self.cruise_m_s(), dt, max_descent=rate)
        if self.u <= 0.0:
            self.u = 0.0
            self.landed = True
            self.ve = self.vn = self.vu = 0.0
            self.events("text", severity=mavlink.MAV_SEVERITY_INFO, text="Landed")
            if self.armed:
                self.disarm()
            return True
        return False

    # ------------------------------------------------------------ the step
    def step(self, dt: float) -> None:
        self.sim_s += dt
        if not self.gps_fix and self.sim_s >= self.gps_fix_delay_s:
            self.gps_fix = True
            self.home = Home(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m)
            self.events("home_set")
        if self.armed:
            self.battery_pct = max(0.0, self.battery_pct - 0.02 * dt)
        if not self.armed:
            self.ve = self.vn = self.vu = 0.0
            if self.u > 0.0:  # disarmed in the air: a fall, as a rigid point (forced disarm)
                self.u = 0.0
            self.landed = True
            return
        b = self.behaviour
        if b is Behaviour.AUTO:
            self.mission.step(dt)
        elif b is Behaviour.RTL:
            if self.landed:
                return
            self.step_rtl(dt)
        elif b is Behaviour.LAND:
            if not self.landed:
                self.step_land(dt)
        elif b is Behaviour.TAKEOFF:
            if self.target is None or self.target[2] <= 0.0:
                self.takeoff(self.takeoff_alt_default_m())
            self.landed = False
            self.hold_here(dt)
            if self.u >= (self.target[2] if self.target else 0.0) - 0.3:
                self.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_LOITER))
        elif not self.landed:
            self.hold_here(dt)
        elif self.target is not None and self.target[2] > 0.0:
            self.landed = False  # a takeoff target above the ground
            self.hold_here(dt)
        if self.u < 0.0:
            self.u = 0.0
            self.vu = max(self.vu, 0.0)

    def snapshot(self) -> dict[str, object]:
        lat, lon, alt = self.lla()
        return {
            "t_s": round(self.sim_s, 3),
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_amsl_m": round(alt, 3),
            "alt_rel_m": round(self.u, 3),
            "enu_m": [round(self.e, 3), round(self.n, 3), round(self.u, 3)],
            "vel_enu_m_s": [round(self.ve, 3), round(self.vn, 3), round(self.vu, 3)],
            "mode": self.flavor.mode_name(self.custom_mode),
            "custom_mode": self.custom_mode,
            "armed": self.armed,
            "landed": self.landed,
            "seq": self.seq,
            "mission_state": self.mission_state(),
        }


__all__ = ["GRAVITY", "RELATIVE_FRAMES", "Home", "Vehicle"]
