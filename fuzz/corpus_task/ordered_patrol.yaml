# Ordered patrol of 3 locations (paper, section V-B3 and Fig. 4a-b) in a
# universe of 1 000 cells.
pattern: ordered_patrol
name: ordered_patrol
description: Patrol three locations in order, forever, photographing each.
workspace:
  grid:
    origin: {lat: -35.3700, lon: 149.1550}
    cell_size: 50
    rows: 25
    cols: 40
    heading: 90
parameters:
  locations: [[4, 6], [20, 12], [10, 33]]
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator:
  sorter: distance
  arrival: free
