# Fire patrol on a 7 x 7 grid like the paper's Fig. 1: columns A-G, rows 1-7,
# the UAV starting near A7. The orange patrol cells include C5, A2 and B2.
pattern: fire_patrol
name: fire_patrol
description: Patrol the orange cells of a 7 x 7 field (the paper's Fig. 1) and photograph fire.
workspace:
  grid:
    origin: {lat: -35.3650, lon: 149.1630}   # south-west corner, near ArduPilot SITL's home
    cell_size: 50                             # metres
    rows: 7                                   # row 0 = "7" ... row 6 = "1" (north is up)
    cols: 7                                   # col 0 = "A" ... col 6 = "G"
    heading: 90                               # columns run east, rows run north
regions:
  patrol_area:          # C5, A2, B2, E3, F3, F4
    cells: [[2, 2], [5, 0], [5, 1], [4, 4], [4, 5], [3, 5]]
sensors:
  patrol: {about: next, region: patrol_area}
  fire:
    about: current
    scenario: {cells: [[5, 1]]}   # fire at B2
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17             # m/s, as the paper's UAV
  min_turn_radius: 50   # m
  altitude: 100         # m above home
  takeoff: automatic
  landing: automatic
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator:
  sorter: distance
  arrival: free
