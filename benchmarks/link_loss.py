"""Mission uploads through a lossy link (issue 15): time and correctness, against the mock and the real SITLs.

    python benchmarks/link_loss.py [--targets mock-ardupilot,mock-px4,ardupilot,px4] [--runs 10]
                                   [--items 120] [--scenarios loss,dup-jitter]
    python benchmarks/link_loss.py --soak 1000 [--targets mock-ardupilot]      (the soak)

Every run is a verified upload of ``--items`` items, what ``uavnav upload`` does (PlanTransfer:
MISSION_COUNT to the final MISSION_ACK with whole-transfer retries, then a read-back compared with
``compare_missions``; a lost final ACK is resolved by that read-back), timed whole; then the benchmark
reads the mission back once more itself and compares: a success whose read-back differs is a *wrong
success*. Scenarios, through benchmarks/link_lossy_proxy.py, each way independently:
``loss`` 30 % of datagrams dropped; ``dup-jitter`` 30 % dropped, 10 % duplicated, every datagram held
uniform 0-30 ms (so reordered). Targets: the bundled sitl_mock's flavours (udpin) and the real
ArduCopter / PX4 SITLs named by UAVNAV_ARDUPILOT_SITL / UAVNAV_PX4_SITL (tests/autopilots.py: own
network namespace, speedup 10; the proxy and the client run inside it). Reported: median and p95 of
the verified upload, the judge's read-back, failures, wrong successes. Targets (issue 15): upload
median <= 5 s and p95 <= 10 s at 30 % loss, median <= 10 s with duplicates and jitter.

``--soak N``: N uploads cycling through ``--scenarios`` (both by default; ``--scenarios dup-jitter``:
every one with loss, duplicates and reordering), each with a mission different from the one before (so
a stale read-back cannot pass), every read-back compared; reports the same plus the count of identical
read-backs. ``--clean-judge``: the judge reads back over a clean link (the verified upload itself still
runs, and verifies, through the faults), which takes a long soak's time down to the uploads'.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import logging
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from link_lossy_proxy import Faults, LossyProxy  # noqa: E402

SCENARIOS = {"loss": Faults(loss=0.3), "dup-jitter": Faults(loss=0.3, dup=0.1, jitter_s=0.03)}


@contextlib.contextmanager
def target(name: str) -> Iterator[tuple[Callable[..., Any], LossyProxy]]:
    """(call, proxy): ``call(fn)`` runs fn where the vehicle's network is; the proxy is in front of it."""
    if name.startswith("mock-"):
        from sitl_mock.process import MockProcess

        mock = MockProcess(flavor=name[5:], endpoint="udpin:127.0.0.1:0", speedup=10, capacity=1000,
                           gps_delay_s=0.2).start()
        try:
            host, port = mock.gcs_url.split(":")[1:]
            with LossyProxy(Faults(), vehicle=(host, int(port))) as proxy:
                yield (lambda fn, *a: fn(*a)), proxy
        finally:
            mock.stop()
        return
    from tests import autopilots

    if name == "ardupilot":
        path = autopilots.ardupilot_binary()
        ap = autopilots.ardupilot(path) if path else None
    else:
        path = autopilots.px4_start_script()
        ap = autopilots.px4(path) if path else None
    if ap is None:
        env = autopilots.ARDUPILOT_ENV if name == "ardupilot" else autopilots.PX4_ENV
        raise SystemExit(f"{name}: {autopilots.skip_reason(env)}")
    with autopilots.started(ap):
        # the firmware pushes to 127.0.0.1:14550: the proxy takes that port (after the start-up check
        # released it) and the client talks to the proxy, all inside the firmware's namespace
        proxy = ap.call(lambda: LossyProxy(Faults(), listen_vehicle_port=14550))
        proxy.start()
        try:
            yield ap.call, proxy
        finally:
            proxy.stop()


def _missions(n_items: int, flavour: Any, count: int) -> list[Any]:
    """``count`` distinct missions of ``n_items`` (each differs from the one before in every item)."""
    from tests.integration.link_helpers import mission_of

    base = mission_of(n_items, flavour)
    return [replace(base, items=[replace(it, z=round(it.z + (k % 7) * 0.5, 1)) if i else it
                                 for i, it in enumerate(base.items)]) for k in range(count)]


def run_scenario(call: Callable[..., Any], proxy: LossyProxy, faults: Faults, runs: int, n_items: int,
                 *, alternate: dict[str, Faults] | None = None, progress: bool = False,
                 clean_judge: bool = False) -> dict[str, Any]:
    """``runs`` verified uploads (PlanTransfer.upload_mission, what ``uavnav upload`` does), each then
    checked by an independent read-back of our own (the judge of a wrong success)."""
    from uavnav.link.client import MissionClient
    from uavnav.link.connection import MavConnection
    from uavnav.link.plan import PlanTransfer, plan_flavour
    from uavnav.mission import compare_missions

    proxy.faults = Faults()  # connect and find the vehicle's home on a clean link
    conn = call(lambda: MavConnection.open(proxy.gcs_url, timeout_s=30))
    res: dict[str, Any] = {"upload": [], "read-back": [], "failed": 0, "wrong": 0, "identical": 0,
                           "rounds": 0, "errors": []}
    try:
        flavour = plan_flavour(conn.identity.flavour)
        client = MissionClient(conn)
        plans = PlanTransfer(client, flavour)
        missions = _missions(n_items, flavour, min(runs, 8))
        call(lambda: plans.upload_mission(missions[-1], wait_ready_s=30))
        cycle = list(alternate.values()) if alternate else [faults]
        for r in range(runs):
            proxy.faults = cycle[r % len(cycle)]
            mission = missions[r % len(missions)]
            t = time.perf_counter()
            try:
                report = call(plans.upload_mission, mission)
            except Exception as exc:  # a failure is counted and named, never hidden
                res["failed"] += 1
                res["errors"].append(f"{type(exc).__name__}: {exc}"[:200])
                continue
            res["upload"].append(time.perf_counter() - t)
            res["rounds"] += report.rounds
            if clean_judge:
                proxy.faults = Faults()
            t = time.perf_counter()
            try:
                got = call(client.download_items)
            except Exception as exc:
                res["errors"].append(f"judge's read-back {type(exc).__name__}: {exc}"[:200])
                continue
            res["read-back"].append(time.perf_counter() - t)
            if compare_missions(list(mission.items), list(got.items), flavour):
                res["wrong"] += 1  # the upload said done and the vehicle holds something else
            else:
                res["identical"] += 1
            if progress and (r + 1) % 50 == 0:
                print(f"    {r + 1}/{runs}: {res['failed']} failed, {res['wrong']} wrong", flush=True)
    finally:
        proxy.faults = Faults()
        call(conn.close)
    return res


def _q(samples: list[float], q: float) -> str:
    if not samples:
        return "n/a"
    s = sorted(samples)
    return f"{s[min(len(s) - 1, round(q * (len(s) - 1)))]:.2f}"


def report(name: str, scenario: str, res: dict[str, Any]) -> None:
    up, rb = res["upload"], res["read-back"]
    med = f"{statistics.median(up):.2f}" if up else "n/a"
    print(f"| {name} | {scenario} | {len(up) + res['failed']} | {med} | {_q(up, 0.95)} | {_q(up, 1.0)} | "
          f"{_q(rb, 0.5)} | {res['failed']} | {res['wrong']} | {res['identical']} |", flush=True)
    for err, n in collections.Counter(res["errors"]).most_common():
        print(f"    {n} x {err}", file=sys.stderr)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", default="mock-ardupilot,mock-px4,ardupilot,px4")
    ap.add_argument("--scenarios", default="loss,dup-jitter")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--items", type=int, default=120)
    ap.add_argument("--soak", type=int, default=0, metavar="N")
    ap.add_argument("--clean-judge", action="store_true",
                    help="the judge's own read-back goes over a clean link")
    args = ap.parse_args()
    logging.basicConfig(level=getattr(logging, os.environ.get("UAVNAV_BENCH_LOG", "ERROR")),
                        format="%(relativeCreated)8.0f %(name)s %(message)s")
    os.environ.setdefault("PYTHONPATH", str(REPO))
    print(f"{args.items} items; seconds; p95/max of the upload; read-back = download + compare")
    print("| target | scenario | runs | upload median | p95 | max | read-back median | failed | wrong "
          "successes | identical |\n|---|---|---|---|---|---|---|---|---|---|")
    for name in args.targets.split(","):
        with target(name) as (call, proxy):
            scenarios = args.scenarios.split(",")
            if args.soak:
                res = run_scenario(call, proxy, SCENARIOS[scenarios[0]], args.soak, args.items,
                                   alternate={k: SCENARIOS[k] for k in scenarios}, progress=True,
                                   clean_judge=args.clean_judge)
                label = " / ".join(scenarios) + (" alternating" if len(scenarios) > 1 else "")
                report(name, f"soak: {label}", res)
                continue
            for scenario in scenarios:
                report(name, scenario, run_scenario(call, proxy, SCENARIOS[scenario], args.runs, args.items,
                                                    clean_judge=args.clean_judge))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
