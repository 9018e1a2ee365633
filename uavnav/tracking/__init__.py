"""Multi-target tracking on filterpy: filters, gating, GNN association, M-of-N initiation, deletion with
re-acquisition, prediction and intercepts, and OSPA/RMSE metrics. See tracker.py for how they compose."""

from uavnav.tracking.association import GlobalNearestNeighbour
from uavnav.tracking.deletion import MissAndCovarianceDeleter
from uavnav.tracking.gating import ChiSquareGate
from uavnav.tracking.initiation import MofNInitiator
from uavnav.tracking.metrics import TrackingScore, ospa, rmse
from uavnav.tracking.models.filters import CVFilterFactory, IMMFilterFactory
from uavnav.tracking.prediction import (
    Intercept,
    intercept_filter,
    predict_position,
    solve_intercept,
    solve_intercept_cv,
)
from uavnav.tracking.tracker import Tracker
from uavnav.tracking.types import Detection, SensorScan, TrackSnapshot, TrackStatus

__all__ = [
    "CVFilterFactory",
    "ChiSquareGate",
    "Detection",
    "GlobalNearestNeighbour",
    "IMMFilterFactory",
    "Intercept",
    "MissAndCovarianceDeleter",
    "MofNInitiator",
    "SensorScan",
    "TrackSnapshot",
    "TrackStatus",
    "Tracker",
    "TrackingScore",
    "intercept_filter",
    "ospa",
    "predict_position",
    "rmse",
    "solve_intercept",
    "solve_intercept_cv",
]
