"""Flight modes of each flavour: ArduCopter's custom mode numbers, PX4's main / sub modes, the aliases
uavnav uses for both (GUIDED, AUTO, HOLD, RTL, LAND), and the flavour a vehicle is driven as."""

from __future__ import annotations

from uavnav.errors import ConfigError
from uavnav.link.connection import MAV, VehicleIdentity
from uavnav.mission.mission import Flavour

# ArduCopter custom modes (ArduCopter/mode.h)
ARDUPILOT_COPTER_MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
                          "RTL": 6, "CIRCLE": 7, "LAND": 9, "BRAKE": 17}
ARDUPILOT_ALIASES = {"MISSION": "AUTO", "HOLD": "LOITER"}

# PX4 main / sub modes (px4_custom_mode.h); custom_mode = main << 16 | sub << 24
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
PX4_ALIASES = {"AUTO": "AUTO.MISSION", "MISSION": "AUTO.MISSION", "GUIDED": "AUTO.LOITER",
               "HOLD": "AUTO.LOITER", "LOITER": "AUTO.LOITER", "RTL": "AUTO.RTL", "LAND": "AUTO.LAND",
               "TAKEOFF": "AUTO.TAKEOFF"}

def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def as_flavour(flavour: Flavour | str) -> Flavour:
    """``Flavour`` from an enum member or its name ("ardupilot", "px4"); ConfigError otherwise."""
    if isinstance(flavour, Flavour):
        return flavour
    try:
        return Flavour(str(flavour).lower())
    except ValueError:
        raise ConfigError(f"unknown flavour {flavour!r}", field="flavour",
                          expected=", ".join(f.value for f in Flavour)) from None


def flavour_of(identity: VehicleIdentity) -> Flavour:
    """How to drive the vehicle: a generic MAVLink autopilot is driven as PX4 (as QGroundControl does)."""
    return Flavour.from_firmware_type(identity.autopilot)


def mode_number(flavour: Flavour | str, name: str) -> tuple[int, tuple[float, float, float]]:
    """(custom_mode as HEARTBEAT shows it, DO_SET_MODE params 1-3) for a mode name of ``flavour``."""
    flavour = as_flavour(flavour)
    key = name.upper().replace("_MISSION", ".MISSION") if flavour is Flavour.PX4 else name.upper()
    flag = float(MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if flavour is Flavour.ARDUPILOT:
        key = ARDUPILOT_ALIASES.get(key, key)
        if key not in ARDUPILOT_COPTER_MODES:
            raise ConfigError(f"unknown ArduCopter mode {name!r}", field="mode",
                              expected=", ".join(sorted(ARDUPILOT_COPTER_MODES)))
        number = ARDUPILOT_COPTER_MODES[key]
        return number, (flag, float(number), 0.0)
    key = PX4_ALIASES.get(key, key)
    main_name, _, sub_name = key.partition(".")
    if main_name not in PX4_MAIN or (sub_name and (main_name != "AUTO" or sub_name not in PX4_AUTO_SUB)):
        raise ConfigError(f"unknown PX4 mode {name!r}", field="mode",
                          expected=", ".join([*PX4_MAIN, *(f"AUTO.{s}" for s in PX4_AUTO_SUB)]))
    main = PX4_MAIN[main_name]
    sub = PX4_AUTO_SUB[sub_name] if sub_name else 0
    return px4_custom_mode(main, sub), (flag, float(main), float(sub))


def mode_name(flavour: Flavour | str, custom_mode: int) -> str:
    if as_flavour(flavour) is Flavour.ARDUPILOT:
        for name, number in ARDUPILOT_COPTER_MODES.items():
            if number == custom_mode:
                return name
        return f"MODE_{custom_mode}"
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    main_name = next((n for n, v in PX4_MAIN.items() if v == main), f"MAIN_{main}")
    if main_name == "AUTO":
        return "AUTO." + next((n for n, v in PX4_AUTO_SUB.items() if v == sub), f"SUB_{sub}")
    return main_name

