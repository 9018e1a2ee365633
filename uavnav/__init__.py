"""uavnav: swarm path planning, MAVLink missions and target tracking for PX4/ArduPilot-style UAVs."""

from uavnav.user_cache import configure as _configure_caches

__version__ = "0.1.0"

_configure_caches()   # before any numba import: compiled kernels go to the user's cache, not the package
