"""What differs between the ArduPilot (ArduCopter) and PX4 flavours: identity, mode numbers, defaults.

Mode numbers are the firmwares' own: ArduCopter's ``Mode::Number`` (STABILIZE 0, ALT_HOLD 2, AUTO 3,
GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17), and PX4's ``px4_custom_mode`` union, where
``custom_mode = main_mode << 16 | sub_mode << 24`` (main: MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4,
ACRO 5, OFFBOARD 6, STABILIZED 7; AUTO sub: READY 1, TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6).

The vehicle itself runs on flavour-neutral *behaviours* (hold, guided, auto, rtl, land, takeoff); a
flavour maps its custom mode numbers onto them.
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
    legacy_upload_request: bool  # ArduPilot drives uploads with MISSION_REQUEST
    upload_timeout_s: float  # no item for this long -> give up (wall time)
    upload_retry_s: float  # re-request the expected item after this long (wall time)
    cancel_ack_on_timeout: bool  # ArduPilot acks OPERATION_CANCELLED; PX4 only logs
    busy_result: int  # the MISSION_ACK a second GCS gets during a transfer
    frames: frozenset[int]  # MAV_FRAMEs accepted in mission items
    partial_write: bool
    flight_sw_version: int
    capabilities: int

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
    legacy_upload_request=True,
    upload_timeout_s=8.0,
    upload_retry_s=1.0,
    cancel_ack_on_timeout=True,
    busy_result=mavlink.MAV_MISSION_DENIED,
    frames=frozenset(_COMMON_FRAMES | {_F.MAV_FRAME_GLOBAL_TERRAIN_ALT, _F.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}),
    partial_write=True,
    flight_sw_version=(4 << 24) | (5 << 16) | (7 << 8) | 255,  # 4.5.7 official
    capabilities=CAPABILITIES | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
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
    legacy_upload_request=False,
    upload_timeout_s=5.0,
    upload_retry_s=0.25,
    cancel_ack_on_timeout=False,
    busy_result=mavlink.MAV_MISSION_ERROR,
    frames=frozenset(_COMMON_FRAMES),
    partial_write=False,
    flight_sw_version=(1 << 24) | (15 << 16) | (2 << 8) | 255,  # v1.15.2 release
    capabilities=CAPABILITIES | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
)

FLAVORS = {"ardupilot": ARDUPILOT, "px4": PX4}


def get_flavor(name: str) -> Flavor:
    try:
        return FLAVORS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown flavour {name!r}; expected one of {sorted(FLAVORS)}") from None
