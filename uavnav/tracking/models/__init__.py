"""Motion models and the filterpy filters built on them."""

from uavnav.tracking.models.filters import (
    ConstantAcceleration,
    ConstantVelocity,
    CVFilterFactory,
    FilterFactory,
    IMMFilterFactory,
    IMMMotionFilter,
    KalmanMotionFilter,
    MotionFilter,
    MotionModel,
    Stationary,
)

__all__ = [
    "CVFilterFactory",
    "ConstantAcceleration",
    "ConstantVelocity",
    "FilterFactory",
    "IMMFilterFactory",
    "IMMMotionFilter",
    "KalmanMotionFilter",
    "MotionFilter",
    "MotionModel",
    "Stationary",
]
