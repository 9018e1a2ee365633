"""The mock's record of the true flight (``--record FILE``): JSON lines, one per record period per
vehicle (sim time, position, mode, armed, seq, ...) and one per event, each with the vehicle's ``sysid``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TextIO

from .vehicle import Vehicle


class Recorder:
    """The vehicles' true state as JSON lines (sim time, position, mode, armed, seq) and events."""

    def __init__(self, path: str, period_s: float) -> None:
        self._f: TextIO = Path(path).open("w", buffering=1)  # noqa: SIM115 - lives as long as the mock
        self.period_s = period_s
        self._next_s: dict[int, float] = {}

    def tick(self, v: Vehicle, sysid: int = 1) -> None:
        if v.sim_s + 1e-9 >= self._next_s.get(sysid, 0.0):
            self._next_s[sysid] = v.sim_s + self.period_s
            self.write({"sysid": sysid, **v.snapshot()})

    def event(self, sim_s: float, kind: str, data: dict[str, Any], sysid: int = 1) -> None:
        self.write({"t_s": round(sim_s, 3), "sysid": sysid, "event": kind, **data})

    def write(self, obj: dict[str, Any]) -> None:
        if not self._f.closed:
            self._f.write(json.dumps(obj) + "\n")

    def close(self) -> None:
        self._f.close()
