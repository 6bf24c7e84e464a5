"""Tasks with no-fly regions the no-fly tests share (``tests/test_nofly.py``), each with its twin without
the region (the overhead is measured against that), small enough to fly on the built-in simulator; and
the check of a flight's reported positions against the regions, for the built-in simulator and SITL alike."""

# A cover whose field holds a no-fly pond of 2 x 3 cells: those cells are dropped, the rest covered.
COVER = """
pattern: cover
name: cover_pond
workspace:
  grid: {origin: {lat: -35.3700, lon: 149.1550}, cell_size: 50, rows: 12, cols: 16, heading: 90}
regions:
  field: {rect: {rows: [2, 9], cols: [2, 13]}}
  pond: {rect: {rows: [5, 6], cols: [6, 8]}}
no_fly: [pond]
sensors:
  cover: {about: next, region: field}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.36985, lon: 149.15520, heading: 90}
iterator: {sorter: distance, arrival: rows}
parameters:
  end: land
"""

# A fire patrol whose two patrol cells have a no-fly wall between them.
PATROL = """
pattern: fire_patrol
name: patrol_wall
workspace:
  grid: {origin: {lat: -35.3700, lon: 149.1550}, cell_size: 50, rows: 12, cols: 14, heading: 90}
regions:
  patrol_area: {cells: [[3, 2], [3, 11]]}
  wall: {rect: {rows: [1, 6], cols: [6, 7]}}
no_fly: [wall]
sensors:
  patrol: {about: next, region: patrol_area}
  fire: {about: current, scenario: {cells: [[3, 11]]}}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.36985, lon: 149.15520, heading: 0}
iterator: {sorter: distance, arrival: free}
"""

# A cover far from home with a no-fly block across the straight way home.
HOME = """
pattern: cover
name: cover_home
workspace:
  grid: {origin: {lat: -35.3700, lon: 149.1550}, cell_size: 50, rows: 12, cols: 14, heading: 90}
regions:
  field: {rect: {rows: [8, 10], cols: [9, 11]}}
  block: {rect: {rows: [3, 5], cols: [3, 7]}}
no_fly: [block]
sensors:
  cover: {about: next, region: field}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.36985, lon: 149.15520, heading: 90}
iterator: {sorter: distance, arrival: free}
parameters:
  end: land
"""

# An irregular field (GeoJSON) with a no-fly polygon in its middle: every cell of the field to cover.
FIELD = """
pattern: cover
name: field_hole
workspace: {geojson: field.geojson, cell_size: 50, heading: 90}
regions:
  field: {all: true}
  hole:
    polygon: [[-35.36640, 149.16000], [-35.36600, 149.16180], [-35.36700, 149.16230], [-35.36760, 149.16080],
              [-35.36640, 149.16000]]
no_fly: [hole]
sensors:
  cover: {about: next, region: field}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.36950, lon: 149.15700, heading: 90}
iterator: {sorter: distance, arrival: free}
parameters:
  end: land
"""

FIELD_GEOJSON = {"type": "Polygon", "coordinates": [[
    [149.1565, -35.3690], [149.1640, -35.3692], [149.1660, -35.3660], [149.1620, -35.3630],
    [149.1575, -35.3645], [149.1565, -35.3690]]]}


def without_no_fly(text: str) -> str:
    """The same task without its no-fly regions (its ``no_fly:`` line dropped)."""
    return "".join(line + "\n" for line in text.splitlines() if not line.startswith("no_fly:"))


def positions_inside(rundir, plan) -> tuple[int, int]:
    """(how many positions the autopilot reported in ``rundir/flight.tlog``, how many of them lie inside
    a no-fly region of ``plan``): every GLOBAL_POSITION_INT, after the plan too, the landing included."""
    import numpy as np
    import shapely
    from pymavlink import mavutil

    from runtime.nofly import NoFlyMap

    log = mavutil.mavlink_connection(str(rundir / "flight.tlog"))
    lat, lon = [], []
    while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        lat.append(msg.lat / 1e7)
        lon.append(msg.lon / 1e7)
    log.close()
    x, y = plan.workspace.grid.to_local(np.array(lat), np.array(lon))
    inside = shapely.contains_xy(NoFlyMap.from_plan(plan).area, x, y)
    return len(lat), int(inside.sum())
