"""``--json``: exactly one JSON document on stdout, on success and on every failure (issue 29: pymavlink's
"[Errno 111] Connection refused sleeping" came first on stdout; ``fly --json`` printed nothing)."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import mission_of
from uavnav.cli import main
from uavnav.mission import save_mission

pytestmark = pytest.mark.integration


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_document(capsys) -> dict:
    out = capsys.readouterr().out
    return json.loads(out)          # raises on anything before or after the one document


@pytest.fixture
def plan(tmp_path: Path) -> Path:
    p = tmp_path / "m.plan"
    save_mission(mission_of(6, "ardupilot"), p)
    return p


@pytest.mark.parametrize("command", ["upload", "fly"])   # download and clear share upload's path
def test_a_closed_tcp_port_gives_one_json_error(command: str, plan: Path, tmp_path: Path, capsys) -> None:
    args = {"upload": [str(plan)], "download": ["--out", str(tmp_path / "d.plan")], "clear": [],
            "fly": [str(plan)]}[command]
    code = main([command, *args, "--connect", f"tcp:127.0.0.1:{_closed_port()}", "--connect-timeout", "0.5",
                 "--json"])
    doc = _one_document(capsys)
    assert code == 1 and doc["ok"] is False and doc["exit_code"] == 1 and doc["command"] == command
    assert "Connection refused" in doc["error"]


@pytest.mark.parametrize("argv", [
    ["fly", "--connect", "tcp:127.0.0.1:5760", "--max-time", "-1", "--json"],          # argparse
    ["run", "no-such-scenario", "--json"],                                              # ConfigError
    ["show", "map5", "--time", "-3", "--json"],
    ["plan", "map5", "--mission", "x.kml", "--json"],
])
def test_bad_input_gives_one_json_error_exit_2(argv: list[str], tmp_path: Path, capsys,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exc:       # argparse's usage errors exit from the parser
        code = exc.code
    doc = _one_document(capsys)
    assert code == 2 and doc["ok"] is False and doc["exit_code"] == 2 and doc["command"] == argv[0]


def test_fly_json_on_success(plan: Path, capsys) -> None:
    m = MockProcess(flavor="ardupilot", speedup=100, gps_delay_s=0.2).start()
    try:
        code = main(["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "60",
                     "--json"])
    finally:
        m.stop()
    doc = _one_document(capsys)
    assert code == 0 and doc == {**doc, "ok": True, "command": "fly", "outcome": "completed", "items": 5,
                                 "landed": True, "exit_code": 0}
