"""Where a commanded vehicle will fly: a point-mass model of a multicopter's position controller.

The safety monitor (uavnav.runner.safety) judges a command by the track it will make, not by the
line it names: a vehicle at speed sent to a point overshoots, swings off its line at corners and
comes to rest beyond a target nearer than its braking distance. The model is the one every
multicopter position controller shares, with the run's own braking deceleration a and speed limit:

* the command acts after a lag τ (the report's age and the command's way to the vehicle); until then
  the vehicle flies on at its velocity;
* along a leg o → w it flies at the speed it can still stop on w from, v = min(v_max, √(2 a d)), d the
  distance left; across the leg it is pulled back onto the line at k metres per second per metre off;
  it climbs and descends no faster than the firmware's vertical speed limits (a climb turning into a
  descent is taken wide, over the top);
* the velocity changes by at most a · dt per step; on a leg the change across it is served first, with
  up to 90 % of that, and the change along it gets the rest (a controller that holds the vehicle on
  its line brakes late when it also has to turn: the widest overshoot, which is the one to check);
* a waypoint is passed once the vehicle is within its acceptance radius, at whatever speed it has
  then (the swing into the next leg is what the model is for); a held waypoint once it is at rest;
  PX4 does not slow to a stop at a waypoint but to the speed its corner allows (``corner_share``).

It is not the vehicle: ArduCopter's S-curves and PX4's jerk-limited trajectories corner more
smoothly than this (they slow sooner), so on the corners that matter it errs wide, which is the side
a safety check wants (docs/runner.md, "The safety monitor").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CROSS_TRACK_GAIN_1_S = 2.0      # m/s of correction per metre off the leg
CROSS_TRACK_SHARE = 0.9         # of the acceleration limit the correction across a leg may take
REST_SPEED_M_S = 0.3            # slower than this the vehicle is at rest


@dataclass(frozen=True)
class Dynamics:
    """What the model knows of the vehicle: its braking deceleration, cruise speed and command lag."""

    accel_m_s2: float
    speed_m_s: float
    lag_s: float = 0.0
    accept_m: float = 1.0
    climb_m_s: float = 2.5          # ArduCopter WPNAV_SPEED_UP; PX4 MPC_Z_VEL_MAX_UP is 3
    descent_m_s: float = 1.5        # both firmwares' default (WPNAV_SPEED_DN, MPC_Z_VEL_MAX_DN)
    corner_share: float = 0.0       # PX4: passes a waypoint at √(share · a · r · tan(α/2)), α the corner's
                                    # angle, r the acceptance radius (TrajMath, MPC_XY_TRAJ_P = 0.5);
                                    # 0: it slows to a stop on each (the widest swing is then at r)


def predict_track(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, waypoints_enu_m: np.ndarray,
                  dyn: Dynamics, *, holds: Sequence[bool] | None = None, dt_s: float = 0.1,
                  horizon_s: float = 30.0, stop_at_hold: bool = True,
                  origin_enu_m: np.ndarray | None = None) -> np.ndarray:
    """Positions (N, 3) every ``dt_s`` of a vehicle at (pos, vel) commanded to fly ``waypoints`` in order,
    from now until it comes to rest on the last (or on the first held one, with ``stop_at_hold``), or
    for ``horizon_s``. ``holds[k]``: the vehicle stops on waypoint k before going on. ``origin``: where
    the first leg starts (default: where the vehicle is when the command acts)."""
    p = [float(x) for x in pos_enu_m]
    v = [float(x) for x in vel_enu_m_s]
    wps = np.asarray(waypoints_enu_m, dtype=float).reshape(-1, 3)
    held = [bool(h) for h in holds] if holds is not None else [False] * len(wps)
    a = max(dyn.accel_m_s2, 0.1)
    lim = a * dt_s
    out = [tuple(p)]
    t = 0.0
    # the lag: the vehicle flies on as it was
    while t < dyn.lag_s - 1e-9 and t < horizon_s:
        p = [p[i] + v[i] * dt_s for i in range(3)]
        out.append(tuple(p))
        t += dt_s
    k = 0
    origin = list(p) if origin_enu_m is None else [float(x) for x in origin_enu_m]
    while k < len(wps) and t < horizon_s:
        w = wps[k]
        last = k == len(wps) - 1
        seg = [w[i] - origin[i] for i in range(3)]
        length = math.sqrt(seg[0] ** 2 + seg[1] ** 2 + seg[2] ** 2)
        u = [s / length for s in seg] if length > 1e-6 else [0.0, 0.0, 0.0]
        along = min(max(sum((p[i] - origin[i]) * u[i] for i in range(3)), 0.0), length)
        left = math.sqrt(sum((w[i] - p[i]) ** 2 for i in range(3)))
        if length > 1e-6:
            end = 0.0 if last or held[k] else _corner_speed(origin, w, wps[k + 1], dyn)
            sp = min(dyn.speed_m_s, math.sqrt(2.0 * a * max(length - along, 0.0) + end * end))
            want = [u[i] * sp + CROSS_TRACK_GAIN_1_S * (origin[i] + u[i] * along - p[i]) for i in range(3)]
        else:
            sp = min(dyn.speed_m_s, math.sqrt(2.0 * a * left))
            want = [(w[i] - p[i]) / max(left, 1e-6) * sp for i in range(3)]
        norm = math.sqrt(sum(x * x for x in want))
        if norm > dyn.speed_m_s:
            want = [x / norm * dyn.speed_m_s for x in want]
        want[2] = min(max(want[2], -dyn.descent_m_s), dyn.climb_m_s)
        dv = [want[i] - v[i] for i in range(3)]
        if length > 1e-6:
            par = sum(dv[i] * u[i] for i in range(3))
            perp = [dv[i] - par * u[i] for i in range(3)]
            pn = math.sqrt(sum(x * x for x in perp))
            if pn > CROSS_TRACK_SHARE * lim:
                perp, pn = [x / pn * CROSS_TRACK_SHARE * lim for x in perp], CROSS_TRACK_SHARE * lim
            par = math.copysign(min(abs(par), math.sqrt(max(lim * lim - pn * pn, 0.0))), par)
            dv = [perp[i] + par * u[i] for i in range(3)]
        else:
            dvn = math.sqrt(sum(x * x for x in dv))
            if dvn > lim:
                dv = [x / dvn * lim for x in dv]
        v = [v[i] + dv[i] for i in range(3)]
        p = [p[i] + v[i] * dt_s for i in range(3)]
        out.append(tuple(p))
        t += dt_s
        speed = math.sqrt(sum(x * x for x in v))
        dist = math.sqrt(sum((w[i] - p[i]) ** 2 for i in range(3)))
        if last or held[k]:
            if dist <= max(dyn.accept_m, 0.3) and speed < REST_SPEED_M_S:
                if last or stop_at_hold:
                    break
                origin, k = [float(x) for x in w], k + 1
        elif dist <= dyn.accept_m:
            origin, k = [float(x) for x in w], k + 1
    return np.array(out, dtype=float)


def _corner_speed(origin: list[float], w: np.ndarray, nxt: np.ndarray, dyn: Dynamics) -> float:
    """The speed a PX4-like vehicle passes waypoint ``w`` with, turning from origin→w onto w→nxt."""
    if dyn.corner_share <= 0.0:
        return 0.0
    a_v = [origin[i] - w[i] for i in range(3)]
    b_v = [nxt[i] - w[i] for i in range(3)]
    na, nb = math.sqrt(sum(x * x for x in a_v)), math.sqrt(sum(x * x for x in b_v))
    if na < 1e-3 or nb < 1e-3:
        return 0.0
    alpha = math.acos(max(-1.0, min(1.0, sum(a_v[i] * b_v[i] for i in range(3)) / (na * nb))))
    if alpha >= math.pi - 1e-3:
        return dyn.speed_m_s
    return min(math.sqrt(dyn.corner_share * dyn.accel_m_s2 * dyn.accept_m * math.tan(alpha / 2.0)),
               dyn.speed_m_s)
