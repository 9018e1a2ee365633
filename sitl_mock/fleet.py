"""A fleet of mock vehicles: who each one is, where it stands and which endpoints are its own.

Vehicle ``k`` (0-based) of a fleet has system id ``first_sysid + k``, stands ``k * spacing_m`` east of
the first one's home (a row on one launch pad) and is the firmware's SITL *instance* ``sysid - 1``,
whose ports follow each firmware's own numbering:

- ArduPilot ``arducopter -I i``: every port +10 per instance, the GCS one ``tcp 5760 + 10 i``.
- PX4 instance ``i`` (system id ``i + 1``): the GCS link's local port ``udp 18570 + i`` and the API
  link's remote ``udp 14540 + i``.

A fleet's endpoints are either shared (every vehicle on one link, each answering only what is addressed
to its system id or to everyone) or each vehicle's own (:func:`own_endpoints`), or both.
"""

from __future__ import annotations

import pymap3d

from .flavors import get_flavor
from .links import EndpointSpec

SITL = "sitl"  # vehicle endpoint template: the firmware's SITL ports for the vehicle's instance
DEFAULT_PAD_SPACING_M = 10.0


def sitl_endpoints(flavor: str, instance: int) -> list[str]:
    """The mock's endpoints that stand in for SITL instance ``instance`` of ``flavor``."""
    if get_flavor(flavor).is_px4:
        return [f"udpin:127.0.0.1:{18570 + instance}", f"udpout:127.0.0.1:{14540 + instance}"]
    return [f"tcpin:127.0.0.1:{5760 + 10 * instance}"]


def own_endpoints(templates: list[str], flavor: str, instance: int) -> list[str]:
    """The endpoints of one vehicle from ``templates``: ``sitl`` (:func:`sitl_endpoints`), or a URL whose
    port is shifted by the instance as the firmware shifts its ports (ArduPilot +10, PX4 +1 per
    instance; port 0 stays 0: a free port for each vehicle)."""
    out: list[str] = []
    for t in templates:
        if t == SITL:
            out += sitl_endpoints(flavor, instance)
            continue
        spec = EndpointSpec.parse(t)
        if spec.port == 0:
            out.append(spec.url())
            continue
        step = 1 if get_flavor(flavor).is_px4 else 10
        port = spec.port + step * instance
        if port > 65535:
            raise ValueError(f"vehicle endpoint {t!r}: instance {instance} would need port {port}")
        out.append(EndpointSpec(spec.kind, spec.host, port).url())
    return out


def pad_home(home: tuple[float, float, float], index: int, spacing_m: float) -> tuple[float, float, float]:
    """The home of vehicle ``index``: ``index * spacing_m`` east of ``home``, at the same altitude."""
    if index == 0 or spacing_m == 0.0:
        return home
    lat, lon, _ = pymap3d.enu2geodetic(index * spacing_m, 0.0, 0.0, home[0], home[1], home[2])
    return (round(float(lat), 9), round(float(lon), 9), home[2])
