"""What a run leaves behind: the track as GeoJSON and PNG, and the summary.

``track.png`` draws the workspace, its regions, the flown path, the photos and
the start, like the paper's Fig. 3 and 4a. Large workspaces are drawn as
outlines and region extents, never cell by cell.

Size: a cover of 10^6 cells takes 10^6 photos and arrivals and millions of
track samples. ``events.jsonl`` keeps every event (it is written as the run
goes); the two pictures of the run are decimated instead: at most
``MAX_PATH_POINTS`` points of the flown path (evenly spaced in time, the last
one kept) and at most ``MAX_MARKERS`` markers of each kind, every k-th one,
with the total count and k in the GeoJSON's properties and the PNG's legend.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .atomic import save_figure_atomic, write_text_atomic

#: Most points of the flown path drawn or written (a day of flight sampled every second is 86 400).
MAX_PATH_POINTS = 20000
#: Most photo or arrival markers of each kind (beyond, every k-th one).
MAX_MARKERS = 2000


def every(count: int, most: int) -> int:
    """The step k that keeps at most ``most`` of ``count`` items (1 when they all fit)."""
    return max(1, -(-count // most))


def thin(items, most: int) -> list:
    """Every k-th item, at most ``most`` of them, the last one always kept (a path ends where the UAV is)."""
    k = every(len(items), most)
    if k == 1:
        return list(items)
    kept = list(items[::k])
    if (len(items) - 1) % k:
        kept[-1:] = [kept[-1], items[-1]] if len(kept) < most else [items[-1]]
    return kept


def write_json(path: Path, data) -> None:
    """Write JSON atomically (a reader never sees half a file); failures name the path (OutputError)."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def track_geojson(track, latlon, photos, arrivals, start) -> dict:
    """A FeatureCollection: the flown path, photos, arrivals and the start, in lat/lon."""
    coords = []
    for _t, x, y, alt, _ in thin(track, MAX_PATH_POINTS):
        lat, lon = latlon(x, y)
        coords.append([round(float(lon), 7), round(float(lat), 7), round(float(alt), 1)])
    features = [{"type": "Feature", "properties": {"kind": "path", "samples": len(track), "shown": len(coords)},
                 "geometry": {"type": "LineString", "coordinates": coords}}]
    lat, lon = latlon(start.x, start.y)
    features.append({"type": "Feature", "properties": {"kind": "start"},
                     "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]}})
    for kind, items in (("photo", photos), ("arrival", arrivals)):
        k = every(len(items), MAX_MARKERS)
        for p in items[::k]:
            features.append({"type": "Feature",
                             "properties": {"kind": kind, "t": round(p["t"], 2), "row": p.get("row"),
                                            "col": p.get("col"), **({"one_in": k, "of": len(items)} if k > 1 else {})},
                             "geometry": {"type": "Point", "coordinates": [float(p["lon"]), float(p["lat"])]}})
    return {"type": "FeatureCollection", "features": features}


PHOTO_DENSITY_ABOVE = 500   # more photos than this are drawn as a density (hexbin), not as stars
REGION_CELLS_SHOWN = 20000  # at most this many cells of a region are drawn (evenly thinned beyond)


def workspace_outline_xy(g) -> tuple[np.ndarray, np.ndarray]:
    """East/north metres of the grid's outline: corners (row, col) = (0, 0), (0, cols), (rows, cols), (rows, 0)."""
    rows = np.array([0, 0, g.rows, g.rows, 0], dtype=float)
    cols = np.array([0, g.cols, g.cols, 0, 0], dtype=float)
    return _grid_to_xy(g, cols, rows)


def track_png(path: Path, locations, masks: dict, track, photos, start, title: str,
              no_fly=None) -> None:
    """Draw the mission: workspace outline, regions (cells to scale), no-fly regions (a ``NoFlyMap``:
    the regions, their clearance and margin, the unreachable locations), the
    flown path, photos (stars, or a density for many), the start; the legend outside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 8), dpi=110)
    g = locations.grid
    ox, oy = workspace_outline_xy(g)
    ax.plot(ox, oy, color="0.4", lw=1, label="workspace")
    ax.set_aspect("equal")
    xs, ys = [ox, [start.x]], [oy, [start.y]]
    if track:
        tx, ty = _track_xy(track)
        xs.append(tx)
        ys.append(ty)
    xs, ys = np.concatenate(xs), np.concatenate(ys)
    pad = 0.02 * max(np.ptp(xs), np.ptp(ys), g.cell_size)
    ax.set_xlim(xs.min() - pad, xs.max() + pad)  # limits first: cell markers are sized from them
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    fig.subplots_adjust(left=0.08, right=0.72, top=0.93, bottom=0.08)
    cell_pt2 = _cell_marker_size(fig, ax, g.cell_size)
    colours = ["tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink"]
    for k, (name, mask) in enumerate(masks.items()):
        _draw_cells(ax, locations, mask, cell_pt2, dict(color=colours[k % len(colours)], alpha=0.35, label=name))
    if no_fly is not None:
        _draw_no_fly(ax, locations, no_fly)
    if track:
        arr = np.array([(x, y) for _, x, y, _, _ in thin(track, MAX_PATH_POINTS)])
        ax.plot(arr[:, 0], arr[:, 1], color="tab:blue", lw=1.0 if len(track) <= MAX_PATH_POINTS else 0.4,
                label="flown path" if len(track) <= MAX_PATH_POINTS else f"flown path ({len(arr)} of {len(track)} samples)")
    _draw_photos(ax, photos, g.cell_size)
    ax.scatter([start.x], [start.y], marker="^", s=90, color="black", zorder=6, label="start")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    try:
        save_figure_atomic(fig, path)
    finally:
        plt.close(fig)


def _draw_no_fly(ax, locations, nofly) -> None:
    """No-fly regions (hatched), the clearance no path enters (dashed), the margin the avoiding
    planner turns about (dotted), and the unreachable locations (crosses)."""
    from matplotlib.patches import Polygon as Patch

    names = ", ".join(nofly.names)
    for k, ring in enumerate(nofly.polygons_xy("area")):
        ax.add_patch(Patch(ring, closed=True, facecolor="none", edgecolor="red", hatch="xxx", lw=0.8,
                           label=f"no-fly: {names}" if k == 0 else None))
    for which, style, what in (("keep_out", "--", f"clearance ({nofly.clearance:.0f} m)"),
                               ("margin", ":", f"turning margin (+{nofly.rho:.0f} m)")):
        for k, ring in enumerate(nofly.polygons_xy(which)):
            ax.plot(ring[:, 0], ring[:, 1], color="red", lw=0.7, ls=style, label=what if k == 0 else None)
    cells = np.asarray(locations.unreachable, dtype=np.int64)
    if cells.size:
        r, c = np.divmod(cells, locations.grid.cols)
        x, y = locations.grid.centres(r, c)
        ax.scatter(x, y, marker="x", s=25, color="darkred", zorder=5, label=f"unreachable ({cells.size})")


def _track_xy(track) -> tuple[np.ndarray, np.ndarray]:
    """x and y of every track sample (a runtime.records table gives its columns, no tuple each)."""
    if hasattr(track, "column"):
        return track.column("x"), track.column("y")
    return np.array([t[1] for t in track]), np.array([t[2] for t in track])


def _cell_marker_size(fig, ax, cell_size: float) -> float:
    """Marker area (points^2) of a square one cell wide, at the axes' scale (equal aspect)."""
    width_in = fig.get_figwidth() * ax.get_position().width
    span = ax.get_xlim()[1] - ax.get_xlim()[0]
    height_in = fig.get_figheight() * ax.get_position().height
    vspan = ax.get_ylim()[1] - ax.get_ylim()[0]
    points_per_metre = 72.0 * min(width_in / span, height_in / vspan)  # equal aspect: the tighter axis
    return max(0.5, (cell_size * points_per_metre) ** 2)


def _draw_cells(ax, locations, mask, cell_pt2: float, style: dict) -> None:
    ids = np.flatnonzero(mask)
    if len(ids) == 0:
        return
    shown = ids if len(ids) <= REGION_CELLS_SHOWN else ids[:: len(ids) // REGION_CELLS_SHOWN + 1]
    style.setdefault("linewidths", 0)
    ax.scatter(locations.x[shown], locations.y[shown], s=cell_pt2, marker="s", **style)


def _draw_photos(ax, photos, cell_size: float) -> None:
    if not photos:
        return
    if hasattr(photos, "column"):  # a runtime.records table: its columns, no dict per photo
        x, y = photos.column("x").astype(float), photos.column("y").astype(float)
    else:
        x = np.array([p["x"] for p in photos])
        y = np.array([p["y"] for p in photos])
    if len(photos) <= PHOTO_DENSITY_ABOVE:
        ax.scatter(x, y, marker="*", s=60, color="red", zorder=5, label="photo")
        return
    span = max(np.ptp(x), np.ptp(y), cell_size)
    hb = ax.hexbin(x, y, gridsize=max(10, min(80, int(span / cell_size))), cmap="Reds", mincnt=1, zorder=4,
                   label=f"photos ({len(photos)}, density)")
    # below the axes: the legend has the right-hand side
    ax.figure.colorbar(hb, ax=ax, orientation="horizontal", fraction=0.04, pad=0.1, label="photos per bin")


def _grid_to_xy(g, cols, rows):
    u_col, u_row = g.axes()
    x = (cols * u_col[0] + rows * u_row[0]) * g.cell_size
    y = (cols * u_col[1] + rows * u_row[1]) * g.cell_size
    return x, y
