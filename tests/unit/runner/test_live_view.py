"""The live view uses the terminal's width: no label is cut, and a wide terminal shows long messages whole
(issue 29: the view was cut at 84 columns in any terminal, "replans / uploa…")."""

from __future__ import annotations

import numpy as np
import pytest
from rich.console import Console

from uavnav.runner.live import LABELS, LiveView
from uavnav.runner.state import Progress


def _frame(columns: int, message: str) -> str:
    view = LiveView("uavnav run map5", budget_s=300.0)
    view.console = Console(width=columns, record=True, force_terminal=True, color_system=None)
    p = Progress(time_s=12.5, phase="search", uav_enu_m=np.array([10.0, 20.0, 15.0]), captured=1,
                 targets=3, tracks=2, pursuing=None, replans=4, uploads=5, message=message, budget_s=300.0)
    view.console.print(view._table(p, 1.0))
    return view.console.export_text()


@pytest.mark.parametrize("columns", [80, 120, 200])
def test_every_label_whole_and_the_view_within_the_terminal(columns: int) -> None:
    text = _frame(columns, "replanned around a moving obstacle")
    for label in LABELS[:-1]:
        assert label in text
    assert max(len(line) for line in text.splitlines()) <= columns


def test_a_wide_terminal_shows_a_long_message_whole() -> None:
    message = "captured static-1 at 3.97 m; replanning towards moving-1 around two runtime obstacles now"
    assert message in _frame(160, message)
    assert message not in _frame(80, message)       # cut to what fits, not wrapped
