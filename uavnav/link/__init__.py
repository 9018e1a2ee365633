"""MAVLink link: connection (connection.py), mission microservice state machines (transfer.py, machine.py,
command.py), vehicle control (vehicle.py), and the MAVSDK backend (mavsdk_backend.py, imported on use)."""

from uavnav.link.connection import MavConnection, VehicleIdentity
from uavnav.link.machine import TransferConfig
from uavnav.link.transfer import MissionClient, PlanTransfer, PlanUploadReport
from uavnav.link.vehicle import Home, MissionProgress, Position, StatusText, Vehicle, VehicleEvent

__all__ = ["Home", "MavConnection", "MissionClient", "MissionProgress", "PlanTransfer", "PlanUploadReport",
           "Position", "StatusText", "TransferConfig", "Vehicle", "VehicleEvent", "VehicleIdentity"]
