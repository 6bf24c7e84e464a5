# Find Nemo: search regions of interest; stay and photograph while Nemo is in sight (paper, V-B1).
name: find_nemo
summary: keep searching the regions of interest; where Nemo is seen, stay and photograph until it is gone
reference: Zudaire et al., Iterator-Based Temporal Logic Task Planning, section V-B1 and Fig. 3 (after Kress-Gazit et al. 2009)
description: |
  Loops over the workspace forever. Locations in a region of interest are
  visited; there the plan asks the Nemo sensor, photographs each sighting and
  asks again, staying until the sensor says Nemo is gone, then resumes the search.
template: find_nemo.lts.j2
end: none
sensors:
  interest:
    about: next
    label: in_roi
    doc: is the iterator's next location in a region of interest
  nemo:
    about: current
    label: nemo
    doc: is Nemo in sight where the UAV is
actions:
  take_photo:
    doc: photograph Nemo
photo_action: take_photo
parameters:
  type: object
  additionalProperties: false
  properties: {}
sim:
  done: {label: no_next, count: 1, doc: one pass over every location}
goals:
  safety: [PHI1, PHI2, PHI3, PHI4, ASK_ONCE, GO_ONLY_IF_YES, GO_ONCE]
  assumption: [NEMO_LEAVES]
  liveness: [PHI0]
