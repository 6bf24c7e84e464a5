"""ArduPlane's flight modes (HEARTBEAT ``custom_mode``), from pymavlink's table, and MAVLink names.

One table for the MAVLink vehicle and the built-in simulator
(``iterplan.simulators.arduplane.modes``).
"""

from __future__ import annotations

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

MODE_NAMES: dict[int, str] = dict(mavutil.mode_mapping_bynumber(mavlink.MAV_TYPE_FIXED_WING))
MODES: dict[str, int] = {name: number for number, name in MODE_NAMES.items()}

MANUAL, CIRCLE, FBWA = MODES["MANUAL"], MODES["CIRCLE"], MODES["FBWA"]
AUTO, RTL, LOITER, TAKEOFF, GUIDED = MODES["AUTO"], MODES["RTL"], MODES["LOITER"], MODES["TAKEOFF"], MODES["GUIDED"]


def mode_name(mode: int | None) -> str:
    """A mode's name (ArduPlane numbering), or its number."""
    return MODE_NAMES.get(mode, str(mode))


def command_name(cmd: int) -> str:
    """MAV_CMD name of a command id."""
    entry = mavlink.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else f"command {cmd}"


def result_name(result) -> str:
    """MAV_RESULT name (or "no answer")."""
    if result is None:
        return "no answer"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


def mission_result_name(result) -> str:
    """MAV_MISSION_RESULT name."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else str(result)
