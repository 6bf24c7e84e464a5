"""``adapt.png``: the track of an adapted run, split at each switch, with the request and
switch points and both missions' regions (drawn by runtime.mission for ``iterplan adapt``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import save_figure_atomic
from .outputs import workspace_outline_xy

_COLOURS = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
_REGIONS = ["tab:orange", "tab:olive", "tab:cyan", "tab:pink"]


def adapt_png(path: Path, plans, track, switches: list[dict], start, title: str) -> None:
    """Draw the flight in one colour per mission; ``plans`` is [(name, Locations, masks)] in
    the order they ran, ``switches`` the adapter's switch records."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 8), dpi=110)
    ax.set_aspect("equal")
    g = plans[0][1].grid
    ox, oy = workspace_outline_xy(g)
    ax.plot(ox, oy, color="0.4", lw=1, label="workspace")
    k = 0
    for name, locations, masks in plans:
        for region, mask in masks.items():
            ids = np.flatnonzero(mask)
            if len(ids):
                ax.scatter(locations.x[ids], locations.y[ids], marker="s", s=120, alpha=0.35,
                           color=_REGIONS[k % len(_REGIONS)], label=f"{name}: {region}")
                k += 1
    cuts = [s["t"] for s in switches]
    bounds = [-np.inf] + cuts + [np.inf]
    for i, (name, _, _) in enumerate(plans):
        part = [(x, y) for t, x, y, _, _ in track if bounds[i] <= t <= bounds[i + 1]]
        if part:
            arr = np.array(part)
            ax.plot(arr[:, 0], arr[:, 1], lw=1.0, color=_COLOURS[i % len(_COLOURS)], label=f"flown: {name}")
    for s in switches:
        if s.get("requested_xy"):
            ax.scatter(*s["requested_xy"], marker="o", s=90, facecolors="none", edgecolors="black",
                       zorder=6, label=f"adapt requested ({s['requested_t']:.0f} s)")
        ax.scatter([s["x"]], [s["y"]], marker="X", s=160, color="black", zorder=7,
                   label=f"switch to {s['plan']} ({s['t']:.0f} s, {s['when']})")
    ax.scatter([start.x], [start.y], marker="^", s=90, color="black", zorder=6, label="start")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    fig.subplots_adjust(left=0.08, right=0.68, top=0.93, bottom=0.08)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    try:
        save_figure_atomic(fig, path)
    finally:
        plt.close(fig)
