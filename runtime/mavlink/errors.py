"""The MAVLink vehicle's errors: set-up errors are bad input (exit 2), flight errors stop the mission (exit 1).

``FlightError`` is also a ``runtime.layer.LayerError``: the mission runner
catches it as it catches every error of the hybrid layer, puts the vehicle in
its safe state and ends the mission with an error.
"""

from __future__ import annotations

from ..errors import InputError, MissionError
from ..layer import LayerError


class VehicleSetupError(InputError):
    """The flight cannot start: bad link, no heartbeat, not a plane, refused arm (exit 2)."""


class ConnectError(VehicleSetupError):
    """The connection string is bad or nothing answers on it."""


class NotAPlane(VehicleSetupError):
    """The vehicle is not a fixed-wing ArduPilot."""


class ArmRefused(VehicleSetupError):
    """The autopilot refused to arm (its STATUSTEXT says why)."""


class FlightError(LayerError, MissionError):
    """The flight cannot go on as planned; the runner puts the vehicle in its safe state (exit 1)."""


class CommandNotAcknowledged(FlightError):
    """A command got no acknowledgement after every retry, or was refused."""


class BatteryLow(FlightError):
    """The battery is low: the vehicle returns and lands."""


class LinkLost(FlightError):
    """The link stayed down longer than the runtime waits for it."""


class LandedWhilePaused(FlightError):
    """The aircraft disarmed on the ground while the plan was paused: whoever had it (the pilot, a
    failsafe's RTL, the operator) landed it, and there is nothing left to wait for."""


class OperatorStopped(FlightError):
    """The operator stopped the runtime (MAVProxy's ``module unload``): the aircraft is left circling."""


class GeofenceViolation(FlightError):
    """A guided target would leave the geofence."""
