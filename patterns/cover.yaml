# Cover: visit every cell of a region once, then land or loiter (paper, section V-B4).
name: cover
summary: visit every cell of a region once, photograph it, then land (or loiter)
reference: Zudaire et al., Iterator-Based Temporal Logic Task Planning, section V-B4 and Fig. 4c-d
description: |
  One pass over the workspace. For each location the iterator offers, the plan
  asks the cover sensor whether it is to be covered; if so it flies there and
  takes a photo. When the iterator is exhausted the UAV lands (or loiters).
template: cover.lts.j2
end: parameter
sensors:
  cover:
    about: next
    label: in_c
    doc: is the iterator's next location in the region to cover
actions:
  take_photo:
    doc: photograph the covered location
photo_action: take_photo
parameters:
  type: object
  additionalProperties: false
  properties:
    end:
      enum: [land, loiter]
      default: land
      description: what the UAV does once every cell is covered
sim:
  done: {label: end_mission, count: 1, doc: the mission ends}
  ideal: cover
goals:
  safety: [PHI1, PHI2, ONCE, END_WHEN_DONE, ASK_ONCE, GO_ONLY_IF_YES, GO_ONCE, PHOTO_ONCE]
  assumption: [FINITE]
  liveness: [ENDS]
