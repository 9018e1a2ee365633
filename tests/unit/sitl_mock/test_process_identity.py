"""The mock comes up on a free port, says so on its ready line, identifies itself like the firmware
it imitates, and stops by PID."""

from __future__ import annotations

import os

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.links import EndpointSpec, gcs_url_for, mavsdk_url_for

from .gcs import Gcs

CAPS = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)


@pytest.mark.parametrize(
    ("flavor", "autopilot", "mode"),
    [
        ("ardupilot", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0),
        ("px4", mavlink.MAV_AUTOPILOT_PX4, (4 << 16) | (3 << 24)),
    ],
)
def test_heartbeat_and_autopilot_version(sitl_mock, flavor, autopilot, mode):
    mock = sitl_mock(flavor=flavor, speedup=20)
    assert mock.urls[0].startswith("udpin:127.0.0.1:") and not mock.urls[0].endswith(":0")
    assert mock.gcs_url == "udpout:127.0.0.1:" + mock.urls[0].rsplit(":", 1)[1]
    with Gcs(mock.gcs_url) as gcs:
        hb = gcs.wait_heartbeat()
        assert hb is not None
        assert hb.autopilot == autopilot and hb.type == mavlink.MAV_TYPE_QUADROTOR
        assert hb.custom_mode == mode and hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        for cmd, p1 in (
            (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
            (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1),
        ):
            ack = gcs.command(cmd, p1)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            ver = gcs.recv("AUTOPILOT_VERSION")
            assert ver is not None and ver.capabilities & CAPS == CAPS
        assert gcs.command(31999).result == mavlink.MAV_RESULT_UNSUPPORTED  # an unknown command


def test_stop_by_pid_reports_stats(sitl_mock):
    mock = sitl_mock(flavor="px4", speedup=5)
    pid = mock.pid
    with Gcs(mock.gcs_url) as gcs:
        assert gcs.wait_heartbeat() is not None
    assert mock.stop() == 0
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert mock.stats is not None and mock.stats["links"][0]["rx"] >= 1


def test_tcpin_endpoint_and_two_gcs(sitl_mock):
    mock = sitl_mock(flavor="ardupilot", endpoint=["tcpin:127.0.0.1:0", "udpin:127.0.0.1:0"], speedup=10)
    assert mock.urls[0].startswith("tcpin:127.0.0.1:") and mock.gcs_urls[0].startswith("tcp:127.0.0.1:")
    with Gcs(mock.gcs_urls[0]) as a, Gcs(mock.gcs_urls[1]) as b:
        assert a.wait_heartbeat() is not None
        assert b.wait_heartbeat() is not None


def test_bad_arguments_exit_2(sitl_mock):
    from sitl_mock.process import MockStartError

    with pytest.raises(MockStartError, match="exited with 2"):
        sitl_mock(flavor="px4", endpoint="serial:/dev/ttyS0")


def test_url_translation():
    assert gcs_url_for("udpin:127.0.0.1:5000") == "udpout:127.0.0.1:5000"
    assert gcs_url_for("udpout:127.0.0.1:14550") == "udpin:127.0.0.1:14550"
    assert gcs_url_for("tcpin:127.0.0.1:5760") == "tcp:127.0.0.1:5760"
    assert mavsdk_url_for("udpin:127.0.0.1:5000") == "udpout://127.0.0.1:5000"
    assert mavsdk_url_for("tcpin:127.0.0.1:5760") == "tcpout://127.0.0.1:5760"
    assert EndpointSpec.parse("udpin:0.0.0.0:0").host == "127.0.0.1"  # never beyond loopback
    with pytest.raises(ValueError, match="expected"):
        EndpointSpec.parse("udp:127.0.0.1")
