"""What the runtime knows of a vehicle: its pose, and the operations it asks of one.

The hybrid layer and the mission drive any vehicle through the ``Vehicle``
protocol; the simulators (``iterplan.simulators``) and the MAVLink vehicle
(``runtime.mavlink``) implement it. Optional capabilities are sub-protocols:
``ResumableVehicle`` (the flight journal: ``runtime.journal``) and
``FlightVehicle`` (a real aircraft behind a link: ``runtime.flight``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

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




# ---- the operations the runtime asks of a vehicle ------------------------------------------------------


Track = list[tuple[float, float, float, float, float]]   # t, x, y, altitude, heading


@runtime_checkable
class Vehicle(Protocol):
    """What the hybrid layer, the interpreter and the mission use on every vehicle.

    Times are mission seconds in the vehicle's own clock (simulated time, or
    the autopilot's ``time_boot_ms``); positions are the plan's local metres.
    """

    events: deque[str]   # uncontrollable vehicle events for the plan: airborne, arrived, landed
    track: Track         # sampled flown track
    distance: float      # metres flown

    @property
    def altitude(self) -> float:
        """Height above home, metres."""

    def now(self) -> float:
        """Mission time, seconds."""

    def pose(self) -> Pose:
        """Where the UAV is."""

    def takeoff(self) -> None:
        """Take off (the plan's way); ``airborne`` when at the cruise altitude."""

    def go(self, path, target, radius: float) -> None:
        """Fly ``path``; ``arrived`` when passing within ``radius`` of ``target``."""

    def land(self, path=None) -> None:
        """Return and land; ``landed`` on the ground. ``path``: a way back round no-fly regions to fly
        first (``runtime.avoid``), given only when the plan has some."""

    def loiter(self) -> None:
        """Circle where the UAV is."""

    def circle(self, centre) -> None:
        """Stay over ``centre`` (x, y): circle it until told otherwise."""

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of vehicle time pass, flying on."""

    def photo(self) -> None:
        """Trigger the camera."""

    def safe_state(self, why: str) -> None:
        """Stop acting on the plan and put the UAV somewhere safe."""

    def spend(self, seconds: float) -> None:
        """The runtime computed for ``seconds``: the UAV flies on meanwhile."""

    def wait_event(self, deadline: float | None = None) -> None:
        """Let time pass until ``events`` is not empty, or mission time ``deadline``."""

    def finish(self) -> None:
        """The mission is over: close the track where the UAV is."""


@runtime_checkable
class ResumableVehicle(Vehicle, Protocol):
    """A vehicle whose flight outlives the runtime: the journal saves and restores it."""

    phase: object   # where the flight is (a hashable value: the journal saves when it changes)

    def start_clock(self, offset: float = 0.0) -> None:
        """Mission time 0 (plus ``offset``) is now."""

    def snapshot(self) -> dict:
        """What a resumed runtime needs to carry on (JSON-able)."""

    def restore(self, snap: dict) -> None:
        """Carry on from ``snapshot()``'s dict."""

    def photo_taken(self, record: dict) -> None:
        """The layer's record of a photo (for a camera hook)."""


@runtime_checkable
class FlightVehicle(ResumableVehicle, Protocol):
    """A real aircraft behind a link: set up, flown with a journal, brought home (``runtime.flight``)."""

    armed: bool
    home_xy: tuple[float, float]
    home_latlon: tuple[float, float] | None   # the autopilot's home (HOME_POSITION)

    @property
    def mode_name(self) -> str:
        """The autopilot's flight mode."""

    @property
    def paused(self) -> str | None:
        """Why the plan is paused, or None."""

    def connect(self) -> None:
        """Open the link and wait until the vehicle is ready to fly."""

    def close(self) -> None:
        """Close the link (idempotent)."""

    def latlon(self, x: float, y: float) -> tuple[float, float]:
        """The plan's local metres to latitude and longitude."""

    def landing_points(self) -> list[tuple[float, float]]:
        """Local (x, y) of the landing approach, far first, then home."""

    def climb_out_points(self) -> list[tuple[float, float]]:
        """Local (x, y) of the take-off's climb-out along the aircraft's heading, to its loiter."""

    def local(self, lat: float, lon: float) -> tuple[float, float]:
        """Latitude and longitude to the plan's local metres."""

    def fetch_params(self, timeout: float = 60.0) -> dict[str, float]:
        """The autopilot's parameters."""

    def upload_fence(self, fence) -> None:
        """Upload the geofence and enable it."""

    def prepare_mission(self) -> None:
        """Upload the take-off and landing mission."""

    def wait_disarmed(self) -> bool:
        """If armed on the ground after a landing, wait for the autopilot's disarm; True if disarmed."""

    def return_home(self) -> None:
        """After the plan: bring the aircraft home as the plan says."""

    def wait_landed(self, timeout: float = 1800.0) -> str:
        """Wait for the landing; how the aircraft ended."""

    def request_pause(self) -> None:
        """Ask the plan to pause (from any thread)."""

    def request_resume(self) -> None:
        """Ask a paused plan to go on (from any thread)."""

    def request_stop(self) -> None:
        """Ask the plan to end with the aircraft circling (from any thread); the operator has it."""
