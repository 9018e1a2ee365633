"""Several UAVs in a scenario: ``[[uav]]`` tables, ``[fleet]`` with a count and a start area, and the
one-``[uav]`` form unchanged."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from uavnav.errors import ConfigError
from uavnav.world import load_scenario, parse_scenario

BASE = """
name = "t"
[grid]
size_cells = [20, 20, 10]
cell_size_m = 2.0
origin = { lat_deg = 47.0, lon_deg = 8.0 }
[[obstacles.fio]]
min_cell = [10, 10, 0]
size_cells = [2, 2, 5]
[[targets]]
id = "a"
kind = "static"
cell = [15, 15, 1]
"""

ONE = BASE + """
[uav]
start_cell = [1, 1, 1]
speed_m_s = 6.0
"""

LIST = BASE + """
[fleet]
min_separation_m = 4.0
[[uav]]
start_cell = [1, 1, 1]
flavour = "ardupilot"
[[uav]]
start_cell = [4, 1, 1]
flavour = "px4"
speed_m_s = 5.0
"""

AREA = BASE + """
[uav]
sensor_radius_m = 20.0
flavour = "px4"
[fleet]
count = 4
start_area_cells = [[0, 0, 1], [9, 9, 1]]
min_separation_m = 6.0
"""


def parse(text: str):
    return parse_scenario(tomllib.loads(text), source="f.toml")


def test_one_uav_is_a_fleet_of_one_as_before() -> None:
    import dataclasses

    s = parse(ONE)
    assert s.uavs == (s.uav,)
    moved = dataclasses.replace(s, uav=dataclasses.replace(s.uav, start_cell=(2, 2, 1)))
    assert moved.uavs == (moved.uav,)           # code that replaces the one uav keeps working
    moved.build_world()
    assert s.uav.start_cell == (1, 1, 1) and s.uav.speed_m_s == 6.0 and s.uav.flavour is None
    assert s.fleet.min_separation_m == 5.0


def test_uav_tables_give_each_vehicle_its_start_and_flavour() -> None:
    s = parse(LIST)
    assert [u.start_cell for u in s.uavs] == [(1, 1, 1), (4, 1, 1)]
    assert [u.flavour for u in s.uavs] == ["ardupilot", "px4"]
    assert [u.speed_m_s for u in s.uavs] == [8.0, 5.0]
    assert s.uav == s.uavs[0] and s.fleet.min_separation_m == 4.0


def test_a_start_area_places_count_vehicles_apart_on_free_cells() -> None:
    s = parse(AREA)
    assert len(s.uavs) == 4
    assert all(u.sensor_radius_m == 20.0 and u.flavour == "px4" for u in s.uavs)
    pts = s.grid.cell_to_enu(np.array([u.start_cell for u in s.uavs]))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert d[np.triu_indices(4, 1)].min() >= 6.0
    assert all(0 <= u.start_cell[0] <= 9 and 0 <= u.start_cell[1] <= 9 for u in s.uavs)
    assert parse(AREA).uavs == s.uavs                       # the same file, the same starts


def test_the_shipped_fleet_scenario_and_map5() -> None:
    s = load_scenario("search_and_capture_fleet")
    assert len(s.uavs) == 4
    kinds = [t.kind for t in s.targets]
    assert len(kinds) >= 8 and {"static", "moving", "time_varying"} <= set(kinds)
    # some targets roam (nearly) the whole height
    top = s.grid.size_cells[2] - 1
    assert any((t.kind == "moving" and t.altitude_band_cells is None) or
               (t.altitude_band_cells and t.altitude_band_cells[1] - t.altitude_band_cells[0] >= 0.8 * top)
               for t in s.targets)
    assert len(load_scenario("map5").uavs) == 1


@pytest.mark.parametrize(("text", "field", "expected"), [
    (LIST.replace("[4, 1, 1]", "[2, 1, 1]"), "uav[1].start_cell", "apart"),
    (LIST.replace('"px4"', '"inav"'), "uav[1].flavour", "ardupilot, px4"),
    (LIST.replace("speed_m_s = 5.0", "speed_m_s = -5.0"), "uav[1].speed_m_s", "(0, 100]"),
    (LIST.replace("speed_m_s = 5.0", "sped = 5.0"), "uav[1].sped", "one of"),
    (LIST.replace("[4, 1, 1]", "[40, 1, 1]"), "uav[1].start_cell", "inside the grid"),
    (LIST.replace("[4, 1, 1]", "[10, 10, 1]"), "uav[1].start_cell", "a free cell"),
    (LIST.replace("min_separation_m = 4.0", "count = 3"), "fleet.count", "the number of [[uav]]"),
    (LIST.replace("min_separation_m = 4.0", "min_separation_m = -1"), "fleet.min_separation_m", "[0, 1000]"),
    (AREA.replace("count = 4", "count = 40"), "fleet.start_area_cells", "a larger area"),
    (AREA.replace("count = 4", "count = 0"), "fleet.count", "[1, 64]"),
    (AREA.replace("[9, 9, 1]]", "[9, 9]]"), "fleet.start_area_cells[1]", "3 integers"),
    (AREA.replace("[[0, 0, 1], [9, 9, 1]]", "[[9, 0, 1], [0, 9, 1]]"), "fleet.start_area_cells", "lowest <="),
    (AREA.replace("count = 4\n", ""), "fleet.count", "how many"),
    (AREA.replace('flavour = "px4"', "start_cell = [1, 1, 1]"), "uav.start_cell", "no start cell"),
    (ONE.replace("speed_m_s = 6.0", "speed_m_s = 6.0\n[fleet]\nmin_sep = 3"), "fleet.min_sep", "one of"),
    ("uav = []\n" + BASE, "uav", "at least one"),
    ('uav = "x"\n' + BASE, "uav", "a table"),
])
def test_bad_fleet_input_names_the_field(text: str, field: str, expected: str) -> None:
    with pytest.raises(ConfigError) as e:
        parse(text)
    msg = str(e.value)
    assert f"f.toml: {field}:" in msg and expected in msg, msg


def test_targets_must_be_slower_than_every_vehicle() -> None:
    text = LIST.replace('cell = [15, 15, 1]', 'cell = [15, 15, 1]\n') + """
[[targets]]
id = "m"
kind = "moving"
cell = [5, 15, 2]
motion = "random_walk"
speed_m_s = 5.5
"""
    with pytest.raises(ConfigError, match=r"targets\[1\].speed_m_s.*below the UAV's 5.0"):
        parse(text)


def test_show_json_lists_every_vehicle(capsys) -> None:
    import json

    from uavnav.cli import main

    assert main(["show", "search_and_capture_fleet", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [v["flavour"] for v in info["vehicles"]] == ["ardupilot", "ardupilot", "px4", "px4"]
    assert info["min_separation_m"] == 5.0 and info["uav"]["start_cell"] == [4, 4, 1]


def test_the_cli_refuses_bad_fleet_input_with_one_line_and_exit_2(tmp_path, capsys) -> None:
    from uavnav.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(LIST.replace("[4, 1, 1]", "[2, 1, 1]"), encoding="utf-8")
    assert main(["show", str(path), "--json"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "uav[1].start_cell" in err and str(path) in err
    assert len(err.strip().splitlines()) == 1
