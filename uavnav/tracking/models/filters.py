"""Per-track filters on filterpy: a constant-velocity Kalman filter and an IMM of CV with a manoeuvre model.

State layout is ordered by derivative, ENU axes inside each block: ``[p_e, p_n, p_u, v_e, v_n, v_u]`` for
CV, plus ``[a_e, a_n, a_u]`` when the state carries acceleration. Measurements are positions, z = H x + w,
w ~ N(0, σ² I₃).

Constant velocity (Bar-Shalom, Li & Kirubarajan 2001, §6.3.3, piecewise-constant white acceleration):

    F = [[I, dt·I], [0, I]],   Q = q · [[dt⁴/4·I, dt³/2·I], [dt³/2·I, dt²·I]]

Constant acceleration (ibid. §6.3.3, piecewise-constant Wiener acceleration):

    F = [[I, dt·I, dt²/2·I], [0, I, dt·I], [0, 0, I]],
    Q = q · [[dt⁴/4, dt³/2, dt²/2], [dt³/2, dt², dt], [dt²/2, dt, 1]] ⊗ I

Stationary (a position random walk; velocity and acceleration forced to zero each step):

    F = diag(I, 0, 0),   Q = diag(q_s·dt·I, ε·I, ε·I)

The IMM (Blom & Bar-Shalom 1988; filterpy.kalman.IMMEstimator) mixes a quiet CV model — embedded in the
9-state so all models share one state space, its acceleration forced to zero each step — with the CA
model that absorbs turns and speed changes and a stationary model. Q is built with
filterpy.common.Q_discrete_white_noise. Why the stationary mode: a filter that estimates velocity pays for
it in position, the variance of a straight-line fit's end point over n scans being ≈ 4σ²/n per axis
against σ²/n for a fixed point; in the search-and-capture loop a track gets only ~10–15 updates before
the capture, so without it a static target's 3D RMSE cannot get below ≈ √(12/n)·σ ≈ 0.9σ.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import IMMEstimator, KalmanFilter

from uavnav.errors import TrackingError
from uavnav.tracking.types import Detection

_I3 = np.eye(3)


class MotionModel(Protocol):
    """A linear-Gaussian motion model: ``matrices(dt) -> (F, Q)`` for a state of size ``dim_x``."""

    @property
    def dim_x(self) -> int: ...

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class ConstantVelocity:
    """Nearly-constant velocity; ``accel_var_m2_s4`` is q, the variance of the white acceleration.

    ``with_acceleration`` embeds the model in the 9-state [p, v, a] (acceleration reset to 0 each step) so
    that it can be mixed with :class:`ConstantAcceleration` in an IMM.
    """

    accel_var_m2_s4: float = 0.01
    with_acceleration: bool = False

    @property
    def dim_x(self) -> int:
        return 9 if self.with_acceleration else 6

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        q6 = Q_discrete_white_noise(dim=2, dt=dt_s, var=self.accel_var_m2_s4, block_size=3,
                                    order_by_dim=False)
        f6 = np.block([[_I3, dt_s * _I3], [np.zeros((3, 3)), _I3]])
        if not self.with_acceleration:
            return f6, q6
        f = np.zeros((9, 9))
        f[:6, :6] = f6
        q = np.zeros((9, 9))
        q[:6, :6] = q6
        q[6:, 6:] = 1e-6 * _I3  # keeps P positive definite; the acceleration itself is reset to 0 by F
        return f, q


@dataclass(frozen=True)
class Stationary:
    """A target that stays put, in the 9-state [p, v, a]; ``pos_var_m2_s`` is the position random walk's
    diffusion (m²/s), kept tiny so the mode can average the noise down like σ/√n."""

    pos_var_m2_s: float = 1e-4

    @property
    def dim_x(self) -> int:
        return 9

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        f = np.zeros((9, 9))
        f[:3, :3] = _I3
        q = np.zeros((9, 9))
        q[:3, :3] = self.pos_var_m2_s * dt_s * _I3
        q[3:, 3:] = 1e-6 * np.eye(6)  # keeps P positive definite; v and a are reset to 0 by F
        return f, q


@dataclass(frozen=True)
class ConstantAcceleration:
    """Nearly-constant acceleration; ``jerk_var`` is the variance of the acceleration increments."""

    jerk_var: float = 1.0

    @property
    def dim_x(self) -> int:
        return 9

    def matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        f = np.block([[_I3, dt_s * _I3, 0.5 * dt_s**2 * _I3],
                      [np.zeros((3, 3)), _I3, dt_s * _I3],
                      [np.zeros((3, 3)), np.zeros((3, 3)), _I3]])
        q = Q_discrete_white_noise(dim=3, dt=dt_s, var=self.jerk_var, block_size=3, order_by_dim=False)
        return f, q


class MotionFilter(Protocol):
    """One track's filter: predict to a time, update with a position, forecast without changing itself."""

    time_s: float

    def predict(self, time_s: float) -> None: ...

    def update(self, pos_enu_m: np.ndarray) -> None: ...

    def innovation_model(self) -> tuple[np.ndarray, np.ndarray]:
        """(predicted measurement (3,), innovation covariance S (3, 3)) at the current time."""
        ...

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position (3,), velocity (3,), position covariance (3, 3))."""
        ...

    def forecast(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The estimate predicted to ``time_s`` (≥ the filter's time); the filter is not changed."""
        ...


class FilterFactory(Protocol):
    """Starts a filter from a track's first detection."""

    def __call__(self, detection: Detection) -> MotionFilter: ...


def _new_kf(model: MotionModel, detection: Detection, sigma_m: float, vel_std_m_s: float,
            acc_std_m_s2: float) -> KalmanFilter:
    n = model.dim_x
    kf = KalmanFilter(dim_x=n, dim_z=3)
    kf.x = np.zeros(n)
    kf.x[:3] = detection.pos_enu_m
    kf.H = np.zeros((3, n))
    kf.H[:, :3] = _I3
    kf.R = sigma_m**2 * _I3
    var = np.concatenate([np.full(3, sigma_m**2), np.full(3, vel_std_m_s**2),
                          np.full(n - 6, acc_std_m_s2**2)])
    kf.P = np.diag(var)
    return kf


def _check_time(current: float, time_s: float) -> float:
    dt = time_s - current
    if not np.isfinite(dt) or dt < -1e-9:
        raise TrackingError(f"cannot predict backwards in time: filter at {current:.3f} s, "
                            f"asked {time_s!r} s")
    return max(dt, 0.0)


class KalmanMotionFilter:
    """A filterpy :class:`KalmanFilter` driven by one :class:`MotionModel` with a variable time step."""

    def __init__(self, model: MotionModel, detection: Detection, sigma_m: float,
                 vel_std_m_s: float = 5.0, acc_std_m_s2: float = 2.0) -> None:
        self.model = model
        self.kf = _new_kf(model, detection, sigma_m, vel_std_m_s, acc_std_m_s2)
        self.time_s = float(detection.time_s)

    def predict(self, time_s: float) -> None:
        dt = _check_time(self.time_s, time_s)
        if dt > 0.0:
            f, q = self.model.matrices(dt)
            self.kf.predict(F=f, Q=q)
        self.time_s = float(time_s)

    def update(self, pos_enu_m: np.ndarray) -> None:
        self.kf.update(np.asarray(pos_enu_m, dtype=float))

    def innovation_model(self) -> tuple[np.ndarray, np.ndarray]:
        h, p = self.kf.H, self.kf.P
        return h @ self.kf.x, h @ p @ h.T + self.kf.R

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, p = self.kf.x, self.kf.P
        return x[:3].copy(), x[3:6].copy(), p[:3, :3].copy()

    def forecast(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = _check_time(self.time_s, time_s)
        f, q = self.model.matrices(dt)
        x = f @ self.kf.x
        p = f @ self.kf.P @ f.T + q
        return x[:3], x[3:6], p[:3, :3]


class IMMMotionFilter:
    """filterpy's :class:`IMMEstimator` over one Kalman filter per model (all of the same state size)."""

    def __init__(self, models: tuple[MotionModel, ...], mode_probs: np.ndarray, transition: np.ndarray,
                 detection: Detection, sigma_m: float, vel_std_m_s: float = 5.0,
                 acc_std_m_s2: float = 2.0) -> None:
        if len({m.dim_x for m in models}) != 1:
            raise TrackingError("IMM models must share one state size (embed CV in the 9-state)")
        self.models = models
        filters = [_new_kf(m, detection, sigma_m, vel_std_m_s, acc_std_m_s2) for m in models]
        self.imm = IMMEstimator(filters, np.asarray(mode_probs, dtype=float), np.asarray(transition, float))
        self.time_s = float(detection.time_s)

    def predict(self, time_s: float) -> None:
        dt = _check_time(self.time_s, time_s)
        if dt > 0.0:
            for model, kf in zip(self.models, self.imm.filters, strict=True):
                kf.F, kf.Q = model.matrices(dt)
            self.imm.predict()
        self.time_s = float(time_s)

    def update(self, pos_enu_m: np.ndarray) -> None:
        self.imm.update(np.asarray(pos_enu_m, dtype=float))

    @property
    def mode_probabilities(self) -> np.ndarray:
        """Current probability of each model, in the order given."""
        return self.imm.mu.copy()

    def innovation_model(self) -> tuple[np.ndarray, np.ndarray]:
        kf0 = self.imm.filters[0]
        h = kf0.H
        return h @ self.imm.x, h @ self.imm.P @ h.T + kf0.R

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, p = self.imm.x, self.imm.P
        return x[:3].copy(), x[3:6].copy(), p[:3, :3].copy()

    def forecast(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # A twin that shares the arrays filterpy's predict only reads and replaces (each filter's x, P,
        # F, Q; the IMM's mixing weights): the same arithmetic as on a deep copy, at a fraction of its
        # cost (the pursuit forecasts several times a step). The IMM's x and P are filled in place.
        twin = copy.copy(self)
        twin.imm = imm = copy.copy(self.imm)
        imm.filters = [copy.copy(kf) for kf in self.imm.filters]
        imm.x, imm.P = self.imm.x.copy(), self.imm.P.copy()
        twin.predict(time_s)
        return twin.estimate()


@dataclass(frozen=True)
class CVFilterFactory:
    """Constant-velocity Kalman filters; ``sigma_m`` is the sensor's per-axis position noise."""

    sigma_m: float
    accel_var_m2_s4: float = 0.01
    vel_std_m_s: float = 5.0

    def __call__(self, detection: Detection) -> KalmanMotionFilter:
        return KalmanMotionFilter(ConstantVelocity(self.accel_var_m2_s4), detection, self.sigma_m,
                                  self.vel_std_m_s)


@dataclass(frozen=True)
class IMMFilterFactory:
    """IMM of a quiet CV model, a CA manoeuvre model and a stationary model (the tracker's default).

    Modes in this order: CV, CA, stationary. Between CV and CA the per-step Markov switching
    probabilities are a = ``cv_to_ca_prob`` (a manoeuvre starts) and b = ``ca_to_cv_prob`` (it ends);
    every mode enters or leaves the stationary mode with probability s = ``stationary_switch_prob``:

        [[1 − a − s, a, s], [b, 1 − b − s, s], [s, s, 1 − 2s]]

    Small switching probabilities are what let the quiet CV mode average the noise down on a straight leg;
    measured at 2 Hz, σ = 2 m, mean of 5 seeds, two modes: a = b = 0.005 gives 3D RMSE ≈ 0.44 σ on a CV
    target and ≈ 1.1 σ in a 0.3 m/s² turn; a = b = 0.02 gives 0.56 σ and 1.04 σ; a = 0.005, b = 0.05
    gives 0.52 σ. The stationary mode serves the static targets of the search-and-capture mission (they do
    not move at all; the moving ones walk at 1.5 m/s, far from stationary for the likelihoods): at 2 Hz,
    σ = 1 m, 300 runs, hits 10–15, it takes a static target's 3D RMSE from 0.93 σ to 0.52 σ and costs a
    1.5 m/s CV target 0.93 σ → 0.96 σ. Its prior weight is 0.2, not more: at 0.4 a 2.2 m/s target seen
    with p_D = 0.6 split into two tracks in 1 of 6 seeds. ``initial_stationary_prob`` = 0 gives the
    two-mode IMM.
    ``initial_cv_prob`` splits the rest of the prior between CV and CA.
    """

    sigma_m: float
    cv_accel_var_m2_s4: float = 1e-4
    ca_jerk_var: float = 0.05
    cv_to_ca_prob: float = 0.005
    ca_to_cv_prob: float = 0.005
    initial_cv_prob: float = 0.8
    vel_std_m_s: float = 5.0
    acc_std_m_s2: float = 1.0
    initial_stationary_prob: float = 0.2
    stationary_switch_prob: float = 0.005
    stationary_pos_var_m2_s: float = 1e-4

    def __call__(self, detection: Detection) -> IMMMotionFilter:
        a, b = self.cv_to_ca_prob, self.ca_to_cv_prob
        ps = self.initial_stationary_prob
        models: tuple[MotionModel, ...] = (ConstantVelocity(self.cv_accel_var_m2_s4, with_acceleration=True),
                                           ConstantAcceleration(self.ca_jerk_var))
        mu = np.array([self.initial_cv_prob, 1.0 - self.initial_cv_prob])
        trans = np.array([[1.0 - a, a], [b, 1.0 - b]])
        if ps > 0.0:
            s = self.stationary_switch_prob
            models = (*models, Stationary(self.stationary_pos_var_m2_s))
            mu = np.r_[(1.0 - ps) * mu, ps]
            trans = np.array([[1.0 - a - s, a, s], [b, 1.0 - b - s, s], [s, s, 1.0 - 2.0 * s]])
        return IMMMotionFilter(models, mu, trans, detection, self.sigma_m, self.vel_std_m_s,
                               self.acc_std_m_s2)
