from __future__ import annotations

import json

import numpy as np
import pytest

from uavnav.cli import main
from uavnav.viz import cuboid_faces, save_world_png
from uavnav.world import load_scenario
from uavnav.world.obstacles import CuboidSpec

from .conftest import MISSIONS, SHIPPED

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_show_writes_a_non_empty_png_for_every_shipped_scenario(tmp_path, capsys, path) -> None:
    out = tmp_path / f"{path.stem}.png"
    assert main(["show", str(path), "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 20_000
    assert str(out) in capsys.readouterr().out


def test_show_json_summary_by_shipped_name(capsys) -> None:
    assert main(["show", "map5", "--json", "--time", "30"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["name"] == "map5" and info["size_cells"] == [64, 64, 64] and info["time_s"] == 30.0
    assert info["obstacles"]["fio"] == 6 and info["obstacles"]["dynamic"] == 8
    assert 0 < info["obstacles"]["fro_fraction"] <= 0.08
    assert [t["kind"] for t in info["targets"]] == ["static", "moving", "time_varying"]
    assert info["pyramid_levels"][0] == [64, 64, 64] and info["pyramid_levels"][1] == [32, 32, 32]


def test_cuboid_faces_span_the_cells_in_metres() -> None:
    f = cuboid_faces([CuboidSpec((2, 3, 0), (4, 1, 2))], 2.0)
    assert f.shape == (6, 4, 3)
    np.testing.assert_allclose(f.reshape(-1, 3).min(0), [3.0, 5.0, -1.0])
    np.testing.assert_allclose(f.reshape(-1, 3).max(0), [11.0, 7.0, 3.0])


def test_save_world_png_draws_paths_and_tracks_over_the_world(tmp_path) -> None:
    w = load_scenario(MISSIONS / "search_and_capture.toml").build_world()
    track = np.array([w.target("moving-1").position_enu_m(t) for t in range(0, 120, 4)])
    plain = save_world_png(w, tmp_path / "plain.png")
    drawn = save_world_png(w, tmp_path / "drawn.png", paths={"plan": np.array([w.start_enu_m, track[0]])},
                           tracks=[track], title="with paths")
    assert plain.read_bytes() != drawn.read_bytes() and drawn.stat().st_size > 20_000
