"""Run the mock as a subprocess (``python -m sitl_mock`` with this interpreter) for tests and the runner.

    with start_mock(flavor="px4", speedup=50) as mock:
        conn = mavutil.mavlink_connection(mock.gcs_url)   # e.g. "udpout:127.0.0.1:54321"
        ...                                               # MAVSDK: mock.mavsdk_url

    with start_fleet(["ardupilot", "px4"]) as fleet:      # two vehicles on one link
        for v in fleet.vehicles:                           # FleetVehicle: sysid, flavor, home, urls
            ... v.sysid, v.gcs_url                         # the same URL for both here
    with start_fleet(["px4"] * 3, shared=False) as fleet:  # one endpoint (a free port) each

The process binds ``udpin:127.0.0.1:0`` by default (a free port, no races) and reports the address on
its ready line; ``start_mock`` waits for that line (bounded) and ``stop()`` ends the process by PID:
SIGTERM, then SIGKILL after a bound.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .faults import FaultConfig
from .links import gcs_url_for, mavsdk_url_for

REPO_ROOT = Path(__file__).resolve().parent.parent
READY_PREFIX = "sitl_mock ready "
VEHICLE_PREFIX = "sitl_mock vehicle "
STATS_PREFIX = "sitl_mock stats "


@dataclass(frozen=True)
class FleetVehicle:
    """One vehicle of a started mock, from its ``sitl_mock vehicle`` line."""

    sysid: int
    flavor: str
    home: tuple[float, float, float]
    urls: tuple[str, ...]  # the mock's own (actual) endpoints this vehicle is on, shared ones first

    @property
    def gcs_urls(self) -> list[str]:
        return [gcs_url_for(u) for u in self.urls]

    @property
    def gcs_url(self) -> str:
        """The pymavlink URL a GCS uses to reach this vehicle (its first endpoint)."""
        return gcs_url_for(self.urls[0])

    @property
    def mavsdk_url(self) -> str:
        return mavsdk_url_for(self.urls[0])


class MockStartError(RuntimeError):
    """The mock did not come up (bad arguments, port in use, or no ready line in time)."""


class MockProcess:
    def __init__(
        self,
        flavor: str = "ardupilot",
        endpoint: str | list[str] = "udpin:127.0.0.1:0",
        speedup: float = 1.0,
        home: tuple[float, float, float] | None = None,
        faults: FaultConfig | list[str] | str | dict[str, Any] | None = None,
        capacity: int | None = None,
        gps_delay_s: float | None = None,
        record: str | os.PathLike[str] | None = None,
        signing_key: str | None = None,
        upload_timeout_s: float | None = None,
        upload_retry_s: float | None = None,
        sysid: int | None = None,
        extra_args: list[str] | None = None,
        ready_timeout_s: float = 15.0,
        fleet: Sequence[str] | None = None,
        vehicle_endpoints: Sequence[str] | None = None,
        pad_spacing_m: float | None = None,
        lockstep: bool = False,
    ) -> None:
        args = [sys.executable, "-m", "sitl_mock", "--flavor", flavor, "--speedup", str(speedup)]
        for ep in [endpoint] if isinstance(endpoint, str) else endpoint:
            args += ["--endpoint", ep]
        if fleet:
            args += ["--fleet", ",".join(fleet)]
        for ep in vehicle_endpoints or []:
            args += ["--vehicle-endpoint", ep]
        if pad_spacing_m is not None:
            args += ["--pad-spacing", str(pad_spacing_m)]
        if lockstep:
            args.append("--lockstep")
        if home is not None:
            args += ["--home", ",".join(str(x) for x in home)]
        if faults:
            specs = (
                faults.to_specs() if isinstance(faults, FaultConfig) else FaultConfig.parse(faults).to_specs()
            )
            for s in specs:
                args += ["--fault", s]
        for flag, value in (
            ("--capacity", capacity),
            ("--gps-delay", gps_delay_s),
            ("--record", record),
            ("--signing-key", signing_key),
            ("--upload-timeout", upload_timeout_s),
            ("--upload-retry", upload_retry_s),
            ("--sysid", sysid),
        ):
            if value is not None:
                args += [flag, str(value)]
        args += ["--parent-pid", str(os.getpid())]  # an orphaned mock stops by itself
        args += list(extra_args or [])
        self.args = args
        self.ready_timeout_s = ready_timeout_s
        self.proc: subprocess.Popen[str] | None = None
        self.urls: list[str] = []
        self.vehicles: list[FleetVehicle] = []  # every vehicle it serves (one unless a fleet)
        self.stats: dict[str, Any] | None = None
        self.stderr_text = ""  # the process's stderr (its log), once stopped
        self._stdout_tail: list[str] = []

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> MockProcess:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO_ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen(
            self.args,
            cwd=str(REPO_ROOT),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
        )
        deadline = time.monotonic() + self.ready_timeout_s
        assert self.proc.stdout is not None
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.stop()
                raise MockStartError(
                    f"sitl_mock gave no ready line within {self.ready_timeout_s} s: {' '.join(self.args)}"
                )
            ready, _, _ = select.select([self.proc.stdout], [], [], min(remaining, 0.5))
            if ready:
                line = self.proc.stdout.readline()
                # the vehicle lines and the ready line come in one write: read on without select(),
                # which cannot see lines already in the file's buffer
                while line.startswith(VEHICLE_PREFIX):
                    v = json.loads(line[len(VEHICLE_PREFIX) :])
                    self.vehicles.append(
                        FleetVehicle(v["sysid"], v["flavor"], tuple(v["home"]), tuple(v["urls"]))
                    )
                    line = self.proc.stdout.readline()
                if line.startswith(READY_PREFIX):
                    self.urls = line[len(READY_PREFIX) :].split()
                    return self
                if line == "" and self.proc.poll() is not None:
                    err = self.proc.stderr.read() if self.proc.stderr else ""
                    raise MockStartError(f"sitl_mock exited with {self.proc.returncode}: {err.strip()}")
            elif self.proc.poll() is not None:
                err = self.proc.stderr.read() if self.proc.stderr else ""
                raise MockStartError(f"sitl_mock exited with {self.proc.returncode}: {err.strip()}")

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM, wait up to ``timeout_s``, then SIGKILL; by PID. Returns the exit code."""
        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, signal.SIGTERM)
            try:
                out, _err = p.communicate(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                out, _err = p.communicate(timeout=timeout_s)
        else:
            out, _err = p.communicate(timeout=timeout_s)
        self.stderr_text = _err or ""
        for line in (out or "").splitlines():
            if line.startswith(STATS_PREFIX):
                self.stats = json.loads(line[len(STATS_PREFIX) :])
        return p.returncode

    def __enter__(self) -> MockProcess:
        return self.start() if self.proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ addresses
    @property
    def pid(self) -> int:
        assert self.proc is not None, "not started"
        return self.proc.pid

    @property
    def url(self) -> str:
        """The mock's own (first) endpoint, as bound, e.g. ``udpin:127.0.0.1:54321``."""
        return self.urls[0]

    @property
    def gcs_url(self) -> str:
        """The pymavlink URL a GCS uses to reach the first endpoint (``udpout:127.0.0.1:54321``)."""
        return gcs_url_for(self.urls[0])

    @property
    def gcs_urls(self) -> list[str]:
        return [gcs_url_for(u) for u in self.urls]

    @property
    def mavsdk_url(self) -> str:
        """The MAVSDK connection URL for the first endpoint (``udpout://127.0.0.1:54321``)."""
        return mavsdk_url_for(self.urls[0])

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


def start_mock(**kwargs: Any) -> MockProcess:
    """Start a mock subprocess and wait for its ready line; use as a context manager or call stop()."""
    return MockProcess(**kwargs).start()


def start_fleet(
    flavors: Sequence[str] | int = 2,
    *,
    shared: bool = True,
    endpoint: str = "udpin:127.0.0.1:0",
    **kwargs: Any,
) -> MockProcess:
    """Start one mock process serving a fleet: ``flavors`` (a list, mixed allowed, or a count of
    ``flavor=``'s) with system ids 1..N. ``shared``: every vehicle on one endpoint (``endpoint``);
    else each on one of its own (``vehicle_endpoints``, default a free UDP port each). The started
    process's ``vehicles`` list each vehicle's sysid, flavor, home and URLs."""
    if isinstance(flavors, int):
        flavors = [kwargs.pop("flavor", "ardupilot")] * flavors
    kwargs.setdefault("flavor", flavors[0])
    if shared:
        kwargs.setdefault("vehicle_endpoints", [])
        return MockProcess(endpoint=endpoint, fleet=list(flavors), **kwargs).start()
    kwargs.setdefault("vehicle_endpoints", ["udpin:127.0.0.1:0"])
    return MockProcess(endpoint=[], fleet=list(flavors), **kwargs).start()
