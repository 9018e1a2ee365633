"""One call for the planner, the runner and ``uavnav plan``: a smoothed path + origin -> a mission file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.mission.builder import mission_from_path
from uavnav.mission.formats import save_mission
from uavnav.mission.mission import Mission


def path_points_enu_m(path: Any) -> np.ndarray:
    """The (N, 3) ENU metres of ``path``: an array, or a planning.smoothing.SmoothPath, whose thinned
    ``waypoints_enu_m`` (not the dense ``curve_enu_m``) are what a mission flies; ``points_enu_m`` /
    ``pos_enu_m`` are accepted too."""
    for name in ("waypoints_enu_m", "points_enu_m", "pos_enu_m"):
        if hasattr(path, name):
            return np.asarray(getattr(path, name), dtype=float)
    return np.asarray(path, dtype=float)


def write_path_mission(path: Any, origin: GeoOrigin, out_path: str | Path, **builder_options: Any
                       ) -> Mission:
    """Build the mission for ``path`` (see ``mission_from_path`` for ``builder_options``: flavour, end,
    speed_m_s, acceptance_radius_m, ...) and write it; the suffix picks the format (.plan unless
    .waypoints / .txt). Parent directories are created. Returns the Mission written."""
    mission = mission_from_path(path_points_enu_m(path), origin, **builder_options)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_mission(mission, out)
    return mission
