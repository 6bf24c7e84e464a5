# Search and map (paper, section V-B2): 29 502 cells; the red target is close to
# the launch pad, as in the paper's flight.
pattern: search_and_map
name: search_and_map
description: Find the red target in a field of 29 502 cells, map the cells around it, then land.
workspace:
  grid:
    origin: {lat: -35.3700, lon: 149.1500}
    cell_size: 50
    rows: 149
    cols: 198
    heading: 90
sensors:
  target:
    about: current
    scenario: {cells: [[62, 17], [62, 18]]}   # seen from these two cells, west of the pad
  adjacent: {about: next, adjacent_to: target}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3420, lon: 149.1620, heading: 90}
iterator:
  sorter: distance
  arrival: cols
parameters:
  end: land
