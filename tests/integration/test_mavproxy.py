"""MAVProxy, headless, uploads a WPL 110 file to the mock (ArduPilot flavour), lists it and saves it
back; the saved file equals the loaded one (up to the "current" column).

MAVProxy is driven through a pseudo-terminal: with --daemon/--non-interactive it only runs --cmd
commands, at start-up, before the link is up, where "wp load" races MAVProxy's own first mission fetch.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t20.000000\t1
2\t0\t3\t16\t2\t0\t0\t0\t47.3986\t8.5456\t20.000000\t1
3\t0\t3\t178\t1\t6\t-1\t0\t0\t0\t0\t1
4\t0\t3\t16\t0\t0\t0\t0\t47.3990\t8.5470\t30.000000\t1
5\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


class Console:
    """MAVProxy on a pty: send a line, wait (bounded) for text in its output."""

    def __init__(self, master_url: str, state_dir: Path) -> None:
        self.fd, slave = os.openpty()
        mavproxy = Path(os.__file__).parents[2] / "bin" / "mavproxy.py"
        exe = [str(mavproxy)] if mavproxy.exists() else ["mavproxy.py"]
        self.proc = subprocess.Popen(
            [*exe, f"--master={master_url}", "--no-state", f"--state-basedir={state_dir}"],
            stdin=slave,
            stdout=slave,
            stderr=slave,
            close_fds=True,
            cwd=state_dir,
        )
        os.close(slave)
        self.out = ""

    def wait_for(self, text: str, timeout: float = 15.0) -> bool:
        deadline = time.monotonic() + timeout
        while text not in self.out and time.monotonic() < deadline:
            ready, _, _ = select.select([self.fd], [], [], 0.2)
            if ready:
                try:
                    self.out += os.read(self.fd, 65536).decode(errors="replace")
                except OSError:
                    break
        return text in self.out

    def send(self, line: str) -> None:
        self.out = ""
        os.write(self.fd, (line + "\n").encode())

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        os.close(self.fd)


def _rows(text: str) -> list[list[float]]:
    rows = []
    for line in text.strip().splitlines()[1:]:
        cols = [float(c) for c in line.split("\t")]
        rows.append(cols[:1] + cols[2:])  # drop the CURRENT column
    return rows


def test_mavproxy_wp_load_list_save(sitl_mock, tmp_path):
    mock = sitl_mock(flavor="ardupilot", speedup=20, gps_delay_s=0.3)
    src, dst = tmp_path / "in.txt", tmp_path / "out.txt"
    src.write_text(WPL)
    console = Console(mock.gcs_url, tmp_path)
    try:
        assert console.wait_for("online system 1"), console.out
        assert console.wait_for("GPS lock"), console.out  # home exists: ArduPilot takes missions now
        console.send(f"wp load {src}")
        assert console.wait_for("Sent all 6 waypoints"), console.out
        assert console.wait_for("MISSION_ACK: TYPE_MISSION: ACCEPTED"), console.out
        console.send("wp list")
        assert console.wait_for("20 0 0.0000000000 0.0000000000 0.000000"), console.out  # RTL, frame 0
        listed = [ln for ln in console.out.splitlines() if ln.strip()[:3] in ("16 ", "22 ", "178", "20 ")]
        assert len(listed) == 6
        console.send(f"wp save {dst}")
        assert console.wait_for(f"Saved 6 waypoints to {dst}"), console.out
    finally:
        console.stop()
    saved, loaded = _rows(dst.read_text()), _rows(WPL)
    for row in loaded:  # ArduPilot stores no location for DO_CHANGE_SPEED and RTL: frame 0 on readback
        if row[2] in (178, 20):
            row[1] = 0.0
    assert len(saved) == len(loaded)
    for a, b in zip(saved[1:], loaded[1:], strict=True):  # row 0 is the vehicle's home, as ArduPilot's
        assert a == pytest.approx(b, abs=1e-6)
    assert saved[0][7:9] == pytest.approx([47.397742, 8.545594])
