"""The even-odd rule one point at a time: the reference the scanline evaluation is tested against."""

from __future__ import annotations

import numpy as np


def points_in_polygon(x, y, ring_x, ring_y) -> np.ndarray:
    """Even-odd rule: which points (x[i], y[i]) lie inside the closed ring.

    Vectorised over points, looping over edges, so memory stays O(points).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    inside = np.zeros(x.shape, dtype=bool)
    for i in range(len(ring_x) - 1):
        x1, y1, x2, y2 = ring_x[i], ring_y[i], ring_x[i + 1], ring_y[i + 1]
        if y1 == y2:
            continue
        crosses = np.flatnonzero((y1 > y) != (y2 > y))
        # Only where the edge spans the point's y: there the crossing lies between x1 and x2, while
        # for other points a near-horizontal edge's extrapolation overflows (a RuntimeWarning).
        x_at = x1 + (y[crosses] - y1) * (x2 - x1) / (y2 - y1)
        inside[crosses] ^= x[crosses] < x_at
    return inside
