# Search and map: find a red target, then map every cell adjacent to one it was seen from (paper, V-B2).
name: search_and_map
summary: search for a target; once seen, map every cell adjacent to a cell it was seen from, then land
reference: Zudaire et al., Iterator-Based Temporal Logic Task Planning, section V-B2 (after Choi et al. 2016)
description: |
  Two modes. Search: visit every location the iterator offers and look for the
  target; each cell it is seen from is stored in a shared structure. When it is
  first seen, map_mode resets the iterator and mapping starts: the adjacency
  sensor says whether the offered location is next to a stored cell (its
  8-neighbourhood, the cell itself included); those are visited, searched and
  photographed. When the mapping pass is over the UAV lands (or loiters).
template: search_and_map.lts.j2
end: parameter
sensors:
  target:
    about: current
    label: red_target
    doc: is the target visible from where the UAV is
  adjacent:
    about: next
    label: adj
    doc: is the iterator's next location adjacent to a cell the target was seen from
actions:
  take_photo:
    doc: photograph a mapped cell
photo_action: take_photo
extra_labels:
  map_mode:
    controllable: true
    binding: {kind: iterator, op: reset, mode: map}
parameters:
  type: object
  additionalProperties: false
  properties:
    end:
      enum: [land, loiter]
      default: land
      description: what the UAV does once the map is complete
sim:
  done: {label: end_mission, count: 1, doc: the mission ends}
goals:
  safety: [SEARCH, ASK_TARGET_ONCE, SWITCH, SWITCH_WHEN_FOUND, SWITCH_ONCE, MAP, MAP_ARRIVED, MAP_ONLY,
           ONE_MAP_PASS, END_WHEN_MAPPED, ASK_ONCE, GO_ONLY_IF_YES, GO_ONCE, PHOTO_ONCE]
  assumption: [TARGET_SEEN, FINITE]
  liveness: [ENDS]
