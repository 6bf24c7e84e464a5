"""The labels of a spec: those the templates emit for the plan, and those a task's sensors add.

A task introduces labels through its sensors' ``label`` stems (a sensor about
the next location with stem ``in_p`` makes ``is_next_in_p``, ``yes_next_in_p``
and ``no_next_in_p``; one about the current location with stem ``fire`` makes
``fire``, ``yes_fire`` and ``no_fire``). Such a label must be none of the
labels the plan reserves (``RESERVED``: the iterator's, the capabilities', the
end's; the pattern's actions and extra labels), and no two sensors may make the
same label: a sensor whose answer is ``arrived`` would let the controller
"arrive" without flying.
"""

from __future__ import annotations

# Every label the templates emit besides the sensors' and the pattern's own, with what it means.
RESERVED = {
    "takeoff": "the take-off command",
    "airborne": "the end of the take-off",
    "has_next": "the iterator's has-next query",
    "yes_next": "the iterator's answer: there is a next location",
    "no_next": "the iterator's answer: there is no next location",
    "remove_next": "the iterator's remove-next command",
    "reset_iterator": "the iterator's reset command",
    "go_next": "the fly-to-the-next-location command",
    "arrived": "the UAV's arrival at the next location",
    "land": "the landing command",
    "landed": "the end of the landing",
    "loiter": "the loiter command",
    "end_mission": "the end of the mission",
}


def sensor_label_names(about: str, stem: str) -> tuple[str, str, str]:
    """(query, yes, no) labels of a sensor about ``about`` (next or current) with label ``stem``."""
    if about == "next":
        return f"is_next_{stem}", f"yes_next_{stem}", f"no_next_{stem}"
    return stem, f"yes_{stem}", f"no_{stem}"


def reserved_labels(pattern) -> dict[str, str]:
    """Label -> what it stands for: every label of ``pattern``'s spec no sensor may make."""
    out = dict(RESERVED)
    for action in pattern.actions:
        out[action] = f"pattern {pattern.name}'s action"
    for label in pattern.extra_labels:
        out[label] = f"pattern {pattern.name}'s label"
    return out
