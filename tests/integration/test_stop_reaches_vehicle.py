"""Ctrl-C (the terminal's SIGINT to the whole foreground process group) and SIGTERM of ``uavnav run``
and ``uavnav fly`` reach the vehicle on every transport: the mock's own record shows the RTL commanded.

The commands run as real processes in a session of their own, and the signal goes to that process group
as a terminal sends it: the UDP receive pump (uavnav.link.pump) is a child process and must not take it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import mission_of
from uavnav.mission import save_mission

pytestmark = pytest.mark.integration
REPO = Path(__file__).resolve().parents[2]
ENDPOINTS = {"udp": "udpin:127.0.0.1:0", "tcp": "tcpin:127.0.0.1:0"}


def _events(record: Path) -> list[dict]:
    if not record.exists():
        return []
    return [json.loads(line) for line in record.read_text().splitlines() if '"event"' in line]


def _wait_for(record: Path, pred, timeout_s: float, what: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(pred(e) for e in _events(record)):
            return
        if proc.poll() is not None:
            raise AssertionError(f"the command ended ({proc.returncode}) before {what}: "
                                 f"{proc.communicate()[1][-2000:]}")
        time.sleep(0.1)
    raise AssertionError(f"no {what} in the mock's record within {timeout_s} s")


def _stop_and_check(argv: list[str], transport: str, sig: int, tmp_path: Path, *, plan: Path | None = None,
                    flying: str = "AUTO") -> str:
    record = tmp_path / "truth.jsonl"
    mock = MockProcess(flavor="ardupilot", endpoint=ENDPOINTS[transport], speedup=10, gps_delay_s=0.2,
                       record=record).start()
    proc = None
    try:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.Popen([sys.executable, "-m", "uavnav", *argv, "--connect", mock.gcs_url],
                                cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        _wait_for(record, lambda e: e["event"] == "mode_changed" and e["mode_name"] == flying, 60.0,
                  f"{flying} mode", proc)
        time.sleep(0.5)
        # a terminal's Ctrl-C goes to every process of the foreground group, the pump child included
        os.killpg(proc.pid, sig) if sig == signal.SIGINT else os.kill(proc.pid, sig)
        _out, err = proc.communicate(timeout=30)
        assert proc.returncode in (1, 130), err
    finally:
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        mock.stop()
    modes = [e["mode_name"] for e in _events(record) if e["event"] == "mode_changed"]
    assert "RTL" in modes[modes.index(flying):], (modes, err)
    assert "closed its stream" not in err      # the receive pump lived until the command closed the link
    return err


@pytest.mark.parametrize(("transport", "sig"), [("udp", signal.SIGINT), ("tcp", signal.SIGTERM)])
def test_ctrl_c_and_sigterm_of_fly_command_rtl(transport: str, sig: int, tmp_path: Path) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(40, "ardupilot"), plan)
    err = _stop_and_check(["fly", str(plan), "--wait-ready", "20", "--max-time", "120"], transport,
                          sig, tmp_path)
    assert "interrupted; commanded RTL" in err


@pytest.mark.parametrize(("transport", "sig"), [("udp", signal.SIGINT), ("tcp", signal.SIGTERM)])
def test_ctrl_c_and_sigterm_of_run_command_rtl(transport: str, sig: int, tmp_path: Path) -> None:
    err = _stop_and_check(["run", "search_and_capture", "--out-dir", str(tmp_path / "out"), "--no-live",
                           "--no-picture"], transport, sig, tmp_path)
    assert "could not command" not in err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["status"] == "interrupted", report["message"]
