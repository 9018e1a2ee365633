"""Eight mock vehicles on one link: concurrent verified uploads, and the cost of their telemetry.

    python benchmarks/fleet_link.py [--vehicles 8] [--items 120] [--repeats 5] [--speedup 5] [--seconds 10]

Eight single-vehicle mocks (half ArduPilot, half PX4; system ids 1..8) all push to one
``udpin:127.0.0.1:PORT``: one FleetConnection, one Vehicle attached per system id.

1. Uploads, on loopback and again with the mission messages delayed ``--latency-ms`` each way (a
   telemetry radio's round trip; the mock's fault injection). T1: a verified upload of ``--items``
   items to one vehicle alone (each vehicle in turn; the median per flavour: ArduPilot verifies by
   read-back, PX4 by its plan id). T8: a verified upload of a different mission to every vehicle at
   once (``upload_missions``), to the last verification. Target: T8 <= 2 x T1 (the slower flavour's).
2. Telemetry. With every vehicle streaming what uavnav asks for, a loop steps every 50 ms, reading
   all vehicles' snapshots (``Telemetry.snapshot()``) and optionally computing ``--work-ms`` of pure
   Python (a planner's step) in between. Reported: the step's own cost (reading 8 snapshots), the
   messages ingested per second, the receive thread's CPU per message, and how old each vehicle's
   newest position was when read (a starved receive thread shows as stale positions).

Medians over repeats; the machine is shared (2 cores), so the spread is printed too.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import HOME, mission_of
from uavnav.link.fleet import FleetConnection, upload_missions
from uavnav.link.vehicle import Vehicle
from uavnav.mission import HomePosition


def _stats(xs: list[float], unit: str = "s", scale: float = 1.0) -> str:
    xs = sorted(x * scale for x in xs)
    p95 = xs[min(len(xs) - 1, int(0.95 * len(xs)))]
    return (f"median {statistics.median(xs):.3f} {unit} (min {xs[0]:.3f}, p95 {p95:.3f}, max {xs[-1]:.3f}; "
            f"n={len(xs)})")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _shifted(east_m: float) -> HomePosition:
    return HomePosition(HOME.lat_deg, HOME.lon_deg + east_m / 75_000.0, HOME.alt_m)


def uploads(vehicles: list[Vehicle], n_items: int, repeats: int) -> dict[str, float]:
    single: dict[str, list[float]] = {}
    together: list[float] = []
    for r in range(repeats):
        for v in vehicles:
            m = mission_of(n_items, v.flavour.value)
            t = time.perf_counter()
            report = v.upload_mission(m)
            assert report.verified
            single.setdefault(v.flavour.value, []).append(time.perf_counter() - t)
        # a different mission of the same size for each vehicle, every round: shifted east by 10 m a vehicle
        pairs = [(v, mission_of(n_items, v.flavour.value, home=_shifted(10.0 * (i + r + 1))))
                 for i, v in enumerate(vehicles)]
        t = time.perf_counter()
        reports = upload_missions(pairs)
        together.append(time.perf_counter() - t)
        assert all(rep.verified for rep in reports)
    for flavour, xs in single.items():
        print(f"  T1 {flavour:9s} one vehicle alone: {_stats(xs)}")
    print(f"  T{len(vehicles)} all at once:            {_stats(together)}")
    t1 = max(statistics.median(xs) for xs in single.values())
    ratio = statistics.median(together) / t1
    print(f"  T{len(vehicles)} / T1 (slower flavour) = {ratio:.2f}  (target <= 2)")
    return {"t1_s": t1, "tn_s": statistics.median(together), "ratio": ratio}


def telemetry(link: FleetConnection, vehicles: list[Vehicle], seconds: float, work_ms: float) -> None:
    steps: list[float] = []
    ages: list[float] = []
    n0, cpu0, main0, t0 = link.messages_received, time.process_time(), time.thread_time(), time.monotonic()
    next_step = t0
    while time.monotonic() - t0 < seconds:
        t = time.perf_counter()
        snaps = [v.telemetry.snapshot() for v in vehicles]
        steps.append(time.perf_counter() - t)
        now = time.monotonic()
        ages += [now - s.position.received_s for s in snaps if s.position is not None]
        end = time.perf_counter() + work_ms / 1000.0
        while time.perf_counter() < end:  # a planner's step holds the GIL like this
            sum(i * i for i in range(200))
        next_step += 0.05
        time.sleep(max(0.0, next_step - time.monotonic()))
    elapsed = time.monotonic() - t0
    msgs = link.messages_received - n0
    rx_cpu = (time.process_time() - cpu0) - (time.thread_time() - main0)  # every other thread's CPU
    print(f"  step reading {len(vehicles)} snapshots: {_stats(steps, 'ms', 1e3)}")
    print(f"  messages ingested: {msgs / elapsed:.0f}/s; other threads' CPU {rx_cpu / elapsed * 100:.0f} % "
          f"of a core, {rx_cpu / max(msgs, 1) * 1e6:.0f} us per message")
    print(f"  newest position's age when read: {_stats(ages, 'ms', 1e3)}")


def run(args: argparse.Namespace, latency_ms: float) -> None:
    """Start the mocks (mission messages delayed ``latency_ms`` each way), measure, stop them."""
    port = _free_port()
    faults = [f"both.delay=1,both.delay_ms={latency_ms:g},msgs=MISSION_"] if latency_ms else None
    mocks = []
    try:
        for k in range(1, args.vehicles + 1):
            h = _shifted(10.0 * k)
            mocks.append(MockProcess(flavor="ardupilot" if k <= (args.vehicles + 1) // 2 else "px4", sysid=k,
                                     speedup=args.speedup, gps_delay_s=0.5, faults=faults,
                                     home=(h.lat_deg, h.lon_deg, h.alt_m),
                                     endpoint=f"udpout:127.0.0.1:{port}").start())
        with FleetConnection.open(f"udpin:127.0.0.1:{port}") as link:
            t = time.perf_counter()
            found = link.vehicles(count=args.vehicles, timeout_s=30)
            print(f"{len(found)} vehicles found on {link.url} in {time.perf_counter() - t:.2f} s: systems "
                  f"{[i.system_id for i in found]}")
            vehicles = [Vehicle.attach(link, i.system_id) for i in found]
            for v in vehicles:
                v.wait_ready(30)
            where = f"mission messages delayed {latency_ms:g} ms each way" if latency_ms else "loopback"
            print(f"uploads of {args.items} items, verified, {args.repeats} rounds, {where}:")
            uploads(vehicles, args.items, args.repeats)
            if not latency_ms:
                print(f"telemetry for {args.seconds:g} s at speed-up {args.speedup:g}, "
                      f"work {args.work_ms:g} ms/step:")
                telemetry(link, vehicles, args.seconds, args.work_ms)
            for v in vehicles:
                v.close()
    finally:
        for m in mocks:
            m.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--items", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--speedup", type=float, default=5.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--work-ms", type=float, default=0.0, help="pure-Python work per telemetry step")
    ap.add_argument("--latency-ms", type=float, default=15.0,
                    help="a second run with mission messages delayed this much each way (0: none)")
    args = ap.parse_args()
    run(args, 0.0)
    if args.latency_ms:
        run(args, args.latency_ms)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
