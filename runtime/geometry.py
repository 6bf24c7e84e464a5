"""Grid geometry: lat/lon <-> local metres, cell centres, point-in-polygon.

The local frame is east-north (ENU, metres) about the grid origin, with an
equirectangular projection: accurate to well under a cell over the few
kilometres a UAV mission spans, and cheap enough to vectorise over 10^7 cells.

Grid frame (``heading`` h = bearing of the column axis, degrees clockwise from
north)::

        row axis (h - 90)
          ^
          |  (r, c) centre = ((c + 1/2) u_col + (r + 1/2) u_row) * cell_size
          |
   origin +------> column axis (h)

A cell's location id is ``row * cols + col``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EARTH_RADIUS = 6_371_000.0


@dataclass(frozen=True)
class Grid:
    """A rows x cols grid of square cells, anchored at the corner of cell (0, 0)."""

    lat0: float
    lon0: float
    cell_size: float
    rows: int
    cols: int
    heading: float = 90.0

    @property
    def n_cells(self) -> int:
        """Number of cells (locations when no polygon masks the grid)."""
        return self.rows * self.cols

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors (east, north) of the column and row axes."""
        h = math.radians(self.heading)
        u_col = np.array([math.sin(h), math.cos(h)])
        u_row = np.array([-math.cos(h), math.sin(h)])
        return u_col, u_row

    def to_local(self, lat, lon):
        """Lat/lon (degrees, scalars or arrays) to east/north metres about the origin."""
        k = math.radians(1.0) * EARTH_RADIUS
        east = (np.asarray(lon, dtype=float) - self.lon0) * k * math.cos(math.radians(self.lat0))
        north = (np.asarray(lat, dtype=float) - self.lat0) * k
        return east, north

    def to_latlon(self, east, north):
        """East/north metres about the origin to lat/lon degrees."""
        k = math.radians(1.0) * EARTH_RADIUS
        lat = self.lat0 + np.asarray(north, dtype=float) / k
        lon = self.lon0 + np.asarray(east, dtype=float) / (k * math.cos(math.radians(self.lat0)))
        return lat, lon

    def to_grid(self, east, north):
        """East/north metres to continuous (row, col) grid coordinates."""
        u_col, u_row = self.axes()
        east = np.asarray(east, dtype=float)
        north = np.asarray(north, dtype=float)
        col = (east * u_col[0] + north * u_col[1]) / self.cell_size
        row = (east * u_row[0] + north * u_row[1]) / self.cell_size
        return row, col

    def centres(self, rows, cols):
        """East/north metres of the centres of cells (rows[i], cols[i])."""
        u_col, u_row = self.axes()
        r = (np.asarray(rows, dtype=float) + 0.5) * self.cell_size
        c = (np.asarray(cols, dtype=float) + 0.5) * self.cell_size
        return c * u_col[0] + r * u_row[0], c * u_col[1] + r * u_row[1]

    def corners_latlon(self) -> list[tuple[float, float]]:
        """The grid's outline as a closed ring of (lat, lon)."""
        u_col, u_row = self.axes()
        w, h = self.cols * self.cell_size, self.rows * self.cell_size
        pts = [np.zeros(2), u_col * w, u_col * w + u_row * h, u_row * h, np.zeros(2)]
        lat, lon = self.to_latlon([p[0] for p in pts], [p[1] for p in pts])
        return [(float(a), float(b)) for a, b in zip(lat, lon)]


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
        crosses = (y1 > y) != (y2 > y)
        x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < x_at)
    return inside


def bounding_grid(ring_lat, ring_lon, cell_size: float, heading: float = 90.0) -> Grid:
    """The smallest grid of the given heading and cell size that covers a polygon."""
    lat0, lon0 = float(np.min(ring_lat)), float(np.min(ring_lon))
    probe = Grid(lat0, lon0, cell_size, 1, 1, heading)
    east, north = probe.to_local(ring_lat, ring_lon)
    row, col = probe.to_grid(east, north)
    # A vertex on a cell boundary must not add a row of empty cells through rounding.
    eps = 1e-9
    r0, c0 = math.floor(float(np.min(row)) + eps), math.floor(float(np.min(col)) + eps)
    rows = max(1, math.ceil(float(np.max(row)) - eps) - r0)
    cols = max(1, math.ceil(float(np.max(col)) - eps) - c0)
    u_col, u_row = probe.axes()
    corner = (c0 * u_col + r0 * u_row) * cell_size
    lat, lon = probe.to_latlon(corner[0], corner[1])
    return Grid(float(lat), float(lon), cell_size, rows, cols, heading)
