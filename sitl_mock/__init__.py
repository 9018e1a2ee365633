"""sitl_mock: a pure-Python MAVLink autopilot (ArduPilot- or PX4-flavoured) for tests and demos.

It deliberately does not import uavnav: it stands in for independent hardware, so uavnav is tested
against a separate implementation of the protocol. Start it with ``python -m sitl_mock`` or from Python
with :func:`sitl_mock.process.start_mock` (a subprocess; several vehicles:
:func:`sitl_mock.process.start_fleet`) or :class:`sitl_mock.server.MockServer` (in-process, in a
thread). A map of the package: docs/sitl_mock.md, "Where things are".
"""

from __future__ import annotations

__all__ = ["__version__"]
__version__ = "0.1.0"
