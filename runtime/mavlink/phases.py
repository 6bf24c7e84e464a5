"""The phases of a flight, as the MAVLink vehicle's state machine moves through them.

    GROUND -> TAKEOFF (automatic) | MANUAL_TAKEOFF (the pilot hands over in GUIDED)
           -> FLYING -> GO (a go-to) | LOITER (circling where it was) | STAY (circling a location)
           -> LANDING (automatic) | RTL (manual landing, safe state) -> LANDED
"""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    """Where the flight is. The values are what the journal stores."""

    GROUND = "ground"
    TAKEOFF = "takeoff"
    MANUAL_TAKEOFF = "manual_takeoff"
    FLYING = "flying"
    GO = "go"
    LOITER = "loiter"
    STAY = "stay"
    LANDING = "landing"
    RTL = "rtl"
    LANDED = "landed"


ON_GROUND = frozenset({Phase.GROUND, Phase.LANDED})
RETURNING = frozenset({Phase.LANDING, Phase.RTL})
GUIDED_PHASES = frozenset({Phase.GO, Phase.LOITER, Phase.STAY})     # the plan flies in GUIDED
CIRCLING = frozenset({Phase.LOITER, Phase.STAY})
IN_FLIGHT_PLAN = frozenset({Phase.TAKEOFF, Phase.FLYING}) | GUIDED_PHASES   # a breach stops the mission
