# Fire patrol: the running example of the paper (section III-C, Fig. 1 and 2).
name: fire_patrol
summary: patrol every cell of a region and photograph the cells where fire is detected
reference: Zudaire et al., Iterator-Based Temporal Logic Task Planning, section III-C
description: |
  Loops over the workspace forever. For each location the iterator offers, the
  plan asks the patrol sensor whether it must be patrolled; if so it flies
  there, asks the fire sensor, and takes a photo exactly when there is fire.
template: fire_patrol.lts.j2
end: none
sensors:
  patrol:
    about: next
    label: in_p
    doc: is the iterator's next location in the patrol area (is.next.inP?)
  fire:
    about: current
    label: fire
    doc: is there fire where the UAV is (fire?)
actions:
  take_photo:
    doc: photograph the current location
photo_action: take_photo
parameters:
  type: object
  additionalProperties: false
  properties: {}
sim:
  # `iterplan sim --until done`: one patrol of the whole workspace.
  done: {label: no_next, count: 1, doc: one pass over every location}
goals:
  safety: [PHI1, PHI2]
  liveness: [PHI0]
