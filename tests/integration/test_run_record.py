"""``uavnav run --record FILE``: a relative FILE is the user's working directory's (the mock runs in one
of its own), and the closing "outputs in" line names it (issue 29: it landed in site-packages/)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.integration.test_runner import ONE_TARGET_TOML
from uavnav.cli import main

pytestmark = pytest.mark.integration


def test_a_relative_record_lands_in_the_working_directory(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "one.toml").write_text(ONE_TARGET_TOML)
    argv = ["run", "one.toml", "--out-dir", "o", "--no-live", "--no-picture", "--record", "rec.jsonl"]
    assert main(argv) == 0
    lines = (tmp_path / "rec.jsonl").read_text().splitlines()
    assert any(json.loads(line).get("event") == "armed_changed" for line in lines)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("outputs in o/")
    assert last.endswith("record of the flight in rec.jsonl")      # as given: the file is where it says


def test_record_is_refused_with_connect(tmp_path: Path, capsys) -> None:
    code = main(["run", "map1", "--connect", "udpout:127.0.0.1:9", "--record", str(tmp_path / "r.jsonl")])
    assert code == 2 and "--record" in capsys.readouterr().err


def test_speedup_without_free_run_is_not_ignored_silently(capsys) -> None:
    assert main(["run", "no-such-scenario", "--speedup", "50"]) == 2      # warned before the input is read
    assert "warning: --speedup sets the free-running mock's rate" in capsys.readouterr().err
    assert main(["run", "no-such-scenario", "--speedup", "50", "--free-run"]) == 2
    assert "warning" not in capsys.readouterr().err
