"""Vehicle asks for its telemetry as a ground station must: on connect, with a fallback for vehicles
without SET_MESSAGE_INTERVAL or REQUEST_MESSAGE, and again after the vehicle restarts.

Runs against the in-process mock (ArduPilot flavour: nothing but HEARTBEAT unasked, as ArduCopter)."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from sitl_mock.server import MockConfig, MockServer
from uavnav.errors import LinkTimeout
from uavnav.link.vehicle import MAV, TELEMETRY_STREAMS, Flavour, Vehicle

R = MAV


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def _mock(port: int, flavor: str = "ardupilot", gps_fix_delay_s: float = 0.5) -> Iterator[MockServer]:
    cfg = MockConfig(flavor=flavor, endpoints=[f"udpin:127.0.0.1:{port}"], speedup=10,
                     gps_fix_delay_s=gps_fix_delay_s)
    server = MockServer(cfg).start_thread()
    try:
        yield server
    finally:
        server.stop()


def test_connect_asks_for_every_stream_and_wait_ready_works() -> None:
    port = _free_udp_port()
    with _mock(port) as server, Vehicle.connect(f"udpout:127.0.0.1:{port}", timeout_s=5) as v:
        assert v.flavour is Flavour.ARDUPILOT and v.flavour == "ardupilot"
        v.wait_ready(10)
        assert v.requests is not None and v.requests.method == "message_interval"
        assert v.requests.results == {s.message_id: R.MAV_RESULT_ACCEPTED for s in TELEMETRY_STREAMS}
        assert v.telemetry.prearm_ok is True
        v.telemetry.wait_for(lambda t: t.landed_state == R.MAV_LANDED_STATE_ON_GROUND, 2, "landed state")
        assert v.home().alt_m == pytest.approx(server.cfg.home[2])
        link = server.links[0]
        assert server.stream_table(link)["GLOBAL_POSITION_INT"][0] == pytest.approx(0.1)  # 10 Hz asked
        assert server.stream_table(link)["ATTITUDE"][0] == 0.0  # not asked for, not sent


def test_without_requests_an_ardupilot_never_gets_ready() -> None:
    port = _free_udp_port()
    with _mock(port), Vehicle.connect(f"udpout:127.0.0.1:{port}", timeout_s=5, telemetry=None) as v:
        with pytest.raises(LinkTimeout, match="GPS fix"):
            v.wait_ready(1.5)
        assert v.telemetry.position is None


def test_an_interval_set_later_is_kept_over_the_default() -> None:
    port = _free_udp_port()
    with _mock(port) as server, Vehicle.connect(f"udpout:127.0.0.1:{port}", timeout_s=5) as v:
        gpi = R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        assert v.command_result(R.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 50_000) == R.MAV_RESULT_ACCEPTED
        assert v.requests is not None
        v.requests.request_again("test")
        deadline = time.monotonic() + 5
        while v.requests.rounds < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)  # the round's commands
        assert server.stream_table(server.links[0])["GLOBAL_POSITION_INT"][0] == pytest.approx(0.05)


def test_data_stream_and_get_home_fallbacks() -> None:
    """A vehicle that answers UNSUPPORTED to SET_MESSAGE_INTERVAL and REQUEST_MESSAGE."""
    port = _free_udp_port()
    with _mock(port, gps_fix_delay_s=10.0) as server:  # home a second (wall) after connect
        handlers = server.autopilots[0].commands.handlers
        handlers[R.MAV_CMD_SET_MESSAGE_INTERVAL] = lambda *a: R.MAV_RESULT_UNSUPPORTED
        handlers[R.MAV_CMD_REQUEST_MESSAGE] = lambda *a: R.MAV_RESULT_UNSUPPORTED
        with Vehicle.connect(f"udpout:127.0.0.1:{port}", timeout_s=5, request_capabilities=False) as v:
            v.wait_ready(10)
            assert v.requests is not None and v.requests.method == "data_stream"
            assert server.commands_handled.get(R.MAV_CMD_GET_HOME_POSITION, 0) >= 1
            v.position(timeout_s=2)
            assert v.telemetry.landed_state is None  # ArduCopter has EXTENDED_SYS_STATE in no stream


def test_asks_again_after_the_vehicle_restarts() -> None:
    port = _free_udp_port()
    first = MockServer(MockConfig(flavor="ardupilot", endpoints=[f"udpin:127.0.0.1:{port}"], speedup=10,
                                  gps_fix_delay_s=0.5)).start_thread()
    v = Vehicle.connect(f"udpout:127.0.0.1:{port}", timeout_s=5)
    try:
        v.telemetry.link_gap_s = 1.5  # the mock's heartbeat is 1 Hz of wall time
        v.wait_ready(10)
        assert v.requests is not None
        v.telemetry.wait_for(lambda t: (t.time_boot_ms or 0) > 30_000, 6, "30 s of vehicle time")
        rounds = v.requests.rounds
        first.stop()  # the vehicle goes away ...
        time.sleep(2.0)
        with _mock(port) as again:  # ... and comes back with a fresh clock and no streams
            # the heartbeat after the gap starts a new round; the streams it turns on carry the fresh
            # clock, which says "reboot" and drops the old home until it is asked for again
            v.telemetry.wait_for(lambda t: t.link_drops >= 1 and t.reboots >= 1, 5, "the restart")
            assert v.requests.rounds > rounds
            v.wait_ready(10)
            assert again.stream_table(again.links[0])["GLOBAL_POSITION_INT"][0] == pytest.approx(0.1)
            assert v.position(timeout_s=2).time_boot_ms < 20_000
    finally:
        v.close()
        first.stop()
