"""Wall time of one CLI command, as a user runs it: ``uavnav upload`` of a 5-item mission to the bundled
sitl_mock on loopback, each run a fresh process, over TCP and over UDP, for both mock flavours.

    python benchmarks/cli_connect.py [--runs 5] [--flavour ardupilot|px4|both] [--mavsdk] [--tree DIR]
    UAVNAV_ARDUPILOT_SITL=... UAVNAV_PX4_SITL=... python benchmarks/cli_connect.py --real

A command's wall time is Python's start, the connect (the vehicle's heartbeat: asked for with
MAV_CMD_REQUEST_MESSAGE, not waited for) and the transfer. ``uavnav --version`` (Python's start and
the CLI's imports, no link) is timed beside it. ``--mavsdk`` adds the same upload through
``--backend mavsdk`` (MAVSDK's own server process and its discovery) for comparison. Target: every
upload <= 0.4 s, median <= 0.3 s. ``--tree`` runs the uavnav of another checkout (e.g. an export of an
earlier commit) against the same mock. ``--real`` times the same upload to the real ArduCopter and PX4
SITL instead (tests/autopilots.py starts them, each in its own network namespace; the command runs in
it through ``nsenter``, over the firmwares' UDP link). The machine is shared: every sample is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sitl_mock.process import MockProcess  # noqa: E402
from tests.integration.link_helpers import mission_of  # noqa: E402
from uavnav.mission import save_mission  # noqa: E402


def _run(args: list[str], tree: Path = ROOT, prefix=lambda argv: argv) -> tuple[float, int, str]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    t = time.perf_counter()
    r = subprocess.run(prefix([sys.executable, "-m", "uavnav", *args]), cwd=tree, capture_output=True,
                       text=True, timeout=60, env=env, stdin=subprocess.DEVNULL)
    return time.perf_counter() - t, r.returncode, (r.stderr or r.stdout).strip().splitlines()[-1:]


def _row(label: str, samples: list[float]) -> str:
    s = ", ".join(f"{x:.2f}" for x in samples)
    return (f"| {label} | {statistics.median(samples):.3f} | {max(samples):.3f} | {s} |")


def real_firmwares(runs: int, tree: Path) -> float:
    """The upload to each real firmware named by the environment (tests/autopilots.py); the slowest run."""
    from tests import autopilots

    worst = 0.0
    starts = {"ardupilot": (autopilots.ardupilot_binary(), autopilots.ardupilot),
              "px4": (autopilots.px4_start_script(), autopilots.px4)}
    with tempfile.TemporaryDirectory() as tmp:
        for flavour, (path, make) in starts.items():
            if path is None:
                print(f"{flavour}: not set ({autopilots.skip_reason(flavour)})", file=sys.stderr)
                continue
            plan = Path(tmp) / f"{flavour}.plan"
            save_mission(mission_of(5, flavour), plan)
            with autopilots.started(make(path)) as ap:
                args = ["upload", str(plan), "--connect", ap.url]
                _run([*args, "--wait-ready", "60"], tree, ap.command)  # not timed: a fix and home first
                samples = []
                for _ in range(runs):
                    wall, rc, tail = _run(args, tree, ap.command)
                    if rc != 0:
                        print(f"{flavour}: exit {rc}: {tail}", file=sys.stderr)
                    samples.append(wall)
                print(_row(f"upload 5 items, real {flavour} SITL, UDP (uavnav)", samples))
                worst = max(worst, *samples)
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--flavour", default="both", choices=("ardupilot", "px4", "both"))
    ap.add_argument("--mavsdk", action="store_true", help="also time --backend mavsdk")
    ap.add_argument("--tree", type=Path, default=ROOT, help="the checkout whose uavnav is run")
    ap.add_argument("--real", action="store_true", help="the real firmwares instead of the mock")
    args = ap.parse_args()
    tree = args.tree.resolve()
    flavours = ("ardupilot", "px4") if args.flavour == "both" else (args.flavour,)
    print("| command | median [s] | max [s] | every run [s] |")
    print("|---|---|---|---|")
    version = [_run(["--version"], tree)[0] for _ in range(args.runs)]
    print(_row("uavnav --version", version))
    if args.real:
        print(f"\nslowest uavnav upload: {real_firmwares(args.runs, tree):.3f} s")
        return 0
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for flavour in flavours:
            plan = Path(tmp) / f"{flavour}.plan"
            save_mission(mission_of(5, flavour), plan)
            mock = MockProcess(flavor=flavour, endpoint=["tcpin:127.0.0.1:0", "udpin:127.0.0.1:0"],
                               gps_delay_s=0.2).start()
            try:
                # not timed: until the mock has a home position (a mission needs one)
                _run(["upload", str(plan), "--connect", mock.gcs_urls[0], "--wait-ready", "20"])
                for url, transport in zip(mock.gcs_urls, ("TCP", "UDP"), strict=True):
                    backends = [("uavnav", [])]
                    if args.mavsdk:
                        backends.append(("MAVSDK", ["--backend", "mavsdk"]))
                    for name, extra in backends:
                        samples = []
                        for _ in range(args.runs):
                            wall, rc, tail = _run(["upload", str(plan), "--connect", url, *extra], tree)
                            if rc != 0:
                                print(f"{flavour} {transport} {name}: exit {rc}: {tail}", file=sys.stderr)
                            samples.append(wall)
                        print(_row(f"upload 5 items, {flavour} mock, {transport} ({name})", samples))
                        if name == "uavnav":
                            worst = max(worst, max(samples))
            finally:
                mock.stop()
    print(f"\nslowest uavnav upload: {worst:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
