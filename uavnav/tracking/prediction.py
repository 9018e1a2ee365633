"""Where a target will be, and where a pursuer of a given speed can meet it.

Constant-velocity intercept (closed form): with the target at x₀ moving at v, the pursuer at p with
speed s, and d = x₀ − p, the meeting time τ ≥ 0 solves |d + v τ| = s τ, i.e.

    (v·v − s²) τ² + 2 (d·v) τ + d·d = 0,

and the intercept point is x₀ + v τ; the smallest non-negative root is taken. No root means the target
outruns the pursuer; the answer is then the point of closest approach along the pursuer's best heading
(flagged ``feasible=False``).

For a motion model that is not constant velocity (the IMM's CA mode), the closed-form τ seeds the
fixed-point iteration τ ← |x(t₀ + τ) − p| / s, a contraction with factor |v| / s when the target is slower
than the pursuer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uavnav.errors import TrackingError
from uavnav.tracking.models.filters import MotionFilter


@dataclass(frozen=True)
class Intercept:
    """A meeting point: at world time ``time_s`` the target is expected at ``point_enu_m``."""

    time_s: float
    point_enu_m: np.ndarray
    feasible: bool
    iterations: int = 0


def solve_intercept_cv(pursuer_enu_m: np.ndarray, speed_m_s: float, target_enu_m: np.ndarray,
                       target_vel_m_s: np.ndarray, time_s: float = 0.0) -> Intercept:
    """Closed-form intercept of a constant-velocity target by a pursuer flying straight at ``speed_m_s``."""
    if not speed_m_s > 0.0:
        raise TrackingError(f"pursuer speed must be > 0 m/s, got {speed_m_s!r}")
    p = np.asarray(pursuer_enu_m, dtype=float)
    x0 = np.asarray(target_enu_m, dtype=float)
    v = np.asarray(target_vel_m_s, dtype=float)
    d = x0 - p
    a = float(v @ v - speed_m_s**2)
    b = 2.0 * float(d @ v)
    c = float(d @ d)
    if c == 0.0:
        return Intercept(time_s, x0.copy(), True)
    roots: list[float]
    if abs(a) < 1e-12:                       # equal speeds: linear equation
        roots = [-c / b] if b < 0 else []
    else:
        disc = b * b - 4 * a * c
        if disc < 0:
            roots = []
        else:
            sq = np.sqrt(disc)
            roots = [(-b - sq) / (2 * a), (-b + sq) / (2 * a)]
    roots = [r for r in roots if r >= 0.0]
    if roots:
        tau = min(roots)
        return Intercept(time_s + tau, x0 + v * tau, True)
    # The target is faster and moving away: aim at its position at the time of closest approach of the
    # straight chase (the best the pursuer can do without a better model).
    tau = max(0.0, -float(d @ v) / max(float(v @ v), 1e-12))
    return Intercept(time_s + tau, x0 + v * tau, False)


def solve_intercept(pursuer_enu_m: np.ndarray, speed_m_s: float,
                    position_at: Callable[[float], np.ndarray], velocity_now_m_s: np.ndarray,
                    time_s: float, *, horizon_s: float = 600.0, tol_s: float = 1e-3,
                    max_iter: int = 50) -> Intercept:
    """Intercept of a target whose predicted position at world time t is ``position_at(t)``."""
    p = np.asarray(pursuer_enu_m, dtype=float)
    first = solve_intercept_cv(p, speed_m_s, position_at(time_s), velocity_now_m_s, time_s)
    tau = min(first.time_s - time_s, horizon_s)
    for k in range(1, max_iter + 1):
        new_tau = min(float(np.linalg.norm(position_at(time_s + tau) - p)) / speed_m_s, horizon_s)
        if abs(new_tau - tau) <= tol_s:
            tau = new_tau
            return Intercept(time_s + tau, np.asarray(position_at(time_s + tau), float),
                             first.feasible and tau < horizon_s, k)
        tau = new_tau
    return Intercept(time_s + tau, np.asarray(position_at(time_s + tau), float), False, max_iter)


def predict_position(filt: MotionFilter, time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, position covariance) of a track's filter predicted to ``time_s``; the filter is kept."""
    pos, _, cov = filt.forecast(time_s)
    return pos, cov


def intercept_filter(filt: MotionFilter, pursuer_enu_m: np.ndarray, speed_m_s: float,
                     time_s: float, *, horizon_s: float = 600.0,
                     manoeuvre_horizon_s: float = 5.0) -> Intercept:
    """Intercept of the target a filter tracks, from the filter's own forecast (CV or IMM).

    The forecast is the filter's for ``manoeuvre_horizon_s``, then straight on at the velocity estimated
    now: an acceleration the IMM's CA mode estimates holds for seconds, not minutes (carried over a
    minute, 0.1 m/s² alone puts the target 180 m off, and a circling target's centripetal one kilometres).
    """
    t0 = max(time_s, filt.time_s)
    _, vel, _ = filt.forecast(t0)
    t_h = t0 + manoeuvre_horizon_s
    pos_h = filt.forecast(t_h)[0]

    def position_at(t: float) -> np.ndarray:
        if t <= t_h:
            return filt.forecast(max(t, t0))[0]
        return pos_h + vel * (t - t_h)

    return solve_intercept(pursuer_enu_m, speed_m_s, position_at, vel, time_s, horizon_s=horizon_s)
