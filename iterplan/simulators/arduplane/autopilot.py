"""The simulated ArduPlane: modes, mission execution, guided flight, failsafes, MAVLink handling.

:class:`Autopilot` is transport-free: ``handle(msg)`` takes a parsed MAVLink
message, ``step(dt)`` advances vehicle time, and everything the vehicle says
goes out through the ``send`` callback.  :class:`iterplan.simulators.arduplane.sim.ArduPlaneSimulator`
ties it to a socket and a clock.

The flight model is :class:`iterplan.simulators.arduplane.guidance.L1LoiterModel`, a
:class:`iterplan.simulators.fixedwing.FixedWingModel` whose loiters (GUIDED targets) follow
ArduPlane's L1 loiter law on SITL's airframe (calibrated on SITL flights: docs/flying.md "Turns";
its speed is the true airspeed, the parameters' the equivalent one), on an ENU frame centred
on home (equirectangular, :class:`runtime.geometry.Grid`).  Altitudes
inside are metres above home; the ground is flat at home altitude.

ArduPlane behaviour reproduced, quirks included (as observed on 4.7-dev SITL):

* NAV_TAKEOFF as a COMMAND_LONG/INT is refused (MAV_RESULT_UNSUPPORTED): on a
  plane only a mission item or TAKEOFF mode take off.
* MISSION_ITEM_INT with current=2 ("guided go-to") is accepted only in GUIDED;
  otherwise MISSION_ACK MAV_MISSION_ERROR and no mode change.
* Entering GUIDED first targets the current position, which is "reached" at
  once: a stale MISSION_ITEM_REACHED(0) follows every entry into GUIDED (sent
  on the next step, i.e. after the COMMAND_ACK).  A second MISSION_ITEM_REACHED(0)
  comes when the plane settles on the circle around the new target.
* GUIDED circles the target at max(|param3| or WP_LOITER_RAD, minimum turn
  radius); positive radius = clockwise, as ArduPlane.
* SET_POSITION_TARGET_GLOBAL_INT only changes the altitude (lat/lon ignored).
* DO_CHANGE_SPEED holds until the next mode change, which restores cruise.
* Link loss: with FS_GCS_ENABL=1 (ArduPlane's default is 0, so off), once a GCS
  heartbeat (from SYSID_MYGCS) has been seen, FS_LONG_TIMEOUT s of vehicle time
  without one trigger the long failsafe: FS_LONG_ACTN 0 continues in AUTO,
  GUIDED and LOITER and RTLs in the manual modes and CIRCLE; 1 is RTL; 2 glides
  (FBWA, throttle off).  RTL and TAKEOFF are left alone, as is a landing.
* Battery: voltage below BATT_LOW_VOLT for BATT_LOW_TIMER s (or remaining mAh
  below BATT_LOW_MAH) gives "Battery 1 is low ..." and BATT_FS_LOW_ACT
  (1 RTL, 2 land via DO_LAND_START, 3 terminate); likewise the critical level.
  ArduPlane ships with BATT_LOW_VOLT 0 and BATT_FS_LOW_ACT 0, so by default nothing happens.
* A change to the mode already in force is accepted and ignored (no re-entry:
  the DO_CHANGE_SPEED speed and the GUIDED target survive it).
* No STATUSTEXT for a mode change a GCS asks for (ArduPlane sends none; GCSs read
  the HEARTBEAT); texts for arming, takeoff, waypoints, landing, failsafes and
  fence breaches follow ArduPilot's wording where known.

Simplifications (deliberate deviations from ArduPlane):

* Flat earth at home altitude, no wind (airspeed = groundspeed), no ground roll:
  the takeoff climbs at 5 m/s from the runway threshold along the runway heading.
* Airspeed changes at once; the minimum turn radius is fixed at start from the
  cruise speed at a 45 degree bank (about 50 m at 22 m/s).
* Landing is a straight glide from where NAV_LAND starts to its point, then a
  stop at touchdown, then "Auto disarmed" after LAND_DISARMDELAY.
* Manual and stabilised modes fly wings-level (no RC input is simulated).
* CAM1_TYPE and other parameters take effect at once (ArduPilot needs a reboot
  for some).  Only the GCS failsafe exists (no RC, so no short failsafe).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from runtime.geometry import Grid
from runtime.vehicle import Pose

from .battery import Battery
from .commands import ABSOLUTE_FRAMES, CommandsMixin
from .failsafes import FailsafesMixin
from .guidance import EAS2TAS, L1LoiterModel
from .handlers import MessagesMixin
from .mission import MISSION, MissionItem, MissionProtocol
from .modes import (
    AUTO,
    CIRCLE,
    GUIDED,
    LOITER,
    MANUAL,
    MODE_NAMES,
    RTL,
    SETTABLE_MODES,
    TAKEOFF,
)
from .navigation import NAV_CMDS, NavigationMixin
from .params import Params
from .telemetry import SEV_INFO, Telemetry

C = mavlink  # MAV_CMD_* etc.
G = 9.80665
BANK_LIMIT = math.radians(45.0)  # CIRCLE mode's bank, and the turn limit of a custom model_factory

class Autopilot(CommandsMixin, NavigationMixin, FailsafesMixin, MessagesMixin):
    """ArduPlane's behaviour over MAVLink, in vehicle time.

    ``home`` = (lat, lon, alt MSL m, runway heading deg).  ``send(msg)`` emits a
    pymavlink message object.  ``gps_warmup`` is the vehicle time before a 3D
    fix; ``refuse_arming`` makes every arming attempt fail (for tests);
    ``low_battery`` starts with the battery forced low.
    """

    def __init__(self, home=(-35.363262, 149.165237, 584.0, 353.0), send=None, *,
                 params: Params | None = None,
                 gps_warmup: float = 5.0, refuse_arming: bool = False, low_battery: bool = False,
                 model_factory=None, on_sysid=None):
        self.home = tuple(float(v) for v in home)
        self.send = send or (lambda msg: None)
        self.params = params or Params()
        self.gps_warmup = gps_warmup
        self.refuse_arming = refuse_arming
        self.on_sysid = on_sysid or (lambda sysid: None)
        self.grid = Grid(self.home[0], self.home[1], 1.0, 1, 1)
        cruise = self.params.cruise_speed()
        runway = math.radians(90.0 - self.home[3])
        if model_factory is None:
            # ArduPlane's L1 loiter law on SITL's airframe (guidance.py); speeds are true airspeeds
            self.model = L1LoiterModel(Pose(0.0, 0.0, runway), cruise * EAS2TAS, None, 0.0, 5.0,
                                       period=self.params.get("NAVL1_PERIOD", 15.0),
                                       damping=self.params.get("NAVL1_DAMPING", 0.75),
                                       roll_limit_deg=self.params.roll_limit())
            self.tas = EAS2TAS
        else:
            self.model = model_factory(Pose(0.0, 0.0, runway), cruise, cruise * cruise / (G * math.tan(BANK_LIMIT)),
                                       0.0, 5.0)
            self.tas = 1.0
        # the smallest loiter radius taken as asked: ArduPlane takes any (the law and the roll limit
        # decide what is flown); a custom model keeps its own minimum
        self.min_turn_radius = 1.0 if self.tas != 1.0 else self.model.min_turn_radius
        self.t = 0.0
        self.mode = MANUAL
        self.armed = False
        self.on_ground = True
        self.gps_fix = False
        self.battery = Battery(capacity_mah=self.params.get("BATT_CAPACITY", 3300.0), forced_low=low_battery)
        self.speed_cmd: float | None = None  # DO_CHANGE_SPEED until the next mode change
        self.climb = 0.0
        self.turn_rate = 0.0
        self.throttle = 0
        self.mission = MissionProtocol(self._send, self._home_item, self._mission_changed)
        self.telemetry = Telemetry(self)
        self.mission_current = 0  # MISSION_CURRENT seq
        self.in_landing_sequence = False  # set by a DO_LAND_START reached; only a set-current clears it
        self._nav: dict = {}  # what the current mission item / mode is doing
        self._guided: dict = {}
        self._guided_radius = 0.0
        self._stale_reached = False
        self.gcs_seen_at: float | None = None
        self._fs_long = False
        self.failsafe_at: float | None = None  # vehicle time of the last long failsafe
        self._jumps: dict[int, int] = {}
        self._camera_images = 0
        self._cam_trigger_dist = 0.0
        self._cam_last_distance = 0.0
        self._greeted = False
        self._post_command = None  # runs after a COMMAND_ACK (replies ArduPilot sends after the ACK)
        self._disarm_at: float | None = None
        self._gliding = False
        self._fence_shapes: list = []
        self.fence_breach = 0  # bitmask of breached fence types
        self.fence_breach_count = 0

    # ============================================================ state views

    @property
    def time_boot_ms(self) -> int:
        return int(self.t * 1000) & 0xFFFFFFFF

    @property
    def east_north(self) -> tuple[float, float]:
        return self.model.pose.x, self.model.pose.y

    @property
    def lat(self) -> float:
        return float(self.grid.to_latlon(self.model.pose.x, self.model.pose.y)[0])

    @property
    def lon(self) -> float:
        return float(self.grid.to_latlon(self.model.pose.x, self.model.pose.y)[1])

    @property
    def rel_alt(self) -> float:
        return max(0.0, self.model.altitude)

    @property
    def alt_msl(self) -> float:
        return self.home[2] + self.rel_alt

    @property
    def airspeed(self) -> float:
        """Equivalent airspeed (what ArduPlane's airspeed parameters and commands mean)."""
        return 0.0 if self.on_ground else self.model.speed / self.tas

    @property
    def groundspeed(self) -> float:
        """True airspeed: no wind."""
        return 0.0 if self.on_ground else self.model.speed

    @property
    def heading_deg(self) -> float:
        """Compass heading, degrees clockwise from north."""
        return (90.0 - math.degrees(self.model.pose.heading)) % 360.0

    @property
    def vn(self) -> float:
        return self.groundspeed * math.sin(self.model.pose.heading)

    @property
    def ve(self) -> float:
        return self.groundspeed * math.cos(self.model.pose.heading)

    @property
    def roll(self) -> float:
        # right turn (negative ENU turn rate) is a positive, right-wing-down roll
        return 0.0 if self.on_ground else -math.atan(self.model.speed * self.turn_rate / G)

    @property
    def pitch(self) -> float:
        return 0.0 if self.on_ground else math.atan2(self.climb, max(self.model.speed, 1.0))

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))

    def nav_target_distance_bearing(self) -> tuple[float, float]:
        """(metres, compass degrees) to what the aircraft flies to: waypoint, circle centre, landing point."""
        nav = self._nav
        target = nav.get("target") or nav.get("centre")
        if target is None:
            return 0.0, self.heading_deg
        x, y = self.east_north
        dx, dy = target[0] - x, target[1] - y
        return math.hypot(dx, dy), math.degrees(math.atan2(dx, dy)) % 360.0

    def system_status(self) -> int:
        """HEARTBEAT system_status as ArduPlane: CRITICAL in a failsafe, ACTIVE flying, else STANDBY."""
        if self.t < 1.0:
            return mavlink.MAV_STATE_BOOT
        if self._fs_long or self.battery.failsafe:
            return mavlink.MAV_STATE_CRITICAL
        return mavlink.MAV_STATE_STANDBY if self.on_ground else mavlink.MAV_STATE_ACTIVE

    def cruise(self) -> float:
        return self.params.cruise_speed()

    def loiter_radius(self, requested: float = 0.0) -> tuple[float, bool]:
        """(radius, clockwise) for a requested signed radius; 0 means WP_LOITER_RAD."""
        r = requested if requested else self.params["WP_LOITER_RAD"]
        clockwise = r >= 0
        return max(abs(r), self.min_turn_radius), clockwise

    # ============================================================ output helpers

    def _send(self, msg) -> None:
        if msg is not None:
            self.send(msg)

    def text(self, severity: int, text: str) -> None:
        """STATUSTEXT, truncated to MAVLink's 50 characters."""
        self._send(mavlink.MAVLink_statustext_message(severity, text[:50].encode()))

    def _ack(self, msg, command: int, result: int) -> None:
        self._send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                       msg.get_srcComponent()))

    def _reached(self, seq: int) -> None:
        self._send(mavlink.MAVLink_mission_item_reached_message(seq))

    def _set_mission_current(self, seq: int) -> None:
        self.mission_current = seq
        self._send(self.mission_current_msg())

    def mission_current_msg(self):
        """MISSION_CURRENT with the MAVLink 2 total / mission_state fields, as ArduPilot 4.5+ fills them."""
        total = len(self.mission.items(MISSION)) - 1
        if total < 1:
            return mavlink.MAVLink_mission_current_message(self.mission_current, 65535,
                                                           mavlink.MISSION_STATE_NO_MISSION)
        if self.mode != AUTO:
            state = mavlink.MISSION_STATE_NOT_STARTED if self.on_ground else mavlink.MISSION_STATE_PAUSED
        elif self._nav.get("kind") in ("auto_rtl", "landed"):
            state = mavlink.MISSION_STATE_COMPLETE
        else:
            state = mavlink.MISSION_STATE_ACTIVE
        return mavlink.MAVLink_mission_current_message(self.mission_current, total, state)

    def _home_item(self) -> MissionItem:
        lat, lon, alt, _ = self.home
        return MissionItem(0, C.MAV_FRAME_GLOBAL, C.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                           int(round(lat * 1e7)), int(round(lon * 1e7)), alt)

    def to_local(self, lat: float, lon: float) -> tuple[float, float]:
        e, n = self.grid.to_local(lat, lon)
        return float(e), float(n)

    def rel_alt_of(self, frame: int, z: float) -> float:
        """Altitude above home of a coordinate in ``frame``."""
        return z - self.home[2] if frame in ABSOLUTE_FRAMES else z

    # ============================================================ time

    def step(self, dt: float) -> None:
        """Advance vehicle time by ``dt`` seconds: sensors, navigation, failsafes, telemetry."""
        self.t = round(self.t + dt, 9)  # no drift from summing 0.05s
        if not self.gps_fix and self.t >= self.gps_warmup:
            self.gps_fix = True
            self.text(SEV_INFO, "GPS 1: detected u-blox")
            self.text(SEV_INFO, "EKF3 IMU0 origin set")
            self.text(SEV_INFO, "EKF3 IMU0 is using GPS")
            self._send(self.telemetry.build("GPS_GLOBAL_ORIGIN"))
            self._send(self.telemetry.build("HOME_POSITION"))
        if self._stale_reached:
            self._stale_reached = False
            self._reached(0)
        alt0 = self.model.altitude
        if self.on_ground:
            self._ground_step()
            self.turn_rate = 0.0
        else:
            self.model.step(dt)
            self.turn_rate = self.model.turn_rate if hasattr(self.model, "turn_rate") else 0.0
            self._nav_step(dt)
        self.climb = (self.model.altitude - alt0) / dt if not self.on_ground else 0.0
        self.throttle = 55 if self.armed and not self.on_ground and not self._gliding else 0
        self._battery_step(dt)
        self._failsafe_step()
        self._fence_step()
        self._camera_step()
        self.mission.tick()
        for msg in self.telemetry.tick(self.t):
            self._send(msg)

    def _ground_step(self) -> None:
        if self._disarm_at is not None and self.t >= self._disarm_at:
            self._disarm_at = None
            if self.armed:
                self.text(SEV_INFO, "Auto disarmed")
                self._disarm()
        if not self.armed:
            return
        if self.mode == TAKEOFF:
            self._begin_takeoff(self.params["TKOFF_ALT"], None)
        elif self.mode == AUTO:
            item = self._mission_item(self.mission_current)
            if item is not None and item.command not in NAV_CMDS:
                self._start_item(item.seq)  # DO items first, up to the first NAV item
                item = self._mission_item(self.mission_current)
            if item is not None and item.command == C.MAV_CMD_NAV_TAKEOFF:
                # a plane takes off only from a NAV_TAKEOFF item (or TAKEOFF mode)
                alt = self.rel_alt_of(item.frame, item.z) or self.params["TKOFF_ALT"]
                self.text(SEV_INFO, f"Mission: {item.seq} Takeoff")
                self._begin_takeoff(alt, item.seq)

    # ============================================================ modes

    def set_mode(self, mode: int, reason: str = "GCS") -> bool:
        """Switch flight mode (False if this plane has no such mode)."""
        if mode not in SETTABLE_MODES:
            return False
        if mode == self.mode:
            return True  # ArduPlane ignores a change to the current mode: no re-entry, speed kept
        self.mode = mode
        self._gliding = False
        if self.speed_cmd is not None:
            self.speed_cmd = None  # every mode change restores the cruise speed
        self._apply_speed()
        if mode == GUIDED:
            self._enter_guided()
        elif mode == AUTO:
            self._enter_auto()
        elif mode == RTL:
            self._enter_rtl()
        elif mode == LOITER:
            if not self.on_ground:
                r, cw = self.loiter_radius()
                self._circle(self.east_north, r, cw, self.rel_alt, kind="loiter")
        elif mode == CIRCLE:
            if not self.on_ground:
                # ArduPlane's CIRCLE is a gentle banked turn, no position target
                radius = self.cruise() ** 2 / (G * math.tan(BANK_LIMIT))
                self._circle(self.east_north, max(radius, self.min_turn_radius), True, self.rel_alt, kind="circle")
        elif mode == TAKEOFF:
            if not self.on_ground:
                alt = max(self.rel_alt, self.params["TKOFF_ALT"])
                r, cw = self.loiter_radius()
                self._circle(self.east_north, r, cw, alt, kind="loiter")
        else:  # manual and stabilised modes: wings level, hold heading and height
            if not self.on_ground:
                self._nav = {"kind": "heading"}
                self.model.fly_heading(self.model.pose.heading)
                self.model.set_altitude(self.rel_alt)
        return True

    def _apply_speed(self) -> None:
        speed = (self.speed_cmd if self.speed_cmd is not None else self.cruise()) * self.tas
        if speed > 0 and abs(self.model.speed - speed) > 1e-9:
            self.model.set_speed(speed)

    def _circle(self, centre, radius, clockwise, alt, kind="loiter", **extra) -> None:
        self._nav = {"kind": kind, "centre": (float(centre[0]), float(centre[1])), "radius": radius,
                     "clockwise": clockwise, "locked": False, **extra}
        self.model.loiter(self._nav["centre"], radius, clockwise)
        self.model.set_altitude(alt)

    def _enter_guided(self) -> None:
        # ArduPlane first aims at where it is: "reached" at once (the stale REACHED)
        self._stale_reached = True
        self._guided = {}
        self._guided_radius = 0.0
        if not self.on_ground:
            r, cw = self.loiter_radius()
            # that first target was already reported (stale): no second REACHED for it
            self._circle(self.east_north, r, cw, self.rel_alt, kind="guided", report=False)

    def guided_target(self, lat: float, lon: float, alt: float, radius: float = 0.0) -> None:
        """Fly to (lat, lon) at ``alt`` m above home and circle it (GUIDED).

        A non-zero signed ``radius`` (DO_REPOSITION param3) holds for later targets too,
        until GUIDED is left, as in ArduPlane; zero means the last one or WP_LOITER_RAD.
        """
        if radius:
            self._guided_radius = radius
        r, cw = self.loiter_radius(self._guided_radius)
        self._guided = {"lat": lat, "lon": lon, "alt": alt, "radius": r}
        if not self.on_ground:
            self._circle(self.to_local(lat, lon), r, cw, alt, kind="guided")

    def _enter_rtl(self) -> None:
        if self.on_ground:
            return
        alt = self.params.rtl_altitude()
        if alt < 0:
            alt = self.rel_alt
        rr = self.params.get("RTL_RADIUS", 0)
        r, cw = self.loiter_radius(rr)
        self._circle((0.0, 0.0), r, cw, alt, kind="rtl")

    def _enter_auto(self) -> None:
        items = self.mission.items(MISSION)
        if self.mission_current < 1 or self.mission_current >= len(items):
            self.mission_current = 1
        if self.on_ground:
            self._set_mission_current(self.mission_current)
            return
        self._start_item(self.mission_current)

    # ============================================================ arming

    def arm(self, force: bool = False) -> tuple[bool, str]:
        """Try to arm; (ok, reason)."""
        if self.armed:
            return True, ""
        if self.refuse_arming and not force:
            return False, "PreArm: simulator set to refuse arming"
        if not force and self.params["ARMING_CHECK"] != 0 and not self.gps_fix:
            return False, "PreArm: GPS 1: Bad fix"
        if self.mode == RTL and not force:
            return False, "Arm: RTL mode not armable"
        if self.in_landing_sequence and not force and self.params["ARMING_CHECK"] != 0:
            return False, "PreArm: In landing sequence"
        self.armed = True
        self.battery.below_since = None
        if self.on_ground and math.hypot(*self.east_north) > 1.0:
            self._set_home(None)  # ArduPilot sets home where it arms
        self.text(SEV_INFO, "Throttle armed")
        return True, ""

    def _disarm(self) -> None:
        self.armed = False
        self._disarm_at = None
        self.text(SEV_INFO, "Throttle disarmed")

    # ============================================================ MAVLink input

    def handle(self, msg) -> None:
        """Act on one parsed MAVLink message from a ground station."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        target = getattr(msg, "target_system", 0)
        sysid = int(self.params["SYSID_THISMAV"])
        if kind != "HEARTBEAT" and target not in (0, sysid):
            return
        if not self._greeted:
            self._greeted = True
            self.text(SEV_INFO, "ArduPlane V4.7.0-dev (iterplan mavsim)")
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is not None:
            handler(msg)
        elif kind.startswith("MISSION_"):
            self.mission.handle(msg)

    def _on_heartbeat(self, msg) -> None:
        if msg.get_srcSystem() == int(self.params["SYSID_MYGCS"]):
            self._gcs_heartbeat()
