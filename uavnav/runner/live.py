"""The live progress view of a run (rich), drawn on stderr so that stdout stays clean for ``--json``."""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.live import Live
from rich.table import Table

from uavnav.runner.loop import Progress


class LiveView:
    """A small table refreshed from the loop's progress callback, at most ``max_hz`` times a second."""

    def __init__(self, title: str, *, enabled: bool = True, max_hz: float = 5.0) -> None:
        self.title = title
        self.console = Console(stderr=True)
        self.enabled = enabled and self.console.is_terminal
        self._period = 1.0 / max_hz
        self._last = 0.0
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
        if self._live is None or now - self._last < self._period:
            return
        self._last = now
        self._live.update(self._table(p))

    def _table(self, p: Progress | None) -> Table:
        t = Table(title=self.title, show_header=False, min_width=60)
        t.add_column("what", style="bold")
        t.add_column("value")
        if p is None:
            t.add_row("status", "connecting ...")
            return t
        t.add_row("world time", f"{p.time_s:7.1f} s")
        t.add_row("phase", p.phase + (f" (track {p.pursuing})" if p.pursuing is not None else ""))
        t.add_row("UAV (ENU)", "  ".join(f"{v:6.1f}" for v in p.uav_enu_m) + " m")
        t.add_row("captured", f"{p.captured} / {p.targets}")
        t.add_row("tracks", str(p.tracks))
        t.add_row("replans / uploads", f"{p.replans} / {p.uploads}")
        t.add_row("last event", p.message[:70])
        return t
