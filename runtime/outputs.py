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
    """Write JSON atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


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
        arr = np.array([(x, y) for _, x, y, _, _ in thin(track, MAX_PATH_POINTS)])
        ax.plot(arr[:, 0], arr[:, 1], color="tab:blue", lw=1.0 if len(track) <= MAX_PATH_POINTS else 0.4,
                label="flown path" if len(track) <= MAX_PATH_POINTS else f"flown path ({len(arr)} of {len(track)} samples)")
    if photos:
        k = every(len(photos), MAX_MARKERS)
        shown = photos[::k]
        ax.scatter([p["x"] for p in shown], [p["y"] for p in shown], marker="*", s=90 if k == 1 else 6, color="red",
                   zorder=5, label="photo" if k == 1 else f"photo (1 in {k} of {len(photos)})")
    ax.scatter([start.x], [start.y], marker="^", s=90, color="black", zorder=6, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _grid_to_xy(g, cols, rows):
    u_col, u_row = g.axes()
    x = (cols * u_col[0] + rows * u_row[0]) * g.cell_size
    y = (cols * u_col[1] + rows * u_row[1]) * g.cell_size
    return x, y
