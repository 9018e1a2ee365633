"""Mission upload speed over loopback to the bundled sitl_mock: uavnav.link vs MAVSDK's MissionRaw.

    python benchmarks/upload_speed.py [--repeats 7] [--flavour ardupilot|px4|both] [--lossy-repeats 7]

1. 700 items, clean link: our upload (to the vehicle's MISSION_ACK, no read-back) and MAVSDK 4.1's
   ``MissionRaw.upload_mission`` of the same items to the same mock in the same run, in alternating
   blocks (each client alone on the link while it is timed), plus our verified upload (upload +
   read-back + compare). Target: ours no slower than MAVSDK.
2. 120 items with the mock's fault injection at 30 % loss in each direction (all messages), seeded:
   our verified upload (what ``uavnav upload`` does). Target: <= 5 s. MAVSDK's upload on the same lossy
   link is shown next to it, with its own timeouts (a failure is reported, not hidden).

Medians over repeats. The machine is shared (2 cores, several other jobs): treat the numbers as noisy;
each run prints every sample so the spread is visible.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import mission_of
from uavnav.link.mavsdk_backend import MavsdkMissions
from uavnav.link.vehicle import Vehicle


def _timed(fn) -> tuple[float | None, str]:
    t = time.perf_counter()
    try:
        fn()
    except Exception as exc:  # a benchmark reports failures, it does not stop at them
        return None, f"{type(exc).__name__}: {str(exc)[:120]}"
    return time.perf_counter() - t, ""


def _fmt(samples: list[float | None]) -> str:
    ok = [s for s in samples if s is not None]
    failed = len(samples) - len(ok)
    if not ok:
        return f"all {failed} runs failed"
    text = f"median {statistics.median(ok):.3f} s  (min {min(ok):.3f}, max {max(ok):.3f}; n={len(ok)})"
    return text + (f", {failed} failed" if failed else "")


def clean_700(flavour: str, repeats: int) -> dict[str, list[float | None]]:
    """Alternating blocks: our client alone on the link, then MAVSDK alone (a second GCS on the same
    udpin endpoint would receive, and decode, the other's whole transfer)."""
    mock = MockProcess(flavor=flavour, speedup=10, capacity=1000, gps_delay_s=0.2).start()
    out: dict[str, list[float | None]] = {"ours": [], "mavsdk": [], "ours_verified": []}
    errors: list[str] = []
    try:
        for _ in range(repeats):
            with Vehicle.connect(mock.gcs_url) as vehicle:
                vehicle.wait_ready(20)
                mission = mission_of(700, vehicle.flavour)
                items = list(mission.items)
                for name, fn in (("ours", lambda v=vehicle, i=items: v.missions.upload_items(i)),
                                 ("ours_verified", lambda v=vehicle, m=mission: v.upload_mission(m))):
                    dt, err = _timed(fn)
                    out[name].append(dt)
                    errors += [f"{name}: {err}"] if err else []
            with MavsdkMissions.connect(mock.gcs_url) as ms:
                dt, err = _timed(lambda s=ms, i=items: s.upload_items(i))
                out["mavsdk"].append(dt)
                errors += [f"mavsdk: {err}"] if err else []
    finally:
        mock.stop()
    for e in errors:
        print("   ", e)
    return out


def lossy_120(flavour: str, repeats: int, loss: float = 0.3) -> dict[str, list[float | None]]:
    out: dict[str, list[float | None]] = {"ours_verified": [], "ours_upload_only": [], "mavsdk": []}
    errors: list[str] = []
    for seed in range(repeats):
        faults = {"both.drop": loss, "seed": seed}
        mock = MockProcess(flavor=flavour, speedup=10, capacity=1000, gps_delay_s=0.2, faults=faults).start()
        try:
            with Vehicle.connect(mock.gcs_url, timeout_s=20) as vehicle:
                vehicle.wait_ready(30)
                mission = mission_of(120, vehicle.flavour)
                dt, err = _timed(lambda v=vehicle, m=mission: v.upload_mission(m))
                out["ours_verified"].append(dt)
                errors += [f"ours_verified seed {seed}: {err}"] if err else []
                dt, err = _timed(lambda v=vehicle, m=mission: v.missions.upload_items(list(m.items)))
                out["ours_upload_only"].append(dt)
                errors += [f"ours_upload_only seed {seed}: {err}"] if err else []
            try:
                with MavsdkMissions.connect(mock.gcs_url, timeout_s=20) as ms:
                    dt, err = _timed(lambda s=ms, m=mission: s.upload_items(list(m.items)))
            except Exception as exc:
                dt, err = None, f"connect: {exc}"
            out["mavsdk"].append(dt)
            errors += [f"mavsdk seed {seed}: {err}"] if err else []
        finally:
            mock.stop()
    for e in errors:
        print("   ", e)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--lossy-repeats", type=int, default=7)
    ap.add_argument("--flavour", choices=("ardupilot", "px4", "both"), default="both")
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    flavours = ["ardupilot", "px4"] if args.flavour == "both" else [args.flavour]
    for flavour in flavours:
        print(f"== {flavour}: 700 items, clean loopback, {args.repeats} repeats")
        res = clean_700(flavour, args.repeats)
        for name, samples in res.items():
            print(f"  {name:<16} {_fmt(samples)}   {[round(s, 3) if s else None for s in samples]}")
        ours, theirs = (statistics.median([s for s in res[k] if s is not None] or [float('nan')])
                        for k in ("ours", "mavsdk"))
        print(f"  ours / MAVSDK = {ours / theirs:.2f}  (target <= 1.0)")
    for flavour in flavours:
        print(f"== {flavour}: 120 items, 30 % loss each direction, {args.lossy_repeats} seeds")
        res = lossy_120(flavour, args.lossy_repeats)
        for name, samples in res.items():
            print(f"  {name:<16} {_fmt(samples)}   {[round(s, 2) if s else None for s in samples]}")
        print("  target: ours_verified <= 5 s")
    return 0


if __name__ == "__main__":
    # each MAVSDK instance leaves a mavsdk-component-metadata-* directory in the temp dir: a temp dir
    # of this run's own, removed after
    with tempfile.TemporaryDirectory(prefix="upload_speed-") as _tmp:
        os.environ["TMPDIR"] = _tmp
        raise SystemExit(main())
