"""Synthetic truth and sensors for the tracker tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavnav.tracking import Detection

Truth = Callable[[float], np.ndarray | None]   # position at t, or None when the target is absent


def cv_truth(p0: tuple[float, float, float], v: tuple[float, float, float]) -> Truth:
    p, vel = np.asarray(p0, float), np.asarray(v, float)
    return lambda t: p + vel * t


def turning_truth(radius_m: float = 30.0, speed_m_s: float = 3.0, straight_s: float = 40.0) -> Truth:
    """Straight north at ``speed_m_s`` until ``straight_s``, then a steady left turn (a = v²/r)."""
    w = speed_m_s / radius_m

    def pos(t: float) -> np.ndarray:
        if t <= straight_s:
            return np.array([radius_m, speed_m_s * (t - straight_s), 20.0])
        a = w * (t - straight_s)
        return np.array([radius_m * np.cos(a), radius_m * np.sin(a), 20.0])

    return pos


def scans(truths: dict[str, Truth], *, sigma_m: float, dt_s: float, n: int, seed: int,
          p_detect: float = 1.0, clutter_rate: float = 0.0,
          clutter_box_m: tuple[float, float] = (-100.0, 100.0)):
    """Yield (t, detections, true positions present) for n scans."""
    rng = np.random.default_rng(seed)
    lo, hi = clutter_box_m
    for k in range(n):
        t = k * dt_s
        present = {tid: f(t) for tid, f in truths.items() if f(t) is not None}
        dets = [Detection(t, pos + rng.normal(0.0, sigma_m, 3), tid) for tid, pos in present.items()
                if rng.random() < p_detect]
        for _ in range(rng.poisson(clutter_rate)):
            dets.append(Detection(t, rng.uniform(lo, hi, 3), None))
        rng.shuffle(dets)
        yield t, dets, present
