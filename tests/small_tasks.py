"""Small tasks the flight tests share: quick to fly on the built-in simulator and on SITL."""

ORDERED = """
pattern: ordered_patrol
name: ordered_small
workspace:
  grid: {origin: {lat: -35.3650, lon: 149.1630}, cell_size: 50, rows: 10, cols: 10, heading: 90}
parameters:
  locations: [[2, 2], [7, 4], [4, 8]]
actions:
  take_photo: {camera: mavlink}
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator: {sorter: distance, arrival: free}
"""
