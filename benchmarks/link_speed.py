"""Mission link speed, uavnav vs MAVSDK's client, side by side in one run (docs/link.md).

    python benchmarks/link_speed.py [--repeats 5] [--items 700] [--vehicles mavsdk,ardupilot,px4]
                                    [--transports udp,tcp] [--cli-repeats 5]

Vehicles: ``mavsdk`` is a vehicle built on MAVSDK 4.1's own mission server (a Mavsdk instance configured
as an autopilot component with ``MissionRawServer``, in its own process: ``--serve URL``); ``ardupilot``
and ``px4`` are the bundled sitl_mock's two flavours. Each over UDP and TCP loopback.

For each vehicle and transport, ``--repeats`` rounds; in each round uavnav's client and MAVSDK's client
(MissionRaw) take turns, each alone on the link (connected, timed, disconnected), and each times:
``upload`` (MISSION_COUNT to the vehicle's MISSION_ACK), ``download`` (REQUEST_LIST to our final ACK)
and ``read-back`` (what a verified upload adds: a download plus ``compare_missions`` against what was
sent). Connecting is not timed. Reported: medians, and uavnav / MAVSDK per operation (<= 1.0 is the
target). Finally the wall time of ``uavnav --version`` and ``uavnav --help`` (fresh processes).
The machine may be shared: compare only numbers from the same run.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


# ------------------------------------------------------------------------------ MAVSDK vehicle server
def serve(url: str) -> None:
    """Run a vehicle on MAVSDK's MissionRawServer at ``url`` (MAVSDK syntax) until SIGTERM."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw_server import MissionRawServerAsync

    async def run() -> None:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
        await sdk.add_any_connection(url)
        server = MissionRawServerAsync(await sdk.server_component())
        print("ready", flush=True)
        async for _result, _plan in server.subscribe_incoming_mission():
            pass  # the server stores the plan and answers downloads itself

    asyncio.run(run())


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavsdkVehicle:
    """The ``--serve`` process; ``gcs_url`` in pymavlink syntax. Stopped by PID."""

    def __init__(self, transport: str) -> None:
        if transport == "udp":
            port = _free_port(socket.SOCK_DGRAM)
            server_url, self.gcs_url = f"udpin://127.0.0.1:{port}", f"udpout:127.0.0.1:{port}"
        else:
            port = _free_port(socket.SOCK_STREAM)
            server_url, self.gcs_url = f"tcpin://127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve", server_url],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert self.proc.stdout is not None
        if self.proc.stdout.readline().strip() != "ready":
            self.stop()
            raise RuntimeError(f"MAVSDK vehicle on {server_url} did not start")

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)


class MockVehicle:
    def __init__(self, flavour: str, transport: str) -> None:
        from sitl_mock.process import MockProcess

        endpoint = "udpin:127.0.0.1:0" if transport == "udp" else "tcpin:127.0.0.1:0"
        self.mock = MockProcess(flavor=flavour, endpoint=endpoint, speedup=10, capacity=1000,
                                gps_delay_s=0.2).start()
        self.gcs_url = self.mock.gcs_url

    def stop(self) -> None:
        self.mock.stop()


# ------------------------------------------------------------------------------ the two clients
def _timed(fn: Callable[[], Any]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def round_uavnav(url: str, n_items: int) -> dict[str, float]:
    from tests.integration.link_helpers import mission_of
    from uavnav.link.client import MissionClient
    from uavnav.link.connection import MavConnection
    from uavnav.link.plan import plan_flavour
    from uavnav.mission import compare_missions

    with MavConnection.open(url, timeout_s=20) as conn:
        flavour = plan_flavour(conn.identity.flavour)
        client = MissionClient(conn)
        items = list(mission_of(n_items, flavour).items)

        def read_back() -> None:
            got = client.download_items()
            diffs = compare_missions(items, list(got.items), flavour)
            if diffs:
                raise RuntimeError(f"uavnav read-back differs: {diffs[:3]}")

        return {"upload": _timed(lambda: client.upload_items(items, wait_ready_s=10)),
                "download": _timed(client.download_items), "read-back": _timed(read_back)}


def round_mavsdk(url: str, n_items: int) -> dict[str, float]:
    from tests.integration.link_helpers import mission_of
    from uavnav.link.mavsdk_backend import MavsdkMissions
    from uavnav.mission import compare_missions

    with MavsdkMissions.connect(url, timeout_s=20) as ms:
        items = list(mission_of(n_items, ms.flavour).items)

        def read_back() -> None:
            got = ms.download_items()
            diffs = compare_missions(items, got, ms.flavour)
            if diffs:
                raise RuntimeError(f"MAVSDK read-back differs: {diffs[:3]}")

        return {"upload": _timed(lambda: ms.upload_items(items)), "download": _timed(ms.download_items),
                "read-back": _timed(read_back)}


def bench_vehicle(vehicle: str, transport: str, n_items: int, repeats: int) -> dict[str, dict[str, list]]:
    """A fresh vehicle for every client round: a udpin vehicle keeps sending to every GCS address it has
    seen, so a vehicle shared between rounds would slow each round by the ones before it."""
    out: dict[str, dict[str, list]] = {"uavnav": {}, "mavsdk": {}}
    for r in range(repeats):
        for who in (("uavnav", "mavsdk") if r % 2 == 0 else ("mavsdk", "uavnav")):
            try:
                target = MavsdkVehicle(transport) if vehicle == "mavsdk" else MockVehicle(vehicle, transport)
            except Exception as exc:  # a loaded machine may not start it in time: report, go on
                print(f"    {vehicle}/{transport} {who} round {r}: vehicle did not start: {exc}"[:300])
                for op in ("upload", "download", "read-back"):
                    out[who].setdefault(op, []).append(None)
                continue
            try:
                if vehicle == "ardupilot":
                    time.sleep(1.0)  # it refuses missions until it has a home (mock: 0.2 s at speedup 10)
                res = (round_uavnav(target.gcs_url, n_items) if who == "uavnav"
                       else round_mavsdk(target.gcs_url, n_items))
            except Exception as exc:  # a benchmark reports a failure, it does not hide it
                print(f"    {vehicle}/{transport} {who} round {r}: {type(exc).__name__}: {exc}"[:300])
                res = {"upload": None, "download": None, "read-back": None}
            finally:
                target.stop()
            for op, dt in res.items():
                out[who].setdefault(op, []).append(dt)
    return out


def _median(samples: list) -> float | None:
    ok = [s for s in samples if s is not None]
    return statistics.median(ok) if ok else None


def _fmt(value: float | None) -> str:
    return "failed" if value is None else f"{value:.3f}"


def cli_times(repeats: int) -> dict[str, float]:
    exe = [sys.executable, "-m", "uavnav"]
    out = {}
    for flag in ("--version", "--help"):
        samples = []
        for _ in range(repeats):
            t = time.perf_counter()
            subprocess.run([*exe, flag], stdout=subprocess.DEVNULL, check=True, cwd=REPO)
            samples.append(time.perf_counter() - t)
        out[flag] = statistics.median(samples)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--serve", metavar="URL", help=argparse.SUPPRESS)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--items", type=int, default=700)
    ap.add_argument("--vehicles", default="mavsdk,ardupilot,px4")
    ap.add_argument("--transports", default="udp,tcp")
    ap.add_argument("--cli-repeats", type=int, default=5)
    args = ap.parse_args()
    if args.serve:
        serve(args.serve)
        return 0
    logging.basicConfig(level=logging.ERROR)
    logging.getLogger("mavsdk").setLevel(logging.CRITICAL)
    print(f"{args.items} items, median of {args.repeats}, seconds; ratio = uavnav / MAVSDK (target <= 1.0)")
    print("| vehicle | link | operation | uavnav s | MAVSDK s | ratio |\n|---|---|---|---|---|---|")
    for vehicle in args.vehicles.split(","):
        for transport in args.transports.split(","):
            res = bench_vehicle(vehicle, transport, args.items, args.repeats)
            for op in ("upload", "download", "read-back"):
                ours, theirs = _median(res["uavnav"][op]), _median(res["mavsdk"][op])
                ratio = f"{ours / theirs:.2f}" if ours and theirs else "n/a"
                print(f"| {vehicle} | {transport} | {op} | {_fmt(ours)} | {_fmt(theirs)} | {ratio} |",
                      flush=True)
            samples = {w: {op: [round(s, 3) if s else None for s in v] for op, v in r.items()}
                       for w, r in res.items()}
            print(f"    samples {vehicle}/{transport}: {samples}", file=sys.stderr)
    if args.cli_repeats:
        for flag, dt in cli_times(args.cli_repeats).items():
            print(f"uavnav {flag}: {dt:.3f} s wall (median of {args.cli_repeats}; target <= 0.3 s)")
    return 0


if __name__ == "__main__":
    # MAVSDK leaves a mavsdk-component-metadata-* directory in the temp dir for every instance (client
    # and server alike, 20 a run): give this run and its children a temp dir of their own, removed after
    with tempfile.TemporaryDirectory(prefix="link_speed-") as _tmp:
        os.environ["TMPDIR"] = _tmp
        raise SystemExit(main())
