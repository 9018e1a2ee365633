"""The pictures' rules that a glance would miss: lines cut at the world's box, palettes that never share a
colour, a legend outside the axes with full names, both panels drawn."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from uavnav import viz
from uavnav.world import load_scenario
from uavnav.world.scenario import resolve_scenario_path


@settings(max_examples=40)
@given(arrays(float, st.tuples(st.integers(1, 30), st.just(3)), elements=st.floats(-50, 150)))
def test_clip_keeps_exactly_the_points_inside_the_box(pts: np.ndarray) -> None:
    lo, hi = np.zeros(3), np.full(3, 100.0)
    out = viz.clip_to_box(pts, lo, hi)
    inside = ((pts >= lo) & (pts <= hi)).all(axis=1)
    np.testing.assert_array_equal(out[inside], pts[inside])
    assert np.isnan(out[~inside]).all()


def test_palettes_share_no_colour_with_each_other_or_the_markers() -> None:
    used = [*viz.PATH_COLOURS, *viz.TRACK_COLOURS, *viz.COLOURS.values()]
    assert len(set(used)) == len(used)


def test_figure_has_a_3d_and_a_top_down_panel_and_an_outside_legend(tmp_path) -> None:
    w = load_scenario(resolve_scenario_path("map5")).build_world()
    far = np.array([[10.0, 10, 10], [60, 60, 20], [400, 60, 20]])  # leaves the 128 m box
    fig = viz.world_figure(w, paths={"flown": far}, tracks={"T2 estimate": far[::-1]},
                           points={"capture": far[1:2]})
    try:
        ax3d, top = fig.axes
        assert ax3d.name == "3d" and top.name == "rectilinear"
        (legend,) = fig.legends
        labels = [t.get_text() for t in legend.get_texts()]
        assert "building (fixed obstacle, FIO)" in labels and "flown" in labels and "capture" in labels
        assert legend.get_window_extent().x0 >= top.get_window_extent().x1  # beside, not over, the map
        drawn = [line for line in top.get_lines() if len(line.get_xdata()) == 3]
        assert len(drawn) == 2 and all(np.isnan(line.get_xdata()).sum() == 1 for line in drawn)  # cut
    finally:
        viz.plt.close(fig)


def test_the_legend_says_appears_in_flight_only_of_cubes_that_do() -> None:
    w = load_scenario(resolve_scenario_path("map5")).build_world()      # some FRO there at t = 0, some later
    for future, name in ((False, viz.NAMES["fro_present"]), (True, viz.NAMES["fro"])):
        fig = viz.world_figure(w, show_future_fro=future)
        try:
            labels = [t.get_text() for t in fig.legends[0].get_texts()]
        finally:
            viz.plt.close(fig)
        assert name in labels and not {viz.NAMES["fro"], viz.NAMES["fro_present"]} - {name} & set(labels)


def test_the_top_down_view_says_how_high_roofs_and_paths_are() -> None:
    w = load_scenario(resolve_scenario_path("map5")).build_world()
    path = np.array([[10.0, 10, 5], [60, 60, 35], [100, 100, 20]])
    fig = viz.world_figure(w, paths={"flown": path})
    try:
        _ax3d, top = fig.axes
        heights = [t.get_text() for t in top.texts if t.get_gid() == "height"]
    finally:
        viz.plt.close(fig)
    roofs = {f"{(c.min_cell[2] + c.size_cells[2]) * w.cell_size_m:.0f} m" for c in w.fio}
    assert roofs <= set(heights)                       # every building's height
    assert "5 m" in heights and "20 m" in heights       # the path's, at its ends


def test_dense_worlds_are_drawn_thinner_so_buildings_show() -> None:
    sparse = load_scenario(resolve_scenario_path("map5")).build_world()
    dense = load_scenario(resolve_scenario_path("map5_density30")).build_world()
    alpha = {(name, kind): a for name, w in (("sparse", sparse), ("dense", dense))
             for kind, _cubes, a in viz._obstacle_layers(w, 0.0, True, True, False)}
    assert alpha["sparse", "fro"] == 0.3                  # a few percent of the cells: as before
    assert alpha["dense", "fill"] <= 0.2 / 4 + 1e-9       # a quarter of the cells: a quarter or less
