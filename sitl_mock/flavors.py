"""What differs between the ArduPilot (ArduCopter) and PX4 flavours: identity, mode numbers, defaults.

Mode numbers are the firmwares' own: ArduCopter's ``Mode::Number`` (STABILIZE 0, ALT_HOLD 2, AUTO 3,
GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17), and PX4's ``px4_custom_mode`` union, where
``custom_mode = main_mode << 16 | sub_mode << 24`` (main: MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4,
ACRO 5, OFFBOARD 6, STABILIZED 7; AUTO sub: READY 1, TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6).

The vehicle itself runs on flavour-neutral *behaviours* (hold, guided, auto, rtl, land, takeoff); a
flavour maps its custom mode numbers onto them.

Telemetry differs most. ArduCopter sends HEARTBEAT, STATUSTEXT, TIMESYNC and, once when home is set,
HOME_POSITION, and nothing else until a GCS asks: SET_MESSAGE_INTERVAL per message (-1 off, 0 back to
the message's stream rate, which is off until REQUEST_DATA_STREAM set one), or REQUEST_DATA_STREAM per
stream (which overrides the intervals of the stream's messages). PX4 streams at the rates of its GCS
link unasked and ignores REQUEST_DATA_STREAM. Measured on ArduCopter 4.7 and PX4 v1.17-dev SITL
(docs/autopilots.md, "Mock vs firmware: vehicle behaviour").
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class Behaviour(StrEnum):
    HOLD = "hold"  # hover where you are (LOITER, BRAKE, manual modes without sticks, PX4 HOLD)
    GUIDED = "guided"  # fly to the GCS's position target, then hold
    AUTO = "auto"  # fly the stored mission
    RTL = "rtl"
    LAND = "land"
    TAKEOFF = "takeoff"  # PX4 AUTO_TAKEOFF: climb, then switch to hold


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MANUAL, PX4_ALTCTL, PX4_POSCTL, PX4_AUTO, PX4_ACRO, PX4_OFFBOARD, PX4_STABILIZED = 1, 2, 3, 4, 5, 6, 7
PX4_AUTO_READY, PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER, PX4_AUTO_MISSION, PX4_AUTO_RTL, PX4_AUTO_LAND = (
    1,
    2,
    3,
    4,
    5,
    6,
)

AP_STABILIZE, AP_ALT_HOLD, AP_AUTO, AP_GUIDED, AP_LOITER, AP_RTL, AP_LAND, AP_BRAKE = 0, 2, 3, 4, 5, 6, 9, 17

# REQUEST_DATA_STREAM ids -> the messages of the mock's that ArduCopter sends in that stream
# (ArduCopter's GCS_Mavlink.cpp stream tables; checked on the SITL). EXTENDED_SYS_STATE and
# HOME_POSITION are in none: only SET_MESSAGE_INTERVAL / REQUEST_MESSAGE bring them.
AP_DATA_STREAMS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME", "EKF_STATUS_REPORT"),
}

# PX4's GCS link (mavlink "normal" mode plus the SITL start script's 50 Hz overrides), in Hz of
# simulated time; measured on the SIH SITL: position and attitude ~45-50, GPS 5, VFR_HUD 4, the
# status messages 1, HOME_POSITION 0.5.
PX4_GCS_RATES_HZ: dict[str, float] = {
    "GLOBAL_POSITION_INT": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "ATTITUDE": 50.0,
    "GPS_RAW_INT": 5.0,
    "VFR_HUD": 4.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "MISSION_CURRENT": 1.0,
    "HOME_POSITION": 0.5,
}

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
)


@dataclass(frozen=True)
class Flavor:
    name: str
    autopilot: int  # MAV_AUTOPILOT
    modes: dict[int, tuple[str, Behaviour]]  # custom_mode -> (name, behaviour)
    initial_mode: int
    default_endpoints: tuple[str, ...]
    home_at_seq0: bool  # ArduPilot keeps home as mission item 0
    # ArduPilot's AP_Mission keeps its nav index when a mission is written, and MISSION_START resumes
    # there (from the start only when the index is past the new mission's end); PX4 starts a new mission
    # from its first item
    upload_keeps_index: bool
    legacy_upload_request: bool  # ArduPilot drives uploads with MISSION_REQUEST
    upload_timeout_s: float  # no item for this long -> give up (wall time)
    upload_retry_s: float  # re-request the expected item after this long (wall time)
    cancel_ack_on_timeout: bool  # ArduPilot acks OPERATION_CANCELLED; PX4 only logs
    busy_result: int  # the MISSION_ACK a second GCS gets during a transfer
    frames: frozenset[int]  # MAV_FRAMEs accepted in mission items
    partial_write: bool
    flight_sw_version: int
    capabilities: int
    capacity: int  # mission items it stores (ArduCopter SITL 650, PX4 SITL 10000)
    unasked_rates_hz: dict[str, float]  # what a new GCS link gets without asking (simulated Hz)
    data_streams: dict[int, tuple[str, ...]]  # REQUEST_DATA_STREAM ids it honours (none: ignored)
    min_interval_us: int  # a shorter SET_MESSAGE_INTERVAL is DENIED (ArduPilot: loop-rate bound)
    unknown_interval_result: int  # SET_MESSAGE_INTERVAL of a message it cannot send
    unknown_request_result: int  # REQUEST_MESSAGE of a message it cannot send
    home_request_before_home: int  # REQUEST_MESSAGE(HOME_POSITION) before home is set
    timesync_period_s: float  # it sends TIMESYNC requests this often (simulated s; 0: never)

    def mode_name(self, custom_mode: int) -> str:
        return self.modes.get(custom_mode, (f"MODE_{custom_mode}", Behaviour.HOLD))[0]

    def behaviour(self, custom_mode: int) -> Behaviour:
        return self.modes.get(custom_mode, ("?", Behaviour.HOLD))[1]

    def mode_for(self, behaviour: Behaviour) -> int:
        for number, (_, b) in self.modes.items():
            if b is behaviour:
                return number
        raise KeyError(behaviour)

    @property
    def is_px4(self) -> bool:
        return self.autopilot == mavlink.MAV_AUTOPILOT_PX4


_F = mavlink
_COMMON_FRAMES = {
    _F.MAV_FRAME_GLOBAL,
    _F.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    _F.MAV_FRAME_GLOBAL_INT,
    _F.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    _F.MAV_FRAME_MISSION,
}

ARDUPILOT = Flavor(
    name="ardupilot",
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={
        AP_STABILIZE: ("STABILIZE", Behaviour.HOLD),
        AP_ALT_HOLD: ("ALT_HOLD", Behaviour.HOLD),
        AP_AUTO: ("AUTO", Behaviour.AUTO),
        AP_GUIDED: ("GUIDED", Behaviour.GUIDED),
        AP_LOITER: ("LOITER", Behaviour.HOLD),
        AP_RTL: ("RTL", Behaviour.RTL),
        AP_LAND: ("LAND", Behaviour.LAND),
        AP_BRAKE: ("BRAKE", Behaviour.HOLD),
    },
    initial_mode=AP_STABILIZE,
    default_endpoints=("tcpin:127.0.0.1:5760",),
    home_at_seq0=True,
    upload_keeps_index=True,
    legacy_upload_request=True,
    upload_timeout_s=8.0,
    upload_retry_s=1.0,
    cancel_ack_on_timeout=True,
    busy_result=mavlink.MAV_MISSION_DENIED,
    frames=frozenset(_COMMON_FRAMES | {_F.MAV_FRAME_GLOBAL_TERRAIN_ALT, _F.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}),
    partial_write=True,
    flight_sw_version=(4 << 24) | (5 << 16) | (7 << 8) | 255,  # 4.5.7 official
    capabilities=CAPABILITIES | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
    capacity=650,
    unasked_rates_hz={},
    data_streams=AP_DATA_STREAMS,
    min_interval_us=3000,  # 400 Hz loop: intervals under 3 ms are refused ("... too fast")
    unknown_interval_result=mavlink.MAV_RESULT_DENIED,  # "No ap_message for mavlink id (N)"
    unknown_request_result=mavlink.MAV_RESULT_FAILED,
    home_request_before_home=mavlink.MAV_RESULT_ACCEPTED,  # and sends nothing
    timesync_period_s=10.0,
)

PX4 = Flavor(
    name="px4",
    autopilot=mavlink.MAV_AUTOPILOT_PX4,
    modes={
        px4_mode(PX4_MANUAL): ("MANUAL", Behaviour.HOLD),
        px4_mode(PX4_ALTCTL): ("ALTCTL", Behaviour.HOLD),
        px4_mode(PX4_POSCTL): ("POSCTL", Behaviour.HOLD),
        px4_mode(PX4_STABILIZED): ("STABILIZED", Behaviour.HOLD),
        px4_mode(PX4_OFFBOARD): ("OFFBOARD", Behaviour.GUIDED),
        px4_mode(PX4_AUTO, PX4_AUTO_READY): ("AUTO_READY", Behaviour.HOLD),
        px4_mode(PX4_AUTO, PX4_AUTO_LOITER): ("AUTO_LOITER", Behaviour.HOLD),
        px4_mode(PX4_AUTO, PX4_AUTO_TAKEOFF): ("AUTO_TAKEOFF", Behaviour.TAKEOFF),
        px4_mode(PX4_AUTO, PX4_AUTO_MISSION): ("AUTO_MISSION", Behaviour.AUTO),
        px4_mode(PX4_AUTO, PX4_AUTO_RTL): ("AUTO_RTL", Behaviour.RTL),
        px4_mode(PX4_AUTO, PX4_AUTO_LAND): ("AUTO_LAND", Behaviour.LAND),
    },
    initial_mode=px4_mode(PX4_AUTO, PX4_AUTO_LOITER),
    default_endpoints=("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540"),
    home_at_seq0=False,
    upload_keeps_index=False,
    legacy_upload_request=False,
    upload_timeout_s=5.0,
    upload_retry_s=0.25,
    cancel_ack_on_timeout=False,
    busy_result=mavlink.MAV_MISSION_ERROR,
    frames=frozenset(_COMMON_FRAMES),
    partial_write=False,
    flight_sw_version=(1 << 24) | (15 << 16) | (2 << 8) | 255,  # v1.15.2 release
    capabilities=CAPABILITIES | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    capacity=10000,  # the SITL takes 10000 and answers NO_SPACE to 10001
    unasked_rates_hz=PX4_GCS_RATES_HZ,
    data_streams={},
    min_interval_us=1,
    unknown_interval_result=mavlink.MAV_RESULT_FAILED,
    unknown_request_result=mavlink.MAV_RESULT_FAILED,
    home_request_before_home=mavlink.MAV_RESULT_FAILED,
    timesync_period_s=0.0,
)

FLAVORS = {"ardupilot": ARDUPILOT, "px4": PX4}


def get_flavor(name: str) -> Flavor:
    try:
        return FLAVORS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown flavour {name!r}; expected one of {sorted(FLAVORS)}") from None
