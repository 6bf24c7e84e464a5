# Cover (paper, section V-D and Fig. 4c-d): 61 contiguous cells to cover in a
# universe of 713 cells (23 x 31), then land.
pattern: cover
name: cover
description: Cover 61 contiguous cells of a 713-cell field once, photographing each, then land.
workspace:
  grid:
    origin: {lat: -35.3700, lon: 149.1550}
    cell_size: 50
    rows: 23
    cols: 31
    heading: 90
regions:
  field:
    cells: [
      [8, 10], [8, 11], [8, 12], [8, 13], [8, 14], [8, 15], [8, 16], [8, 17], [8, 18], [8, 19],
      [9, 10], [9, 11], [9, 12], [9, 13], [9, 14], [9, 15], [9, 16], [9, 17], [9, 18], [9, 19],
      [10, 10], [10, 11], [10, 12], [10, 13], [10, 14], [10, 15], [10, 16], [10, 17], [10, 18], [10, 19],
      [11, 10], [11, 11], [11, 12], [11, 13], [11, 14], [11, 15], [11, 16], [11, 17], [11, 18], [11, 19],
      [12, 10], [12, 11], [12, 12], [12, 13], [12, 14], [12, 15], [12, 16], [12, 17], [12, 18], [12, 19],
      [13, 10], [13, 11], [13, 12], [13, 13], [13, 14], [13, 15], [13, 16], [13, 17], [13, 18], [13, 19],
      [14, 14]]
sensors:
  cover: {about: next, region: field}
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator:
  sorter: distance
  arrival: rows
parameters:
  end: land
