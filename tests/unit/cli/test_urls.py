"""Connection URLs: both spellings read the same, and a bad one is a ConfigError before any socket."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError
from uavnav.link.urls import LinkAddress, mavsdk_url, no_answer_hint, parse_url, pymavlink_url

SAME = [  # (pymavlink spelling, MAVSDK spelling, what both mean)
    ("udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540", LinkAddress("udpin", "0.0.0.0", 14540)),
    ("udpout:127.0.0.1:14550", "udpout://127.0.0.1:14550", LinkAddress("udpout", "127.0.0.1", 14550)),
    ("tcp:127.0.0.1:5760", "tcpout://127.0.0.1:5760", LinkAddress("tcp", "127.0.0.1", 5760)),
    ("tcpin:0.0.0.0:5760", "tcpin://0.0.0.0:5760", LinkAddress("tcpin", "0.0.0.0", 5760)),
    ("serial:/dev/ttyUSB0:57600", "serial:///dev/ttyUSB0:57600",
     LinkAddress("serial", "/dev/ttyUSB0", baud=57600)),
]


@pytest.mark.parametrize(("pym", "msdk", "address"), SAME)
def test_both_spellings_are_the_same_address(pym: str, msdk: str, address: LinkAddress) -> None:
    assert parse_url(pym) == parse_url(msdk) == address
    assert address.pymavlink == pym and address.mavsdk == msdk


@pytest.mark.parametrize(("url", "pym", "msdk"), [
    ("udp://:14540", "udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),       # MAVSDK 1 / PX4 docs
    ("udpin://:14540", "udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),     # MAVSDK rejects the empty host
    ("udp:127.0.0.1:14550", "udpin:127.0.0.1:14550", "udpin://127.0.0.1:14550"),  # pymavlink's udp listens
    ("tcp://10.0.0.2:5760", "tcp:10.0.0.2:5760", "tcpout://10.0.0.2:5760"),
    ("/dev/ttyACM0", "serial:/dev/ttyACM0:57600", "serial:///dev/ttyACM0:57600"),
    ("/dev/ttyUSB0,921600", "serial:/dev/ttyUSB0:921600", "serial:///dev/ttyUSB0:921600"),
    ("COM3,115200", "serial:COM3:115200", "serial://COM3:115200"),
    ("serial://COM4", "serial:COM4:57600", "serial://COM4:57600"),
    (" UDPOUT://localhost:14550 ", "udpout:localhost:14550", "udpout://localhost:14550"),
])
def test_other_spellings(url: str, pym: str, msdk: str) -> None:
    assert pymavlink_url(url) == pym
    assert mavsdk_url(url) == msdk


@pytest.mark.parametrize(("url", "needle"), [
    ("udpout:127.0.0.1:99999", "port '99999'"), ("udpin://0.0.0.0:0", "port '0'"),
    ("udpout://:14550", "no host"), ("tcp::5760", "no host"), ("tcp:127.0.0.1", "port"),
    ("carrier-pigeon", "unknown connection string"), ("http://x:80", "scheme 'http'"),
    ("serial:///dev/ttyUSB0:fast", "baud rate 'fast'"), ("/dev/ttyUSB0,0", "baud rate"),
    ("serial_flowcontrol:///dev/ttyUSB0:57600", "flow control"), ("udpin:a b:1", "bad host"),
])
def test_bad_urls_name_connect_and_what_is_wrong(url: str, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_url(url)
    text = str(info.value)
    assert needle in text and "--connect" in text and "\n" not in text


@settings(max_examples=60)
@given(st.sampled_from(["udpin", "udpout", "tcp", "tcpin"]),
       st.text(alphabet="abcxyz0123456789.-", min_size=1, max_size=20), st.integers(1, 65535))
def test_round_trip_through_either_spelling(kind: str, host: str, port: int) -> None:
    a = LinkAddress(kind, host, port)
    assert parse_url(a.pymavlink) == a == parse_url(a.mavsdk)


@pytest.mark.parametrize(("url", "needle"), [
    ("udpin:0.0.0.0:14540", "udp port 14540"), ("udpout:127.0.0.1:14550", "listen with udpin"),
    ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5760"), ("/dev/ttyUSB0", "baud rate"),
])
def test_hints_say_what_to_check(url: str, needle: str) -> None:
    hint = no_answer_hint(url)
    assert needle in hint and "\n" not in hint
