"""What the runner needs from a vehicle, and the telemetry it gets back.

The runner speaks to the vehicle only through :class:`VehicleIO`; :mod:`uavnav.runner.link_vehicle`
implements it over uavnav.link (pymavlink) for the bundled mock or any PX4 / ArduPilot. The vehicle's
telemetry is the truth about where the UAV is; its clock (``time_boot_ms``) is the world's clock, so the
world and the vehicle stay in step at any simulator speed-up, and in lockstep.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from uavnav.mission.mission import Mission


@dataclass(frozen=True)
class Telemetry:
    """One position report: GLOBAL_POSITION_INT (lat/lon degE7, alt AMSL mm, velocity cm/s NED) stamped
    with time_boot_ms."""

    time_boot_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    armed: bool = False
    mode: str = ""
    vel_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)   # GLOBAL_POSITION_INT vx, vy, vz


@dataclass(frozen=True)
class UploadStats:
    """A verified mission upload: how many items and how long it took (wall clock)."""

    items: int
    wall_s: float


class VehicleIO(Protocol):
    """The vehicle as the runner sees it. Every call is bounded in time; a dead link raises LinkError."""

    @property
    def speedup(self) -> float:
        """Simulated seconds per wall second (1.0 for a real vehicle); sizes wall-clock timeouts."""
        ...

    @property
    def lockstep(self) -> bool:
        """True when the vehicle's clock advances only when the runner lets it (the bundled mock in
        lockstep, the unit tests' fake): then the runner's own work takes no world time unless it
        says so with :meth:`spend`."""
        ...

    def spend(self, world_s: float) -> None:
        """Let ``world_s`` of the vehicle's time pass (lockstep: the modelled time a plan or an upload
        takes, flown meanwhile; otherwise nothing: that time passed by itself)."""
        ...

    def latest(self) -> Telemetry:
        """The newest position report (LinkError if the link is down, LinkTimeout if none comes)."""
        ...

    def drain(self) -> Sequence[Telemetry]:
        """Every position report received since the last call, oldest first."""
        ...

    def wait_newer(self, time_boot_s: float, timeout_wall_s: float) -> Telemetry:
        """Block until a report newer than ``time_boot_s`` arrives (LinkTimeout after the timeout)."""
        ...

    def arm_and_takeoff(self, alt_m: float) -> None:
        """GUIDED, arm, take off to ``alt_m`` above home; returns once the command is accepted."""
        ...

    def upload_mission(self, mission: Mission) -> UploadStats:
        """Upload and read back; raises MissionError / LinkError when the vehicle does not hold it."""
        ...

    def start_mission(self) -> None:
        """Fly the uploaded mission from its first item (AUTO)."""
        ...

    def install_fence(self, fence: Mission, params: Sequence[tuple[str, float, bool]]) -> list[str]:
        """Upload and verify ``fence``'s fence items, then set ``params`` (name, value, integer) in
        order; -> the parameters the vehicle did not take (the fence is then not enforced)."""
        ...

    def param(self, name: str) -> float | None:
        """A parameter's value, or None when the vehicle does not answer for it."""
        ...

    def set_params(self, params: Sequence[tuple[str, float, bool]]) -> list[str]:
        """Set (name, value, integer) in order; -> those the vehicle did not take, with why."""
        ...

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> None:
        """GUIDED reposition to a point ``rel_alt_m`` above home (fast retargeting, no upload)."""
        ...

    def mission_current(self) -> tuple[int, int]:
        """(current seq, total items) as the vehicle last reported; (-1, 0) if unknown."""
        ...

    def return_to_launch(self) -> None:
        ...

    def hold(self) -> None:
        """Stop and hold position (ArduCopter LOITER, PX4 AUTO.LOITER)."""
        ...

    def land(self) -> None:
        """Land where it is."""
        ...

    def close(self) -> None:
        ...
