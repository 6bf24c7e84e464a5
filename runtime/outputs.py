"""What a run leaves behind: the track as GeoJSON and PNG, and the summary.

``track.png`` draws the workspace, its regions, the flown path, the photos and
the start, like the paper's Fig. 3 and 4a. Large workspaces are drawn as
outlines and region extents, never cell by cell.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .atomic import save_figure_atomic, write_text_atomic


def write_json(path: Path, data) -> None:
    """Write JSON atomically (a reader never sees half a file); failures name the path (OutputError)."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def track_geojson(track, latlon, photos, arrivals, start) -> dict:
    """A FeatureCollection: the flown path, photos, arrivals and the start, in lat/lon."""
    coords = []
    for _t, x, y, alt, _ in track:
        lat, lon = latlon(x, y)
        coords.append([round(float(lon), 7), round(float(lat), 7), round(float(alt), 1)])
    features = [{"type": "Feature", "properties": {"kind": "path"},
                 "geometry": {"type": "LineString", "coordinates": coords}}]
    lat, lon = latlon(start.x, start.y)
    features.append({"type": "Feature", "properties": {"kind": "start"},
                     "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]}})
    for kind, items in (("photo", photos), ("arrival", arrivals)):
        for p in items:
            features.append({"type": "Feature",
                             "properties": {"kind": kind, "t": round(p["t"], 2), "row": p.get("row"),
                                            "col": p.get("col")},
                             "geometry": {"type": "Point", "coordinates": [float(p["lon"]), float(p["lat"])]}})
    return {"type": "FeatureCollection", "features": features}


def track_png(path: Path, locations, masks: dict, track, photos, start, title: str) -> None:
    """Draw the mission: workspace, regions, path, photos, start."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    g = locations.grid
    outline = np.array([[0, 0], [g.cols, 0], [g.cols, g.rows], [0, g.rows], [0, 0]], dtype=float)
    ox, oy = _grid_to_xy(g, outline[:, 1], outline[:, 0])
    ax.plot(ox, oy, color="0.4", lw=1, label="workspace")
    colours = ["tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink"]
    for k, (name, mask) in enumerate(masks.items()):
        ids = np.flatnonzero(mask)
        if len(ids) == 0:
            continue
        shown = ids if len(ids) <= 20000 else ids[:: len(ids) // 20000 + 1]
        ax.scatter(locations.x[shown], locations.y[shown], s=max(1.0, 4000.0 / max(len(shown), 1)),
                   marker="s", color=colours[k % len(colours)], alpha=0.35, label=name, linewidths=0)
    if track:
        arr = np.array([(x, y) for _, x, y, _, _ in track])
        ax.plot(arr[:, 0], arr[:, 1], color="tab:blue", lw=1.0, label="flown path")
    if photos:
        ax.scatter([p["x"] for p in photos], [p["y"] for p in photos], marker="*", s=90, color="red",
                   zorder=5, label="photo")
    ax.scatter([start.x], [start.y], marker="^", s=90, color="black", zorder=6, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path)
    finally:
        plt.close(fig)


def _grid_to_xy(g, cols, rows):
    u_col, u_row = g.axes()
    x = (cols * u_col[0] + rows * u_row[0]) * g.cell_size
    y = (cols * u_col[1] + rows * u_row[1]) * g.cell_size
    return x, y
