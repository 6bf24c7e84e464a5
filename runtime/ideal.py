"""Ideal mission lengths, as the paper defines them (Fig. 4 note).

"Ideal duration is calculated using the minimum flight distance needed for the
mission using constant speed, ignoring the UAV's movement restrictions." The
methods, written into every summary that uses them:

* ``loop`` (ordered patrol): the closed polygon l1 -> l2 -> ... -> ln -> l1 of
  straight segments between the patrol locations.
* ``cover``: from the start of the mission to the nearest cell to cover, then
  one cell size per further cell (each move to a not yet covered cell is at
  least one cell long, and a boustrophedon of a contiguous region achieves it).
"""

from __future__ import annotations

import math

import numpy as np

from .plan import Ideal, Plan

METHODS = {
    "loop": "closed polygon through the patrol locations in order, straight segments",
    "cover": "start to the nearest cell to cover, then one cell size per further cell to cover",
}


def ideal_distance(plan: Plan, locations, start_xy, masks: dict) -> tuple[float, str] | None:
    """(metres, method) for the plan's pattern, or None where the pattern defines none."""
    method = plan.ideal
    if method is Ideal.LOOP:
        cells = plan.patrol_cells()
        idx = [locations.index_of_cell(r, c) for r, c in cells]
        pts = [(float(locations.x[i]), float(locations.y[i])) for i in idx]
        total = sum(math.dist(pts[k], pts[(k + 1) % len(pts)]) for k in range(len(pts))) if len(pts) > 1 else 0.0
        return total, METHODS["loop"]
    if method is Ideal.COVER:
        mask = next(iter(masks.values()))
        ids = np.flatnonzero(mask)
        if len(ids) == 0:
            return 0.0, METHODS["cover"]
        d = np.hypot(locations.x[ids] - start_xy[0], locations.y[ids] - start_xy[1])
        return float(d.min()) + (len(ids) - 1) * locations.grid.cell_size, METHODS["cover"]
    return None
