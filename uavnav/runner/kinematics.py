"""Pure kinematics of the loop: where a braking vehicle comes to rest, how a new path is led into from
where the vehicle is, which mission corners hold, and the short GUIDED steps ("carrots").

Every function takes arrays (ENU metres, m/s) and returns new ones; none talks to the vehicle.

Braking (constant deceleration a after a lag τ): a vehicle at speed v comes to rest

    d = v·τ + v² / (2·a)

ahead along its velocity. A vehicle at speed cannot turn onto a path that starts where it is: it
overshoots by up to that distance, off every line that was checked, so paths start at the stop point.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from uavnav.runner.geometry import clearance_m, segment_is_free
from uavnav.runner.pathing import PlannedPath, dedupe_points
from uavnav.world.grid import GridSpec


def braking_distance_m(speed_m_s: float, lag_s: float, accel_m_s2: float) -> float:
    """d = v·τ + v² / (2·a) (see the module docstring)."""
    return speed_m_s * lag_s + speed_m_s**2 / (2.0 * accel_m_s2)


def clip_to_grid(p_enu_m: np.ndarray, grid: GridSpec, min_alt_m: float = 1.0) -> np.ndarray:
    """The point moved inside the grid's cells and at least ``min_alt_m`` above the ground."""
    half = grid.cell_size_m / 2
    hi = grid.extent_m - half - 0.01
    g = np.clip(np.asarray(p_enu_m, dtype=float), -half + 0.01, hi)
    g[2] = max(g[2], min_alt_m)
    return g


def rest_at_target(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, target_enu_m: np.ndarray,
                   accel_m_s2: float, straight_deg: float = 5.0, lag_s: float = 0.0) -> np.ndarray | None:
    """Where a vehicle flying GUIDED at ``target`` comes to rest, or None when the target is off its
    heading (more than ``straight_deg``: the autopilot then spends part of its acceleration limit on
    turning, the mock, like a position controller, serving the cross-track part first).

    Flying straight at it, it is braking to it already (the command is under way: only the lag
    ``lag_s`` of the command's own way to the vehicle): it stops on the target from at least its
    braking distance v·τ + v² / 2a, and nearer it overshoots to that distance along the line. A new
    stop point with the lag of a new command is farther on still: after a capture beside a cube that
    lag put the stop point 0.6 m from the cube (map5 seed 5).
    """
    v = np.asarray(vel_enu_m_s, dtype=float)
    target = np.asarray(target_enu_m, dtype=float)
    speed = float(np.linalg.norm(v))
    d = target - pos_enu_m
    dist = float(np.linalg.norm(d))
    if dist < 0.05:
        return target.copy()
    if float(d @ v) < math.cos(math.radians(straight_deg)) * dist * speed:
        return None
    return pos_enu_m + d / dist * max(dist, braking_distance_m(speed, lag_s, accel_m_s2))


def braking_stop(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, lag_s: float, accel_m_s2: float,
                 grid: GridSpec, min_alt_m: float = 1.0) -> np.ndarray:
    """Where the vehicle comes to rest braking ``lag_s`` from now along its velocity, inside the grid."""
    pos = np.asarray(pos_enu_m, dtype=float)
    v = np.asarray(vel_enu_m_s, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed < 1e-9:
        return clip_to_grid(pos, grid, min_alt_m)
    return clip_to_grid(pos + v / speed * braking_distance_m(speed, lag_s, accel_m_s2), grid, min_alt_m)


def swing_m(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, target_enu_m: np.ndarray,
            accel_m_s2: float) -> float:
    """How far a vehicle sent straight to ``target`` swings off that line: v_across² / (2 a), the
    distance it needs to stop the part of its velocity across the line.

    A position controller holds the vehicle on its line with the acceleration it has, so that part
    dies out over this distance while the vehicle goes on along the line; the swing can be at its
    widest as late as the target, and it carries on into whatever comes after (the sitl_mock's track
    model; ArduCopter's and PX4's position controllers are limited the same way).
    """
    pos = np.asarray(pos_enu_m, dtype=float)
    v = np.asarray(vel_enu_m_s, dtype=float)
    d = np.asarray(target_enu_m, dtype=float) - pos
    length_sq = float(np.dot(d, d))
    across = v if length_sq < 1e-18 else v - float(np.dot(v, d)) / length_sq * d
    return float(np.dot(across, across)) / (2.0 * max(accel_m_s2, 1e-3))


def carrot(pos_enu_m: np.ndarray, target_enu_m: np.ndarray, h_m: float, v_m: float) -> np.ndarray:
    """A point on the straight line to ``target``, at most ``h_m`` ahead horizontally and ``v_m``
    vertically. An autopilot flies a far GUIDED target with its horizontal and vertical speeds limited
    apart, so the flown track bends away from the straight (checked) line; re-issued short steps keep it
    on the line."""
    pos = np.asarray(pos_enu_m, dtype=float)
    d = np.asarray(target_enu_m, dtype=float) - pos
    dh, dz = float(np.linalg.norm(d[:2])), abs(float(d[2]))
    f = min(1.0, h_m / dh if dh > 1e-9 else 1.0, v_m / dz if dz > 1e-9 else 1.0)
    return pos + f * d


def arc_points(poly: np.ndarray, cum: np.ndarray, s0: float, s1: float) -> np.ndarray:
    """The polyline's points from arc length ``s0`` to ``s1`` (backwards if s1 < s0): the point at s0,
    the vertices passed, the point at s1. ``cum`` is the cumulative length at each vertex."""
    def at(s: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2))
        f = (s - cum[k]) / max(cum[k + 1] - cum[k], 1e-12)
        return poly[k] + min(max(f, 0.0), 1.0) * (poly[k + 1] - poly[k])

    inner = np.nonzero((cum > min(s0, s1)) & (cum < max(s0, s1)))[0]
    if s1 < s0:
        inner = inner[::-1]
    return np.vstack([at(s0), poly[inner].reshape(-1, 3), at(s1)])


def cumulative_length_m(poly: np.ndarray) -> np.ndarray:
    """Arc length at each vertex of a polyline (0 at the first)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])


def _with_points(path: PlannedPath, pts: np.ndarray) -> PlannedPath:
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    return dataclasses.replace(path, path_enu_m=pts, length_m=length)


def stop_lead_in(occ: np.ndarray, grid: GridSpec, here_enu_m: np.ndarray, stop_enu_m: np.ndarray,
                 path: PlannedPath, straight_deg: float = 10.0) -> PlannedPath:
    """A path planned from the stop point, flown from where the braking vehicle is now:
    [here, stop, path...]. The stop vertex is dropped when the next point lies straight on (within
    ``straight_deg``) and the line to it is free on ``occ``: the vehicle keeps going instead of stopping
    to go on the same way."""
    here = np.asarray(here_enu_m, dtype=float)
    stop = np.asarray(stop_enu_m, dtype=float)
    pts = dedupe_points(np.vstack([here, stop, path.path_enu_m]))
    if len(pts) > 2 and float(np.linalg.norm(stop - here)) > 0.05:
        w, d = pts[1] - pts[0], pts[2] - pts[0]
        straight_on = float(w @ d) >= math.cos(math.radians(straight_deg)) * float(np.linalg.norm(w) *
                                                                                   np.linalg.norm(d))
        if straight_on and segment_is_free(occ, grid, pts[0], pts[2]):
            pts = np.delete(pts, 1, axis=0)
    return _with_points(path, pts)


def corner_holds(path_enu_m: np.ndarray, known: np.ndarray | None, grid: GridSpec, clearance: float,
                 corner_radius_m: float, hold_s: float, turn_deg: float = 20.0) -> np.ndarray:
    """Hold time per waypoint (the path's points after the first).

    An autopilot passing a waypoint turns for the next leg within its waypoint radius, cutting the
    corner by up to that radius; where the corner is nearer a known obstacle than the clearance plus
    that radius, the mission holds there instead, so the vehicle stops on the corner and turns in
    place. Straight-on points (turn < ``turn_deg``) never hold; nor does the last point (the loiter).
    """
    pts = np.asarray(path_enu_m, dtype=float)
    holds = np.zeros(max(len(pts) - 1, 0))
    if len(pts) < 3:
        return holds
    a, b = pts[1:-1] - pts[:-2], pts[2:] - pts[1:-1]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    cos = (a * b).sum(1) / np.maximum(na * nb, 1e-12)
    need = clearance + corner_radius_m
    near = True if known is None else clearance_m(known, grid, pts[1:-1], need + 1.0) < need
    holds[:-1][(cos < math.cos(math.radians(turn_deg))) & near] = hold_s
    return holds


def densify_climbs(path_enu_m: np.ndarray, max_dz_m: float) -> np.ndarray:
    """Split every leg that climbs or descends more than ``max_dz_m`` into equal parts that do not: the
    vehicle stops at each waypoint, so short climbing legs keep its track close to the straight line."""
    out = [path_enu_m[0]]
    for a, b in itertools.pairwise(np.asarray(path_enu_m, dtype=float)):
        n = max(1, math.ceil(abs(b[2] - a[2]) / max_dz_m))
        out.extend(a + (b - a) * k / n for k in range(1, n + 1))
    return np.array(out)
