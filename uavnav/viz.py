"""Pictures of a world (matplotlib, Agg backend: no display needed): a 3D view and a top-down map side by
side, a legend with full names outside both.

Colours follow the paper's figures where it has them: green UAV, red static target, yellow moving target,
blue time-varying target, black dynamic obstacles; buildings (the paper's FIO, fixed individual
obstacles) slate grey, the random obstacles that appear at run time (FRO) tan, random blocks of a density
fill light blue. Obstacles are drawn faint and paths on top, so a path through a dense map stays visible.
Axes are ENU metres from the scenario origin; lines are cut where they leave the world's box.

Reusable by the other parts of the stack: :func:`draw_world` / :func:`draw_world_top` onto any axes, then
:func:`draw_paths` for planned paths, flown tracks or target tracks and :func:`draw_points` for
waypoints or captures; or :func:`save_world_png` for the whole figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")   # before pyplot: never needs a display

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection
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
    "fio": "slategrey",
    "fill": "lightsteelblue",
    "fro": "tan",
}
NAMES = {
    "fio": "building (fixed obstacle, FIO)",
    "fill": "random block (density fill)",
    "fro": "random obstacle (appears in flight, FRO)",
    "fro_present": "random obstacle (FRO, there from the start)",
    "dynamic": "moving obstacle",
    "static": "static target",
    "moving": "moving target",
    "time_varying": "time-varying target",
    "uav": "UAV start",
}
# Paths (planned, flown) and tracks (targets, estimates) draw from palettes that share no colour with each
# other or with the markers above, so "flown" never looks like a track estimate.
PATH_COLOURS = ("darkviolet", "deepskyblue", "darkorange", "deeppink", "saddlebrown")
TRACK_COLOURS = ("tab:olive", "tab:cyan", "tab:pink", "navy", "tab:brown", "teal", "salmon", "darkkhaki")

# The 6 faces of a unit cube as corner indices into _CORNERS.
_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
                    dtype=float)
_FACES = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]])

PathsArg = Mapping[str, np.ndarray] | Sequence[np.ndarray] | None
StylesArg = Mapping[str, Mapping[str, Any]] | None


def cuboid_faces(cuboids: Sequence[CuboidSpec], cell_size_m: float) -> np.ndarray:
    """(6 N, 4, 3) face polygons in ENU metres of cell blocks (a cell spans its centre ± half a cell)."""
    if not cuboids:
        return np.zeros((0, 4, 3))
    lo = (np.array([c.min_cell for c in cuboids], float) - 0.5) * cell_size_m
    size = np.array([c.size_cells for c in cuboids], float) * cell_size_m
    corners = lo[:, None, :] + _CORNERS[None, :, :] * size[:, None, :]      # (N, 8, 3)
    return corners[:, _FACES, :].reshape(-1, 4, 3)


def _footprints(cuboids: Sequence[CuboidSpec], cell_size_m: float) -> np.ndarray:
    """(N, 4, 2) east/north rectangles of cell blocks, for the top-down view."""
    if not cuboids:
        return np.zeros((0, 4, 2))
    lo = (np.array([c.min_cell for c in cuboids], float)[:, :2] - 0.5) * cell_size_m
    size = np.array([c.size_cells for c in cuboids], float)[:, :2] * cell_size_m
    unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    return lo[:, None, :] + unit[None, :, :] * size[:, None, :]


def _obstacle_layers(world: World, t: float, show_fro: bool, show_fill: bool,
                     show_future_fro: bool) -> list[tuple[str, Sequence[CuboidSpec], float]]:
    """(kind, cuboids, 3D alpha), bottom layer first. The small cubes' alpha falls as they fill more of
    the world, so that a line of sight crosses about as much of them at 30 % density as at 5 %: at a
    fixed alpha the 3D view of map5_density30 was fog, its buildings hidden."""
    layers: list[tuple[str, Sequence[CuboidSpec], float]] = [("fio", world.fio, 0.22)]
    cells = float(np.prod(world.grid.shape))
    if show_fill and world.fill_blocks:
        layers.append(("fill", world.fill_blocks, _thinned(0.2, world.fill_blocks, cells)))
    if show_fro and world.fro:
        cubes = [c.cube for c in world.fro if show_future_fro or c.appear_s <= t]
        layers.append(("fro", cubes, _thinned(0.3, cubes, cells)))
    return layers


FOG_FREE_FRACTION = 0.05   # up to this share of the cells, small cubes get their full alpha


def _thinned(alpha: float, cuboids: Sequence[CuboidSpec], cells: float) -> float:
    filled = sum(float(np.prod(c.size_cells)) for c in cuboids) / max(cells, 1.0)
    return alpha * min(1.0, max(FOG_FREE_FRACTION / max(filled, 1e-9), 0.25))


def _layer_name(world: World, kind: str, t: float, show_future_fro: bool) -> str:
    """The legend's name of a layer: FRO cubes "appear in flight" only if some shown one appears after
    t = 0 (the legend called cubes that were there from the start so)."""
    if kind != "fro":
        return NAMES[kind]
    shown = [c for c in world.fro if show_future_fro or c.appear_s <= t]
    return NAMES["fro"] if any(c.appear_s > 0 for c in shown) else NAMES["fro_present"]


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


def clip_to_box(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``pts`` (N, 3) with the points outside the box [lo, hi] set to NaN: matplotlib breaks the line
    there instead of drawing it out of the picture (3D axes do not clip)."""
    out = np.array(pts, dtype=float, copy=True)
    outside = ((out < lo) | (out > hi)).any(axis=1)
    out[outside] = np.nan
    return out


def _box(world: World) -> tuple[np.ndarray, np.ndarray]:
    half = world.cell_size_m / 2
    return np.full(3, -half), np.asarray(world.grid.extent_m, float) - half


def draw_paths(ax: Any, paths: PathsArg, *, kind: str = "path", colours: Sequence[str] | None = None,
               linewidth: float | None = None, styles: StylesArg = None, world: World | None = None,
               top_down: bool = False, label: bool = True) -> None:
    """Draw ENU-metre polylines: ``kind="path"`` solid (planned, flown), ``"track"`` dashed (targets;
    dotted when the name says "estimate"), each with a start circle and an end square. ``styles``
    overrides matplotlib keywords per name; with ``world`` the lines are cut at its box; ``top_down``
    draws east/north on a 2D axes."""
    colours = colours or (PATH_COLOURS if kind == "path" else TRACK_COLOURS)
    base = {"ls": "-" if kind == "path" else "--", "lw": linewidth or (2.2 if kind == "path" else 1.3)}
    for i, (name, pts) in enumerate(_as_named(paths, kind)):
        if not len(pts):
            continue
        if world is not None:
            pts = clip_to_box(pts, *_box(world))
        dotted = {"ls": ":", "lw": base["lw"] + 0.3} if kind == "track" and "estimate" in name else {}
        style = {**base, **dotted, "zorder": 5, "color": colours[i % len(colours)],
                 **(styles or {}).get(name, {})}
        mark_ends = style.pop("ends", True)  # styles may say ends=False
        coords = (pts[:, 0], pts[:, 1]) if top_down else (pts[:, 0], pts[:, 1], pts[:, 2])
        ax.plot(*coords, label=name if label else None, **style)
        ends = pts[np.isfinite(pts).all(axis=1)]
        if top_down and kind == "path" and len(ends) > 1:
            _height_labels(ax, ends, style["color"])
        if len(ends) > 1 and mark_ends:
            for point, marker in ((ends[0], "o"), (ends[-1], "s")):
                xyz = point[:2] if top_down else point
                ax.plot(*[[v] for v in xyz], marker=marker, ms=5, ls="", color=style["color"], mec="k",
                        mew=0.5, zorder=6)


MAX_HEIGHT_LABELS = 40   # buildings labelled with their height in the top-down view (more: clutter)
PATH_HEIGHT_LABELS = 6   # heights written along a path in the top-down view


def _height_labels(ax: Any, pts: np.ndarray, colour: str) -> None:
    """The path's height above the ground at a few points spread along it (the top-down view has none)."""
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(step)])
    if along[-1] <= 0:
        return
    for s in np.linspace(0.0, along[-1], PATH_HEIGHT_LABELS):
        i = int(min(np.searchsorted(along, s), len(pts) - 1))
        ax.annotate(f"{pts[i, 2]:.0f} m", (pts[i, 0], pts[i, 1]), xytext=(4, 3), textcoords="offset points",
                    fontsize=7, color=colour, zorder=7, gid="height",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75})


def draw_points(ax: Any, points: Mapping[str, np.ndarray] | None, *, top_down: bool = False,
                label: bool = True) -> None:
    """Marked positions (ENU metres): mission waypoints (white diamonds), captures (red stars), others
    with a marker per name."""
    markers = (("P", "orange", 50), ("X", "magenta", 50), ("v", "cyan", 40))
    for i, (name, pts) in enumerate((points or {}).items()):
        p = np.asarray(pts, float).reshape(-1, 3)
        if not len(p):
            continue
        if "capture" in name:
            m, c, size = "*", "crimson", 160
        elif "waypoint" in name:
            m, c, size = "D", "white", 22
        else:
            m, c, size = markers[i % len(markers)]
        coords = (p[:, 0], p[:, 1]) if top_down else (p[:, 0], p[:, 1], p[:, 2])
        kw = {} if top_down else {"depthshade": False}
        ax.scatter(*coords, marker=m, s=size, c=c, edgecolors="k", linewidths=0.7, zorder=9,
                   label=name if label else None, **kw)


def draw_world(ax: Any, world: World, *, t_s: float | None = None, uav_pos_enu_m: np.ndarray | None = None,
               known: KnownMap | None = None, show_fro: bool = True, show_fill: bool = True,
               show_future_fro: bool = False) -> None:
    """Draw ``world`` at time ``t_s`` (default: its current time) on a 3D axes.

    Obstacles get zorder 1, markers 3-9, paths 5-6: with ``ax.computed_zorder = False`` (as
    :func:`world_figure` sets) paths and targets stay visible through dense obstacles.

    ``uav_pos_enu_m`` defaults to the scenario start. ``known`` additionally marks the cells the UAV
    knows to be occupied (small dots) — handy for local-planning pictures.
    """
    t = world.time_s if t_s is None else t_s
    cs = world.cell_size_m
    for kind, cuboids, alpha in _obstacle_layers(world, t, show_fro, show_fill, show_future_fro):
        _add_cuboids(ax, cuboids, cs, COLOURS[kind], alpha, edge="dimgrey" if kind == "fio" else None,
                     label=_layer_name(world, kind, t, show_future_fro))
    if world.dynamic:
        d = world.dynamic_positions_enu_m(t)
        ax.scatter(d[:, 0], d[:, 1], d[:, 2], c=COLOURS["dynamic"], s=14, depthshade=False,
                   label=NAMES["dynamic"], zorder=3)
    _draw_targets(ax, world, t, top_down=False)
    if known is not None:
        k = np.argwhere(known.occupancy & ~world.fio_occupancy)
        if len(k):
            e = world.cell_to_enu(k)
            ax.scatter(e[:, 0], e[:, 1], e[:, 2], s=1, c="tab:red", alpha=0.3, label="known (sensed)",
                       zorder=2)
    u = world.start_enu_m if uav_pos_enu_m is None else np.asarray(uav_pos_enu_m, float)
    ax.scatter([u[0]], [u[1]], [u[2]], s=80, c=COLOURS["uav"], edgecolors="k", depthshade=False,
               label=NAMES["uav"] if uav_pos_enu_m is None else "UAV", zorder=8)
    lo, hi = _box(world)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.set_box_aspect(tuple(world.grid.extent_m))


def _draw_targets(ax: Any, world: World, t: float, *, top_down: bool) -> None:
    labelled: set[str] = set()
    for g in world.targets:
        p = g.position_enu_m(t)
        present = g.present(t)
        lab = None if g.kind in labelled else NAMES[g.kind] + ("" if present else " (hollow: absent now)")
        labelled.add(g.kind)
        face = COLOURS[g.kind] if present else "none"
        if top_down:
            ax.scatter([p[0]], [p[1]], s=60, edgecolors="k", linewidths=0.6, c=face, label=lab, zorder=7)
            ax.annotate(g.id, (p[0], p[1]), xytext=(4, 4), textcoords="offset points", fontsize=7, zorder=7)
        else:
            ax.scatter([p[0]], [p[1]], [p[2]], s=60, depthshade=False, edgecolors="k", linewidths=0.6,
                       c=face, label=lab, zorder=6)
            ax.text(p[0], p[1], p[2], f" {g.id}", fontsize=6, zorder=7)


def draw_world_top(ax: Any, world: World, *, t_s: float | None = None, show_fro: bool = True,
                   show_fill: bool = True, show_future_fro: bool = False) -> None:
    """The world from above on a 2D axes (east right, north up): obstacle footprints (darker where
    taller; buildings labelled with their height), moving obstacles, targets and the UAV start, at time
    ``t_s``. Paths drawn on it (:func:`draw_paths`) carry their heights in metres at a few points."""
    t = world.time_s if t_s is None else t_s
    cs = world.cell_size_m
    top = float(world.grid.extent_m[2])
    # buildings last: from above they stand over the small cubes around them
    for kind, cuboids, _ in _obstacle_layers(world, t, show_fro, show_fill, show_future_fro)[::-1]:
        rects = _footprints(cuboids, cs)
        if not len(rects):
            continue
        heights = np.array([(c.min_cell[2] + c.size_cells[2]) * cs for c in cuboids])
        alpha = 0.7 + 0.3 * np.clip(heights / top, 0, 1) if kind == "fio" else 0.4
        ax.add_collection(PolyCollection(rects, facecolors=COLOURS[kind], alpha=alpha,
                                         edgecolors="dimgrey" if kind == "fio" else "none", linewidths=0.4,
                                         zorder=1))
        if kind == "fio" and len(rects) <= MAX_HEIGHT_LABELS:
            # a roof's height, so a path drawn across it reads as over it (with the path's own heights)
            for rect, h in zip(rects, heights, strict=True):
                cx, cy = rect.mean(axis=0)
                ax.text(cx, cy, f"{h:.0f} m", ha="center", va="center", fontsize=6, color="white",
                        zorder=2, gid="height")
    if world.dynamic:
        d = world.dynamic_positions_enu_m(t)
        ax.scatter(d[:, 0], d[:, 1], c=COLOURS["dynamic"], s=12, zorder=3)
    _draw_targets(ax, world, t, top_down=True)
    u = world.start_enu_m
    ax.scatter([u[0]], [u[1]], s=80, c=COLOURS["uav"], edgecolors="k", zorder=8)
    lo, hi = _box(world)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title("from above", fontsize=9)
    ax.grid(alpha=0.3)


def world_figure(world: World, *, paths: PathsArg = None, tracks: PathsArg = None, title: str | None = None,
                 t_s: float | None = None, elev: float = 28.0, azim: float = -60.0,
                 points: Mapping[str, np.ndarray] | None = None, styles: StylesArg = None,
                 **draw_kw: Any) -> Any:
    """A new figure: the 3D world and the top-down map side by side, planned or flown ``paths`` (solid),
    target ``tracks`` (dashed) and marked ``points`` on both, one legend to the right of them."""
    fig = plt.figure(figsize=(14.5, 6.2))
    ax = fig.add_axes((-0.01, 0.02, 0.43, 0.9), projection="3d")
    ax.computed_zorder = False      # obstacles behind, paths and markers on top: readable, not exact depth
    draw_world(ax, world, t_s=t_s, **draw_kw)
    draw_paths(ax, paths, kind="path", styles=styles, world=world)
    draw_paths(ax, tracks, kind="track", styles=styles, world=world)
    draw_points(ax, points)
    ax.view_init(elev=elev, azim=azim)
    top = fig.add_axes((0.47, 0.1, 0.28, 0.78))
    top_kw = {k: v for k, v in draw_kw.items() if k in ("show_fro", "show_fill", "show_future_fro")}
    draw_world_top(top, world, t_s=t_s, **top_kw)
    draw_paths(top, paths, kind="path", styles=styles, world=world, top_down=True, label=False)
    draw_paths(top, tracks, kind="track", styles=styles, world=world, top_down=True, label=False)
    draw_points(top, points, top_down=True, label=False)
    t = world.time_s if t_s is None else t_s
    fig.suptitle(title or f"{world.scenario.name}  (t = {t:.0f} s, seed {world.seed})", fontsize=11)
    handles, labels = ax.get_legend_handles_labels()
    if paths or tracks:
        handles.append(plt.Line2D([], [], marker="o", ls="", color="grey", mec="k", mew=0.5))
        labels.append("start of a line (end: square)")
    fig.legend(handles, labels, loc="center left", bbox_to_anchor=(0.77, 0.5), fontsize=8, frameon=False,
               markerscale=0.9)
    return fig


def save_world_png(world: World, path: str | Path, *, paths: PathsArg = None, tracks: PathsArg = None,
                   title: str | None = None, dpi: int = 100, **kw: Any) -> Path:
    """Draw the world (see :func:`world_figure`) and write it as a PNG; returns the path written."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = world_figure(world, paths=paths, tracks=tracks, title=title, **kw)
    try:
        fig.savefig(out, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return out
