"""The same short mission flown on the real firmware and on the mock's flavour of it, compared from each
vehicle's own reports (GLOBAL_POSITION_INT, MISSION_ITEM_REACHED).

    UAVNAV_ARDUPILOT_SITL=.../arducopter UAVNAV_PX4_SITL=.../start.sh \\
        python benchmarks/flight_model.py [--firmware px4 ardupilot] [--speedup 10]

The mission: take off to 10 m, DO_CHANGE_SPEED 8 m/s, a 60 m leg east, a 60 m leg north (a 90° corner),
a leg climbing 10 m over 40 m, then loiter. Per vehicle: cruise speed (95th percentile of horizontal
speed), the largest horizontal acceleration, climb and descent rates, the closest pass to the corner
waypoint, and the world time of each MISSION_ITEM_REACHED from the mission start.

``--hold S`` gives the corner waypoint a hold of S seconds and reports, from the vehicle's track, when it
came within 2 m of the corner (ArduCopter's WPNAV_RADIUS), when it was at rest there (< 0.3 m/s), and
when the corner's MISSION_ITEM_REACHED came: the hold runs from which of the two?
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
from rich.console import Console
from rich.table import Table

from tests import autopilots
from uavnav.geo import GeoOrigin
from uavnav.link.vehicle import Vehicle
from uavnav.mission import MissionEnd, mission_from_path

LEGS_ENU_M = np.array([[0.0, 0.0, 10.0], [60.0, 0.0, 10.0], [60.0, 60.0, 10.0], [60.0, 100.0, 20.0]])


def fly(url: str, timeout_s: float = 120.0, hold_s: float = 0.0) -> dict:
    """Fly the mission on the vehicle at ``url``; -> its reports and item-reached times."""
    v = Vehicle.connect(url, timeout_s=20.0)
    reports: list[tuple[float, np.ndarray, np.ndarray]] = []
    reached: list[tuple[int, float]] = []
    lock = threading.Lock()

    def on(msg) -> None:
        if msg.get_srcSystem() != v.identity.system_id:
            return
        with lock:
            if msg.get_type() == "GLOBAL_POSITION_INT":
                reports.append((msg.time_boot_ms / 1000.0, np.array([msg.lat / 1e7, msg.lon / 1e7,
                                                                     msg.relative_alt / 1000.0]),
                                np.array([msg.vy, msg.vx, -msg.vz]) / 100.0))
            elif reports:
                reached.append((int(msg.seq), reports[-1][0]))

    sub = v.conn.subscribe(on, ("GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"))
    try:
        v.wait_ready(60.0)
        home = v.telemetry.home
        deadline = time.monotonic() + 60.0
        while True:      # ArduCopter: a fix and a home before its EKF is ready to arm
            try:
                v.takeoff(10.0, wait=True, timeout_s=60.0)
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        p = v.position()
        origin = GeoOrigin(p.lat_deg, p.lon_deg, home.alt_m)
        mission = mission_from_path(LEGS_ENU_M, origin, flavour=v.flavour, home=origin, speed_m_s=8.0,
                                    acceptance_radius_m=1.0, end=MissionEnd.LOITER,
                                    hold_time_s=[0.0, hold_s, 0.0])
        v.upload_mission(mission, verify=True)
        with lock:
            t_start = reports[-1][0]
        v.start_mission()
        last = len(mission.items) - 1
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with lock:
                done = any(s >= last - 1 for s, _ in reached)
            if done:
                time.sleep(1.0)
                break
            time.sleep(0.1)
        with lock:
            rep, rch = list(reports), list(reached)
    finally:
        sub.close()
        v.close()
    return {"origin": origin, "t_start": t_start, "reports": [r for r in rep if r[0] >= t_start],
            "reached": [(s, t - t_start) for s, t in rch if t >= t_start], "items": len(mission.items),
            "corner_seq": next(i.seq for i in mission.nav_items
                               if i.command == 16 and np.allclose(origin.to_enu(np.array(
                                   [i.lat_deg, i.lon_deg, origin.alt_m]))[:2], LEGS_ENU_M[2, :2], atol=0.5))}


def stats(run: dict) -> dict:
    o: GeoOrigin = run["origin"]
    t = np.array([r[0] for r in run["reports"]])
    pos = np.array([o.to_enu(np.array([r[1][0], r[1][1], o.alt_m])) for r in run["reports"]])
    pos[:, 2] = [r[1][2] for r in run["reports"]]
    vel = np.array([r[2] for r in run["reports"]])
    h = np.linalg.norm(vel[:, :2], axis=1)
    dt = np.diff(t)
    ok = dt > 1e-3
    acc = np.linalg.norm(np.diff(vel[:, :2], axis=0)[ok], axis=1) / dt[ok]
    to_corner = np.linalg.norm(pos[:, :2] - LEGS_ENU_M[2, :2], axis=1)
    corner = float(to_corner.min())
    speed = np.linalg.norm(vel, axis=1)
    t_rel = t - t[0]
    inside = np.nonzero(to_corner <= 2.0)[0]
    enter = float(t_rel[inside[0]]) if len(inside) else None
    rest_i = [i for i in inside if speed[i] < 0.3]
    rest = float(t_rel[rest_i[0]]) if rest_i else None
    done = dict(run["reached"]).get(run["corner_seq"])
    return {"cruise_m_s": float(np.percentile(h, 95)), "max_accel_m_s2": float(np.percentile(acc, 99)),
            "climb_m_s": float(vel[:, 2].max()), "descent_m_s": float(-vel[:, 2].min()),
            "corner_pass_m": corner, "report_hz": float(len(t) / max(t[-1] - t[0], 1e-9)),
            "reached_s": {s: round(x, 1) for s, x in run["reached"]},
            "corner": {"within_2m_s": enter, "at_rest_s": rest, "reached_s": done,
                       "speed_at_reached_m_s": None if done is None else
                       float(speed[int(np.argmin(np.abs(t_rel - done)))])}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--firmware", nargs="+", choices=("px4", "ardupilot"), default=["px4", "ardupilot"])
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--hold", type=float, default=0.0, metavar="S", help="hold time at the corner [s]")
    args = ap.parse_args()
    from sitl_mock.process import start_mock

    con = Console()
    rows = []
    for kind in args.firmware:
        real = (autopilots.px4(autopilots.px4_start_script(), speedup=args.speedup) if kind == "px4"
                else autopilots.ardupilot(autopilots.ardupilot_binary(), speedup=args.speedup))
        with autopilots.started(real):
            rows.append((f"{kind} (real)", stats(real.call(fly, real.url, hold_s=args.hold))))
        with start_mock(flavor=kind, speedup=args.speedup) as mock:
            rows.append((f"{kind} (mock)", stats(fly(mock.gcs_url, hold_s=args.hold))))
        for name, st in rows[-2:]:
            con.print(name, st)
    t = Table(title=f"the same mission, speed-up {args.speedup:g}")
    for col in ("vehicle", "cruise [m/s]", "accel p99 [m/s²]", "climb [m/s]", "descent [m/s]",
                "corner pass [m]", "reports [Hz]", "item reached [s from start]"):
        t.add_column(col)
    for name, st in rows:
        t.add_row(name, f"{st['cruise_m_s']:.2f}", f"{st['max_accel_m_s2']:.2f}", f"{st['climb_m_s']:.2f}",
                  f"{st['descent_m_s']:.2f}", f"{st['corner_pass_m']:.2f}", f"{st['report_hz']:.1f}",
                  " ".join(f"{s}:{x}" for s, x in sorted(st["reached_s"].items())))
    con.print(t)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
