"""How much world time the loop's own work takes: measured on a free-running vehicle, modelled in
lockstep.

On a real vehicle (or a free-running simulator) the vehicle flies on while the runner plans and
uploads, for as long as that takes on the machine; the loop measures it (wall seconds × the speed-up).
In lockstep the simulator stands still while the runner works, so that time would be zero, and a run
would depend on nothing but its inputs, but would not show what planning costs in flight. So in
lockstep the runner lets the vehicle fly on for a *modelled* time after each plan and each upload:

    plan_s   = plan_fixed_s + plan_s_per_evaluation × evaluations      (the planner's objective evaluations)
    upload_s = upload_s_per_item × items                               (items sent and read back)

The defaults are what this machine measured for the shipped scenario on the bundled mock at speed-up 1
(docs/runner.md): hGSO spends ~0.1 ms of wall time per evaluation plus ~30 ms of map preparation and
smoothing; a verified upload over UDP on 127.0.0.1 takes ~20 ms per item. A slow telemetry radio would
need a larger ``upload_s_per_item`` (set it in RunOptions.latency).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LatencyModel:
    """World seconds of planning and uploading in lockstep (see the module docstring)."""

    plan_fixed_s: float = 0.03
    plan_s_per_evaluation: float = 1e-4
    upload_s_per_item: float = 0.02

    def plan_s(self, evaluations: int) -> float:
        return self.plan_fixed_s + self.plan_s_per_evaluation * max(int(evaluations), 0)

    def upload_s(self, items: int) -> float:
        return self.upload_s_per_item * max(int(items), 0)
