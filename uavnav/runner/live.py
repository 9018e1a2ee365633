"""The live progress view of a run (rich), drawn on stderr so that stdout stays clean for ``--json``.

Every value is padded to one width, so the table does not change width between frames; that width is
what the terminal leaves beside the labels (read at each frame: a resized terminal is followed), between
``MIN_VALUE_WIDTH`` and ``MAX_VALUE_WIDTH``.
"""

from __future__ import annotations

import math
import time
from types import TracebackType

from rich.console import Console
from rich.live import Live
from rich.table import Table

from uavnav.runner.state import Progress

MIN_VALUE_WIDTH, MAX_VALUE_WIDTH = 40, 140
LABELS = ("world time", "phase", "mission item", "UAV (ENU)", "captured", "tracks", "replans / uploads",
          "last event", "status")
LABEL_WIDTH = max(map(len, LABELS))
FRAME_WIDTH = 7   # the table's borders and the cells' padding, two columns


class LiveView:
    """A small table refreshed from the loop's progress callback, at most ``max_hz`` times a second."""

    def __init__(self, title: str, *, enabled: bool = True, max_hz: float = 5.0,
                 budget_s: float = math.inf) -> None:
        self.title = title
        self.console = Console(stderr=True)
        self.enabled = enabled and self.console.is_terminal
        self.budget_s = budget_s
        self._period = 1.0 / max_hz
        self._last = 0.0
        self._first: tuple[float, float] | None = None     # (wall, world time) of the first frame
        self._live: Live | None = None

    def __enter__(self) -> LiveView:
        if self.enabled:
            self._live = Live(self._table(None), console=self.console, refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._live is not None:
            self._live.__exit__(et, ev, tb)

    def __call__(self, p: Progress) -> None:
        now = time.monotonic()
        if self._first is None:
            self._first = (now, p.time_s)
        if self._live is None or now - self._last < self._period:
            return
        self._last = now
        self._live.update(self._table(p, now))

    def eta_wall_s(self, p: Progress, now: float) -> float | None:
        """Wall seconds until the time budget is spent at the world speed seen so far."""
        if self._first is None or not math.isfinite(p.budget_s):
            return None
        dw, dt = now - self._first[0], p.time_s - self._first[1]
        if dw < 1.0 or dt <= 0:
            return None
        return max(p.budget_s - p.time_s, 0.0) * dw / dt

    def value_width(self) -> int:
        """The value column's width in the console's current width."""
        return max(MIN_VALUE_WIDTH, min(MAX_VALUE_WIDTH, self.console.width - LABEL_WIDTH - FRAME_WIDTH))

    def _table(self, p: Progress | None, now: float = 0.0) -> Table:
        width = self.value_width()
        t = Table(title=self.title, show_header=False)
        t.add_column("what", style="bold", width=LABEL_WIDTH, no_wrap=True)
        t.add_column("value", width=width, no_wrap=True)

        def row(name: str, value: str) -> None:
            t.add_row(name, value[:width].ljust(width))

        if p is None:
            row("status", "connecting ...")
            return t
        budget = p.budget_s if math.isfinite(p.budget_s) else self.budget_s
        eta = self.eta_wall_s(p, now)
        row("world time", f"{p.time_s:7.1f} s of {budget:5.0f} s ({100 * p.time_s / budget:3.0f} %)"
            + (f", budget spent in <= {eta:5.0f} s wall" if eta is not None else ""))
        row("phase", p.phase + (f" (track {p.pursuing})" if p.pursuing is not None else ""))
        row("mission item", f"{p.mission_item:3d} / {p.mission_items:3d}" if p.mission_items > 0 else "-")
        row("UAV (ENU)", "  ".join(f"{v:6.1f}" for v in p.uav_enu_m) + " m")
        row("captured", f"{p.captured} / {p.targets}")
        row("tracks", str(p.tracks))
        row("replans / uploads", f"{p.replans:3d} / {p.uploads:3d}")
        row("last event", p.message)
        return t
