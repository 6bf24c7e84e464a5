"""The runtime's vehicle over MAVLink, for an ArduPilot ArduPlane: see ``runtime.mavlink.vehicle``."""

from .config import MavlinkConfig, VehicleSpec, parse_connection
from .errors import (
    ArmRefused,
    BatteryLow,
    CommandNotAcknowledged,
    ConnectError,
    FlightError,
    GeofenceViolation,
    LinkLost,
    NotAPlane,
    VehicleSetupError,
)
from .guidance import Carrot
from .vehicle import MavlinkVehicle

__all__ = ["ArmRefused", "BatteryLow", "Carrot", "CommandNotAcknowledged", "ConnectError", "FlightError",
           "GeofenceViolation", "LinkLost", "MavlinkConfig", "MavlinkVehicle", "NotAPlane", "VehicleSetupError",
           "VehicleSpec", "parse_connection"]
