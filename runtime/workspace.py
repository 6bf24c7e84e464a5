"""The runtime's locations: the plan's workspace as numpy arrays.

A location is a cell centre. Its *index* (0..n-1) is what the iterator, the
sorters and the sensors use; its *cell id* is ``row * cols + col`` on the
plan's grid. For a grid workspace the two coincide; for a polygon workspace the
locations are the cells whose centre lies inside the ring, in increasing cell
id, so ``cell`` is sorted and ``index_of_cell`` is a binary search.

Nothing here holds a Python object per location: ``cell`` (int64, 8 bytes),
``x``/``y`` (float32, 4 + 4 bytes) and the bool masks ``region_mask`` returns
(1 byte each) are all there is.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.errors import InputError
from runtime.geometry import EARTH_RADIUS, Grid, ring_grid_mask, ring_window
from runtime.plan import Plan, Region, RegionKind, Workspace

# Rows are processed in blocks of about this many cells so that float64
# temporaries stay a few MB even for 10^7-cell workspaces.
_BLOCK = 1 << 20

# The 8-neighbourhood and the cell itself, as (d_row, d_col).
_NEIGHBOURHOOD = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]


def grid_of(plan: Plan) -> Grid:
    """The plan's grid (for a polygon workspace: the ring's bounding grid)."""
    return plan.workspace.grid


class Locations:
    """The locations of a plan's workspace (see the module docstring).

    ``n``: number of locations; ``cell``: int64 cell id per location index;
    ``x``, ``y``: float32 ENU metres of the cell centres about the grid origin;
    ``grid``: the ``Grid``; ``regions``: the plan's regions, by name (for unions).
    """

    def __init__(self, grid: Grid, cell: np.ndarray | None = None, regions: dict[str, Region] | None = None,
                 ring=None):
        self.grid = grid
        self.ring = ring
        self.regions = dict(regions or {})
        # A grid workspace keeps ``cell`` as arange: index == cell id, no search needed.
        self._dense = cell is None
        self.cell = np.arange(grid.n_cells, dtype=np.int64) if cell is None else np.asarray(cell, np.int64)
        self.n = int(self.cell.size)
        self.x, self.y = self._centres()
        # Set by from_plan when the plan has no-fly regions (runtime.nofly).
        self.no_fly_cells = 0
        self.unreachable = np.empty(0, dtype=np.int64)
        self.nofly = None

    # ---- construction -------------------------------------------------------

    @classmethod
    def from_plan(cls, plan: Plan) -> Locations:
        """The locations of the plan's workspace, with its regions for region masks.

        With no-fly regions, the cells in them and the cells no path can reach
        (``runtime.nofly``) are not locations: ``no_fly_cells`` counts the first,
        ``unreachable`` holds the cell ids of the second (reported, never offered).
        """
        base = cls.from_workspace(plan.workspace, plan.regions)
        if not plan.no_fly:
            return base
        from runtime.nofly import NoFlyMap  # shapely only for plans with no-fly regions

        nofly = NoFlyMap.from_plan(plan)
        inside = np.zeros(base.n, dtype=bool)
        for name in plan.no_fly:
            inside |= base.region_mask(name)
        unreachable = ~inside & nofly.unreachable(base.x, base.y, home_pose(plan)[:2], _outline(base))
        keep = ~(inside | unreachable)
        if not keep.any():
            raise InputError("every location of the workspace lies in, next to or cut off by a no-fly region")
        out = cls(base.grid, base.cell[keep], base.regions, base.ring)
        out.no_fly_cells = int(inside.sum())
        out.unreachable = base.cell[unreachable]
        out.nofly = nofly
        return out

    @classmethod
    def from_workspace(cls, workspace: Workspace, regions: dict[str, Region] | None = None) -> Locations:
        """The locations of a workspace (a grid, or the cells of a grid inside a ring)."""
        grid = workspace.grid
        if not workspace.ring:
            return cls(grid, None, regions)
        ring = [tuple(p) for p in workspace.ring]
        inside = ring_grid_mask(grid, ring)
        return cls(grid, np.flatnonzero(inside.ravel()), regions, ring)

    def _centres(self) -> tuple[np.ndarray, np.ndarray]:
        x = np.empty(self.n, dtype=np.float32)
        y = np.empty(self.n, dtype=np.float32)
        for a in range(0, self.n, _BLOCK):
            b = min(self.n, a + _BLOCK)
            r, c = np.divmod(self.cell[a:b], self.grid.cols)
            x[a:b], y[a:b] = self.grid.centres(r, c)
        return x, y

    # ---- index <-> cell -------------------------------------------------------

    def row_col(self, index):
        """(row, col) of a location index (int or array)."""
        r, c = np.divmod(self.cell[index], self.grid.cols)
        if np.ndim(r) == 0:
            return int(r), int(c)
        return r, c

    def index_of_cell(self, row: int, col: int) -> int:
        """Location index of cell (row, col), or -1 if that cell is not a location."""
        g = self.grid
        if not (0 <= row < g.rows and 0 <= col < g.cols):
            return -1
        cid = row * g.cols + col
        if self._dense:
            return cid
        i = int(np.searchsorted(self.cell, cid))
        return i if i < self.n and int(self.cell[i]) == cid else -1

    def indices_of_cells(self, rows, cols) -> np.ndarray:
        """Vectorised ``index_of_cell``: int64 indices, -1 where a cell is not a location."""
        rows = np.asarray(rows, dtype=np.int64)
        cols = np.asarray(cols, dtype=np.int64)
        g = self.grid
        ok = (rows >= 0) & (rows < g.rows) & (cols >= 0) & (cols < g.cols)
        cid = np.where(ok, rows * g.cols + cols, 0)
        if self._dense:
            return np.where(ok, cid, -1)
        i = np.searchsorted(self.cell, cid)
        found = ok & (i < self.n)
        found[found] = self.cell[i[found]] == cid[found]
        return np.where(found, i, -1)

    def latlon(self, x, y):
        """ENU metres (about the grid origin) to (lat, lon) degrees; floats for scalars."""
        if type(x) is float and type(y) is float:
            # one position (every logged pose, photo and arrival): Grid.to_latlon's operations, in
            # the same order, on plain floats, without numpy's 0-d arrays
            g = self.grid
            k = math.radians(1.0) * EARTH_RADIUS
            return float(g.lat0 + y / k), float(g.lon0 + x / (k * math.cos(math.radians(g.lat0))))
        lat, lon = self.grid.to_latlon(x, y)
        if np.ndim(lat) == 0:
            return float(lat), float(lon)
        return lat, lon

    # ---- neighbourhoods -------------------------------------------------------

    def neighbour_indices(self, index: int) -> list[int]:
        """Indices of the 8-neighbourhood of one location, itself included (O(1))."""
        r, c = self.row_col(int(index))
        out = []
        for dr, dc in _NEIGHBOURHOOD:
            i = self.index_of_cell(r + dr, c + dc)
            if i >= 0:
                out.append(i)
        return out

    def neighbours_mask(self, indices) -> np.ndarray:
        """Bool mask of the locations in the 8-neighbourhood of ``indices``, the locations included."""
        mask = np.zeros(self.n, dtype=bool)
        indices = np.atleast_1d(np.asarray(indices, dtype=np.int64))
        if indices.size == 0:
            return mask
        r, c = np.divmod(self.cell[indices], self.grid.cols)
        for dr, dc in _NEIGHBOURHOOD:
            i = self.indices_of_cells(r + dr, c + dc)
            mask[i[i >= 0]] = True
        return mask

    # ---- regions ---------------------------------------------------------------

    def region_mask(self, region: str | Region, regions: dict[str, Region] | None = None) -> np.ndarray:
        """Bool mask over location indices of a region: its name or a ``Region``.

        Kinds: rect, cells, polygon (a lat/lon ring), all, union (of regions
        named in ``regions``, default the plan's).
        """
        return self._region_mask(region, self.regions if regions is None else regions, ())

    def _region_mask(self, region, regions: dict, seen: tuple) -> np.ndarray:
        if isinstance(region, str):
            if region in seen:
                raise ValueError(f"region '{region}' is defined through itself")
            if region not in regions:
                raise KeyError(f"unknown region '{region}' (regions: {', '.join(regions) or 'none'})")
            return self._region_mask(regions[region], regions, seen + (region,))
        kind = region.kind
        if kind is RegionKind.ALL:
            return np.ones(self.n, dtype=bool)
        if kind is RegionKind.UNION:
            mask = np.zeros(self.n, dtype=bool)
            for member in region.members:
                mask |= self._region_mask(member, regions, seen)
            return mask
        if kind is RegionKind.CELLS:
            mask = np.zeros(self.n, dtype=bool)
            cells = np.asarray(region.cells, dtype=np.int64).reshape(-1, 2)
            i = self.indices_of_cells(cells[:, 0], cells[:, 1])
            mask[i[i >= 0]] = True
            return mask
        g = self.grid
        if kind is RegionKind.RECT:
            (r0, r1), (c0, c1) = region.rows, region.cols
            if self._dense:
                mask = np.zeros((g.rows, g.cols), dtype=bool)
                mask[max(r0, 0):r1 + 1, max(c0, 0):c1 + 1] = True
                return mask.ravel()
            window = ((max(r0, 0), min(r1, g.rows - 1)), (max(c0, 0), min(c1, g.cols - 1)))
            return self._window_to_locations(window, None)
        ring = [tuple(p) for p in region.ring]
        window = ring_window(g, ring)
        if window is None:
            return np.zeros(self.n, dtype=bool)
        return self._window_to_locations(window, ring_grid_mask(g, ring, *window))

    def _window_to_locations(self, window, inside: np.ndarray | None) -> np.ndarray:
        """Mask over locations of a (rows, cols) window, optionally masked by ``inside``."""
        (r0, r1), (c0, c1) = window
        mask = np.zeros(self.n, dtype=bool)
        if r0 > r1 or c0 > c1:
            return mask
        g = self.grid
        if inside is None:
            inside = np.ones((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
        if self._dense:
            mask.reshape(g.rows, g.cols)[r0:r1 + 1, c0:c1 + 1] = inside
            return mask
        # Only the locations whose cell id falls in the window's row span can be in it.
        lo, hi = (int(v) for v in np.searchsorted(self.cell, [r0 * g.cols, (r1 + 1) * g.cols]))
        for a in range(lo, hi, _BLOCK):
            b = min(hi, a + _BLOCK)
            r, c = np.divmod(self.cell[a:b], g.cols)
            ok = (c >= c0) & (c <= c1)
            sub = np.zeros(b - a, dtype=bool)
            sub[ok] = inside[r[ok] - r0, c[ok] - c0]
            mask[a:b] = sub
        return mask


def _outline(loc: Locations) -> list[tuple[float, float]]:
    """The workspace outline in local metres (the grid's rectangle or the polygon's ring)."""
    g = loc.grid
    if loc.ring:
        east, north = g.to_local([p[0] for p in loc.ring], [p[1] for p in loc.ring])
        return list(zip(np.asarray(east, float).tolist(), np.asarray(north, float).tolist()))
    u_col, u_row = g.axes()
    w, h = g.cols * g.cell_size, g.rows * g.cell_size
    return [tuple(p) for p in (np.zeros(2), u_col * w, u_col * w + u_row * h, u_row * h)]


def home_pose(plan: Plan) -> tuple[float, float, float]:
    """(x, y, heading) of the plan's vehicle home: ENU metres, radians CCW from east.

    The plan's heading is a bearing (degrees clockwise from north). Without a
    home, or a home without heading, the pose is the grid origin (resp. the
    home) headed along the grid's column axis.
    """
    grid = plan.workspace.grid
    home = plan.vehicle.home
    x = y = 0.0
    bearing = grid.heading
    if home is not None:
        east, north = grid.to_local(home.lat, home.lon)
        x, y = float(east), float(north)
        bearing = float(grid.heading if home.heading is None else home.heading)
    heading = math.radians(90.0 - bearing)
    heading = math.remainder(heading, math.tau)  # wrap to (-pi, pi]
    if heading <= -math.pi:
        heading += math.tau
    return x, y, heading
