"""The closed vocabularies of the plan contract (``runtime.plan``), as string enums.

Each member's value is what ``NAME.plan.json`` spells; a ``StrEnum`` compares
equal to its value, so ``binding.kind == "sensor"`` and ``BindingKind.SENSOR``
are the same test. ``runtime.plan`` re-exports them all.
"""

from __future__ import annotations

from enum import StrEnum


class End(StrEnum):
    """How the mission ends."""

    NONE = "none"
    LAND = "land"
    LOITER = "loiter"


class About(StrEnum):
    """What a sensor asks about: the iterator's next location or where the UAV is."""

    NEXT = "next"
    CURRENT = "current"


class Answer(StrEnum):
    """Which label of a sensor a binding is: the query or one of its answers."""

    QUERY = "query"
    YES = "yes"
    NO = "no"


class BindingKind(StrEnum):
    """What part of the hybrid layer a label drives."""

    ITERATOR = "iterator"
    SENSOR = "sensor"
    ACTION = "action"
    CAPABILITY = "capability"
    END = "end"


class WorkspaceKind(StrEnum):
    """A whole grid, or the cells of a grid whose centres lie in a polygon."""

    GRID = "grid"
    POLYGON = "polygon"


class RegionKind(StrEnum):
    """How a region is described (never as a list of its cells when large)."""

    RECT = "rect"
    CELLS = "cells"
    POLYGON = "polygon"
    ALL = "all"
    UNION = "union"


class SensorSource(StrEnum):
    """Where a sensor's answers come from."""

    REGION = "region"
    CELLS = "cells"
    ADJACENT_TO = "adjacent_to"
    SCENARIO = "scenario"
    HOOK = "hook"


class Mode(StrEnum):
    """Take-off and landing: by the autopilot or by the pilot."""

    AUTOMATIC = "automatic"
    MANUAL = "manual"


class Camera(StrEnum):
    """How a photo is taken."""

    MAVLINK = "mavlink"
    HOOK = "hook"
    BOTH = "both"


class Sorter(StrEnum):
    """The iterator's order (see ``runtime.sorters``)."""

    DISTANCE = "distance"
    EUCLIDEAN = "euclidean"
    RANDOM = "random"
    LAST = "last"
    GIVEN = "given"


class Words(StrEnum):
    """Path words of the motion planner: the paper's four CSC words, or all six Dubins words."""

    CSC = "csc"
    DUBINS = "dubins"


class ArrivalKind(StrEnum):
    """How the UAV arrives at a location."""

    FREE = "free"
    ROWS = "rows"
    COLS = "cols"
    HEADING = "heading"


class Ideal(StrEnum):
    """How the summary computes the ideal mission length (``runtime.ideal``)."""

    LOOP = "loop"
    COVER = "cover"
