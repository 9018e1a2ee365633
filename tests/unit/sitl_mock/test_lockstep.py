"""The mock's lockstep clock over MAVLink: simulated time stands still until a ground station sends
SIM_STEP (MAV_CMD_USER_1, param1 = the time to run to); the telemetry of the steps comes before the
ACK, a resent step does not step twice, and a free-running mock refuses the command."""

from __future__ import annotations

import itertools
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.clock import SimClock
from sitl_mock.server import MAV_CMD_SIM_STEP

from .gcs import Gcs


def _positions_until_ack(gcs: Gcs, timeout_s: float = 5.0) -> tuple[list[int], object]:
    """GLOBAL_POSITION_INT time_boot_ms values received before the SIM_STEP ACK, and the ACK."""
    times: list[int] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = gcs.conn.recv_match(type=["GLOBAL_POSITION_INT", "COMMAND_ACK"], blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.get_type() == "COMMAND_ACK":
            if m.command == MAV_CMD_SIM_STEP:
                return times, m
            continue
        times.append(m.time_boot_ms)
    return times, None


def test_time_stands_still_until_stepped_and_the_steps_telemetry_precedes_the_ack(sitl_mock) -> None:
    mock = sitl_mock(flavor="ardupilot", gps_delay_s=0.2, extra_args=["--lockstep"])
    with Gcs(mock.gcs_url) as gcs:
        assert gcs.wait_heartbeat() is not None          # asks GLOBAL_POSITION_INT at 5 Hz
        time.sleep(0.5)                                  # wall time passes ...
        gcs.discard_pending()
        gcs.mav.command_long_send(1, 1, MAV_CMD_SIM_STEP, 0, 0.0, 0, 0, 0, 0, 0, 0)
        times, ack = _positions_until_ack(gcs)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.result_param2 == 0                    # ... simulated time does not
        gcs.mav.command_long_send(1, 1, MAV_CMD_SIM_STEP, 0, 2.0, 0, 0, 0, 0, 0, 0)
        times, ack = _positions_until_ack(gcs)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.result_param2 == 2000
        # every report of those 2 s (5 Hz from the GPS fix at 0.2 s), each stamped with its own step's
        # time, before the ACK
        assert len(times) >= 9 and times == sorted(times) and max(times) == 2000
        assert max(b - a for a, b in itertools.pairwise(times)) <= 200
        # the same target again (a resent command) runs nothing
        gcs.mav.command_long_send(1, 1, MAV_CMD_SIM_STEP, 0, 2.0, 0, 0, 0, 0, 0, 0)
        times, ack = _positions_until_ack(gcs)
        assert ack.result_param2 == 2000 and times == []


def test_a_free_running_mock_refuses_to_be_stepped(sitl_mock) -> None:
    mock = sitl_mock(flavor="px4", speedup=5)
    with Gcs(mock.gcs_url) as gcs:
        assert gcs.wait_heartbeat() is not None
        ack = gcs.command(MAV_CMD_SIM_STEP, 10.0)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED


def test_lockstep_targets_land_on_the_step_grid() -> None:
    clock = SimClock(lockstep=True)
    assert clock.steps_due(400) == 0
    assert clock.steps_to(12.35000038) == 247            # a float32 param1
    for _ in range(247):
        clock.advance()
    assert clock.time_boot_ms == 12350 and clock.steps_to(12.35) == 0 and clock.steps_to(1.0) == 0
    assert clock.steps_to(12.356) == 1                   # off the grid: to the next step, not back
