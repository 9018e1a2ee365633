"""3D pictures of a world (matplotlib, Agg backend: no display needed).

Colours follow the paper's figures: green UAV, red static target, yellow moving target, blue
time-varying target, black dynamic obstacles, grey cuboids (FIO) and small grey cubes (FRO). Axes are
ENU metres from the scenario origin.

Reusable by the other parts of the stack: :func:`draw_world` onto any 3D axes, then :func:`draw_paths`
for planned paths, flown tracks or target tracks; or :func:`save_world_png` for the whole figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")   # before pyplot: never needs a display

import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

if TYPE_CHECKING:
    from uavnav.world.obstacles import CuboidSpec
    from uavnav.world.sensing import KnownMap
    from uavnav.world.state import World

COLOURS = {
    "uav": "limegreen",
    "static": "red",
    "moving": "gold",
    "time_varying": "blue",
    "dynamic": "black",
    "fio": "grey",
    "fill": "darkgrey",
    "fro": "dimgrey",
}
PATH_COLOURS = ("tab:purple", "tab:cyan", "tab:orange", "tab:pink", "tab:brown", "tab:olive")

# The 6 faces of a unit cube as corner indices into _CORNERS.
_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
                    dtype=float)
_FACES = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]])

PathsArg = Mapping[str, np.ndarray] | Sequence[np.ndarray] | None


def cuboid_faces(cuboids: Sequence[CuboidSpec], cell_size_m: float) -> np.ndarray:
    """(6 N, 4, 3) face polygons in ENU metres of cell blocks (a cell spans its centre ± half a cell)."""
    if not cuboids:
        return np.zeros((0, 4, 3))
    lo = (np.array([c.min_cell for c in cuboids], float) - 0.5) * cell_size_m
    size = np.array([c.size_cells for c in cuboids], float) * cell_size_m
    corners = lo[:, None, :] + _CORNERS[None, :, :] * size[:, None, :]      # (N, 8, 3)
    return corners[:, _FACES, :].reshape(-1, 4, 3)


def _add_cuboids(ax: Any, cuboids: Sequence[CuboidSpec], cell_size_m: float, colour: str, alpha: float,
                 edge: str | None = None, label: str | None = None) -> None:
    faces = cuboid_faces(cuboids, cell_size_m)
    if len(faces) == 0:
        return
    coll = Poly3DCollection(faces, facecolor=colour, alpha=alpha, edgecolor=edge or "none", linewidth=0.2,
                            zorder=1)
    ax.add_collection3d(coll)
    if label:
        ax.plot([], [], [], marker="s", ls="", color=colour, label=label)


def _as_named(paths: PathsArg, prefix: str) -> list[tuple[str, np.ndarray]]:
    if paths is None:
        return []
    if isinstance(paths, Mapping):
        return [(str(k), np.asarray(v, float).reshape(-1, 3)) for k, v in paths.items()]
    return [(f"{prefix} {i + 1}", np.asarray(v, float).reshape(-1, 3)) for i, v in enumerate(paths)]


def draw_paths(ax: Any, paths: PathsArg, *, kind: str = "path", colours: Sequence[str] = PATH_COLOURS,
               linewidth: float = 1.8) -> None:
    """Draw ENU-metre polylines: ``kind="path"`` solid (planned), ``"track"`` dashed (flown / target)."""
    ls = "-" if kind == "path" else "--"
    for i, (name, pts) in enumerate(_as_named(paths, kind)):
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], ls=ls, lw=linewidth, color=colours[i % len(colours)],
                    label=name, zorder=5)


def draw_world(ax: Any, world: World, *, t_s: float | None = None, uav_pos_enu_m: np.ndarray | None = None,
               known: KnownMap | None = None, show_fro: bool = True, show_fill: bool = True,
               show_future_fro: bool = False) -> None:
    """Draw ``world`` at time ``t_s`` (default: its current time) on a 3D axes.

    Obstacles get zorder 1, markers 3-8, paths 5: with ``ax.computed_zorder = False`` (as
    :func:`world_figure` sets) paths and targets stay visible through dense obstacles.

    ``uav_pos_enu_m`` defaults to the scenario start. ``known`` additionally marks the cells the UAV
    knows to be occupied (small dots) — handy for local-planning pictures.
    """
    t = world.time_s if t_s is None else t_s
    cs = world.cell_size_m
    _add_cuboids(ax, world.fio, cs, COLOURS["fio"], 0.35, edge="dimgrey", label="FIO")
    if show_fill and world.fill_blocks:
        _add_cuboids(ax, world.fill_blocks, cs, COLOURS["fill"], 0.25, label="random blocks")
    if show_fro and world.fro:
        cubes = [c.cube for c in world.fro if show_future_fro or c.appear_s <= t]
        _add_cuboids(ax, cubes, cs, COLOURS["fro"], 0.55, label="FRO")
    if world.dynamic:
        d = world.dynamic_positions_enu_m(t)
        ax.scatter(d[:, 0], d[:, 1], d[:, 2], c=COLOURS["dynamic"], s=14, depthshade=False,
                   label="dynamic obstacle", zorder=3)
    labelled: set[str] = set()
    names = {"static": "static target", "moving": "moving target", "time_varying": "time-varying target"}
    for g in world.targets:
        p = g.position_enu_m(t)
        present = g.present(t)
        lab = names[g.kind] if g.kind not in labelled else None
        labelled.add(g.kind)
        ax.scatter([p[0]], [p[1]], [p[2]], s=60, depthshade=False, edgecolors="k", linewidths=0.6,
                   c=COLOURS[g.kind] if present else "none", label=lab, zorder=6)
        ax.text(p[0], p[1], p[2], f" {g.id}", fontsize=6, zorder=7)
    if known is not None:
        k = np.argwhere(known.occupancy & ~world.fio_occupancy)
        if len(k):
            e = world.cell_to_enu(k)
            ax.scatter(e[:, 0], e[:, 1], e[:, 2], s=1, c="tab:red", alpha=0.3, label="known (sensed)",
                       zorder=2)
    u = world.start_enu_m if uav_pos_enu_m is None else np.asarray(uav_pos_enu_m, float)
    ax.scatter([u[0]], [u[1]], [u[2]], s=80, c=COLOURS["uav"], edgecolors="k", depthshade=False, label="UAV",
               zorder=8)
    ext = world.grid.extent_m
    half = cs / 2
    ax.set_xlim(-half, ext[0] - half)
    ax.set_ylim(-half, ext[1] - half)
    ax.set_zlim(-half, ext[2] - half)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.set_box_aspect(tuple(ext))


def world_figure(world: World, *, paths: PathsArg = None, tracks: PathsArg = None, title: str | None = None,
                 t_s: float | None = None, elev: float = 28.0, azim: float = -60.0,
                 **draw_kw: Any) -> Any:
    """A new figure with the world, planned ``paths`` (solid) and ``tracks`` (dashed), ENU metres."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False      # obstacles behind, paths and markers on top: readable, not exact depth
    draw_world(ax, world, t_s=t_s, **draw_kw)
    draw_paths(ax, paths, kind="path")
    draw_paths(ax, tracks, kind="track", colours=PATH_COLOURS[::-1])
    ax.view_init(elev=elev, azim=azim)
    t = world.time_s if t_s is None else t_s
    ax.set_title(title or f"{world.scenario.name}  (t = {t:.0f} s, seed {world.seed})", fontsize=10)
    ax.legend(loc="upper left", fontsize=7, markerscale=0.8)
    return fig


def save_world_png(world: World, path: str | Path, *, paths: PathsArg = None, tracks: PathsArg = None,
                   title: str | None = None, dpi: int = 110, **kw: Any) -> Path:
    """Draw the world (see :func:`world_figure`) and write it as a PNG; returns the path written."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = world_figure(world, paths=paths, tracks=tracks, title=title, **kw)
    try:
        fig.savefig(out, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return out
