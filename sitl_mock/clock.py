"""Simulated time. The vehicle's physics, mission timers (hold, loiter), GPS-fix delay, telemetry rates
and ``time_boot_ms`` run on simulated time, ``speedup`` times faster than the wall clock. The MAVLink
protocol's own timeouts (mission transfer retries and cancellation), link fault delays and the
heartbeat run on wall time: they are properties of the wire and of the ground station on the other
side, which lives in wall time.
"""

from __future__ import annotations

import time


class SimClock:
    def __init__(self, speedup: float = 1.0, step_s: float = 0.05) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.speedup = float(speedup)
        self.step_s = float(step_s)  # fixed physics step in simulated seconds
        self.sim_s = 0.0
        self._wall0 = time.monotonic()

    @staticmethod
    def wall() -> float:
        return time.monotonic()

    def target_sim_s(self) -> float:
        """Where simulated time should be now if the loop kept up."""
        return (time.monotonic() - self._wall0) * self.speedup

    def steps_due(self, max_steps: int) -> int:
        """How many fixed steps to run now (bounded, so I/O is served even when the CPU can't keep up;
        then simulated time falls behind the nominal speedup instead of the link starving)."""
        behind = self.target_sim_s() - self.sim_s
        n = int(behind / self.step_s)
        if n > max_steps:
            # don't try to catch up later: forget the lag beyond one batch
            self._wall0 += (n - max_steps) * self.step_s / self.speedup
            n = max_steps
        return max(n, 0)

    def advance(self) -> None:
        self.sim_s += self.step_s

    def wall_until_next_step(self) -> float:
        return max(0.0, (self.sim_s + self.step_s - self.target_sim_s()) / self.speedup)

    @property
    def time_boot_ms(self) -> int:
        return int(self.sim_s * 1000.0) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(self.sim_s * 1e6)
