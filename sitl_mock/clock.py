"""Simulated time. The vehicle's physics, mission timers (hold, loiter), GPS-fix delay, telemetry rates
and ``time_boot_ms`` run on simulated time. The MAVLink protocol's own timeouts (mission transfer
retries and cancellation), link fault delays and the heartbeat run on wall time: they are properties of
the wire and of the ground station on the other side, which lives in wall time.

Two ways for simulated time to pass:

- **free-running** (the default): ``speedup`` times faster than the wall clock, as a SITL does; any
  ground station works against it.
- **lockstep**: only when the ground station lets it. Simulated time stands still until a
  ``SIM_STEP`` command (:data:`MAV_CMD_SIM_STEP`, see ``sitl_mock.commands``) asks the mock to run to a
  given time; the steps run at once, as fast as the machine can, and their telemetry goes out before
  the command's ACK. So a run is a function of its inputs, not of the machine's load.

Time is counted in whole fixed steps (``steps`` × ``step_s``); a lockstep target runs to the first step
at or after it, so a target lands on the same step whatever float rounding it came with.
"""

from __future__ import annotations

import math
import time


class SimClock:
    def __init__(self, speedup: float = 1.0, step_s: float = 0.05, *, lockstep: bool = False) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.speedup = float(speedup)
        self.step_s = float(step_s)  # fixed physics step in simulated seconds
        self.lockstep = lockstep
        self.steps = 0
        self._wall0 = time.monotonic()

    @property
    def sim_s(self) -> float:
        return self.steps * self.step_s

    @staticmethod
    def wall() -> float:
        return time.monotonic()

    def target_sim_s(self) -> float:
        """Where simulated time should be now if the loop kept up (free-running)."""
        return (time.monotonic() - self._wall0) * self.speedup

    def steps_due(self, max_steps: int) -> int:
        """How many fixed steps to run now (bounded, so I/O is served even when the CPU can't keep up;
        then simulated time falls behind the nominal speedup instead of the link starving). None in
        lockstep: there the steps run when a ground station asks (:meth:`steps_to`)."""
        if self.lockstep:
            return 0
        behind = self.target_sim_s() - self.sim_s
        n = int(behind / self.step_s)
        if n > max_steps:
            # don't try to catch up later: forget the lag beyond one batch
            self._wall0 += (n - max_steps) * self.step_s / self.speedup
            n = max_steps
        return max(n, 0)

    def steps_to(self, target_sim_s: float) -> int:
        """Lockstep: the steps that bring simulated time to ``target_sim_s`` or just past it (the first
        step not before it, give or take 1e-4 of a step for a float32 param; 0 when it is not ahead)."""
        return max(0, math.ceil(target_sim_s / self.step_s - 1e-4) - self.steps)

    def advance(self) -> None:
        self.steps += 1

    def wall_until_next_step(self) -> float:
        if self.lockstep:
            return float("inf")
        return max(0.0, (self.sim_s + self.step_s - self.target_sim_s()) / self.speedup)

    @property
    def time_boot_ms(self) -> int:
        return round(self.sim_s * 1000.0) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return round(self.sim_s * 1e6)
