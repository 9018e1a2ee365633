"""The mock answers MAV_CMD_REQUEST_MESSAGE(HEARTBEAT) as the real firmwares do (the same check as
tests/real_sitl/test_connect_at_once.py makes of them)."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from sitl_mock.process import MockProcess
from tests.real_sitl.test_connect_at_once import _answers

M = mavutil.mavlink


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_the_mock_answers_a_heartbeat_request_as_its_firmware_does(flavor: str) -> None:
    mock = MockProcess(flavor=flavor).start()
    try:
        out = _answers(mock.gcs_url)
    finally:
        mock.stop()
    ack = f"ACK {M.MAV_RESULT_ACCEPTED}"
    if flavor == "ardupilot":
        assert all(seen[:2] == [ack, "HEARTBEAT"] for seen in out.values()), out
    else:
        assert not any(a.startswith("ACK") for a in out[(0, 0)]), out
        assert out[(1, 0)][:2] == ["HEARTBEAT", ack], out
