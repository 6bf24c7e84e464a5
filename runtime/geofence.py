"""The geofence of a flight: the workspace to stay in, the no-fly regions to stay out of.

The inclusion polygon is the workspace outline (the grid's rectangle, or the
polygon workspace's ring) pushed outwards by a margin (default three minimum turn
radii): a fixed-wing turning at an edge cell swings up to two turn radii
beyond it, and its guided target (kept two radii inside the fence) runs ahead
of it; a fence that cut every such turn would only make the autopilot's fence
action fire. When home (and the
landing approach) lies outside that, the inclusion polygon becomes the convex
hull of the buffered outline and a circle of the margin round each of those
points, so the aircraft can take off and land inside its own fence.

Exclusions come from ``plan.no_fly`` (region names): a rect is its outline,
``cells`` become one rectangle per run of consecutive cells in a row (far fewer
vertices than one square per cell, the same area), a polygon is its ring, a
union contributes its members.

Containment, the buffer and the hull are shapely's (prepared polygons: the vehicle checks
every guided target it sends). Everything is held in the plan's local ENU frame (metres about the grid
origin, ``Grid.to_local``) for the hard checks, and converted to lat/lon for
the MAVLink fence items and QGroundControl's ``.plan`` file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from runtime.errors import InputError
from runtime.geometry import Grid
from runtime.workspace import grid_of

Ring = list[tuple[float, float]]  # (x, y) metres, not closed

# MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION (MAVLink common.xml)
CMD_INCLUSION = 5001
CMD_EXCLUSION = 5002


class GeofenceError(InputError):
    """The plan's workspace or no-fly regions cannot be made into a fence (exit 2)."""


def _inside(x: float, y: float, ring: Ring) -> bool:
    """Point in an open ring (shapely; a point on the boundary is outside)."""
    return bool(shapely.contains_xy(Polygon(ring), x, y))


def _open(ring: Ring) -> Ring:
    pts = [(float(x), float(y)) for x, y in ring]
    if len(pts) > 1 and math.isclose(pts[0][0], pts[-1][0]) and math.isclose(pts[0][1], pts[-1][1]):
        pts = pts[:-1]
    return pts


def buffer_ring(ring: Ring, margin: float) -> Ring:
    """The ring pushed outwards by ``margin`` metres (shapely's mitred buffer, the mitre capped at 2x).

    Exact for convex rings such as the grid's rectangle; for a concave ring the outer
    boundary of the mitred offset.
    """
    pts = _open(ring)
    if margin <= 0 or len(pts) < 3:
        return pts
    grown = Polygon(pts).buffer(margin, join_style="mitre", mitre_limit=2.0)
    return _open(list(grown.exterior.coords))


def convex_hull(points) -> Ring:
    """Counter-clockwise convex hull (shapely)."""
    hull = shapely.MultiPoint([(float(x), float(y)) for x, y in points]).convex_hull
    if not isinstance(hull, Polygon):
        return sorted({(float(x), float(y)) for x, y in points})
    return _open(list(orient(hull, 1.0).exterior.coords))


def _circle(x: float, y: float, r: float, n: int = 12) -> Ring:
    return [(x + r * math.cos(2 * math.pi * k / n), y + r * math.sin(2 * math.pi * k / n)) for k in range(n)]


class Geofence:
    """Inclusion ring and exclusion rings in local metres, with lat/lon conversion.

    ``contains_xy(x, y)``: inside the inclusion and outside every exclusion,
    the hard check the hybrid layer applies before every ``go_next`` and the
    MAVLink vehicle applies to every guided target (carrot) it sends.
    """

    def __init__(self, grid: Grid, inclusion: Ring, exclusions: list[Ring] | None = None, *,
                 workspace: Ring | None = None, margin: float = 0.0):
        self.grid = grid
        self.inclusion = _open(inclusion)
        self.exclusions = [_open(r) for r in (exclusions or [])]
        self.workspace = _open(workspace) if workspace else list(self.inclusion)
        self.margin = float(margin)
        # How far a guided target must keep from an exclusion (contains_disc): the avoiding
        # planner's clearance (runtime.nofly), which from_plan sets.
        self.exclusion_clearance = 0.0
        if len(self.inclusion) < 3:
            raise GeofenceError("the inclusion fence needs at least three vertices")
        self._bounds = (min(p[0] for p in self.inclusion), max(p[0] for p in self.inclusion),
                        min(p[1] for p in self.inclusion), max(p[1] for p in self.inclusion))
        # Prepared shapely geometry: the checks run for every guided target the vehicle sends.
        self._inclusion = Polygon(self.inclusion)
        self._exclusion = shapely.union_all([Polygon(r) for r in self.exclusions if len(r) >= 3])
        shapely.prepare(self._inclusion)
        shapely.prepare(self._exclusion)

    # ---- construction --------------------------------------------------------

    @classmethod
    def from_plan(cls, plan, *, margin: float | None = None, keep_inside=(),
                  keep_radius: float | None = None) -> Geofence:
        """The fence of ``plan``: workspace + ``margin`` (default 3 min turn radii), minus no-fly regions.

        ``keep_inside``: (x, y) points (home, the landing approach) that the
        inclusion must contain with ``keep_radius`` (default 2 margins: room
        for the turns a plane makes at an approach waypoint) round them.
        """
        grid = grid_of(plan)
        ws = plan.workspace
        rho = float(plan.vehicle.min_turn_radius)
        margin = 3.0 * rho if margin is None else float(margin)
        if ws.ring:
            outline = _latlon_ring_to_xy(grid, ws.ring)
        else:
            outline = _cells_rect(grid, 0, grid.rows - 1, 0, grid.cols - 1)
        inclusion = buffer_ring(outline, margin)
        r_keep = 2.0 * margin if keep_radius is None else keep_radius
        extra = [p for p in keep_inside
                 if not all(_inside(x, y, inclusion) for x, y in [tuple(p)] + _circle(p[0], p[1], r_keep, 8))]
        if extra:
            pts = list(inclusion)
            for x, y in extra:
                pts += _circle(x, y, max(2.0 * margin if keep_radius is None else keep_radius, 1.0))
            inclusion = convex_hull(pts)
        regions = plan.regions
        exclusions: list[Ring] = []
        for name in plan.no_fly:
            if name not in regions:
                raise GeofenceError(f"no_fly: unknown region '{name}'")
            exclusions += _region_rings(grid, regions[name], regions, ())
        fence = cls(grid, inclusion, exclusions, workspace=outline, margin=margin)
        if exclusions:
            from runtime.nofly import clearance_for  # shapely only for plans with no-fly regions

            fence.exclusion_clearance = 0.5 * clearance_for(rho)
        return fence

    # ---- checks --------------------------------------------------------------

    def contains_xy(self, x: float, y: float) -> bool:
        """True if the point (local metres) may be flown to."""
        x0, x1, y0, y1 = self._bounds
        if not (x0 <= x <= x1 and y0 <= y <= y1) or not shapely.contains_xy(self._inclusion, x, y):
            return False
        return not shapely.contains_xy(self._exclusion, x, y)

    def contains_disc(self, x: float, y: float, r: float) -> bool:
        """``contains_xy`` for the centre and 8 points round it at ``r`` (a plane circling there)
        against the inclusion; against the exclusions, at most ``exclusion_clearance`` round it.

        Paths are planned round the no-fly regions with their own clearance (``runtime.avoid``),
        so a guided target on such a path, a turn radius or two from a region, is where it should
        be: it must keep the planner's clearance from the region, not a whole circle.
        """
        if not self.contains_xy(x, y):
            return False
        ring = np.asarray(_circle(x, y, r, 8))
        if not shapely.contains_xy(self._inclusion, ring[:, 0], ring[:, 1]).all():
            return False
        if not self.exclusions:
            return True
        near = np.asarray(_circle(x, y, min(r, self.exclusion_clearance), 8))
        return not shapely.contains_xy(self._exclusion, near[:, 0], near[:, 1]).any()

    def contains_latlon(self, lat: float, lon: float) -> bool:
        """``contains_xy`` for a lat/lon point."""
        x, y = self.grid.to_local(lat, lon)
        return self.contains_xy(float(x), float(y))

    # ---- outputs -------------------------------------------------------------

    def latlon(self, ring: Ring) -> list[tuple[float, float]]:
        """A local ring as (lat, lon) pairs (open, as MAVLink and QGC want it)."""
        lat, lon = self.grid.to_latlon([p[0] for p in ring], [p[1] for p in ring])
        return [(float(a), float(b)) for a, b in zip(lat, lon)]

    def polygons(self) -> list[tuple[bool, list[tuple[float, float]]]]:
        """(inclusion?, lat/lon vertices) for every polygon, the inclusion first."""
        return [(True, self.latlon(self.inclusion))] + [(False, self.latlon(r)) for r in self.exclusions]

    def mission_items(self) -> list[dict]:
        """The fence as mission-protocol items (mission_type FENCE), in upload order.

        Each item: command (5001/5002), param1 (vertex count of its polygon),
        lat, lon (degrees).
        """
        items = []
        for inclusion, ring in self.polygons():
            cmd = CMD_INCLUSION if inclusion else CMD_EXCLUSION
            for lat, lon in ring:
                items.append({"command": cmd, "param1": float(len(ring)), "lat": lat, "lon": lon})
        return items

    def qgc_plan(self, home: tuple[float, float, float] | None = None, cruise_speed: float = 0.0) -> dict:
        """QGroundControl's ``.plan`` JSON with this fence (no mission items, no rally points)."""
        polygons = [{"inclusion": inc, "polygon": [[round(a, 8), round(b, 8)] for a, b in ring], "version": 1}
                    for inc, ring in self.polygons()]
        if home is None:
            home = (self.grid.lat0, self.grid.lon0, 0.0)
        return {
            "fileType": "Plan",
            "version": 1,
            "groundStation": "iterplan",
            "mission": {
                "version": 2,
                "firmwareType": 3,       # MAV_AUTOPILOT_ARDUPILOTMEGA
                "vehicleType": 1,        # MAV_TYPE_FIXED_WING
                "cruiseSpeed": float(cruise_speed),
                "hoverSpeed": 0,
                "items": [],
                "plannedHomePosition": [float(home[0]), float(home[1]), float(home[2])],
            },
            "geoFence": {"version": 2, "polygons": polygons, "circles": []},
            "rallyPoints": {"version": 2, "points": []},
        }

    def write_qgc(self, path: str | Path, home=None, cruise_speed: float = 0.0) -> Path:
        """Write ``fence.plan`` (atomically: a reader never sees half a file)."""
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.qgc_plan(home, cruise_speed), indent=2) + "\n", encoding="utf-8")
        tmp.replace(path)
        return path


# ---- region outlines -------------------------------------------------------------


def _corner(grid: Grid, r: float, c: float) -> tuple[float, float]:
    u_col, u_row = grid.axes()
    s = grid.cell_size
    return (float(c * s * u_col[0] + r * s * u_row[0]), float(c * s * u_col[1] + r * s * u_row[1]))


def _cells_rect(grid: Grid, r0: int, r1: int, c0: int, c1: int) -> Ring:
    """Outline of the cells r0..r1 x c0..c1 (inclusive), counter-clockwise in grid terms."""
    return [_corner(grid, r0, c0), _corner(grid, r0, c1 + 1), _corner(grid, r1 + 1, c1 + 1),
            _corner(grid, r1 + 1, c0)]


def _latlon_ring_to_xy(grid: Grid, ring) -> Ring:
    east, north = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    return _open(list(zip((float(e) for e in east), (float(n) for n in north))))


def region_rings(grid: Grid, region, regions: dict) -> list[Ring]:
    """Outlines (local metres, open rings) of a region given by name or as a ``Region``."""
    return _region_rings(grid, region, regions, ())


def _region_rings(grid: Grid, region, regions: dict, seen: tuple) -> list[Ring]:
    if isinstance(region, str):
        if region in seen or region not in regions:
            raise GeofenceError(f"no_fly: cannot resolve region '{region}'")
        return _region_rings(grid, regions[region], regions, seen + (region,))
    kind = region.kind
    if kind == "rect":
        (r0, r1), (c0, c1) = region.rows, region.cols
        return [_cells_rect(grid, int(r0), int(r1), int(c0), int(c1))]
    if kind == "cells":
        # one rectangle per run of consecutive columns in a row
        rows: dict[int, list[int]] = {}
        for r, c in region.cells:
            rows.setdefault(int(r), []).append(int(c))
        rings = []
        for r in sorted(rows):
            cols = sorted(set(rows[r]))
            start = prev = cols[0]
            for c in cols[1:] + [None]:
                if c is not None and c == prev + 1:
                    prev = c
                    continue
                rings.append(_cells_rect(grid, r, r, start, prev))
                if c is not None:
                    start = prev = c
        return rings
    if kind == "polygon":
        return [_latlon_ring_to_xy(grid, region.ring)]
    if kind == "union":
        out = []
        for member in region.members:
            out += _region_rings(grid, member, regions, seen)
        return out
    raise GeofenceError(f"no_fly: a region of kind {kind!r} cannot be a fence exclusion")
