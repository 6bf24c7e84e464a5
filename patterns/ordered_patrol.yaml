# Ordered patrol: visit n locations in a given order, forever (paper, section V-B3).
name: ordered_patrol
summary: patrol n locations in a given order, forever, photographing each
reference: Zudaire et al., Iterator-Based Temporal Logic Task Planning, section V-B3 and Fig. 4a-b (after Menghi et al. 2019)
description: |
  One next-location sensor per patrol location says whether the iterator's
  next location is that one. The plan asks only the sensor of the current
  target, flies there when it says yes, photographs, resets the iterator and
  searches for the next target. The worst case for an iterator: with the
  `last` sorter every target is offered after every other location.
template: ordered_patrol.lts.j2
end: none
sensors:
  at:
    about: next
    label: at
    indexed_by: locations
    doc: is the iterator's next location patrol location i
actions:
  take_photo:
    doc: photograph the patrol location
photo_action: take_photo
parameters:
  type: object
  additionalProperties: false
  required: [locations]
  properties:
    locations:
      type: array
      description: the patrol locations, in order, as [row, col] cells (1 to 8)
      minItems: 1
      maxItems: 8
      uniqueItems: true
      x-cells: true
      items:
        type: array
        items: {type: integer, minimum: 0}
        minItems: 2
        maxItems: 2
checks:
  - when: "parameters.locations | length > 4"
    path: parameters.locations
    warning: "{{ parameters.locations | length }} ordered locations: synthesis grows as 2^n in the number of ordered locations (paper, section V-C)"
sim:
  # One loop: arrive at location 1, then 2 .. n, then at 1 again.
  done: {label: arrived, count: "parameters.locations | length + 1", doc: one loop of the patrol}
  ideal: loop
goals:
  safety: [{name: ORDER, when: "n > 1"}, PHI1, PHI2, RESET_AFTER_VISIT, RESET_ONLY_AFTER_VISIT, ASK_ONCE, GO_ONLY_IF_YES, GO_ONCE, PHOTO_ONCE]
  assumption: ["FAIR[i]"]
  liveness: ["VISIT[i]"]
