"""The planner/runner entry point: path + origin -> a file that reads back as the same mission."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as C

from uavnav.errors import MissionError
from uavnav.mission import load_mission, mission_from_path
from uavnav.mission.compare import compare_missions
from uavnav.mission.export import write_path_mission
from uavnav.planning.smoothing import smooth_path

from .conftest import ORIGIN


@dataclass(frozen=True)
class _SmoothPathLike:
    points_enu_m: np.ndarray


@pytest.mark.parametrize(("name", "flavour"), [("out/m.plan", "px4"), ("deep/er/m.plan", "ardupilot"),
                                               ("m.waypoints", "ardupilot")])
def test_written_file_reads_back_as_the_built_mission(tmp_path, path_enu_m, name, flavour):
    written = write_path_mission(_SmoothPathLike(path_enu_m), ORIGIN, tmp_path / name, flavour=flavour,
                                 end="land", speed_m_s=3.0)
    assert written == mission_from_path(path_enu_m, ORIGIN, flavour=flavour, end="land", speed_m_s=3.0)
    back = load_mission(tmp_path / name, flavour=flavour)
    assert compare_missions(written, back, flavour) == []
    assert compare_missions(written.items, back.items, "px4") == []  # even without ArduPilot leniency


def test_a_real_smooth_path_flies_its_thinned_waypoints(tmp_path):
    occ = np.zeros((12, 12, 8), dtype=bool)
    occ[4:7, 3:9, 0:6] = True  # a wall to go around
    cells = np.array([[1.0, 6.0, 3.0], [5.0, 10.0, 3.0], [10.0, 6.0, 4.0]])
    sp = smooth_path(occ, cells, cell_size_m=5.0)
    m = write_path_mission(sp, ORIGIN, tmp_path / "s.plan", end="rtl")
    positioned = [it for it in m.items if it.command in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_WAYPOINT)]
    assert len(positioned) == len(sp.waypoints_enu_m) < len(sp.curve_enu_m)
    lla = np.array([[it.lat_deg, it.lon_deg, it.z + ORIGIN.alt_m] for it in positioned])
    assert np.abs(ORIGIN.to_enu(lla) - sp.waypoints_enu_m).max() < 0.012
    assert compare_missions(m, load_mission(tmp_path / "s.plan"), "px4") == []


def test_plain_arrays_work_and_bad_paths_are_refused(tmp_path, path_enu_m):
    assert write_path_mission(path_enu_m.tolist(), ORIGIN, tmp_path / "a.plan").items
    with pytest.raises(MissionError, match="shape"):
        write_path_mission(_SmoothPathLike(path_enu_m[:, :2]), ORIGIN, tmp_path / "b.plan")
    assert not (tmp_path / "b.plan").exists()
