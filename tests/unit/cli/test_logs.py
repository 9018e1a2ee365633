"""Log lines go to whatever sys.stderr is at the time: rich's progress bars swap it for a proxy that
prints above the bar, and a handler holding the old stream would break the bar."""

from __future__ import annotations

import io
import logging
import sys

import pytest

from uavnav.cli.logs import StderrNow


def test_a_log_line_goes_to_the_stderr_of_the_moment(monkeypatch: pytest.MonkeyPatch) -> None:
    handler = StderrNow()
    log = logging.getLogger("uavnav.test_logs")
    log.addHandler(handler)
    log.propagate = False
    try:
        before, during = io.StringIO(), io.StringIO()
        monkeypatch.setattr(sys, "stderr", before)
        log.warning("first")
        monkeypatch.setattr(sys, "stderr", during)  # what rich's Progress(redirect_stderr=True) does
        log.warning("second")
        assert before.getvalue() == "first\n" and during.getvalue() == "second\n"
    finally:
        log.removeHandler(handler)
