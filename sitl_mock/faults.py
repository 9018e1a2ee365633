"""Seeded link faults, per direction: drop, duplicate, delay and reorder.

Faults act on whole MAVLink frames (a datagram or TCP stream loses, repeats or delays a frame, never
half of one; bit errors are the fuzz test's business). Each direction has its own seeded
``random.Random`` so a run is reproducible from its seed. Delays are in wall-clock milliseconds: a
link's latency is a property of the wire, not of the simulated vehicle.

Spec strings (CLI ``--fault``, API ``faults=``) look like ``out.drop=0.1``, ``in.dup=0.05``,
``both.delay=0.2``, ``out.delay_ms=300``, ``in.reorder=0.1``, ``seed=7``, ``msgs=MISSION_``
(only frames whose message name starts with one of the comma-free ``+``-joined prefixes are faulted).
"""

from __future__ import annotations

import heapq
import itertools
import random
from dataclasses import dataclass, field
from typing import Any

KINDS = ("drop", "dup", "delay", "reorder")


@dataclass
class DirectionFaults:
    """Fault rates for one direction (probabilities in [0, 1])."""

    drop: float = 0.0
    dup: float = 0.0
    delay: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 200.0

    def active(self) -> bool:
        return any(getattr(self, k) > 0.0 for k in KINDS)


@dataclass
class FaultConfig:
    """Both directions' rates, the seed and the optional message-name filter."""

    inbound: DirectionFaults = field(default_factory=DirectionFaults)
    outbound: DirectionFaults = field(default_factory=DirectionFaults)
    seed: int = 0
    msg_prefixes: tuple[str, ...] = ()

    @classmethod
    def parse(cls, specs: list[str] | str | dict[str, Any] | None) -> FaultConfig:
        """Build from CLI strings (``["out.drop=0.1", "seed=3"]``, or one comma-joined string) or a
        dict with the same keys. Raises ValueError naming the bad entry."""
        cfg = cls()
        if not specs:
            return cfg
        if isinstance(specs, dict):
            entries = [f"{k}={v}" for k, v in specs.items()]
        elif isinstance(specs, str):
            entries = [s for s in specs.split(",") if s.strip()]
        else:
            entries = [s for spec in specs for s in spec.split(",") if s.strip()]
        for entry in entries:
            key, sep, value = entry.strip().partition("=")
            if not sep:
                raise ValueError(f"fault spec {entry!r}: expected KEY=VALUE")
            key = key.strip()
            if key == "seed":
                cfg.seed = int(value)
                continue
            if key == "msgs":
                cfg.msg_prefixes = tuple(p.strip().upper() for p in value.split("+") if p.strip())
                continue
            direction, dot, kind = key.partition(".")
            if not dot or direction not in ("in", "out", "both") or kind not in (*KINDS, "delay_ms"):
                raise ValueError(f"fault spec {entry!r}: expected in|out|both.{'|'.join(KINDS)}|delay_ms")
            num = float(value)
            if kind != "delay_ms" and not 0.0 <= num <= 1.0:
                raise ValueError(f"fault spec {entry!r}: a rate must be within [0, 1]")
            if kind == "delay_ms" and num < 0:
                raise ValueError(f"fault spec {entry!r}: delay_ms must be >= 0")
            targets = (
                [cfg.inbound, cfg.outbound]
                if direction == "both"
                else ([cfg.inbound] if direction == "in" else [cfg.outbound])
            )
            for t in targets:
                setattr(t, kind, num)
        return cfg

    def to_specs(self) -> list[str]:
        """The inverse of parse (for passing an API config on to a subprocess)."""
        out = [f"seed={self.seed}"]
        if self.msg_prefixes:
            out.append("msgs=" + "+".join(self.msg_prefixes))
        for name, d in (("in", self.inbound), ("out", self.outbound)):
            for k in (*KINDS, "delay_ms"):
                out.append(f"{name}.{k}={getattr(d, k)}")
        return out


@dataclass
class FaultStats:
    passed: int = 0
    dropped: int = 0
    duplicated: int = 0
    delayed: int = 0
    reordered: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class FaultLine:
    """Applies one direction's faults to a stream of items (frames or parsed messages).

    ``push(item, name, now_s)`` returns the items to deliver now; ``due(now_s)`` the delayed ones whose
    time has come. Reorder holds an item back until the next one has gone by, then releases it.
    """

    def __init__(self, rates: DirectionFaults, seed: int, prefixes: tuple[str, ...] = ()) -> None:
        self.rates = rates
        self.rng = random.Random(seed)
        self.prefixes = prefixes
        self.stats = FaultStats()
        self._held: list[tuple[float, int, Any]] = []  # heap of (release time, tiebreak, item)
        self._counter = itertools.count()
        self._reorder_slot: Any | None = None

    def _applies(self, name: str) -> bool:
        return not self.prefixes or name.upper().startswith(self.prefixes)

    def push(self, item: Any, name: str, now_s: float) -> list[Any]:
        if not self.rates.active() or not self._applies(name):
            self.stats.passed += 1
            return self._with_reorder_release([item])
        r = self.rates
        rng = self.rng
        if rng.random() < r.drop:
            self.stats.dropped += 1
            return []
        copies = [item]
        if rng.random() < r.dup:
            self.stats.duplicated += 1
            copies.append(item)
        if rng.random() < r.delay:
            self.stats.delayed += 1
            for c in copies:
                heapq.heappush(self._held, (now_s + r.delay_ms / 1000.0, next(self._counter), c))
            return []
        if self._reorder_slot is None and rng.random() < r.reorder:
            self.stats.reordered += 1
            self._reorder_slot = copies[0]
            # a held frame must not wait forever if nothing follows it
            heapq.heappush(self._held, (now_s + 0.5, next(self._counter), _ReorderTimeout()))
            return copies[1:]
        self.stats.passed += 1
        return self._with_reorder_release(copies)

    def _with_reorder_release(self, items: list[Any]) -> list[Any]:
        if self._reorder_slot is not None:
            held, self._reorder_slot = self._reorder_slot, None
            return [*items, held]
        return items

    def due(self, now_s: float) -> list[Any]:
        out: list[Any] = []
        while self._held and self._held[0][0] <= now_s:
            _, _, item = heapq.heappop(self._held)
            if isinstance(item, _ReorderTimeout):
                if self._reorder_slot is not None:
                    out.append(self._reorder_slot)
                    self._reorder_slot = None
            else:
                out.append(item)
        return out

    def next_due_s(self) -> float | None:
        return self._held[0][0] if self._held else None


class _ReorderTimeout:
    """Marker in the delay heap: release a frame held for reordering."""
