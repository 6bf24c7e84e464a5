"""What the MAVLink vehicle is told: its tuning knobs, what it takes from the plan, the connection string."""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..plan import Action, Plan
from ..workspace import grid_of, home_pose
from .errors import ConnectError, VehicleSetupError

_NET = re.compile(r"^(udp|udpin|udpout|tcp|tcpin):([A-Za-z0-9_.\-]+):(\d{1,5})$")
_SERIAL = re.compile(r"^(/dev/[^,\s]+|COM\d+)(,(\d+))?$")


@dataclass(frozen=True)
class MavlinkConfig:
    """The MAVLink vehicle's tuning knobs. Times are wall seconds where named so, else vehicle seconds."""

    baud: int | None = None
    source_system: int = 255          # our MAVLink system id (the autopilot's SYSID_MYGCS)
    source_component: int = 190
    heartbeat_timeout: float = 15.0   # wall s to wait for the first heartbeat
    ready_timeout: float = 120.0      # for a 3D fix, the EKF origin, a position and the home
    arm_deadline: float = 120.0       # for an armable autopilot (pre-arm checks, refusals retried)
    link_timeout: float = 2.0         # wall s of silence: the link is lost
    heartbeat_loss: float = 5.0       # no heartbeat for this long: the link is lost
    link_give_up: float = 300.0       # wall s of lost link before the mission is abandoned
    ack_timeout: float = 3.0          # per try, for a COMMAND_ACK
    ack_wall_min: float = 0.3         # ... and at least this many wall s (a fast SITL)
    retries: int = 3
    battery_low_percent: float = 15.0
    battery_low_voltage: float = 0.0  # 0: not checked
    carrot_lead: float | None = None  # default 2.5 x the turn radius
    position_rate: float = 10.0       # GLOBAL_POSITION_INT per second
    track_every: float = 1.0          # track sample period
    max_wait: float = 6 * 3600        # no vehicle event for this long: the plan is stuck
    stall_limit: float = 10.0         # wall s without a receive pass: our heartbeats stop
    failsafe_wait: float = 120.0      # for the autopilot's report that its failsafe is over


@dataclass(frozen=True)
class VehicleSpec:
    """What the MAVLink vehicle needs from the plan (read in one place: ``from_plan``)."""

    speed: float
    rho: float
    altitude: float
    takeoff: str        # automatic | manual
    landing: str        # automatic | manual
    grid: object        # runtime.geometry.Grid: the plan's local frame
    home: tuple[float, float, float]   # x, y, heading
    camera: dict        # the photo action's spec (camera, hook)

    @classmethod
    def from_plan(cls, plan: Plan) -> VehicleSpec:
        """The vehicle's part of a plan."""
        v = plan.vehicle
        actions = plan.actions
        action = actions.get("take_photo") or next((a for a in actions.values() if a != Action()), None) or Action()
        camera = {"camera": action.camera.value if action.camera else "mavlink"}
        if action.hook:
            camera["hook"] = action.hook
        return cls(speed=float(v.speed), rho=float(v.min_turn_radius), altitude=float(v.altitude),
                   takeoff=v.takeoff.value, landing=v.landing.value,
                   grid=grid_of(plan), home=tuple(home_pose(plan)), camera=camera)


def parse_connection(connect: str, baud: int | None = None) -> tuple[str, int]:
    """Validate a connection string; return (pymavlink device, baud).

    Accepted: ``udp:HOST:PORT`` (listen), ``udpin:``, ``udpout:``, ``tcp:HOST:PORT``
    (connect), ``tcpin:``, or a serial device ``/dev/ttyUSB0`` / ``/dev/ttyUSB0,57600`` / ``COM3``.
    """
    s = connect.strip()
    m = _NET.match(s)
    if m:
        port = int(m.group(3))
        if not 0 < port < 65536:
            raise ConnectError(f"connection string {connect!r}: port {port} out of range")
        return s, int(baud or 57600)
    m = _SERIAL.match(s)
    if m:
        return m.group(1), int(m.group(3) or baud or 57600)
    raise ConnectError(f"bad connection string {connect!r}: expected udp:HOST:PORT, udpin:HOST:PORT, "
                       "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device such as "
                       "/dev/ttyUSB0,57600")


def camera_hook(camera: dict):
    """The photo action's camera ("mavlink", "hook", "both") and its hook, loaded (or None)."""
    kind = camera.get("camera", "mavlink")
    if kind not in ("hook", "both"):
        return kind, None
    if not camera.get("hook"):
        raise VehicleSetupError(f"actions: camera '{kind}' needs a hook (module:function)")
    from ..sensors import SensorError, load_hook
    try:
        return kind, load_hook(camera["hook"])
    except SensorError as err:
        raise VehicleSetupError(str(err).replace("sensor hook", "camera hook")) from None
