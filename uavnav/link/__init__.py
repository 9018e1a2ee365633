"""MAVLink link: the connection (connection.py); the mission microservice as state machines on one
base (machine.py): upload.py, download.py, clear_current.py, with command.py for COMMAND_LONG and wire.py
for what they share; the wire-level client (client.py); whole plans, verified (plan.py, the layer that
uses uavnav.mission's plan API); vehicle control (vehicle.py, with modes.py, telemetry.py and
streams.py); several vehicles on one link (fleet.py, roster.py); and the MAVSDK backend
(mavsdk_backend.py, imported on use)."""

from uavnav.link.client import MissionClient
from uavnav.link.connection import MavConnection, VehicleIdentity
from uavnav.link.fleet import FleetConnection, SystemLink, upload_missions
from uavnav.link.machine import TransferConfig
from uavnav.link.plan import PlanTransfer, PlanUploadReport
from uavnav.link.telemetry import TelemetrySnapshot
from uavnav.link.vehicle import Home, MissionProgress, Position, StatusText, Vehicle, VehicleEvent

__all__ = ["FleetConnection", "Home", "MavConnection", "MissionClient", "MissionProgress", "PlanTransfer",
           "PlanUploadReport", "Position", "StatusText", "SystemLink", "TelemetrySnapshot", "TransferConfig",
           "Vehicle", "VehicleEvent", "VehicleIdentity", "upload_missions"]
