"""The one exception tree of uavnav.

Every error a user can cause or meet derives from :class:`UavnavError`. ``exit_code`` is what the CLI
returns for it: 2 for bad input (the user can fix the file or the arguments), 1 for a failure at run time.
"""

from __future__ import annotations


class UavnavError(Exception):
    """Base of every uavnav error."""

    exit_code = 1


WHOLE_FILE = "<file>"


class ConfigError(UavnavError):
    """Bad input: a scenario, a mission file or an argument that is not what was expected.

    ``source`` names the file (or ``"<args>"``), ``field`` the key, line or argument, ``expected`` what
    would have been accepted. The message always names all that is known.
    """

    exit_code = 2

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None,
                 expected: str | None = None) -> None:
        self.source = source
        self.field = field
        self.expected = expected
        # field "<file>" is the file as a whole: the message names the file alone ("x.plan: no such
        # file", not "x.plan: <file>: no such file")
        where = ": ".join(p for p in (source, field) if p and p != WHOLE_FILE)
        text = f"{where}: {message}" if where else message
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)


class WorldError(UavnavError):
    """The world cannot be built or queried as asked (e.g. no map can have the requested density)."""

    exit_code = 2


class PlanningError(UavnavError):
    """Invalid input to a planner. Not reaching the goal is a result (``reached=False``), not this."""

    exit_code = 2


class MissionError(UavnavError):
    """A mission could not be built, read, written or transferred."""


class MissionFileError(MissionError, ConfigError):
    """A malformed .plan or WPL file; names the file and the line or field."""

    exit_code = 2


class MissionRejected(MissionError):
    """The vehicle answered a mission transfer with a non-zero MAV_MISSION_RESULT."""

    def __init__(self, result: int, seq: int | None = None, message: str | None = None) -> None:
        self.result = result
        self.seq = seq
        name = mission_result_name(result)
        text = message or f"vehicle rejected the mission: {name} ({result})"
        if seq is not None:
            text += f" at seq {seq}"
        super().__init__(text)


class MissionVerifyError(MissionError):
    """After an upload, the mission read back from the vehicle is not the one sent (``differences``)."""

    def __init__(self, message: str, differences: list | None = None) -> None:
        self.differences = list(differences or [])
        super().__init__(message)


class FleetUploadError(MissionError):
    """One or more of several concurrent uploads failed. ``errors``: vehicle ("system 2 on URL") -> the
    exception; ``reports``: vehicle -> the report of each upload that succeeded (and was verified)."""

    def __init__(self, errors: dict, reports: dict) -> None:
        self.errors = dict(errors)
        self.reports = dict(reports)
        failed = "; ".join(f"{name}: {exc}" for name, exc in sorted(self.errors.items()))
        super().__init__(f"{len(self.errors)} of {len(self.errors) + len(self.reports)} uploads failed: "
                         f"{failed}")


class VehicleNotReady(MissionRejected):
    """The vehicle refused a mission because it is not ready for one yet (ArduPilot without a home answers
    MISSION_COUNT with NO_SPACE, "Only 0 items are supported"). ``result`` is the code it sent."""


class LinkError(UavnavError):
    """The MAVLink link failed: cannot connect, no heartbeat, the peer went away, a command was refused."""


class LinkTimeout(LinkError):
    """No answer within the configured timeout and retries."""


class DuplicateSystemId(LinkError):
    """Two vehicles answer as one system id on one link: whatever is sent to that id reaches both, so
    nothing is sent to it (no mission, no arming). ``sources`` describes the two heartbeat sources."""

    def __init__(self, system_id: int, sources: tuple[str, str], url: str, evidence: str) -> None:
        self.system_id = system_id
        self.sources = sources
        super().__init__(
            f"two vehicles answer as system {system_id} on {url}: {sources[0]} and {sources[1]} "
            f"({evidence}); give each its own system id (ArduPilot SYSID_THISMAV or --sysid, PX4 MAV_SYS_ID "
            f"or its instance number) before flying them")


class CommandRejected(LinkError):
    """A COMMAND_LONG / COMMAND_INT was answered with a MAV_RESULT other than ACCEPTED."""

    def __init__(self, command: int, result: int, message: str | None = None) -> None:
        self.command = command
        self.result = result
        super().__init__(message or f"vehicle refused command {command}: MAV_RESULT {result}")


class TrackingError(UavnavError):
    """Invalid input to the tracker."""

    exit_code = 2


_MISSION_RESULTS = {
    0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
    6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
    14: "DENIED", 15: "OPERATION_CANCELLED",
}


def mission_result_name(result: int) -> str:
    """MAV_MISSION_RESULT name for a code, e.g. 4 -> 'MAV_MISSION_NO_SPACE'."""
    return "MAV_MISSION_" + _MISSION_RESULTS.get(result, f"UNKNOWN_{result}")
