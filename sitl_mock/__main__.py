"""``python -m sitl_mock``: run the mock vehicle (or a fleet of them) until SIGINT / SIGTERM.

Once every endpoint is bound it prints one ``sitl_mock vehicle {json}`` line per vehicle (sysid,
flavor, home, the URLs it is on) and then ``sitl_mock ready URL [URL ...]`` with every actual address
(so ``udpin:127.0.0.1:0`` tells you the port it got), and on exit one line ``sitl_mock stats {json}``
(per-link traffic, fault counters, mission transfer counters, per vehicle).

A fleet: ``--vehicles N`` (of ``--flavor``) or ``--fleet ardupilot,px4,...`` (mixed), system ids
``--sysid``.. on; ``--endpoint`` then gives the endpoints every vehicle shares, ``--vehicle-endpoint``
each vehicle's own (``sitl``: the firmwares' SITL ports by instance; the default for a fleet without
``--endpoint``). See docs/sitl_mock.md, "A fleet".
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys

from .faults import FaultConfig
from .flavors import FLAVORS
from .links import signing_key_from
from .server import MockConfig, MockServer, print_ready


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"--home {text!r}: expected LAT,LON,ALT (degrees, degrees, metres AMSL)"
        )
    try:
        lat, lon, alt = (float(x) for x in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--home {text!r}: LAT,LON,ALT must be numbers") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"--home {text!r}: latitude/longitude out of range")
    return lat, lon, alt


def _fleet(text: str) -> list[str]:
    names = [n.strip().lower() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in FLAVORS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"--fleet {text!r}: expected a comma-separated list of {' | '.join(sorted(FLAVORS))}"
        )
    return names


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m sitl_mock", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--flavor", "--flavour", choices=sorted(FLAVORS), default="ardupilot")
    ap.add_argument(
        "--endpoint",
        action="append",
        default=[],
        metavar="URL",
        help="udpin:HOST:PORT | udpout:HOST:PORT | tcpin:HOST:PORT (repeatable; default: the "
        "flavour's SITL: ArduPilot tcpin:127.0.0.1:5760, PX4 udpout to 14550 and 14540)",
    )
    ap.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    ap.add_argument(
        "--lockstep",
        action="store_true",
        help="simulated time stands still until a ground station sends MAV_CMD_USER_1 (31010, SIM_STEP) "
        "with param1 = the simulated time in s to run to; --speedup is then unused",
    )
    ap.add_argument("--home", type=_home, default=MockConfig.home, metavar="LAT,LON,ALT")
    ap.add_argument("--sysid", type=int, default=1, help="system id (a fleet's first; the others follow)")
    fleet = ap.add_mutually_exclusive_group()
    fleet.add_argument("--vehicles", type=int, default=None, metavar="N", help="serve N vehicles of --flavor")
    fleet.add_argument(
        "--fleet",
        type=_fleet,
        default=None,
        metavar="FLAVOR,...",
        help="serve one vehicle per listed flavour (ardupilot | px4, mixed allowed)",
    )
    ap.add_argument(
        "--vehicle-endpoint",
        action="append",
        default=[],
        metavar="URL|sitl",
        help="an endpoint of each vehicle's own (repeatable): sitl = the firmware's SITL ports for the "
        "vehicle's instance (ArduPilot tcpin 5760+10i; PX4 udpin 18570+i and udpout 14540+i, i = sysid-1); "
        "a URL's port is shifted likewise (ArduPilot +10, PX4 +1 per instance; port 0: a free one each)",
    )
    ap.add_argument(
        "--pad-spacing",
        type=float,
        default=10.0,
        metavar="M",
        help="metres between a fleet's homes: vehicle k starts k*M east of --home (10)",
    )
    ap.add_argument(
        "--gps-delay",
        type=float,
        default=2.0,
        metavar="S",
        help="simulated seconds until GPS fix and home (arming refused before)",
    )
    ap.add_argument(
        "--capacity",
        type=int,
        default=None,
        help="mission items the vehicle can store (default: the flavour's, ArduPilot 650, PX4 10000)",
    )
    ap.add_argument("--fence-capacity", type=int, default=100)
    ap.add_argument("--rally-capacity", type=int, default=20)
    ap.add_argument(
        "--upload-timeout",
        type=float,
        default=None,
        metavar="S",
        help="wall seconds without an item before an upload is cancelled (flavour default)",
    )
    ap.add_argument(
        "--upload-retry",
        type=float,
        default=None,
        metavar="S",
        help="wall seconds before the expected item is requested again (flavour default)",
    )
    ap.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="e.g. out.drop=0.1 in.dup=0.05 both.delay=0.2 out.delay_ms=300 in.reorder=0.1 "
        "seed=7 msgs=MISSION_ (repeatable or comma-joined)",
    )
    ap.add_argument(
        "--signing-key",
        default=None,
        metavar="KEY",
        help="MAVLink 2 signing: 64 hex digits, or a passphrase (SHA-256 as MAVProxy does)",
    )
    ap.add_argument("--record", default=None, metavar="FILE", help="write the true flight as JSON lines")
    ap.add_argument("--record-period", type=float, default=0.2, metavar="S")
    ap.add_argument(
        "--parent-pid",
        type=int,
        default=None,
        metavar="PID",
        help="exit when this process (the one that started us) is gone",
    )
    ap.add_argument("-v", "--verbose", action="count", default=0)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        stream=sys.stderr,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    try:
        if not 1 <= args.sysid <= 255:
            raise ValueError(f"--sysid {args.sysid}: expected 1..255")
        if not args.speedup > 0:
            raise ValueError(f"--speedup {args.speedup}: expected > 0")
        if args.capacity is not None and args.capacity < 0:
            raise ValueError(f"--capacity {args.capacity}: expected >= 0")
        if args.vehicles is not None and not 1 <= args.vehicles <= 255:
            raise ValueError(f"--vehicles {args.vehicles}: expected 1..255")
        fleet = args.fleet or ([args.flavor] * args.vehicles if args.vehicles else [])
        cfg = MockConfig(
            flavor=args.flavor,
            endpoints=args.endpoint,
            speedup=args.speedup,
            home=args.home,
            sysid=args.sysid,
            gps_fix_delay_s=args.gps_delay,
            capacity=args.capacity,
            fence_capacity=args.fence_capacity,
            rally_capacity=args.rally_capacity,
            faults=FaultConfig.parse(args.fault),
            signing_key=signing_key_from(args.signing_key) if args.signing_key else None,
            record=args.record,
            record_period_s=args.record_period,
            upload_timeout_s=args.upload_timeout,
            parent_pid=args.parent_pid,
            upload_retry_s=args.upload_retry,
            lockstep=args.lockstep,
            fleet=fleet,
            pad_spacing_m=args.pad_spacing,
            vehicle_endpoints=args.vehicle_endpoint,
        )
        server = MockServer(cfg)
        urls = server.open()
    except (ValueError, OSError) as exc:
        print(f"sitl_mock: error: {exc}", file=sys.stderr)
        return 2

    def _stop(signum: int, frame: object) -> None:
        server.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print_ready(urls, vehicles=server.vehicles())
    server.run()
    try:
        sys.stdout.write("sitl_mock stats " + json.dumps(server.stats()) + "\n")
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):  # whoever read our stdout is gone
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
