"""Start a fleet of real SITL autopilots: N ArduCopter and M PX4 (SIH) instances, on one launch pad, all
sending to one ground-station port; stop them by PID.

    python -m uavnav.sitl_fleet --arducopter 2 --px4 2 --speedup 5

The firmware comes from ``--arducopter-bin`` / ``--px4-build`` or, as for the tests, from
``UAVNAV_ARDUPILOT_SITL`` (the ``arducopter`` binary; ``copter.parm`` beside it or
``UAVNAV_ARDUPILOT_DEFAULTS``) and ``UAVNAV_PX4_SITL`` (a PX4 SITL build: ``bin/px4`` and ``etc/``).

Each vehicle gets a system id, ports and a work directory of its own:

- ArduCopter *i* (0-based) runs ``arducopter -I i --sysid i+1 --home LAT,LON,ALT,0 --serial0
  udpclient:127.0.0.1:PORT``: ``-I`` moves every port it binds by 10·i, ``--sysid`` sets MAV_SYSID.
- PX4 takes its system id from its instance number (``rcS`` sets MAV_SYS_ID = instance + 1 after any
  ``PX4_PARAM_*``), so PX4 instances are numbered from N on (system ids N+1 ...), skipping numbers
  another px4 on the machine holds (``/tmp/px4_lock-K``). Its ground-station link (from UDP 18570+K)
  always sends to 14550, so the fleet's port is 14550 whenever PX4 is in it. Home: ``PX4_HOME_LAT``,
  ``PX4_HOME_LON``, ``PX4_HOME_ALT`` (the SIH start position).
- Homes lie ``--spacing-m`` (10 m) apart along a line east of ``--home``, in system-id order.

With ``--netns`` (root) the whole fleet runs in one private network namespace with loopback up (both
firmwares bind their UDP ports on every interface); join it with ``nsenter --net=/proc/PID/ns/net``,
PID being the printed namespace holder. Ready means every vehicle's HEARTBEAT was heard on the port.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import ctypes
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import pymap3d

T = TypeVar("T")

ARDUPILOT_ENV, PX4_ENV, DEFAULTS_ENV = "UAVNAV_ARDUPILOT_SITL", "UAVNAV_PX4_SITL", "UAVNAV_ARDUPILOT_DEFAULTS"
PX4_GCS_PORT = 14550  # where PX4's ground-station link sends (px4-rc.mavlink), not configurable
DEFAULT_HOME = (47.397742, 8.545594, 488.0)
CLONE_NEWNET = 0x40000000


class FleetStartError(RuntimeError):
    """A firmware did not start, or sent no HEARTBEAT in time."""


@dataclass(frozen=True)
class Member:
    """One running vehicle of the fleet."""

    flavour: str           # "ardupilot" | "px4"
    system_id: int
    instance: int          # ArduPilot -I, PX4 -i
    home: tuple[float, float, float]  # lat_deg, lon_deg, alt_m AMSL
    workdir: Path
    pid: int


Lla = tuple[float, float, float]


def homes(count: int, origin: Lla, spacing_m: float) -> list[Lla]:
    """``count`` homes ``spacing_m`` apart along a line east of ``origin`` (the first at it)."""
    lat0, lon0, alt0 = origin
    out = []
    for k in range(count):
        lat, lon, _ = pymap3d.enu2geodetic(k * spacing_m, 0.0, 0.0, lat0, lon0, alt0)
        out.append((round(float(lat), 7), round(float(lon), 7), float(alt0)))
    return out


def netns_available() -> bool:
    """Whether this process may make network namespaces (``unshare -n``; root, in practice)."""
    if shutil.which("unshare") is None or shutil.which("nsenter") is None:
        return False
    try:
        return subprocess.run(["unshare", "-n", "true"], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def px4_tree(build: Path, into: Path) -> Path:
    """A runnable PX4 SITL tree in ``into``: ``bin/px4``, ``bin/px4-<module>`` symlinks to it, ``etc``.

    PX4's module commands (``px4-param`` ...) are symlinks to ``px4`` in its build; copies that lost the
    links (a plain file holding the target's name) or the write bits are repaired here. The binary and
    the ROMFS are linked, not copied. Returns the ``px4`` to run.
    """
    (into / "bin").mkdir(parents=True)
    (into / "etc").symlink_to(build / "etc")
    for entry in (build / "bin").iterdir():
        target: str | Path = entry
        if entry.is_symlink():
            target = os.readlink(entry)
        elif entry.name != "px4" and entry.stat().st_size < 64:
            target = entry.read_text().strip()  # a symlink flattened to its target's name
        (into / "bin" / entry.name).symlink_to(target)
    return into / "bin" / "px4"


def _locked(path: str) -> bool:
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return True
    try:
        fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.lockf(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def reserve_px4_instance(start: int = 0, stop: int = 64) -> tuple[int, int]:
    """A PX4 instance number in ``start..stop-1`` no px4 holds and no other process has reserved:
    (number, reservation fd; close it once px4 runs or is stopped).

    px4 keeps a POSIX lock on /tmp/px4_lock-N while it runs; between choosing N and px4 taking that lock
    another process could choose N too, so N is also reserved with our own flock until the fd is closed.
    """
    for n in range(start, stop):
        if _locked(f"/tmp/px4_lock-{n}"):
            continue
        fd = os.open(f"/tmp/uavnav-px4-instance-{n}", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return n, fd
    raise FleetStartError(f"no free PX4 instance number in {start}..{stop - 1}")


class NetnsThread:
    """One worker thread inside a network namespace (setns on /proc/PID/ns/net)."""

    def __init__(self, pid: int) -> None:
        self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="netns",
                                                           initializer=self._enter, initargs=(pid,))

    @staticmethod
    def _enter(pid: int) -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        fd = os.open(f"/proc/{pid}/ns/net", os.O_RDONLY)
        try:
            if libc.setns(fd, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), "setns(CLONE_NEWNET) failed")
        finally:
            os.close(fd)

    def call(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        return self._pool.submit(fn, *args, **kwargs).result()

    def close(self) -> None:
        self._pool.shutdown(wait=True)


class SitlFleet:
    """N ArduCopter and M PX4 SITL instances sending to ``udpin:127.0.0.1:PORT``; a context manager.

    :meth:`start` launches them (each process's PID is the firmware's own); :meth:`call` runs a
    function where the fleet's sockets are (inside its namespace with ``netns``), e.g.
    ``fleet.call(FleetConnection.open, fleet.url)``; :meth:`stop` ends every process by PID.
    """

    def __init__(self, *, arducopter: int = 0, px4: int = 0, arducopter_bin: Path | None = None,
                 px4_build: Path | None = None, defaults: Path | None = None, speedup: float = 1.0,
                 home: tuple[float, float, float] = DEFAULT_HOME, spacing_m: float = 10.0,
                 port: int | None = None, netns: bool = False, keep_workdirs: bool = False) -> None:
        if arducopter < 0 or px4 < 0 or arducopter + px4 == 0:
            raise ValueError(f"a fleet needs vehicles: --arducopter {arducopter}, --px4 {px4}")
        if arducopter and arducopter_bin is None:
            raise ValueError(f"--arducopter {arducopter} needs the ArduCopter SITL binary "
                             f"(--arducopter-bin or {ARDUPILOT_ENV})")
        if arducopter and arducopter_bin is not None and not arducopter_bin.is_file():
            raise ValueError(f"{arducopter_bin}: no ArduCopter SITL binary there")
        if px4 and px4_build is None:
            raise ValueError(f"--px4 {px4} needs a PX4 SITL build (--px4-build or {PX4_ENV})")
        if px4_build is not None and px4 and not (px4_build / "bin" / "px4").exists():
            raise ValueError(f"{px4_build}: expected a PX4 SITL build with bin/px4 and etc/")
        if px4 and port not in (None, PX4_GCS_PORT):
            raise ValueError(f"--port {port}: PX4 sends to {PX4_GCS_PORT} only")
        if not speedup > 0:
            raise ValueError(f"--speedup {speedup}: expected > 0")
        self.n_arducopter, self.n_px4 = arducopter, px4
        self.arducopter_bin, self.px4_build = arducopter_bin, px4_build
        if defaults is None and arducopter_bin is not None:
            beside = arducopter_bin.parent / "copter.parm"
            defaults = beside if beside.exists() else None
        self.defaults = defaults
        self.speedup = speedup
        self.port = port or PX4_GCS_PORT
        self.url = f"udpin:127.0.0.1:{self.port}"
        self.homes = homes(arducopter + px4, home, spacing_m)
        self.netns = netns
        self.keep_workdirs = keep_workdirs
        self.members: list[Member] = []
        self.root = Path(tempfile.mkdtemp(prefix="uavnav-sitl-fleet-"))
        self._procs: list[subprocess.Popen[bytes]] = []
        self._holder: subprocess.Popen[bytes] | None = None
        self._reservations: list[int] = []
        self._ns: NetnsThread | None = None

    @classmethod
    def from_env(cls, **kw: Any) -> SitlFleet:
        """Firmware paths from UAVNAV_ARDUPILOT_SITL / UAVNAV_PX4_SITL (and UAVNAV_ARDUPILOT_DEFAULTS)."""
        arducopter_bin, px4_build, defaults = env_paths()
        return cls(arducopter_bin=arducopter_bin, px4_build=px4_build, defaults=defaults, **kw)

    # ------------------------------------------------------------------ life cycle
    def start(self) -> SitlFleet:
        try:
            if self.netns:
                self._start_namespace()
            for i in range(self.n_arducopter):
                self._start_arducopter(i)
            next_instance = self.n_arducopter
            for _ in range(self.n_px4):
                instance, fd = reserve_px4_instance(next_instance)
                self._reservations.append(fd)
                next_instance = instance + 1
                self._start_px4(instance)
        except BaseException:
            self.stop()
            raise
        return self

    def _start_namespace(self) -> None:
        self._holder = subprocess.Popen(
            ["unshare", "-n", "sh", "-c", "ip link set lo up && echo up && exec sleep 2147483647"],
            stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, start_new_session=True)
        assert self._holder.stdout is not None
        if self._holder.stdout.readline().strip() != b"up":
            raise FleetStartError("could not make a network namespace with loopback up (unshare -n; root?)")

    def _launch(self, argv: list[str], workdir: Path, env: dict[str, str], log_name: str) -> int:
        if self._holder is not None:  # nsenter execs the firmware: its PID is the one started here
            argv = ["nsenter", f"--net=/proc/{self._holder.pid}/ns/net", "--", *argv]
        with open(workdir / log_name, "wb") as log:
            proc = subprocess.Popen(argv, cwd=workdir, env=env, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self._procs.append(proc)
        return proc.pid

    def _start_arducopter(self, i: int) -> None:
        assert self.arducopter_bin is not None
        sysid, home = i + 1, self.homes[len(self.members)]
        workdir = self.root / f"arducopter-{sysid}"
        workdir.mkdir()
        argv = [str(self.arducopter_bin), "--model", "+", "--speedup", f"{self.speedup:g}", "-I", str(i),
                "--sysid", str(sysid), "--home", f"{home[0]:.7f},{home[1]:.7f},{home[2]:g},0", "--wipe",
                "--serial0", f"udpclient:127.0.0.1:{self.port}", "--serial1", "none", "--serial2", "none"]
        if self.defaults is not None:
            argv += ["--defaults", str(self.defaults)]
        pid = self._launch(argv, workdir, dict(os.environ), "arducopter.log")
        self.members.append(Member("ardupilot", sysid, i, home, workdir, pid))

    def _start_px4(self, instance: int) -> None:
        assert self.px4_build is not None
        sysid, home = instance + 1, self.homes[len(self.members)]
        workdir = self.root / f"px4-{sysid}"
        binary = px4_tree(self.px4_build, workdir / "px4")
        (workdir / "instance").mkdir()
        env = dict(os.environ, PX4_SIMULATOR="sihsim", PX4_SIM_SPEED_FACTOR=f"{self.speedup:g}",
                   PX4_PARAM_SDLOG_MODE="-1", PX4_HOME_LAT=f"{home[0]:.7f}", PX4_HOME_LON=f"{home[1]:.7f}",
                   PX4_HOME_ALT=f"{home[2]:g}")
        env.setdefault("PX4_SIM_MODEL", "sihsim_quadx")
        argv = [str(binary), "-d", "-i", str(instance), "-w", str(workdir / "instance"),
                str(workdir / "px4" / "etc")]
        pid = self._launch(argv, workdir / "instance", env, "px4.log")
        self.members.append(Member("px4", sysid, instance, home, workdir, pid))

    def failed(self) -> list[str]:
        """One line for each vehicle whose process has exited, with the tail of its log."""
        out = []
        for member, proc in zip(self.members, self._procs, strict=True):
            if proc.poll() is not None:
                logs = sorted(member.workdir.rglob("*.log"))
                tail = logs[0].read_text(errors="replace")[-600:] if logs else ""
                out.append(f"{member.flavour} system {member.system_id} (pid {member.pid}) exited with "
                           f"{proc.returncode}: {tail!r}")
        return out

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGTERM every firmware by PID, SIGKILL what is left after ``timeout_s``; then the namespace."""
        if self._ns is not None:
            self._ns.close()
            self._ns = None
        for proc in self._procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGTERM)
        for proc in self._procs:
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout_s)
        self._procs.clear()
        if self._holder is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._holder.pid, signal.SIGTERM)
            self._holder.wait(timeout_s)
            self._holder = None
        while self._reservations:
            os.close(self._reservations.pop())
        if not self.keep_workdirs:
            shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> SitlFleet:
        return self.start() if not self.members else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def namespace_pid(self) -> int | None:
        """The PID whose network namespace the fleet runs in (None: the host's)."""
        return self._holder.pid if self._holder is not None else None

    def call(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Run ``fn`` where the fleet's loopback is: in its namespace, or here."""
        if self._holder is None:
            return fn(*args, **kwargs)
        if self._ns is None:
            self._ns = NetnsThread(self._holder.pid)
        return self._ns.call(fn, *args, **kwargs)

    def wait_ready(self, timeout_s: float = 90.0) -> list[Any]:
        """Listen on the fleet's port until every vehicle's HEARTBEAT has come; their identities."""
        from uavnav.errors import LinkTimeout
        from uavnav.link.fleet import FleetConnection

        with self.call(FleetConnection.open, self.url) as link:
            try:
                return link.vehicles(count=len(self.members), timeout_s=timeout_s)
            except LinkTimeout as exc:
                raise FleetStartError(f"{exc}; {'; '.join(self.failed()) or 'every process still runs'}") \
                    from exc


def env_paths() -> tuple[Path | None, Path | None, Path | None]:
    """(ArduCopter binary, PX4 build, ArduCopter defaults) named by the environment, as the tests read it."""
    ap, px, dflt = (os.environ.get(n) for n in (ARDUPILOT_ENV, PX4_ENV, DEFAULTS_ENV))
    px4_build = Path(px).resolve() if px else None
    if px4_build is not None and not px4_build.is_dir():
        px4_build = px4_build.parent  # (a file in the build, e.g. its start script)
    return (Path(ap).resolve() if ap else None), px4_build, (Path(dflt) if dflt else None)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m uavnav.sitl_fleet", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arducopter", type=int, default=0, metavar="N", help="ArduCopter instances")
    ap.add_argument("--px4", type=int, default=0, metavar="M", help="PX4 (SIH quadrotor) instances")
    ap.add_argument("--arducopter-bin", type=Path, default=None, help=f"default: ${ARDUPILOT_ENV}")
    ap.add_argument("--px4-build", type=Path, default=None, help=f"default: ${PX4_ENV}")
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--home", default="{:.7f},{:.7f},{:g}".format(*DEFAULT_HOME), metavar="LAT,LON,ALT")
    ap.add_argument("--spacing-m", type=float, default=10.0)
    ap.add_argument("--port", type=int, default=None, help=f"ground-station UDP port (PX4: {PX4_GCS_PORT})")
    ap.add_argument("--netns", action="store_true", help="run the fleet in a network namespace of its own")
    ap.add_argument("--keep-workdirs", action="store_true")
    ap.add_argument("--ready-timeout", type=float, default=90.0, metavar="S")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        try:
            lat, lon, alt = (float(v) for v in args.home.split(","))
        except ValueError:
            raise ValueError(f"--home {args.home!r}: expected LAT,LON,ALT (degrees, degrees, metres AMSL)") \
                from None
        arducopter_bin, px4_build, defaults = env_paths()
        fleet = SitlFleet(arducopter=args.arducopter, px4=args.px4,
                          arducopter_bin=args.arducopter_bin or arducopter_bin,
                          px4_build=args.px4_build or px4_build, defaults=defaults,
                          speedup=args.speedup, home=(lat, lon, alt), spacing_m=args.spacing_m,
                          port=args.port, netns=args.netns, keep_workdirs=args.keep_workdirs)
    except ValueError as exc:
        print(f"sitl_fleet: error: {exc}", file=sys.stderr)
        return 2
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    with fleet:
        try:
            fleet.wait_ready(args.ready_timeout)
        except (FleetStartError, KeyboardInterrupt) as exc:
            print(f"sitl_fleet: {exc}", file=sys.stderr)
            return 1
        for m in fleet.members:
            print(f"{m.flavour} system {m.system_id} instance {m.instance} pid {m.pid} home "
                  f"{m.home[0]:.7f},{m.home[1]:.7f},{m.home[2]:g} workdir {m.workdir}")
        ns = fleet.namespace_pid
        where = f" (join: nsenter --net=/proc/{ns}/ns/net -- COMMAND)" if ns else ""
        print(f"sitl_fleet ready {fleet.url}{where}", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            while not stop and not fleet.failed():
                time.sleep(0.5)
        for line in fleet.failed():
            print(f"sitl_fleet: {line}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
