# Missing person near the patrol area of fire_patrol.yaml (the scenario of Zudaire,
# Nahabedian, Uchitel, "Assured Mission Adaptation of UAVs", ACM TAAS 2022): a person in
# a red jacket is reported near C5-E3; the UAV on patrol is switched in flight
# (`iterplan adapt RUNDIR tasks/missing_person.yaml`) to a find-nemo search of the cells
# around the report, and photographs the person while in sight. Same field (grid,
# origin, heading) as the fire patrol, so the running geofence and frame still hold.
pattern: find_nemo
name: missing_person
description: Search the cells around a reported missing person (red jacket) near the patrol area; photograph while in sight.
workspace:
  grid:
    origin: {lat: -35.3650, lon: 149.1630}
    cell_size: 50
    rows: 7
    cols: 7
    heading: 90
regions:
  reported_area: {rect: {rows: [1, 3], cols: [3, 5]}}   # D6-F4, next to C5 and E3
sensors:
  interest: {about: next, region: reported_area}
  nemo:
    about: current
    scenario:
      cells: [[2, 4]]             # the person, at E5
      initially_present: true
      disappear_rate: 0.01        # in sight for 100 s on average (walks under the trees)
      appear_rate: 0.5            # back in sight after 2 s on average
      seed: 3
actions:
  take_photo: {camera: mavlink}   # the red-jacket camera
vehicle:
  speed: 17
  min_turn_radius: 50
  altitude: 100
  takeoff: automatic
  landing: automatic
  home: {lat: -35.3650, lon: 149.1630, heading: 90}
iterator:
  sorter: distance
  arrival: free
adapt:
  when: after_location        # asap | after_location | after_round
  carry_over: []              # [done] would keep the patrol's Done set (same workspace)
