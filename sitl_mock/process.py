"""Run the mock as a subprocess (``python -m sitl_mock`` with this interpreter) for tests and the runner.

    with start_mock(flavor="px4", speedup=50) as mock:
        conn = mavutil.mavlink_connection(mock.gcs_url)   # e.g. "udpout:127.0.0.1:54321"
        ...                                               # MAVSDK: mock.mavsdk_url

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
from pathlib import Path
from typing import Any

from .faults import FaultConfig
from .links import gcs_url_for, mavsdk_url_for

REPO_ROOT = Path(__file__).resolve().parent.parent
READY_PREFIX = "sitl_mock ready "
STATS_PREFIX = "sitl_mock stats "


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
    ) -> None:
        args = [sys.executable, "-m", "sitl_mock", "--flavor", flavor, "--speedup", str(speedup)]
        for ep in [endpoint] if isinstance(endpoint, str) else endpoint:
            args += ["--endpoint", ep]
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
