"""``uavnav plan``: writes the plan JSON and the picture; bad input exits 2 with one line."""

from __future__ import annotations

import json

import numpy as np

from uavnav.cli import main
from uavnav.planning.traversal import path_is_free
from uavnav.world.scenario import load_scenario, resolve_scenario_path


def test_plan_writes_json_and_png(tmp_path) -> None:
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    assert main(["plan", "map2", "--algo", "hgso", "--seed", "1", "--out", str(out), "--png", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert doc["reached"] and doc["algorithm"] == "hgso"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    world = load_scenario(resolve_scenario_path("map2")).build_world(1)
    assert path_is_free(world.occupancy, np.array(doc["path_cells"]))
    wps = np.array(doc["smooth"]["waypoints_enu_m"])
    np.testing.assert_allclose(wps[0], np.array(doc["start_cell"]) * doc["cell_size_m"])
    np.testing.assert_allclose(wps[-1], np.array(doc["goal_cell"]) * doc["cell_size_m"])


def test_plan_bad_input_exits_2(capsys) -> None:
    assert main(["plan", "map1", "--param", "popsize"]) == 2
    assert "--param" in capsys.readouterr().err
    assert main(["plan", "map1", "--param", "nonsense=3"]) == 2
    assert "nonsense" in capsys.readouterr().err
