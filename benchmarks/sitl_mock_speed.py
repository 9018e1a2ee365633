"""How fast the SITL mock simulates, and what it costs when idle (medians over repeats).

    python benchmarks/sitl_mock_speed.py [--repeats 3] [--speedup 5000] [--idle-s 10]

- flight: a 100-waypoint mission (takeoff, 100 waypoints 60 m apart on a lawn-mower pattern, RTL) flown
  in AUTO by each flavour at a nominal ``--speedup`` far above what the CPU can deliver, so the loop
  runs flat out; the ratio is simulated seconds (MISSION_CURRENT's time_boot_ms clock, from the flight
  record) over wall seconds from MISSION_START to mission complete. Target: >= 100x.
- idle: the mock's own CPU time (utime + stime from /proc) over ``--idle-s`` wall seconds, disarmed,
  one GCS connected (so telemetry streams), at speedup 1 and 50; as % of one core.

The machine is shared (2 cores, several helpers): read the numbers as orders of magnitude.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from sitl_mock.process import start_mock  # noqa: E402

LAT0, LON0 = 47.397742, 8.545594
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _gcs(url: str) -> mavutil.mavfile:
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    conn.mav = mavlink.MAVLink(conn, srcSystem=255, srcComponent=190)
    conn.WIRE_PROTOCOL_VERSION, conn.first_byte = "2.0", False
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return conn


def _recv(conn: mavutil.mavfile, types: list[str], timeout: float, cond=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.5)
        if m is not None and (cond is None or cond(m)):
            return m
    raise TimeoutError(f"no {types} within {timeout} s")


def _mission(ardupilot: bool, n: int = 100) -> list[tuple]:
    items = [(0, 16, 0, 0, LAT0, LON0, 0)] if ardupilot else []
    items.append((REL, 22, 0, 0, LAT0, LON0, 20))
    for i in range(n):
        row, col = divmod(i, 10)
        col = col if row % 2 == 0 else 9 - col  # lawn-mower
        lat = LAT0 + (row * 60.0) / 111_320.0
        lon = LON0 + (col * 60.0) / (111_320.0 * math.cos(math.radians(LAT0)))
        items.append((REL, 16, 0, 0, lat, lon, 20))
    items.append((REL, 20, 0, 0, 0, 0, 0))
    return items


def _upload(conn: mavutil.mavfile, items: list[tuple]) -> None:
    conn.mav.mission_count_send(1, 1, len(items), 0)
    while True:
        m = _recv(conn, ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], 10)
        if m.get_type() == "MISSION_ACK":
            if m.type != 0:
                raise RuntimeError(f"upload refused: {m}")
            return
        frame, cmd, p1, p2, lat, lon, z = items[m.seq]
        conn.mav.mission_item_int_send(1, 1, m.seq, frame, cmd, 0, 1, p1, p2, 0, 0,
                                       round(lat * 1e7), round(lon * 1e7), z, 0)


def fly_once(flavor: str, speedup: float) -> dict[str, float]:
    ardupilot = flavor == "ardupilot"
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(tmp) / "rec.jsonl"
        with start_mock(flavor=flavor, speedup=speedup, gps_delay_s=1.0, record=record,
                        extra_args=["--record-period", "5"]) as mock:
            conn = _gcs(mock.gcs_url)
            _recv(conn, ["HOME_POSITION"], 20)
            items = _mission(ardupilot)
            _upload(conn, items)
            if ardupilot:
                conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
                conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                time.sleep(0.2)
            t0 = time.monotonic()
            conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
            _recv(conn, ["MISSION_CURRENT"], 600, cond=lambda m: m.mission_state == 5)
            wall = time.monotonic() - t0
            conn.close()
        events = [json.loads(x) for x in record.read_text().splitlines()]
    start = next(e["t_s"] for e in events if e.get("event") == "mode_changed" and e["mode"] in (3, 67371008))
    end = next(e["t_s"] for e in events if e.get("event") == "mission_complete")
    reached = sum(1 for e in events if e.get("event") == "item_reached")
    return {"sim_s": end - start, "wall_s": wall, "ratio": (end - start) / wall, "reached": reached}


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def idle_once(flavor: str, speedup: float, seconds: float) -> float:
    with start_mock(flavor=flavor, speedup=speedup, gps_delay_s=0.5) as mock:
        conn = _gcs(mock.gcs_url)
        _recv(conn, ["HEARTBEAT"], 10)
        c0, t0 = _cpu_s(mock.pid), time.monotonic()
        while time.monotonic() - t0 < seconds:  # keep reading, as a GCS does
            conn.recv_match(blocking=True, timeout=0.2)
        c1, t1 = _cpu_s(mock.pid), time.monotonic()
        conn.close()
    return 100.0 * (c1 - c0) / (t1 - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--speedup", type=float, default=5000.0)
    ap.add_argument("--idle-s", type=float, default=10.0)
    args = ap.parse_args()
    print("| flavour | measure | median | runs |")
    print("|---|---|---|---|")
    for flavor in ("ardupilot", "px4"):
        runs = [fly_once(flavor, args.speedup) for _ in range(args.repeats)]
        ratios = [r["ratio"] for r in runs]
        print(f"| {flavor} | 100-waypoint mission: sim/wall (nominal {args.speedup:g}x) | "
              f"{statistics.median(ratios):.0f}x | " + ", ".join(f"{x:.0f}" for x in ratios)
              + f" (sim {statistics.median(r['sim_s'] for r in runs):.0f} s, "
              f"{runs[0]['reached']} items reached) |")
        for speedup in (1.0, 50.0):
            cpu = [idle_once(flavor, speedup, args.idle_s) for _ in range(args.repeats)]
            print(f"| {flavor} | idle CPU, speedup {speedup:g}, 1 GCS | {statistics.median(cpu):.1f} % | "
                  + ", ".join(f"{x:.1f}" for x in cpu) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
