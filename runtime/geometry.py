"""Grid geometry: lat/lon <-> local metres, cell centres, cells in a polygon.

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

Cells in a polygon: a cell is inside a (lat, lon) ring when its centre
(row + 1/2, col + 1/2 in grid coordinates) is, by the even-odd rule: a
horizontal ray from the centre crosses the ring's edges an odd number of
times, an edge (r1, c1)-(r2, c2) being crossed at row r when
``(r1 > r) != (r2 > r)`` and the centre lies left of
``c1 + (r - r1) * (c2 - c1) / (r2 - r1)``. Compiler and runtime both use
``ring_grid_mask`` (and ``cells_in_ring``, ``count_cells_in_ring`` built on
it), which evaluates that rule by scanlines; the tests check it against a
point-at-a-time evaluation.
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


def ring_grid_mask(grid: Grid, ring, rows: tuple[int, int] | None = None,
                   cols: tuple[int, int] | None = None) -> np.ndarray:
    """Cells of ``grid`` whose centre lies inside a (lat, lon) ring, as a (rows, cols) bool array.

    The even-odd rule of the module docstring on the grid coordinates of the
    centres (row + 1/2, col + 1/2), evaluated by scanlines: for
    each row of centres the ring's crossings are found edge by edge and each
    crossing toggles the centres left of it. That costs O(rows * edges + cells)
    instead of O(cells * edges), so a GeoJSON ring of many vertices over 10^7
    cells stays fast. ``rows``/``cols`` (inclusive) restrict the window; the
    result then covers only that window.
    """
    r0, r1 = rows if rows is not None else (0, grid.rows - 1)
    c0, c1 = cols if cols is not None else (0, grid.cols - 1)
    nr, nc = r1 - r0 + 1, c1 - c0 + 1
    if nr <= 0 or nc <= 0:
        return np.zeros((max(nr, 0), max(nc, 0)), dtype=bool)
    east, north = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    ring_r, ring_c = grid.to_grid(east, north)
    # toggles[i, m] ^= 1 means "the centres at window columns < m are crossed once more".
    toggles = np.zeros((nr, nc + 1), dtype=np.uint8)
    ys = np.arange(r0, r1 + 1, dtype=float) + 0.5
    for i in range(len(ring_r) - 1):
        y1, y2 = float(ring_r[i]), float(ring_r[i + 1])
        if y1 == y2:
            continue
        x1, x2 = float(ring_c[i]), float(ring_c[i + 1])
        crosses = np.flatnonzero((y1 > ys) != (y2 > ys))
        if crosses.size == 0:
            continue
        y = ys[crosses]
        x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)  # the rule's crossing, exactly as written
        # Centre (col + 1/2) is left of x_at iff col < x_at - 1/2: ceil() counts those columns.
        m = np.clip(np.ceil(x_at - 0.5) - c0, 0, nc).astype(np.int64)
        np.bitwise_xor.at(toggles, (crosses, m), 1)
    # Parity of the crossings right of each centre: a reversed cumulative XOR.
    parity = np.bitwise_xor.accumulate(toggles[:, ::-1], axis=1)[:, ::-1]
    return parity[:, 1:].astype(bool)


def ring_window(grid: Grid, ring) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The inclusive (rows, cols) window of cells a ring can cover, or None if off the grid."""
    east, north = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    rr, rc = grid.to_grid(east, north)
    r0, r1 = max(0, math.floor(float(np.min(rr)))), min(grid.rows - 1, math.ceil(float(np.max(rr))))
    c0, c1 = max(0, math.floor(float(np.min(rc)))), min(grid.cols - 1, math.ceil(float(np.max(rc))))
    if r0 > r1 or c0 > c1:
        return None
    return (r0, r1), (c0, c1)


def cells_in_ring(grid: Grid, ring, rows, cols) -> np.ndarray:
    """Which cells (rows[i], cols[i]) of ``grid`` have their centre inside a (lat, lon) ring.

    The one cells-in-polygon rule of compiler and runtime: ``ring_grid_mask``
    evaluated on the window the query cells and the ring share (cells off the
    grid or outside the ring's window are outside).
    """
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    out = np.zeros(rows.shape, dtype=bool)
    window = ring_window(grid, ring)
    if window is None or rows.size == 0:
        return out
    (wr0, wr1), (wc0, wc1) = window
    r0, r1 = max(wr0, int(rows.min())), min(wr1, int(rows.max()))
    c0, c1 = max(wc0, int(cols.min())), min(wc1, int(cols.max()))
    if r0 > r1 or c0 > c1:
        return out
    mask = ring_grid_mask(grid, ring, (r0, r1), (c0, c1))
    ok = (rows >= r0) & (rows <= r1) & (cols >= c0) & (cols <= c1)
    out[ok] = mask[rows[ok] - r0, cols[ok] - c0]
    return out


def count_cells_in_ring(grid: Grid, ring, within=None, rows: tuple[int, int] | None = None,
                        cols: tuple[int, int] | None = None, block: int = 1 << 20) -> int:
    """How many cells of ``grid`` (in the inclusive ``rows``/``cols`` window, default all) have their
    centre inside ``ring`` and, if given, inside the ring ``within`` too.

    Blocks of about ``block`` cells keep memory bounded for 10^7-cell workspaces.
    """
    window = ring_window(grid, ring)
    if window is None:
        return 0
    (r0, r1), (c0, c1) = window
    if rows is not None:
        r0, r1 = max(r0, rows[0]), min(r1, rows[1])
    if cols is not None:
        c0, c1 = max(c0, cols[0]), min(c1, cols[1])
    if r0 > r1 or c0 > c1:
        return 0
    step = max(1, block // (c1 - c0 + 1))
    total = 0
    for a in range(r0, r1 + 1, step):
        b = min(r1, a + step - 1)
        inside = ring_grid_mask(grid, ring, (a, b), (c0, c1))
        if within is not None:
            inside &= ring_grid_mask(grid, within, (a, b), (c0, c1))
        total += int(inside.sum())
    return total
