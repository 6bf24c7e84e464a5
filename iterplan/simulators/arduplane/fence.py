"""Geofence checks: maximum altitude, circle about home, and the uploaded FENCE list.

FENCE_TYPE is ArduPilot's bitmask (1 max altitude, 2 circle of FENCE_RADIUS about
home, 4 polygons and circles of the uploaded fence).  A breach is checked only
when FENCE_ENABLE=1; what the aircraft does about it is the autopilot's business.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

ALT_MAX, CIRCLE, POLYGON = 1, 2, 4
NAMES = {ALT_MAX: "Max Alt", CIRCLE: "Circle", POLYGON: "Polygon"}


def _inside(x: float, y: float, poly: list[tuple[float, float]]) -> bool:
    """Even-odd rule point-in-polygon."""
    inside = False
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


def shapes(items, to_local) -> list[tuple[str, bool, object]]:
    """The fence list as (kind, inclusion, geometry).

    ``("poly", inclusion, [(e, n), ...])`` or ``("circle", inclusion, (e, n, r))``.
    """
    out = []
    i = 0
    while i < len(items):
        it = items[i]
        cmd = it.command
        if cmd in (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                   mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = max(int(round(it.param1)), 1)
            pts = [to_local(v.lat, v.lon) for v in items[i:i + n]]
            out.append(("poly", cmd == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, pts))
            i += n
            continue
        if cmd in (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            e, n = to_local(it.lat, it.lon)
            out.append(("circle", cmd == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (e, n, it.param1)))
        i += 1
    return out


def breaches(params, east: float, north: float, rel_alt: float, fence_shapes) -> int:
    """Bitmask of breached fence types (0 when the fence is off or respected)."""
    if params.get("FENCE_ENABLE", 0) == 0:
        return 0
    kinds = int(params.get("FENCE_TYPE", 0))
    out = 0
    if kinds & ALT_MAX and rel_alt > params.get("FENCE_ALT_MAX", 100.0):
        out |= ALT_MAX
    if kinds & CIRCLE and math.hypot(east, north) > params.get("FENCE_RADIUS", 300.0):
        out |= CIRCLE
    if kinds & POLYGON:
        for kind, inclusion, geo in fence_shapes:
            if kind == "poly":
                inside = _inside(east, north, geo)
            else:
                inside = math.hypot(east - geo[0], north - geo[1]) <= geo[2]
            if inside != inclusion:
                out |= POLYGON
                break
    return out


def describe(mask: int) -> str:
    """Names of the breached fences, e.g. "Circle, Polygon"."""
    return ", ".join(name for bit, name in NAMES.items() if mask & bit)


def return_point(items):
    """(lat, lon) of the uploaded fence return point, or None."""
    for it in items:
        if it.command == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT:
            return it.lat, it.lon
    return None
