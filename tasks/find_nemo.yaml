# Find Nemo (paper, section V-B1 and Fig. 3): 437 regions of interest, the cells
# of two islands, out of 102 307 cells; Nemo appears and disappears at random.
# The east island lies 0.6 km from the west one (it lay 4.5 km further, at rows
# 180-198, cols 250-259): with the 14.6 km of transit that made, the flight did not
# fit ArduPlane SITL's 3300 mAh battery (issue 10, item 7; docs/flying.md "Battery").
pattern: find_nemo
name: find_nemo
description: Search two islands (437 of 102 307 cells) for Nemo; stay and photograph while it is in sight.
workspace:
  grid:
    origin: {lat: -35.4200, lon: 149.0800}
    cell_size: 50
    rows: 263
    cols: 389
    heading: 90
regions:
  west_island: {rect: {rows: [100, 118], cols: [150, 162]}}   # 19 x 13 = 247 cells
  east_island: {rect: {rows: [125, 143], cols: [172, 181]}}   # 19 x 10 = 190 cells
  islands: {union: [west_island, east_island]}
sensors:
  interest: {about: next, region: islands}
  nemo:
    about: current
    scenario:
      cells: [[105, 155], [134, 176]]   # where Nemo can be, one per island
      initially_present: true
      disappear_rate: 0.004             # per second: in sight for 250 s on average
      appear_rate: 0.01                 # per second: back after 100 s on average
      seed: 7
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3800, lon: 149.1600, heading: 180}
iterator:
  sorter: distance
  arrival: rows
