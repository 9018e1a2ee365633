"""Every class of bad scenario input is refused with a ConfigError naming file, field and expectation,
and the CLI turns it into exit code 2 and one line on stderr, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from uavnav.cli import main
from uavnav.errors import ConfigError, WorldError
from uavnav.world import load_scenario

from .conftest import MISSIONS, ROOT

BASE = (MISSIONS / "map2.toml").read_text()


def _write(tmp_path, text: str, name: str = "bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


CASES = {
    # class: (edited text, field named, words of the expectation)
    "wrong_type": (_edit("speed_m_s = 8.0", 'speed_m_s = "fast"'), "uav.speed_m_s", "a number"),
    "unknown_key": (_edit("speed_m_s = 8.0", "speed_m_s = 8.0\nsped_m_s = 3.0"), "uav.sped_m_s", "one of"),
    "out_of_range": (_edit("p_detect = 0.95", "p_detect = 1.5"), "uav.p_detect", "in (0, 1]"),
    "nan": (_edit("cell_size_m = 2.0", "cell_size_m = nan"), "grid.cell_size_m", "a number"),
    "start_outside_grid": (_edit("start_cell = [4, 4, 6]", "start_cell = [4, 64, 6]"), "uav.start_cell",
                           "inside the grid"),
    "start_in_obstacle": (_edit("start_cell = [4, 4, 6]", "start_cell = [15, 11, 3]"), "uav.start_cell",
                          "a free cell"),
    "target_outside_grid": (_edit("cell = [58, 58, 20]", "cell = [58, 58, -1]"), "targets[0].cell",
                            "inside the grid"),
    "target_in_obstacle": (_edit("cell = [58, 58, 20]", "cell = [31, 27, 10]"), "targets[0].cell",
                           "a free cell"),
    "impossible_density": (BASE + "\n[obstacles.density]\noccupied_fraction = 0.95\n",
                           "obstacles.density.occupied_fraction", "in [0, 0.6]"),
    "density_below_fixed_obstacles": (BASE + "\n[obstacles.density]\noccupied_fraction = 0.05\n",
                                      "obstacles.density.occupied_fraction", "(FIO)"),
    "target_faster_than_uav": (_edit("speed_m_s = 1.0", "speed_m_s = 9.0"), "targets[1].speed_m_s",
                               "slower than the UAV"),
    "band_without_start": (_edit("speed_m_s = 1.0", "speed_m_s = 1.0\naltitude_band_cells = [0, 8]"),
                           "targets[1].altitude_band_cells", "lowest <= cell z <= highest"),
    "band_above_grid": (_edit("speed_m_s = 1.0", "speed_m_s = 1.0\naltitude_band_cells = [10, 64]"),
                        "targets[1].altitude_band_cells", "in [0, 63]"),
    "missing_field": (_edit("cell_size_m = 2.0\n", ""), "grid.cell_size_m", "a number"),
    "not_toml": (BASE + "\n[grid\n", "<syntax>", "TOML"),
    "cell_too_small_for_the_sensor": (_edit("cell_size_m = 2.0", "cell_size_m = 1e-300"),
                                      "uav.sensor_radius_m", "at most 256 cells"),
    "grid_too_big": (_edit("size_cells = [64, 64, 64]", "size_cells = [1024, 1024, 512]"), "grid.size_cells",
                     "at most"),
    "float_for_integer": (_edit("count = 8", "count = 8.5") if "count = 8" in BASE else
                          _edit("seed = 2", "seed = 2.5"), "seed", "an integer"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario_is_refused_naming_file_field_and_expectation(tmp_path, case) -> None:
    text, field, expected = CASES[case]
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    err = info.value
    assert err.source == str(path)
    assert err.field == field
    assert expected in (err.expected or "")
    assert str(path) in str(err) and field in str(err)
    assert err.exit_code == 2


@pytest.mark.parametrize("case", ["wrong_type", "impossible_density", "start_in_obstacle"])
def test_cli_exits_2_with_one_line_and_no_traceback(tmp_path, capsys, case) -> None:
    path = _write(tmp_path, CASES[case][0])
    assert main(["show", str(path), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and CASES[case][1] in err and str(path) in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


def test_cli_bad_input_in_a_real_process(tmp_path) -> None:
    path = _write(tmp_path, CASES["nan"][0])
    r = subprocess.run([sys.executable, "-m", "uavnav", "show", str(path)], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "grid.cell_size_m" in r.stderr and "finite" in r.stderr


def test_missing_file_is_bad_input(tmp_path, capsys) -> None:
    assert main(["show", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_density_the_keep_out_cannot_leave_is_a_world_error_exit_2(tmp_path, capsys) -> None:
    text = BASE.replace("size_cells = [64, 64, 64]", "size_cells = [5, 5, 5]")
    text = text.split("# FIO")[0].split("# Three targets")[0]
    text = text.replace("start_cell = [4, 4, 6]", "start_cell = [1, 1, 1]")
    text += "\n[obstacles.density]\noccupied_fraction = 0.55\n"
    path = _write(tmp_path, text)
    with pytest.raises(WorldError, match="impossible"):
        load_scenario(path).build_world()
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert "obstacles.density.occupied_fraction" in err and str(path) in err and "Traceback" not in err


def test_negative_seed_is_bad_input(capsys) -> None:
    s = load_scenario(MISSIONS / "map1.toml")
    with pytest.raises(ConfigError, match="seed"):
        s.build_world(-1)
    assert main(["show", "map1", "--seed", "-1"]) == 2
    assert main(["show", "map1", "--time", "1e9"]) == 2
    err = capsys.readouterr().err
    assert "--seed" in err and "--time" in err and "Traceback" not in err
