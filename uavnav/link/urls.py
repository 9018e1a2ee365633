"""Connection URLs in both spellings users bring: pymavlink's and MAVSDK's (the PX4 docs use MAVSDK's).

    pymavlink / MAVProxy          MAVSDK / PX4 docs             meaning
    udpin:0.0.0.0:14540           udpin://0.0.0.0:14540         listen on a UDP port (PX4 SITL sends here)
    udp:0.0.0.0:14540             udp://:14540                  the same (older spelling of both)
    udpout:127.0.0.1:14550        udpout://127.0.0.1:14550      send to a UDP port (a vehicle listening)
    tcp:127.0.0.1:5760            tcp:// or tcpout://H:P        connect over TCP (ArduPilot SITL: 5760)
    tcpin:0.0.0.0:5760            tcpin://0.0.0.0:5760          accept one TCP connection
    /dev/ttyUSB0,57600            serial:///dev/ttyUSB0:57600   a serial port (telemetry radio, USB)
    serial:/dev/ttyUSB0:57600     serial://COM3:57600

``parse_url`` reads any of them into a LinkAddress, checking the port (1..65535), the host (needed where
we connect out) and the baud rate, so a bad URL is one ConfigError naming ``--connect`` before any socket
is opened (pymavlink would otherwise fail in a background thread, e.g. OverflowError for port 99999).
``LinkAddress.pymavlink`` / ``.mavsdk`` give it back in each library's spelling; ``no_answer_hint``
says what to check when nothing answers there.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from uavnav.errors import ConfigError

UDP_IN, UDP_OUT, TCP_OUT, TCP_IN, SERIAL = "udpin", "udpout", "tcp", "tcpin", "serial"
DEFAULT_BAUD = 57600

EXPECTED = ("udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, a serial device such as "
            "/dev/ttyUSB0,57600, or the MAVSDK spellings udpin://HOST:PORT, udp://:PORT, udpout://, "
            "tcp://, tcpout://, tcpin://, serial:///dev/ttyUSB0:57600")

# scheme as written -> kind (pymavlink's "udp:" listens, like MAVSDK's "udp://"; both "tcp"s connect out)
_NETWORK_SCHEMES = {"udpin": UDP_IN, "udp": UDP_IN, "udpout": UDP_OUT, "tcp": TCP_OUT, "tcpout": TCP_OUT,
                    "tcpin": TCP_IN}
_WINDOWS_PORT = re.compile(r"COM\d+", re.IGNORECASE)


@dataclass(frozen=True)
class LinkAddress:
    """Where the link goes: ``kind`` (udpin / udpout / tcp / tcpin / serial), ``host`` (a device path for
    serial; empty = all interfaces when listening), ``port`` (network) or ``baud`` (serial)."""

    kind: str
    host: str
    port: int | None = None
    baud: int | None = None

    @property
    def listens(self) -> bool:
        return self.kind in (UDP_IN, TCP_IN)

    @property
    def pymavlink(self) -> str:
        """pymavlink's spelling (``mavutil.mavlink_connection``); serial as ``serial:DEVICE:BAUD``."""
        if self.kind == SERIAL:
            return f"serial:{self.host}:{self.baud or DEFAULT_BAUD}"
        return f"{self.kind}:{self.host or '0.0.0.0'}:{self.port}"

    @property
    def mavsdk(self) -> str:
        """MAVSDK's spelling (``Mavsdk.add_any_connection`` / ``System.connect``)."""
        if self.kind == SERIAL:
            device = self.host if self.host.startswith("/") else self.host.upper()
            return f"serial://{device}:{self.baud or DEFAULT_BAUD}"
        scheme = "tcpout" if self.kind == TCP_OUT else self.kind
        return f"{scheme}://{self.host or '0.0.0.0'}:{self.port}"

    def __str__(self) -> str:
        return self.pymavlink


def _bad(url: str, why: str) -> ConfigError:
    return ConfigError(f"{why} in {url!r}", field="--connect", expected=EXPECTED)


def _number(url: str, text: str, what: str, lo: int, hi: int) -> int:
    if not text.isdigit() or not lo <= int(text) <= hi:
        raise _bad(url, f"{what} {text!r} is not a whole number in {lo}..{hi}")
    return int(text)


def _serial(url: str, device: str, baud: str, default_baud: int) -> LinkAddress:
    if not device:
        raise _bad(url, "no serial device")
    rate = _number(url, baud, "baud rate", 50, 20_000_000) if baud else default_baud
    return LinkAddress(SERIAL, device, baud=rate)


def parse_url(url: str, *, baud: int = DEFAULT_BAUD) -> LinkAddress:
    """Any accepted spelling (see the module docstring) -> LinkAddress; ConfigError naming --connect when
    it is not one. ``baud`` is the rate for a serial device given without one."""
    text = str(url).strip()
    scheme, sep, rest = text.partition("://")
    if sep:  # MAVSDK style
        scheme = scheme.lower()
        if scheme in ("serial", "serial_flowcontrol"):
            if scheme == "serial_flowcontrol":
                raise _bad(url, "hardware flow control is not supported")
            device, _, rate = rest.rpartition(":") if ":" in rest else (rest, "", "")
            return _serial(url, device, rate, baud)
    elif text.startswith("/") or _WINDOWS_PORT.match(text):  # pymavlink: /dev/ttyUSB0[,BAUD], COM3[,BAUD]
        device, _, rate = text.partition(",")
        return _serial(url, device, rate, baud)
    else:
        scheme, sep, rest = text.partition(":")
        if not sep:
            raise _bad(url, "unknown connection string")
        scheme = scheme.lower()
        if scheme == "serial":
            device, _, rate = rest.rpartition(":") if ":" in rest else (rest, "", "")
            return _serial(url, device, rate, baud)
    kind = _NETWORK_SCHEMES.get(scheme)
    if kind is None:
        raise _bad(url, f"unknown connection string (scheme {scheme!r})")
    host, colon, port = rest.rpartition(":")
    if not colon:
        raise _bad(url, "no port")
    host = host.strip("[]")  # [::1]:14550
    if not host and kind in (UDP_OUT, TCP_OUT):
        raise _bad(url, f"no host to connect to ({kind} sends to HOST:PORT)")
    if any(c in host for c in "/@?# "):
        raise _bad(url, f"bad host {host!r}")
    return LinkAddress(kind, host, port=_number(url, port, "port", 1, 65535))


def pymavlink_url(url: str, *, baud: int = DEFAULT_BAUD) -> str:
    """``url`` in any accepted spelling -> pymavlink's (checked)."""
    return parse_url(url, baud=baud).pymavlink


def mavsdk_url(url: str, *, baud: int = DEFAULT_BAUD) -> str:
    """``url`` in any accepted spelling -> MAVSDK's (checked)."""
    return parse_url(url, baud=baud).mavsdk


SITL_ADDRESSES = ("ArduPilot SITL listens on tcp:127.0.0.1:5760 (sim_vehicle.py / MAVProxy forward to udp "
                  "14550: udpin:0.0.0.0:14550); PX4 SITL sends to udp 14540 (API) and 14550 (GCS): "
                  "udpin:0.0.0.0:14540")


def no_answer_hint(url: str) -> str:
    """What to check when no vehicle answered on ``url`` (one sentence, appended to the timeout error)."""
    try:
        a = parse_url(url)
    except ConfigError:
        return f"check the address; {SITL_ADDRESSES}"
    if a.kind == SERIAL:
        return (f"is the radio / autopilot on {a.host} powered, is {a.baud} the right baud rate (SiK radios "
                "57600, USB 115200), and is no other program (a ground station) holding the port?")
    if a.kind == UDP_IN:
        return f"is the autopilot running and sending to udp port {a.port} of this machine? {SITL_ADDRESSES}"
    if a.kind == UDP_OUT:
        return (f"is the autopilot running and listening on udp {a.host}:{a.port}? If it sends to you "
                f"instead, listen with udpin:0.0.0.0:PORT. {SITL_ADDRESSES}")
    return (f"is the autopilot running and serving MAVLink on {a.kind} {a.host or '0.0.0.0'}:{a.port}? "
            f"{SITL_ADDRESSES}")
