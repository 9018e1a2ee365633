"""The loop's inputs: the vehicle's reports (to the referee and the run state), the world brought to the
vehicle's time and sensed along the reported track (into the known map), and the tracker's scan.

The world and the sensor follow the vehicle's reports, not the loop's steps: a plan and an upload on a
busy machine held the loop for seconds of wall time (on the mock at speed-up 10, 25-130 s of flight
between two steps were measured), and stepped once from the step's position the world let run-time cubes
appear where the vehicle had meanwhile flown, and the sensor never saw what it passed (it flew through a
cube, came back and planned through it again). So between two steps the world is advanced to, and sensed
from, points of the reported track ``track_sense_spacing_m`` apart, and last from the newest report.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from uavnav.runner.context import RunContext
from uavnav.runner.flight import Flight
from uavnav.runner.referee import Capture
from uavnav.runner.state import RunState
from uavnav.tracking import Detection, TrackSnapshot, TrackStatus
from uavnav.world.sensing import KnownUpdate


class Senses:
    """Reports in, world and known map forward, tracks out (see the module docstring)."""

    def __init__(self, ctx: RunContext, state: RunState, flight: Flight) -> None:
        self.ctx, self.s, self.flight = ctx, state, flight

    def ingest(self, on_capture: Callable[[Capture], None]) -> None:
        """Take in every report since the last call: referee (captures, safety) and the UAV's position."""
        s = self.s
        for rep in list(self.ctx.vehicle.drain()):
            t = rep.time_boot_s - s.t_boot0
            if t < s.t - 1e-6:                 # stale or duplicated report
                continue
            pos = self.flight.enu(rep)
            if t > s.t:
                s.report_dt_s = 0.9 * s.report_dt_s + 0.1 * min(t - s.t, 2.0)
            s.t, s.pos = t, pos
            s.vel = np.asarray(rep.vel_enu_m_s, dtype=float)
            s.unsensed.append((t, pos))
            # after the state is this report's: a capture starts the next search from here
            for cap in self.ctx.referee.observe_uav(t, pos, airborne=rep.relative_alt_m > 1.0):
                on_capture(cap)

    def sense(self) -> tuple[Any, KnownUpdate]:
        """Bring the world to the vehicle's time, sense along the reported track since the last call
        (see the module docstring), update the known map; -> (the newest observation, the net change).
        What was seen on the way is known from now on, the step's time."""
        ctx, s = self.ctx, self.s
        track, s.unsensed = s.unsensed, []
        if not track or track[-1][0] < s.t:
            track.append((s.t, s.pos))
        spacing = ctx.opt.track_sense_spacing_m
        last_p = s.sensed_at_enu_m
        new_occ: list[np.ndarray] = []
        cleared: list[np.ndarray] = []
        obs = None
        for i, (t, p) in enumerate(track):
            if i < len(track) - 1 and last_p is not None and float(np.linalg.norm(p - last_p)) < spacing:
                continue
            last_p = p
            dt = t - ctx.world.time_s
            change = ctx.world.step(dt, p) if dt > 0 else None
            if change is not None and change.appeared:
                s.stats.fro_appeared += len(change.appeared)
            obs = ctx.sensor.sense(ctx.world, p, ctx.rng)
            upd = ctx.known.integrate(obs)
            if len(upd.new_occupied):
                new_occ.append(upd.new_occupied)
            if len(upd.cleared):
                cleared.append(upd.cleared)
        s.sensed_at_enu_m = last_p
        # the net change (a moving obstacle's cell can be seen taken at one point and free at the next)
        known = ctx.known.occupancy
        occ_new = net_cells(new_occ, known, True)
        occ_cleared = net_cells(cleared, known, False)
        if len(occ_new) or len(occ_cleared):
            ctx.margins.invalidate()
            s.pending_new.append(occ_new)
            ctx.referee.note_known_change(s.t, occ_new, occ_cleared)
        return obs, KnownUpdate(occ_new, occ_cleared)

    def take_new_cells(self) -> np.ndarray | None:
        """The newly occupied cells since the last call (to check paths against), or None."""
        new = np.vstack(self.s.pending_new) if self.s.pending_new else None
        self.s.pending_new = []
        return new

    def track(self, obs: Any) -> tuple[TrackSnapshot, ...]:
        """One tracker scan on the observation; -> the confirmed and lost tracks (scored by the referee).

        A captured target is out of play (caught): the sensor no longer reports it. This is the world's
        rule, applied to the sensor's output; the tracker and the runner's choices never see identities.
        """
        ctx, s = self.ctx, self.s
        t, pos = s.t, s.pos
        dets = [Detection(t, d.pos_enu_m) for d, tid in zip(obs.detections, obs.truth_ids, strict=True)
                if tid not in ctx.referee.captures]
        r2 = ctx.sensor.radius_m ** 2
        tracks = ctx.tracker.step(t, dets, in_view=lambda p: float(((p - pos) ** 2).sum()) <= r2)
        conf = tuple(x for x in tracks if x.status in (TrackStatus.CONFIRMED, TrackStatus.LOST))
        ctx.referee.observe_tracks(t, pos, conf)
        for x in conf:
            s.est_tracks.setdefault(x.track_id, []).append(np.r_[t, x.pos_enu_m])
        return conf


def net_cells(parts: list[np.ndarray], known: np.ndarray, occupied: bool) -> np.ndarray:
    """The distinct cells of ``parts`` whose known state is ``occupied`` now; (N, 3)."""
    if not parts:
        return np.zeros((0, 3), dtype=int)
    c = np.unique(np.vstack(parts), axis=0)
    return c[known[c[:, 0], c[:, 1], c[:, 2]] == occupied]
