"""The command line's log handler."""

from __future__ import annotations

import logging
import sys
from typing import Any


class StderrNow(logging.StreamHandler):  # type: ignore[type-arg]
    """Writes to whatever ``sys.stderr`` is at the time. rich's progress bars and live views swap it for a
    proxy that prints above the bar; a plain StreamHandler keeps the stream it started with, and its
    lines then break the bar."""

    @property  # type: ignore[override]
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass  # StreamHandler.__init__ sets it; the property decides
