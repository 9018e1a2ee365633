"""Keeping vehicles apart: altitude layers, staggered RTL altitudes, take-off and landing order, and
the run-time check that brakes (or holds) before two vehicles come too near.

- **Layers.** Each vehicle gets its own transit and RTL altitude, ``min_separation_m`` apart, so that
  paths at different altitudes can cross (ArduPilot ``RTL_ALT`` / PX4 ``RTL_RETURN_ALT`` per vehicle).
- **Take-off and landing.** Vehicles take off highest layer first (a later one never climbs through a
  layer already flown) and land lowest first (none descends through a layer still held); each waits,
  in steps of ``gap_s``, until its climb or descent is clear in space and time of those scheduled
  before it (uavnav.fleet.spacetime).
- **Run time.** A vehicle must stop now when going on for one more step and braking then would bring
  it nearer than the separation to another vehicle that brakes now or after one more step (it runs
  the same check; whichever of the two comes nearer). Braking is the runner's model
  (uavnav.runner.kinematics): speed v held for the lag τ, then a constant deceleration a to rest,
  d = v·τ + v² / (2a). If every vehicle runs this check each step (no longer than ``step_s``) and
  stops when it says so, the stops themselves keep the separation: the check one step earlier cleared
  exactly that.
"""

from __future__ import annotations

import enum
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from uavnav.errors import ConfigError
from uavnav.fleet.spacetime import Trajectory, closest_approach, first_conflict


def layer_altitudes_m(vehicle_ids: Sequence[Hashable], base_alt_m: float, min_separation_m: float,
                      max_alt_m: float | None = None) -> dict[Hashable, float]:
    """vehicle id -> its own altitude, ``base_alt_m`` upwards ``min_separation_m`` apart, in the
    order given (e.g. the RTL altitudes; ConfigError if the highest would exceed ``max_alt_m``)."""
    alts = {v: base_alt_m + k * min_separation_m for k, v in enumerate(vehicle_ids)}
    if max_alt_m is not None and alts and max(alts.values()) > max_alt_m + 1e-9:
        raise ConfigError(f"{len(alts)} vehicles {min_separation_m} m apart from {base_alt_m} m need "
                          f"{max(alts.values()):.1f} m", field="fleet.min_separation_m",
                          expected=f"layers up to {max_alt_m:.1f} m: fewer vehicles or a smaller separation")
    return alts


def vertical_move(home_enu_m: np.ndarray, from_alt_m: float, to_alt_m: float, rate_m_s: float,
                  t0_s: float = 0.0) -> Trajectory:
    """Straight up or down over ``home`` from one altitude to another at ``rate_m_s``."""
    a = np.array([home_enu_m[0], home_enu_m[1], from_alt_m], dtype=float)
    b = np.array([home_enu_m[0], home_enu_m[1], to_alt_m], dtype=float)
    return Trajectory(np.array([t0_s, t0_s + abs(to_alt_m - from_alt_m) / rate_m_s]), np.vstack([a, b]))


def _stagger(order: Sequence[Hashable], moves: Mapping[Hashable, Trajectory], min_separation_m: float,
             gap_s: float, max_wait_s: float, *, landed_gone: bool) -> dict[Hashable, float]:
    """Start times in ``order``: each at least ``gap_s`` after the one before, and later still (in steps
    of gap_s) until its move, from its start on, is clear of every move scheduled before it (a vehicle
    still on its pad is no conflict; with ``landed_gone`` neither is one that has landed)."""
    start: dict[Hashable, float] = {}
    placed: list[Trajectory] = []
    t = 0.0

    def clear(m: Trajectory) -> bool:
        t0 = float(m.t_s[0])
        return all(first_conflict(m, o, min_separation_m, t0, o.end_s if landed_gone else
                                  max(m.end_s, o.end_s)) is None
                   for o in placed if not (landed_gone and o.end_s <= t0))

    for v in order:
        limit = t + max_wait_s
        while not clear(moves[v].shifted(t)):
            t += gap_s
            if t > limit:
                raise ConfigError(f"vehicle {v}'s move is not clear of the others within {max_wait_s} s",
                                  field="fleet.min_separation_m", expected="homes farther apart")
        start[v] = t
        placed.append(moves[v].shifted(t))
        t += gap_s
    return start


def takeoff_schedule(homes_enu_m: Mapping[Hashable, np.ndarray], alts_m: Mapping[Hashable, float],
                     min_separation_m: float, *, climb_m_s: float = 2.5, gap_s: float = 2.0,
                     max_wait_s: float = 120.0) -> dict[Hashable, float]:
    """vehicle id -> take-off time (s from the first): highest layer first, each climb clear of those
    before it (see the module docstring). ``homes`` are ground points."""
    order = sorted(homes_enu_m, key=lambda v: -alts_m[v])
    moves = {v: vertical_move(homes_enu_m[v], float(homes_enu_m[v][2]), alts_m[v], climb_m_s)
             for v in order}
    return _stagger(order, moves, min_separation_m, gap_s, max_wait_s, landed_gone=False)


def landing_schedule(homes_enu_m: Mapping[Hashable, np.ndarray], alts_m: Mapping[Hashable, float],
                     min_separation_m: float, *, descent_m_s: float = 1.0, gap_s: float = 2.0,
                     max_wait_s: float = 300.0) -> dict[Hashable, float]:
    """vehicle id -> time its descent from its RTL altitude over home starts: lowest layer first, each
    descent clear of those before it."""
    order = sorted(homes_enu_m, key=lambda v: alts_m[v])
    moves = {v: vertical_move(homes_enu_m[v], alts_m[v], float(homes_enu_m[v][2]), descent_m_s)
             for v in order}
    return _stagger(order, moves, min_separation_m, gap_s, max_wait_s, landed_gone=True)


@dataclass(frozen=True)
class BrakeModel:
    """How a vehicle stops: its speed held for ``lag_s``, then ``accel_m_s2`` of deceleration."""

    lag_s: float
    accel_m_s2: float


def braking_trajectory(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray, model: BrakeModel, *,
                       go_on_s: float = 0.0, t0_s: float = 0.0, pieces: int = 8) -> Trajectory:
    """Going on at the velocity for ``go_on_s`` plus the lag, then braking to rest (straight on, the
    parabola sampled at ``pieces`` + 1 points; a chord is within a·Δt²/8 of it), then holding."""
    p = np.asarray(pos_enu_m, dtype=float)
    v = np.asarray(vel_enu_m_s, dtype=float)
    speed = float(np.linalg.norm(v))
    cruise = go_on_s + model.lag_s
    if speed < 1e-9:
        return Trajectory(np.array([t0_s]), p[None])
    stop_s = speed / model.accel_m_s2
    tau = np.linspace(0.0, stop_s, pieces + 1)
    along = speed * cruise + speed * tau - 0.5 * model.accel_m_s2 * tau**2
    pts = np.vstack([p, p + np.outer(along, v / speed)])
    return Trajectory(t0_s + np.concatenate([[0.0], cruise + tau]), pts)


class Action(enum.Enum):
    CONTINUE = "continue"
    BRAKE = "brake"              # moving: brake now
    HOLD = "hold"                # at rest: do not set off


@dataclass(frozen=True)
class SeparationCheck:
    """What the run-time check says, and about whom: the nearest the two would come."""

    action: Action
    closest_m: float
    other: Hashable | None = None

    @property
    def must_stop(self) -> bool:
        return self.action is not Action.CONTINUE


def separation_check(pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray,
                     others: Mapping[Hashable, tuple[np.ndarray, np.ndarray]], model: BrakeModel,
                     min_separation_m: float, step_s: float, *,
                     next_vel_enu_m_s: np.ndarray | None = None,
                     at_rest_m_s: float = 0.2) -> SeparationCheck:
    """Brake or hold now? ``others``: id -> (position, velocity). Going on means flying one more
    ``step_s`` at ``next_vel`` (default: the velocity now; for a vehicle at rest the one it would set off
    with) and braking then; each other vehicle is taken to brake now or after one more step, whichever
    comes nearer (see the module docstring). Two
    vehicles already nearer than the separation may go on only if that takes them no nearer."""
    nv = np.asarray(vel_enu_m_s if next_vel_enu_m_s is None else next_vel_enu_m_s, dtype=float)
    here = np.asarray(pos_enu_m, dtype=float)
    mine = braking_trajectory(here, nv, model, go_on_s=step_s)
    closest, who, breach = np.inf, None, False
    for k, (p, v) in others.items():
        # the other brakes now or after one more step (it runs the same check): whichever comes nearer
        # (braking now is the nearer for one following the other, going on for one head-on)
        d = min(closest_approach(mine, braking_trajectory(p, v, model, go_on_s=go))[0]
                for go in (0.0, step_s))
        # already inside the separation (a start on the pad, a vehicle that overshot): only moving
        # apart is allowed
        now = float(np.linalg.norm(here - np.asarray(p, dtype=float)))
        breach |= d < min(min_separation_m, now) - 1e-6
        if d < closest:
            closest, who = d, k
    if not breach:
        return SeparationCheck(Action.CONTINUE, float(closest), who)
    moving = float(np.linalg.norm(vel_enu_m_s)) > at_rest_m_s
    return SeparationCheck(Action.BRAKE if moving else Action.HOLD, float(closest), who)
