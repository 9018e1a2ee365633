"""The planner/runner entry point: path + origin -> a file that reads back as the same mission."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from uavnav.errors import MissionError
from uavnav.mission import load_mission, mission_from_path
from uavnav.mission.compare import compare_missions
from uavnav.mission.export import write_path_mission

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


def test_plain_arrays_work_and_bad_paths_are_refused(tmp_path, path_enu_m):
    assert write_path_mission(path_enu_m.tolist(), ORIGIN, tmp_path / "a.plan").items
    with pytest.raises(MissionError, match="shape"):
        write_path_mission(_SmoothPathLike(path_enu_m[:, :2]), ORIGIN, tmp_path / "b.plan")
    assert not (tmp_path / "b.plan").exists()
