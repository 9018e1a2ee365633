"""The safety monitor: every command is judged by the track it will make before it is sent.

Every position the vehicle is told to go to or will come to rest at passes through here: GUIDED targets
(carrots, hand-over starts, lead-ins), the stop point of every brake, and every mission before it is
started. The monitor predicts the track the command makes from the vehicle's newest report
(uavnav.runner.predict: its speed, the braking deceleration of its flavour, the command's lag) and
checks it against the *known* map with the safety margin:

    ok  ⇔  min over the predicted track of d(p, known obstacles)  ≥  m + b,   or, for a track that starts
           inside that, ≥ its start's clearance (a vehicle already inside the margin may only leave)

(m the scenario's safety margin, b = ``RunOptions.monitor_buffer_m`` for what the model does not know).
A command that fails is not sent: a GUIDED target is replaced by the best stop the vehicle can make
(:meth:`SafetyMonitor.safe_stop`), and a mission waits, uploaded, until the vehicle is at rest or the
predicted start is clear. See docs/runner.md, "The safety monitor".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavnav.runner.geometry import clearance_m
from uavnav.runner.kinematics import braking_distance_m, clip_to_grid
from uavnav.runner.predict import Dynamics, predict_track
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import KnownMap


@dataclass(frozen=True)
class Verdict:
    """A judged command: ``ok``, the predicted track's least clearance and where it is."""

    ok: bool
    clearance_m: float
    where_enu_m: np.ndarray
    track_enu_m: np.ndarray

    def describe(self) -> str:
        w = ", ".join(f"{x:.0f}" for x in self.where_enu_m)
        return f"predicted to pass {self.clearance_m:.2f} m from a known obstacle at ({w}) m"


class SafetyMonitor:
    """Judges commands against the known map (see the module docstring)."""

    def __init__(self, known: KnownMap, grid: GridSpec, safety_margin_m: float, *, buffer_m: float,
                 accel_m_s2: float, speed_m_s: float, accept_m: float, min_alt_m: float,
                 corner_share: float = 0.0) -> None:
        self.known, self.grid = known, grid
        self.need_m = safety_margin_m + buffer_m
        self.accel_m_s2, self.speed_m_s, self.accept_m = accel_m_s2, speed_m_s, accept_m
        self.min_alt_m = min_alt_m
        self.corner_share = corner_share
        self.refused = 0          # commands replaced or held back

    def dynamics(self, lag_s: float) -> Dynamics:
        return Dynamics(self.accel_m_s2, self.speed_m_s, lag_s, self.accept_m,
                        corner_share=self.corner_share)

    def judge_track(self, track_enu_m: np.ndarray) -> Verdict:
        """The predicted track against the known map (see the module docstring)."""
        pts = np.asarray(track_enu_m, dtype=float).reshape(-1, 3)
        reach = self.need_m + 1.0
        c = clearance_m(self.known.occupancy, self.grid, pts, reach)
        i = int(np.argmin(c))
        need = min(self.need_m, float(c[0])) - 0.05
        return Verdict(bool(c[i] >= need), float(c[i]), pts[i].copy(), pts)

    def judge(self, pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, waypoints_enu_m: np.ndarray,
              lag_s: float, *, holds: np.ndarray | None = None, horizon_s: float = 30.0,
              origin_enu_m: np.ndarray | None = None) -> Verdict:
        """The track of flying ``waypoints`` from (pos, vel) after ``lag_s`` (the first leg from
        ``origin``, if given), judged."""
        track = predict_track(pos_enu_m, vel_enu_m_s, waypoints_enu_m, self.dynamics(lag_s),
                              holds=None if holds is None else [bool(h) for h in holds],
                              horizon_s=horizon_s, origin_enu_m=origin_enu_m, stop_at_hold=False)
        return self.judge_track(track)

    def safe_stop(self, pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray,
                  lag_s: float) -> tuple[np.ndarray, Verdict]:
        """Where to send the vehicle to stop: its stop point along the velocity when that track keeps
        the margin, else the nearest target beside, above or short of it whose track does, else the
        one whose track comes nearest to doing so. -> (target, its verdict)."""
        pos = np.asarray(pos_enu_m, dtype=float)
        vel = np.asarray(vel_enu_m_s, dtype=float)
        speed = float(np.linalg.norm(vel))
        if speed < 0.05:
            target = clip_to_grid(pos, self.grid, self.min_alt_m)
            return target, self.judge(pos, vel, target[None], lag_s)
        d = braking_distance_m(speed, lag_s, self.accel_m_s2)
        ahead = vel / speed
        stop = pos + ahead * d
        side = np.array([-ahead[1], ahead[0], 0.0])
        if float(np.linalg.norm(side)) < 1e-6:
            side = np.array([1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        up = np.array([0.0, 0.0, 1.0])
        candidates = [stop]
        for off in (1.0, 2.0, 3.0, 4.5):
            candidates += [stop + off * side, stop - off * side, stop + off * up, stop - off * up]
        candidates += [pos + ahead * f * d for f in (0.6, 0.3, 0.0)]
        best: tuple[np.ndarray, Verdict] | None = None
        for c in candidates:
            target = clip_to_grid(c, self.grid, self.min_alt_m)
            verdict = self.judge(pos, vel, target[None], lag_s, horizon_s=max(10.0, 3.0 * speed))
            if verdict.ok:
                return target, verdict
            if best is None or verdict.clearance_m > best[1].clearance_m:
                best = (target, verdict)
        assert best is not None
        return best

    def reach_m(self, extra_m: float) -> float:
        """How near a newly learnt cell's centre must be to a path for the monitor to look again."""
        return self.need_m + extra_m + self.grid.cell_size_m * math.sqrt(3) / 2
