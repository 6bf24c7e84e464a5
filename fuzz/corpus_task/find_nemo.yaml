# Find Nemo (paper, section V-B1 and Fig. 3): 437 regions of interest, the cells
# of two islands, out of 102 307 cells; Nemo appears and disappears at random.
# Sized for one battery of ArduPlane SITL's plane (3300 mAh, ~4.9 A: about 2050 s of
# flight to the 15 % at which fly returns): the east island lies south-east of home,
# 0.6 km from it (it lay 7 km away, at rows 180-198, cols 250-259: 14.6 km of transit),
# and Nemo is in sight for 50 s on average (it was 250 s: one stay lasted 469 s), so
# the flight takes some 1700-1900 s (issue 10, item 7; docs/flying.md "Battery").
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
  east_island: {rect: {rows: [60, 78], cols: [160, 169]}}     # 19 x 10 = 190 cells
  islands: {union: [west_island, east_island]}
sensors:
  interest: {about: next, region: islands}
  nemo:
    about: current
    scenario:
      cells: [[105, 155], [69, 164]]    # where Nemo can be, one per island
      initially_present: true
      disappear_rate: 0.02              # per second: in sight for 50 s on average
      appear_rate: 0.02                 # per second: back after 50 s on average
      seed: 9                           # in sight at most 96 and 141 s in a row before 2600 s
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
