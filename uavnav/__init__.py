"""uavnav: swarm path planning, MAVLink missions and target tracking for PX4/ArduPilot-style UAVs."""

__version__ = "0.1.0"
