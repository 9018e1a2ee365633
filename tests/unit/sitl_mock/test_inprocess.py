"""The in-process API: a MockServer running in a thread serves a GCS like the subprocess does."""

from __future__ import annotations

import json

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.server import MockConfig, MockServer

from .gcs import Gcs, offset, takeoff, wp


def test_mock_server_in_a_thread(tmp_path):
    record = tmp_path / "r.jsonl"
    cfg = MockConfig(
        flavor="px4", endpoints=["udpin:127.0.0.1:0"], speedup=50, gps_fix_delay_s=0.2, record=str(record)
    )
    with MockServer(cfg) as server:
        assert server.actual_urls()[0].startswith("udpin:127.0.0.1:")
        with Gcs(server.gcs_urls()[0]) as gcs:
            assert gcs.wait_heartbeat() is not None and gcs.wait_gps_home() is not None
            ack, _ = gcs.upload([takeoff(5), wp(*offset(20, 0), 5)])
            assert ack.type == mavlink.MAV_MISSION_ACCEPTED
            assert gcs.command(mavlink.MAV_CMD_MISSION_START).result == mavlink.MAV_RESULT_ACCEPTED
            assert gcs.recv("MISSION_ITEM_REACHED", timeout=10, cond=lambda m: m.seq == 1) is not None
        assert server.vehicle.armed and server.missions.plans[0].opaque_id != 0
    assert server._thread is not None and not server._thread.is_alive()
    events = [json.loads(x) for x in record.read_text().splitlines() if '"event"' in x]
    modes = [e["mode_name"] for e in events if e["event"] == "mode_changed"]
    assert modes[-2:] == ["AUTO_MISSION", "AUTO_LOITER"]  # PX4 holds once the mission is done
