"""ArduPlane flight-mode numbers (HEARTBEAT custom_mode) and the groups the simulator treats alike.

The table itself is pymavlink's, shared with the MAVLink vehicle (``runtime.mavlink.modes``).
"""

from runtime.mavlink.modes import AUTO, CIRCLE, FBWA, GUIDED, LOITER, MANUAL, MODE_NAMES, MODES, RTL, TAKEOFF

__all__ = ["AUTO", "CIRCLE", "FBWA", "GUIDED", "LOITER", "MANUAL", "MODES", "MODE_NAMES", "RTL", "SETTABLE_MODES",
           "STABILISED_MODES", "TAKEOFF"]

# modes a plane without Q_ENABLE can be put in by a GCS
SETTABLE_MODES = {0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12, 13, 15}
STABILISED_MODES = {0, 2, 3, 4, 5, 6, 7, 8}
