"""A small pymavlink ground station for the mock's tests: written here, independent of uavnav.link."""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER
LAT0, LON0 = 47.397742, 8.545594
TELEMETRY_HZ = {
    "GLOBAL_POSITION_INT": 5.0,
    "LOCAL_POSITION_NED": 5.0,
    "ATTITUDE": 10.0,
    "GPS_RAW_INT": 2.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "VFR_HUD": 4.0,
    "MISSION_CURRENT": 1.0,
    "HOME_POSITION": 0.2,
}


class Gcs:
    def __init__(self, url: str, sysid: int = GCS_SYSID, compid: int = GCS_COMPID) -> None:
        self.conn = mavutil.mavlink_connection(
            url, source_system=sysid, source_component=compid, dialect="ardupilotmega"
        )
        # Speak MAVLink 2 from the first byte (mavutil would start with 1 and swap codecs later,
        # without touching the process-wide MAVLINK20 switch).
        self.conn.mav = mavlink.MAVLink(self.conn, srcSystem=sysid, srcComponent=compid)
        self.conn.mav.robust_parsing = True
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.conn.first_byte = False
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Gcs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def recv(self, types: str | Iterable[str], timeout: float = 3.0, cond: Any = None) -> Any:
        """The next message of these types (and satisfying cond), or None after timeout (wall s)."""
        wanted = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            m = self.conn.recv_match(type=list(wanted), blocking=True, timeout=min(remaining, 0.5))
            if m is not None and (cond is None or cond(m)):
                return m

    def wait_heartbeat(self, timeout: float = 5.0, *, ask_telemetry: bool = True) -> Any:
        """The vehicle's first HEARTBEAT; then (by default) ask for the telemetry the tests read, as a
        ground station must (the ArduPilot flavour, like ArduCopter, streams nothing unasked)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = self.recv("HEARTBEAT", timeout=0.5)
            if hb is not None:
                if ask_telemetry:
                    self.ask_telemetry()
                return hb
        return None

    def ask_telemetry(self, rates_hz: dict[str, float] | None = None) -> None:
        """SET_MESSAGE_INTERVAL for each message (Hz of simulated time); answers are not awaited."""
        for name, hz in (rates_hz or TELEMETRY_HZ).items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            self.mav.command_long_send(
                1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz, 0, 0, 0, 0, 0
            )

    def discard_pending(self) -> None:
        """Read and forget whatever is queued now (bounded)."""
        for _ in range(100_000):
            if self.conn.recv_match(blocking=False) is None:
                return

    def drain(self, duration: float = 0.1) -> None:
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            if self.conn.recv_match(blocking=True, timeout=0.02) is None:
                pass

    # ------------------------------------------------------------------ commands
    def command(
        self,
        command: int,
        *params: float,
        timeout: float = 3.0,
        use_int: bool = False,
        frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    ) -> Any:
        self.discard_pending()  # a long unread backlog would overflow the socket and lose the ACK
        p = list(params) + [0.0] * (7 - len(params))
        if use_int:
            self.mav.command_int_send(
                1, 1, frame, command, 0, 0, p[0], p[1], p[2], p[3], round(p[4] * 1e7), round(p[5] * 1e7), p[6]
            )
        else:
            self.mav.command_long_send(1, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == command)

    def wait_gps_home(self, timeout: float = 10.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.mav.command_long_send(
                1,
                1,
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                0,
                mavlink.MAVLINK_MSG_ID_HOME_POSITION,
                0,
                0,
                0,
                0,
                0,
                0,
            )
            home = self.recv("HOME_POSITION", timeout=0.3)
            if home is not None:
                return home
        return None

    # ------------------------------------------------------------------ missions
    def upload(
        self, items: list[tuple], mission_type: int = 0, timeout: float = 10.0, use_int: bool = True
    ) -> tuple[Any, list[str]]:
        """Upload (frame, command, p1..p4, lat_deg, lon_deg, z) tuples; returns (final MISSION_ACK,
        types of the request messages the vehicle sent)."""
        self.mav.mission_count_send(1, 1, len(items), mission_type)
        requests: list[str] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.recv(
                ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                timeout=2.0,
                cond=lambda m: getattr(m, "mission_type", 0) == mission_type,
            )
            if m is None:
                return None, requests
            if m.get_type() == "MISSION_ACK":
                return m, requests
            requests.append(m.get_type())
            self.send_item(m.seq, items[m.seq], mission_type, use_int)
        return None, requests

    def send_item(self, seq: int, item: tuple, mission_type: int = 0, use_int: bool = True) -> None:
        frame, command, p1, p2, p3, p4, lat, lon, z = item
        if use_int:
            global_frame = frame in (0, 3, 10, 5, 6, 11)
            x = round(lat * 1e7) if global_frame else int(lat)
            y = round(lon * 1e7) if global_frame else int(lon)
            self.mav.mission_item_int_send(
                1, 1, seq, frame, command, 0, 1, p1, p2, p3, p4, x, y, z, mission_type
            )
        else:  # the float message carries the plain frames (PX4 refuses an INT frame in it)
            frame = {5: 0, 6: 3, 11: 10}.get(frame, frame)
            self.mav.mission_item_send(
                1, 1, seq, frame, command, 0, 1, p1, p2, p3, p4, lat, lon, z, mission_type
            )

    def download(
        self, mission_type: int = 0, use_int: bool = True, timeout: float = 10.0
    ) -> list[Any] | None:
        self.mav.mission_request_list_send(1, 1, mission_type)
        cnt = self.recv("MISSION_COUNT", timeout=3.0, cond=lambda m: m.mission_type == mission_type)
        if cnt is None:
            return None
        out = []
        for seq in range(cnt.count):
            for _attempt in range(5):
                if use_int:
                    self.mav.mission_request_int_send(1, 1, seq, mission_type)
                    it = self.recv("MISSION_ITEM_INT", 1.0, cond=lambda m, s=seq: m.seq == s)
                else:
                    self.mav.mission_request_send(1, 1, seq, mission_type)
                    it = self.recv("MISSION_ITEM", 1.0, cond=lambda m, s=seq: m.seq == s)
                if it is not None:
                    out.append(it)
                    break
            else:
                return None
        self.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return out

    def clear(self, mission_type: int = 0) -> Any:
        self.mav.mission_clear_all_send(1, 1, mission_type)
        return self.recv("MISSION_ACK", 3.0)


def wp(
    lat: float,
    lon: float,
    alt: float,
    hold_s: float = 0.0,
    radius_m: float = 0.0,
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
) -> tuple:
    return (frame, mavlink.MAV_CMD_NAV_WAYPOINT, hold_s, radius_m, 0.0, float("nan"), lat, lon, alt)


def takeoff(alt: float) -> tuple:
    return (
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        0,
        0,
        0,
        float("nan"),
        0.0,
        0.0,
        alt,
    )


def home_placeholder() -> tuple:
    return (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0.0, 0.0, 0.0)


def offset(d_north_m: float, d_east_m: float) -> tuple[float, float]:
    """lat/lon a few metres from the default home (flat-earth, fine for tests)."""
    import math

    return (LAT0 + d_north_m / 111_320.0, LON0 + d_east_m / (111_320.0 * math.cos(math.radians(LAT0))))
