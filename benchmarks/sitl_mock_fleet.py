"""What a fleet costs the mock: lockstep steps and concurrent uploads with N vehicles on one endpoint.

    python benchmarks/sitl_mock_fleet.py [--vehicles 1,2,4,8] [--steps 200] [--items 120]

- step: one ground station on the shared endpoint asks every vehicle for uavnav's telemetry (position
  and local position 10 Hz, attitude 10 Hz, SYS_STATUS / EXTENDED_SYS_STATE / VFR_HUD 2 Hz), then sends
  ``--steps`` SIM_STEPs of 0.25 s (to vehicle 1: every vehicle runs) and waits for each ACK; the wall
  time per step (median, p95) and the messages per step it received.
- upload: ``--items``-item missions uploaded and verified (uavnav's ``Vehicle.upload_mission``) to every
  vehicle at once, one uavnav connection per vehicle on the same endpoint, free-running at speed-up 10;
  the wall time until the last one is verified, and the ratio to one vehicle's.

The machine is shared (2 cores, several helpers): read the numbers as orders of magnitude.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from sitl_mock.process import start_fleet  # noqa: E402
from sitl_mock.server import MAV_CMD_SIM_STEP  # noqa: E402
from tests.integration.link_helpers import mission_of  # noqa: E402
from uavnav.link.vehicle import Vehicle  # noqa: E402

RATES_HZ = {"GLOBAL_POSITION_INT": 10, "LOCAL_POSITION_NED": 10, "ATTITUDE": 10, "SYS_STATUS": 2,
            "EXTENDED_SYS_STATE": 2, "VFR_HUD": 2}


def _step_times(n: int, steps: int) -> tuple[list[float], float]:
    with start_fleet(n, flavor="ardupilot", lockstep=True, gps_delay_s=0.5) as fleet:
        conn = mavutil.mavlink_connection(fleet.vehicles[0].gcs_url, source_system=255, source_component=190)
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
            for v in fleet.vehicles:
                for name, hz in RATES_HZ.items():
                    conn.mav.command_long_send(v.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), 1e6 / hz,
                                               0, 0, 0, 0, 0)
            times, received, t_sim = [], 0, 1.0
            for _ in range(steps):
                t_sim += 0.25
                t0 = time.perf_counter()
                conn.mav.command_long_send(1, 1, MAV_CMD_SIM_STEP, 0, t_sim, 0, 0, 0, 0, 0, 0)
                while True:
                    m = conn.recv_match(blocking=True, timeout=5)
                    if m is None:
                        raise RuntimeError("no SIM_STEP ACK")
                    received += 1
                    if m.get_type() == "COMMAND_ACK" and m.command == MAV_CMD_SIM_STEP:
                        break
                times.append(time.perf_counter() - t0)
            return times, received / steps
        finally:
            conn.close()


def _upload_wall_s(n: int, items: int) -> float:
    flavours = ["ardupilot", "px4"] * n
    with start_fleet(flavours[:n], speedup=10, gps_delay_s=0.5) as fleet:
        url = fleet.vehicles[0].gcs_url
        vehicles = [Vehicle.connect(url, target_system=v.sysid, timeout_s=20) for v in fleet.vehicles]
        try:
            for v in vehicles:
                v.wait_ready(20)
            missions = [mission_of(items, fv.flavor) for fv in fleet.vehicles]
            errors: list[BaseException] = []

            def upload(k: int) -> None:
                try:
                    vehicles[k].upload_mission(missions[k])
                except BaseException as exc:
                    errors.append(exc)

            threads = [threading.Thread(target=upload, args=(k,)) for k in range(n)]
            t0 = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - t0
            if errors:
                raise errors[0]
            return wall
        finally:
            for v in vehicles:
                v.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", default="1,2,4,8")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--items", type=int, default=120)
    args = ap.parse_args()
    counts = [int(x) for x in args.vehicles.split(",")]
    one_upload = None
    print("N  step median ms  p95 ms  msgs/step  upload s  vs N=1")
    for n in counts:
        times, per_step = _step_times(n, args.steps)
        times.sort()
        wall = _upload_wall_s(n, args.items)
        one_upload = one_upload or wall
        print(f"{n:<2} {statistics.median(times) * 1e3:13.1f} {times[int(0.95 * len(times))] * 1e3:7.1f} "
              f"{per_step:10.1f} {wall:9.2f} {wall / one_upload:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
