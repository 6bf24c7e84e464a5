"""The plan's no-fly regions as shapely geometry in the local frame, and which locations they take away.

Three areas, each the one before grown (shapely ``buffer``)::

    area        the no-fly regions themselves (union of their outlines, local ENU metres)
    keep_out    area grown by the clearance: the tracking error a follower may make
                about a planned path; no planned path may enter it
    margin      keep_out grown by the minimum turn radius: where the avoiding planner
                (``runtime.avoid``) puts its visibility-graph corners, so a plane
                turning at a corner still keeps out of keep_out

A location whose cell centre lies in ``area`` is a no-fly cell: it is taken out
of the iterator's universe (the compiler warns how many of which region). One
whose centre lies in ``keep_out`` (but not in ``area``) cannot be flown over
without entering ``keep_out``: it is *unreachable*, taken out too, and reported
(``events.jsonl``, ``summary.json``, ``track.png``). A cell is in ``area`` by
the one cells-in-polygon rule of compiler and runtime (``runtime.geometry``:
its centre, even-odd), through ``Locations.region_mask``.

Everything is vectorised over numpy arrays (``shapely.contains_xy``); nothing
holds a Python object per location.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from runtime.geofence import region_rings

# The plan's clearance: the tracking error a follower makes about a planned path (metres), as a
# fraction of the minimum turn radius plus a constant. The kinematic simulator's L1 follower
# (iterplan.simulators.fixedwing) stays within a few metres of its path; the constant covers
# position noise. A vehicle that tracks worse says so (``tracking_error``, runtime.mavlink.avoiding)
# and gets its own, larger clearance from the layer.
CLEARANCE_RHO = 0.1
CLEARANCE_METRES = 10.0
# Circles grown by buffer() are polygons of 4 * QUAD_SEGS sides: few corners for the
# visibility graph, and the chords cut in by at most 1 - cos(pi / 16) ~ 2 % of the radius.
QUAD_SEGS = 4


def clearance_for(rho: float) -> float:
    """The default clearance (tracking error allowance) for a plane of minimum turn radius ``rho``."""
    return CLEARANCE_RHO * float(rho) + CLEARANCE_METRES


class NoFlyMap:
    """No-fly ``area``, ``keep_out`` (+ clearance) and ``margin`` (+ turn radius), local metres."""

    def __init__(self, polygons, rho: float, clearance: float | None = None, names=()):
        self.names = tuple(names)
        self.rho = float(rho)
        self.clearance = clearance_for(rho) if clearance is None else float(clearance)
        self.area = unary_union([p for p in polygons if not p.is_empty])
        self.keep_out = self.area.buffer(self.clearance, quad_segs=QUAD_SEGS)
        self.margin = self.area.buffer(self.clearance + self.rho, quad_segs=QUAD_SEGS)
        shapely.prepare(self.area)
        shapely.prepare(self.keep_out)

    @classmethod
    def from_plan(cls, plan, clearance: float | None = None) -> NoFlyMap | None:
        """The plan's no-fly map, or None when it has no no-fly region."""
        if not plan.no_fly:
            return None
        grid = plan.workspace.grid
        polygons = []
        for name in plan.no_fly:
            polygons += [Polygon(r) for r in region_rings(grid, name, plan.regions)]
        return cls(polygons, float(plan.vehicle.min_turn_radius), clearance, plan.no_fly)

    @property
    def empty(self) -> bool:
        """True when the regions cover no area at all."""
        return self.area.is_empty

    def in_area(self, x, y) -> np.ndarray:
        """Bool array: the points (numpy arrays of metres) inside a no-fly region."""
        return self._contains(self.area, x, y)

    def in_keep_out(self, x, y) -> np.ndarray:
        """Bool array: the points closer to a no-fly region than the clearance (or inside one)."""
        return self._contains(self.keep_out, x, y)

    def _contains(self, geom, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        out = np.zeros(x.shape, dtype=bool)
        if geom.is_empty or x.size == 0:
            return out
        # Only points in the bounding box can be inside: the test runs on those alone.
        x0, y0, x1, y1 = geom.bounds
        box = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        if box.any():
            out[box] = shapely.contains_xy(geom, x[box], y[box])
        return out

    def unreachable(self, x, y, home_xy, outline, fence_margin: float | None = None) -> np.ndarray:
        """Bool array: the points no planned path can fly over.

        Those in ``keep_out``, and those cut off from home: outside the part of the flyable
        area (the workspace ``outline`` grown by the fence margin, default three turn radii,
        as ``runtime.geofence``, minus ``keep_out``) that holds home.
        """
        out = self.in_keep_out(x, y)
        margin = 3.0 * self.rho if fence_margin is None else float(fence_margin)
        flyable = Polygon(outline).buffer(margin, join_style="mitre").union(
            shapely.Point(home_xy).buffer(2.0 * margin)).difference(self.keep_out)
        parts = list(getattr(flyable, "geoms", [flyable]))
        if len(parts) > 1:
            home = shapely.Point(home_xy)
            mine = min(parts, key=lambda p: p.distance(home))
            x = np.asarray(x, dtype=float)
            y = np.asarray(y, dtype=float)
            shapely.prepare(mine)
            rest = ~out
            rest[rest] = ~shapely.contains_xy(mine, x[rest], y[rest])
            out |= rest
        return out

    def clear(self, waypoints) -> bool:
        """True if the polyline through ``waypoints`` ((n, 2) metres) stays out of ``keep_out``."""
        pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        if self.keep_out.is_empty:
            return True
        if len(pts) == 1:
            return not bool(self.in_keep_out(pts[:1, 0], pts[:1, 1])[0])
        return not self.keep_out.intersects(LineString(pts))

    def first_entry(self, waypoints) -> int | None:
        """Index of the first segment of the polyline that enters ``keep_out``, or None."""
        pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        if len(pts) < 2 or self.keep_out.is_empty:
            return None
        hits = shapely.intersects(self.keep_out, shapely.linestrings(
            np.stack([pts[:-1], pts[1:]], axis=1)))
        idx = np.flatnonzero(hits)
        return int(idx[0]) if idx.size else None

    def distance(self, x: float, y: float) -> float:
        """Metres from a point to the nearest no-fly region (0 inside one)."""
        return float(self.area.distance(shapely.Point(x, y)))

    def polygons_xy(self, which: str = "area") -> list[np.ndarray]:
        """Exterior and interior rings of an area (``area``, ``keep_out``, ``margin``) as (n, 2) arrays."""
        geom = getattr(self, which)
        rings = []
        for poly in getattr(geom, "geoms", [geom]):
            if poly.is_empty:
                continue
            rings.append(np.asarray(poly.exterior.coords))
            rings += [np.asarray(r.coords) for r in poly.interiors]
        return rings


def report(locations, planner=None, layer=None) -> dict:
    """What the no-fly regions took away, for the log and ``summary.json`` (empty without any)."""
    if getattr(locations, "nofly", None) is None:
        return {}
    cells = np.asarray(locations.unreachable, dtype=np.int64)
    out = {"no_fly_cells_dropped": int(locations.no_fly_cells), "unreachable": int(cells.size)}
    if cells.size:
        r, c = np.divmod(cells, locations.grid.cols)
        out["unreachable_first"] = [int(r[0]), int(c[0])]
        out["unreachable_last"] = [int(r[-1]), int(c[-1])]
    if planner is not None:
        out["detours"] = getattr(layer, "detours_flown", 0)
        out["detour_paths_planned"] = planner.detours
    skipped = getattr(layer, "unreachable", [])
    if skipped:
        out["unreachable"] += len(skipped)
        out["unreachable_skipped"] = skipped
    return out


def disc_clear(nofly: NoFlyMap, x: float, y: float, radius: float) -> bool:
    """True if a circle flown about (x, y) at ``radius`` stays out of ``keep_out``."""
    if nofly.keep_out.is_empty:
        return True
    return nofly.keep_out.distance(shapely.Point(x, y)) > radius


def segment_clear(nofly: NoFlyMap, x0: float, y0: float, heading: float, length: float) -> bool:
    """True if the straight flight of ``length`` metres from (x0, y0) on ``heading`` stays out of ``keep_out``."""
    x1, y1 = x0 + length * math.cos(heading), y0 + length * math.sin(heading)
    return nofly.clear([(x0, y0), (x1, y1)])
