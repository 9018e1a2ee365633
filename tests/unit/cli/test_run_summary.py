"""The result table of ``uavnav run`` on a terminal keeps its units ("[s]", "[m]" are rich markup: they
vanished, issue 29)."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from uavnav.cli.run_cmds import _summary

REPORT = {
    "scenario": "map5", "status": "completed", "seed": 7, "algorithm": "hgso",
    "vehicle": {"clock": "lockstep"},
    "message": "all 1 targets captured [at t = 5 s]", "totals": {}, "sim_time_s": 5.0, "wall_time_s": 1.0,
    "files": {"report": "report.json"},
    "targets": [{"id": "static-1", "kind": "static", "captured": True, "capture_time_s": 5.0,
                 "capture_distance_m": 3.9, "true_position_enu_m": [1, 2, 3],
                 "estimated_position_enu_m": [1, 2, 3.5]}],
}


def test_the_terminal_table_keeps_its_units_and_brackets() -> None:
    con = Console(width=160, record=True, force_terminal=True, color_system=None)
    _summary(REPORT, Path("out"), console=con)
    text = con.export_text()
    assert "time [s]" in text and "capture distance [m]" in text and "tracker error [m]" in text
    assert "[at t = 5 s]" in text


def test_a_run_that_never_got_going_prints_no_none() -> None:
    from uavnav.cli.run_cmds import summary_lines

    rep = {"scenario": "map5", "status": "link_lost", "seed": None, "algorithm": None, "vehicle": {},
           "message": "no HEARTBEAT from any vehicle", "targets": []}
    _rows, lines = summary_lines(rep, Path("out"))
    assert lines[0] == "map5: link_lost" and "None" not in "\n".join(lines)
