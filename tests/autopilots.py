"""Real autopilot firmware (ArduCopter SITL, PX4 SITL with SIH) as test vehicles, on a private loopback.

The binaries are not part of the project: tests find them through environment variables,

- ``UAVNAV_ARDUPILOT_SITL``: the ``arducopter`` SITL binary (``--board sitl`` build). Default parameters
  come from ``UAVNAV_ARDUPILOT_DEFAULTS``, else a ``copter.parm`` beside the binary, else none.
- ``UAVNAV_PX4_SITL``: a PX4 SITL build directory (``bin/px4`` and ``etc/``, e.g. PX4's
  ``build/px4_sitl_default``), or a file in it; it flies PX4's SIH quadrotor, no simulator process.

Both firmwares bind UDP ports on every interface, so each one runs in a network namespace of its own
(``unshare -n`` with ``lo`` up) and the test talks to it from inside that namespace: in-process through
:meth:`RealAutopilot.call` (a thread that has entered the namespace; sockets keep the namespace they were
made in) and as a subprocess through :meth:`RealAutopilot.command` (``nsenter --net``). Where the machine
allows no namespaces (no root), the firmware runs on the host loopback instead. Every process started is
stopped by PID.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from uavnav import sitl_fleet
from uavnav.sitl_fleet import NetnsThread, reserve_px4_instance
from uavnav.sitl_fleet import px4_tree as _px4_tree

T = TypeVar("T")

ARDUPILOT_ENV = "UAVNAV_ARDUPILOT_SITL"
PX4_ENV = "UAVNAV_PX4_SITL"
GCS_URL = "udpin:127.0.0.1:14550"
"""Both firmwares send to 127.0.0.1:14550 (ArduPilot: ``--serial0 udpclient:``; PX4: its GCS link)."""


class AutopilotStartError(RuntimeError):
    """The firmware did not start, or sent no HEARTBEAT in time."""


def ardupilot_binary() -> Path | None:
    value = os.environ.get(ARDUPILOT_ENV)
    return Path(value).resolve() if value else None


def px4_start_script() -> Path | None:
    """The PX4 SITL build directory (or a file in it) that ``UAVNAV_PX4_SITL`` names."""
    value = os.environ.get(PX4_ENV)
    return Path(value).resolve() if value else None


def skip_reason(env: str) -> str:
    return (f"real-autopilot tier: set {env} to run it (see the README, 'Testing against real "
            "autopilots')")


netns_available = cache(sitl_fleet.netns_available)


def _reserve_px4_instance() -> tuple[int, int]:
    """A PX4 instance number in 0..9 no px4 holds and no other test process has reserved."""
    return reserve_px4_instance(0, 10)


class RealAutopilot:
    """One running firmware instance; ``flavour`` is "ardupilot" or "px4", ``url`` the GCS URL.

    In-process clients are made with :meth:`call` (``ap.call(Vehicle.connect, ap.url)``) so their sockets
    live in the firmware's namespace; subprocesses are run with :meth:`command`.
    """

    def __init__(self, flavour: str, argv: Sequence[str], *, workdir: Path, env: dict[str, str],
                 log_name: str, sysid: int, keep_workdir: bool = False) -> None:
        self.flavour = flavour
        self.url = GCS_URL
        self.sysid = sysid
        self.workdir = workdir
        self.cleanup_dir = workdir
        self.log_path = workdir / log_name
        self.isolated = netns_available()
        self._argv = list(argv)
        self._env = env
        self._keep = keep_workdir
        self._proc: subprocess.Popen[bytes] | None = None
        self._ns: NetnsThread | None = None
        self.on_stop: list[Callable[[], None]] = []

    # -------------------------------------------------------------------- lifecycle
    def start(self, heartbeat_timeout_s: float = 60.0) -> RealAutopilot:
        cmd = self._argv
        if self.isolated:
            # exec keeps one PID: the firmware's own, which is what stop() signals
            inner = "ip link set lo up && exec " + " ".join(_quote(a) for a in self._argv)
            cmd = ["unshare", "-n", "sh", "-c", inner]
        log = open(self.log_path, "wb")  # noqa: SIM115 - handed to the child, closed here after Popen
        try:
            self._proc = subprocess.Popen(cmd, cwd=self.workdir, env=self._env, stdout=log,
                                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                          start_new_session=True)
        finally:
            log.close()
        try:
            self._wait_heartbeat(heartbeat_timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_heartbeat(self, timeout_s: float) -> None:
        from pymavlink import mavutil

        deadline = time.monotonic() + timeout_s
        while self.isolated and not _has_netns(self.pid):
            if time.monotonic() > deadline or not self.alive:
                raise AutopilotStartError(self._failure("did not start"))
            time.sleep(0.02)

        def wait() -> None:
            conn = mavutil.mavlink_connection(self.url, source_system=250)
            try:
                while time.monotonic() < deadline:
                    if not self.alive:
                        raise AutopilotStartError(self._failure("exited"))
                    msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
                    if msg is not None and msg.get_srcSystem() == self.sysid:
                        return
                raise AutopilotStartError(self._failure(f"sent no HEARTBEAT within {timeout_s:.0f} s"))
            finally:
                conn.close()

        self.call(wait)

    def _failure(self, what: str) -> str:
        tail = ""
        with contextlib.suppress(OSError):
            tail = self.log_path.read_text(errors="replace")[-1500:]
        return f"{self.flavour} SITL {what} ({' '.join(self._argv)}); log tail:\n{tail}"

    def stop(self, timeout_s: float = 10.0) -> int | None:
        if self._ns is not None:
            self._ns.close()
            self._ns = None
        code = None
        if self._proc is not None:
            if self._proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(self._proc.pid, signal.SIGTERM)
                try:
                    self._proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(self._proc.pid, signal.SIGKILL)
                    self._proc.wait(timeout_s)
            code = self._proc.returncode
            self._proc = None
        if not self._keep:
            shutil.rmtree(self.cleanup_dir, ignore_errors=True)
        while self.on_stop:
            self.on_stop.pop()()
        return code

    def __enter__(self) -> RealAutopilot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def pid(self) -> int:
        if self._proc is None:
            raise RuntimeError("not started")
        return self._proc.pid

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    # -------------------------------------------------------------------- talking to it
    def call(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Run ``fn`` in the firmware's network namespace (or here, when not isolated)."""
        if not self.isolated:
            return fn(*args, **kwargs)
        if self._ns is None:
            self._ns = NetnsThread(self.pid)
        return self._ns.call(fn, *args, **kwargs)

    def command(self, argv: Sequence[str]) -> list[str]:
        """``argv`` prefixed so that it runs in the firmware's network namespace."""
        if not self.isolated:
            return list(argv)
        return ["nsenter", f"--net=/proc/{self.pid}/ns/net", "--", *argv]

    def run(self, argv: Sequence[str], *, timeout_s: float = 120.0,
            **kw: Any) -> subprocess.CompletedProcess[str]:
        return subprocess.run(self.command(argv), capture_output=True, text=True, timeout=timeout_s,
                              stdin=subprocess.DEVNULL, **kw)


def _has_netns(pid: int) -> bool:
    try:
        return os.readlink(f"/proc/{pid}/ns/net") != os.readlink("/proc/self/ns/net")
    except OSError:
        return False


def _quote(arg: str) -> str:
    import shlex

    return shlex.quote(arg)


def ardupilot(binary: Path, *, speedup: float = 10.0, defaults: Path | None = None,
              extra_args: Sequence[str] = (), keep_workdir: bool = False) -> RealAutopilot:
    """An ArduCopter SITL (``+`` frame, default parameters, wiped EEPROM) sending to 127.0.0.1:14550."""
    if defaults is None:
        env_defaults = os.environ.get("UAVNAV_ARDUPILOT_DEFAULTS")
        beside = binary.parent / "copter.parm"
        defaults = Path(env_defaults) if env_defaults else (beside if beside.exists() else None)
    workdir = Path(tempfile.mkdtemp(prefix="uavnav-arducopter-"))
    argv = [str(binary), "--model", "+", "--speedup", f"{speedup:g}", "-I0", "--wipe",
            "--serial0", f"udpclient:{GCS_URL.split(':', 1)[1]}", "--serial1", "none", "--serial2", "none"]
    if defaults is not None:
        argv += ["--defaults", str(defaults)]
    argv += list(extra_args)
    return RealAutopilot("ardupilot", argv, workdir=workdir, env=dict(os.environ), log_name="arducopter.log",
                         sysid=1, keep_workdir=keep_workdir)


def px4(path: Path, *, speedup: float = 10.0, params: dict[str, float] | None = None,
        keep_workdir: bool = False) -> RealAutopilot:
    """A PX4 SIH quadrotor (airframe ``sihsim_quadx``), fresh parameters and mission, no flight logs.

    ``path`` is a PX4 SITL build directory (``bin/px4`` and ``etc/``, e.g. ``build/px4_sitl_default``)
    or a file inside it (a start script). px4 runs the way PX4's own SIH launch does: ``px4 -d -i N
    -w WORKDIR ROMFS`` with ``PX4_SIMULATOR=sihsim`` and ``PX4_SIM_SPEED_FACTOR`` (lockstep).
    """
    build = path if path.is_dir() else path.parent
    if not (build / "bin" / "px4").exists():
        raise AutopilotStartError(f"{path}: expected a PX4 SITL build with bin/px4 and etc/")
    workdir = Path(tempfile.mkdtemp(prefix="uavnav-px4-"))
    binary = _px4_tree(build, workdir / "px4")
    instance, reservation = _reserve_px4_instance()
    (workdir / "instance").mkdir()
    env = dict(os.environ, PX4_SIMULATOR="sihsim", PX4_SIM_SPEED_FACTOR=f"{speedup:g}",
               PX4_PARAM_SDLOG_MODE="-1")
    env.setdefault("PX4_SIM_MODEL", "sihsim_quadx")
    for name, value in (params or {}).items():
        env[f"PX4_PARAM_{name}"] = f"{value:g}"
    argv = [str(binary), "-d", "-i", str(instance), "-w", str(workdir / "instance"),
            str(workdir / "px4" / "etc")]
    ap = RealAutopilot("px4", argv, workdir=workdir / "instance", env=env, log_name="px4.log",
                       sysid=instance + 1, keep_workdir=keep_workdir)
    ap.cleanup_dir = workdir
    ap.on_stop.append(lambda: os.close(reservation))
    return ap


@contextlib.contextmanager
def started(ap: RealAutopilot) -> Iterator[RealAutopilot]:
    ap.start()
    try:
        yield ap
    finally:
        ap.stop()
