"""What the runtime knows of a vehicle: its pose, and the operations it asks of one.

The hybrid layer and the mission drive any vehicle through the ``Vehicle``
protocol; the simulators (``iterplan.simulators``) and the MAVLink vehicle
(``runtime.mavlink``) implement it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi


@dataclass(slots=True)
class Pose:
    """Position in metres (local ENU) and heading in radians CCW from east."""

    x: float
    y: float
    heading: float


def wrap_pi(angle: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


