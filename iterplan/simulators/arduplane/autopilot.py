"""The simulated ArduPlane: modes, mission execution, guided flight, failsafes, MAVLink handling.

:class:`Autopilot` is transport-free: ``handle(msg)`` takes a parsed MAVLink
message, ``step(dt)`` advances vehicle time, and everything the vehicle says
goes out through the ``send`` callback.  :class:`iterplan.simulators.arduplane.sim.ArduPlaneSimulator`
ties it to a socket and a clock.

The flight model is the runtime's :class:`runtime.vehicle.FixedWingModel`
(constant airspeed, bounded turn rate, L1 guidance), on an ENU frame centred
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
from iterplan.simulators.fixedwing import FixedWingModel
from runtime.vehicle import Pose

from . import fence
from .battery import Battery
from .commands import ABSOLUTE_FRAMES, CommandsMixin
from .mission import FENCE, MISSION, MissionItem, MissionProtocol
from .modes import (
    AUTO,
    CIRCLE,
    FBWA,
    GUIDED,
    LOITER,
    MANUAL,
    MODE_NAMES,
    RTL,
    SETTABLE_MODES,
    STABILISED_MODES,
    TAKEOFF,
)
from .params import Params
from .telemetry import Telemetry

G = 9.80665
BANK_LIMIT = math.radians(45.0)  # gives ArduPlane SITL's ~50 m circles at 22 m/s

SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6

C = mavlink  # MAV_CMD_* etc.
NAV_CMDS = {C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS,
            C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, C.MAV_CMD_NAV_LAND,
            C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_LOITER_TO_ALT}
CMD_LABELS = {  # AP_Mission's names, for "Mission: N name"
    C.MAV_CMD_NAV_WAYPOINT: "WP", C.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    C.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    C.MAV_CMD_NAV_LOITER_TIME: "LoitTime", C.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL", C.MAV_CMD_NAV_LAND: "Land",
    C.MAV_CMD_NAV_TAKEOFF: "Takeoff", C.MAV_CMD_NAV_LOITER_TO_ALT: "LoitAltitude",
    C.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed", C.MAV_CMD_DO_LAND_START: "LandStart", C.MAV_CMD_DO_JUMP: "Jump",
    C.MAV_CMD_DO_DIGICAM_CONTROL: "DigiCamCtrl", C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: "CamTrigDist",
}


class Autopilot(CommandsMixin):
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
        model_factory = model_factory or FixedWingModel
        self.grid = Grid(self.home[0], self.home[1], 1.0, 1, 1)
        cruise = self.params.cruise_speed()
        self.min_turn_radius = cruise * cruise / (G * math.tan(BANK_LIMIT))
        runway = math.radians(90.0 - self.home[3])
        self.model = model_factory(Pose(0.0, 0.0, runway), cruise, self.min_turn_radius, 0.0, 5.0)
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
        return 0.0 if self.on_ground else self.model.speed

    groundspeed = airspeed  # no wind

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
            self.text(SEV_INFO, "EKF3 IMU0 is using GPS")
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
                self._circle(self.east_north, self.min_turn_radius, True, self.rel_alt, kind="circle")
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
        speed = self.speed_cmd if self.speed_cmd is not None else self.cruise()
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

    # ============================================================ mission execution

    def _mission_item(self, seq: int) -> MissionItem | None:
        items = self.mission.items(MISSION)
        return items[seq] if 1 <= seq < len(items) else None

    def _mission_changed(self, mission_type: int) -> None:
        if mission_type == FENCE:
            self._fence_shapes = fence.shapes(self.mission.items(FENCE), self.to_local)
        if mission_type == MISSION:
            self._jumps.clear()
            items = self.mission.items(MISSION)
            if self.mission_current >= len(items):
                self.mission_current = 1 if len(items) > 1 else 0

    def _begin_takeoff(self, alt: float, seq: int | None) -> None:
        self.on_ground = False
        self._disarm_at = None
        runway = math.radians(90.0 - self.home[3])
        self.model.pose.heading = runway
        self.model.fly_heading(runway)
        self.model.set_altitude(alt)
        self._apply_speed()
        self._nav = {"kind": "takeoff", "alt": alt, "seq": seq}
        self.text(SEV_INFO, f"Takeoff to {alt:.0f}m")

    def _start_item(self, seq: int) -> None:
        """Begin mission item ``seq``: run DO items at once, then set up the next NAV item."""
        for _ in range(1000):  # bounded: a DO_JUMP loop without a NAV item must not hang
            item = self._mission_item(seq)
            if item is None:
                self._mission_complete()
                return
            self.mission_current = seq
            self.text(SEV_INFO, f"Mission: {seq} {CMD_LABELS.get(item.command, '?')}")
            if item.command in NAV_CMDS:
                self._set_mission_current(seq)
                self._start_nav(item)
                return
            nxt = self._do_command(item)
            self._reached(seq)
            seq = seq + 1 if nxt is None else nxt
        self._mission_complete()

    def _do_command(self, item: MissionItem) -> int | None:
        """Execute a DO item from the mission; return the next seq if it jumps."""
        cmd = item.command
        if cmd == C.MAV_CMD_DO_JUMP:
            target, repeat = int(item.param1), int(item.param2)
            done = self._jumps.get(item.seq, 0)
            if repeat < 0 or done < repeat:
                self._jumps[item.seq] = done + 1
                return target
        elif cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            self._change_speed(item.param2)
        elif cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if item.x in (1, 10_000_000):  # param5 "shoot", as int or as a scaled "latitude"
                self.trigger_camera()
        elif cmd == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            self._cam_trigger_dist = max(0.0, item.param1)
            self._cam_last_distance = self.model.distance
            if item.param3 == 1 and self._cam_trigger_dist > 0:
                self.trigger_camera()
        return None

    def _start_nav(self, item: MissionItem) -> None:
        cmd = item.command
        alt = self.rel_alt_of(item.frame, item.z)
        here = self.east_north
        if item.x == 0 and item.y == 0:
            target = here  # ArduPilot: a zero location means "here"
        else:
            target = self.to_local(item.lat, item.lon)
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            alt = alt or self.params["TKOFF_ALT"]
            if self.on_ground:
                return  # waits for arming: _ground_step starts the takeoff
            self._nav = {"kind": "takeoff", "alt": alt, "seq": item.seq}
            self.model.fly_heading(self.model.pose.heading)
            self.model.set_altitude(max(alt, self.rel_alt))
        elif cmd == C.MAV_CMD_NAV_WAYPOINT:
            self._nav = {"kind": "wp", "seq": item.seq, "target": target, "start": here}
            if math.hypot(target[0] - here[0], target[1] - here[1]) < 1.0:
                self.model.fly_heading(self.model.pose.heading)
            else:
                self.model.follow([here, target])
            self.model.set_altitude(alt if alt or item.z else self.rel_alt)
        elif cmd in (C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LOITER_TIME):
            r, cw = self.loiter_radius(item.param3)
            self._circle(target, r, cw, alt, kind="mission_loiter", seq=item.seq, cmd=cmd, turned=0.0,
                         since=None, last_heading=None)
        elif cmd == C.MAV_CMD_NAV_LOITER_TO_ALT:
            r, cw = self.loiter_radius(item.param2)
            self._circle(target, r, cw, alt, kind="mission_loiter", seq=item.seq, cmd=cmd, turned=0.0,
                         since=None, last_heading=None)
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            alt = self.params.rtl_altitude()
            r, cw = self.loiter_radius()
            self._circle((0.0, 0.0), r, cw, alt if alt >= 0 else self.rel_alt, kind="mission_loiter",
                         seq=item.seq, cmd=cmd, turned=0.0, since=None, last_heading=None)
        elif cmd == C.MAV_CMD_NAV_LAND:
            dist = math.hypot(target[0] - here[0], target[1] - here[1])
            self._nav = {"kind": "land", "seq": item.seq, "target": target, "start": here,
                         "alt0": self.rel_alt,
                         "dist0": max(dist, 1.0), "flared": False}
            if dist < 1.0:
                self.model.fly_heading(self.model.pose.heading)
            else:
                self.model.follow([here, target])

    def _mission_complete(self) -> None:
        # ArduPlane stays in AUTO and loiters over home at the RTL altitude
        self.text(SEV_INFO, "Returning to HOME")
        if self.on_ground:
            return
        alt = self.params.rtl_altitude()
        r, cw = self.loiter_radius()
        self._circle((0.0, 0.0), r, cw, alt if alt >= 0 else self.rel_alt, kind="auto_rtl")

    def _next_item(self, seq: int) -> None:
        self._reached(seq)
        if self.mode == AUTO:
            self._start_item(seq + 1)

    # ============================================================ navigation per step

    def _nav_step(self, dt: float) -> None:
        nav = self._nav
        kind = nav.get("kind")
        if kind == "takeoff":
            if self.model.altitude >= nav["alt"] - 0.5:
                self.text(SEV_INFO, f"Takeoff complete at {self.rel_alt:.2f}m")
                if nav.get("seq") is not None and self.mode == AUTO:
                    self._next_item(nav["seq"])
                else:
                    r, cw = self.loiter_radius()
                    self._circle(self.east_north, r, cw, nav["alt"], kind="loiter")
        elif kind == "wp":
            tx, ty = nav["target"]
            x, y = self.east_north
            dist = math.hypot(tx - x, ty - y)
            sx, sy = nav["start"]
            leg = math.hypot(tx - sx, ty - sy)
            passed = leg > 1.0 and ((x - sx) * (tx - sx) + (y - sy) * (ty - sy)) / leg >= leg
            if dist <= max(self.params["WP_RADIUS"], 1.0) or passed:
                self.text(SEV_INFO, f"Reached waypoint #{nav['seq']} dist {dist:.0f}m")
                self._next_item(nav["seq"])
        elif kind in ("guided", "mission_loiter", "rtl", "loiter", "circle", "auto_rtl"):
            self._circle_step(nav, dt)
        elif kind == "land":
            self._land_step(nav)
        elif kind == "glide":
            if self.model.altitude <= 0.05:
                self._touchdown()

    def _circle_step(self, nav: dict, dt: float) -> None:
        cx, cy = nav["centre"]
        x, y = self.east_north
        dx, dy = x - cx, y - cy
        dist = math.hypot(dx, dy)
        r = nav["radius"]
        if not nav["locked"]:
            # locked on: on the circle and flying along it
            h = self.model.pose.heading
            tx, ty = (dy, -dx) if nav["clockwise"] else (-dy, dx)
            along = (math.cos(h) * tx + math.sin(h) * ty) / max(dist, 1e-9)
            if abs(dist - r) <= max(0.1 * r, 8.0) and along > math.cos(math.radians(25)):
                nav["locked"] = True
                nav["since"] = self.t
                nav["last_heading"] = h
                if nav["kind"] == "guided" and nav.get("report", True):
                    self._reached(0)
            return
        if nav["kind"] != "mission_loiter":
            return
        h = self.model.pose.heading
        dh = (h - nav["last_heading"] + math.pi) % (2 * math.pi) - math.pi
        nav["last_heading"] = h
        nav["turned"] += abs(dh)
        cmd = nav["cmd"]
        item = self._mission_item(nav["seq"])
        done = False
        if cmd == C.MAV_CMD_NAV_LOITER_TURNS:
            done = nav["turned"] >= 2 * math.pi * max(item.param1 if item else 1, 0)
        elif cmd == C.MAV_CMD_NAV_LOITER_TIME:
            done = self.t - nav["since"] >= (item.param1 if item else 0)
        elif cmd == C.MAV_CMD_NAV_LOITER_TO_ALT:
            done = abs(self.model.altitude - self.model.target_altitude) < 1.0
        if done and self.mode == AUTO:
            self._next_item(nav["seq"])

    def _land_step(self, nav: dict) -> None:
        tx, ty = nav["target"]
        sx, sy = nav["start"]
        x, y = self.east_north
        leg = nav["dist0"]
        along = ((x - sx) * (tx - sx) + (y - sy) * (ty - sy)) / leg if leg > 1.0 else leg
        remaining = max(0.0, leg - along)
        # straight glide slope from where the approach began to the touchdown point
        self.model.set_altitude(max(0.0, nav["alt0"] * remaining / leg))
        flare_alt = self.params["LAND_FLARE_ALT"]
        if not nav["flared"] and self.model.altitude <= flare_alt:
            nav["flared"] = True
            self.text(SEV_INFO, f"Flare {self.rel_alt:.1f}m sink={-self.climb:.2f} "
                                f"speed={self.model.speed:.1f} "
                                f"dist={remaining:.1f}")
        if self.model.altitude <= 0.05 and self.model.target_altitude <= 0.05:
            self._touchdown()
            self._reached(nav["seq"])

    def _touchdown(self) -> None:
        self.on_ground = True
        self.model.altitude = 0.0
        self.model.set_altitude(0.0)
        self._nav = {"kind": "landed"}
        self._gliding = False
        if self.armed:
            self._disarm_at = self.t + max(0.0, self.params["LAND_DISARMDELAY"])

    # ============================================================ battery, failsafes, camera

    def force_low_battery(self, low: bool = True) -> None:
        """Pin the battery voltage below any sensible BATT_LOW_VOLT (or release it)."""
        self.battery.forced_low = low

    def _battery_step(self, dt: float) -> None:
        level = self.battery.update(dt, self.t, self.params, self.armed, self.on_ground, self._gliding,
                                    self.climb)
        if level:
            b = self.battery
            self.text(SEV_CRITICAL, f"Battery 1 is {level} {b.voltage:.2f}V used {b.consumed_mah:.0f} mAh")
            action = self.params["BATT_FS_CRT_ACT" if level == "critical" else "BATT_FS_LOW_ACT"]
            self._battery_action(int(action))

    def _landing(self) -> bool:
        return self._nav.get("kind") in ("land", "landed")

    def _battery_action(self, action: int) -> None:
        if action == 0 or self.on_ground or self._landing():
            return
        if action == 2 and self._jump_to_land_start():
            return
        if action == 3:  # terminate: motors off, fall
            self.text(SEV_CRITICAL, "Terminating")
            self.armed = False
            self._glide()
            return
        if self.mode != RTL:
            self.set_mode(RTL, "BATTERY_FAILSAFE")

    def _jump_to_land_start(self) -> bool:
        for it in self.mission.items(MISSION)[1:]:
            if it.command == C.MAV_CMD_DO_LAND_START:
                self.set_mode(AUTO, "BATTERY_FAILSAFE")
                self._start_item(it.seq)
                return True
        return False

    def _glide(self) -> None:
        self._gliding = True
        self._nav = {"kind": "glide"}
        self.model.fly_heading(self.model.pose.heading)
        self.model.set_altitude(0.0)

    def _failsafe_step(self) -> None:
        if self.params["FS_GCS_ENABL"] == 0 or self.gcs_seen_at is None:
            return
        silent = self.t - self.gcs_seen_at
        if self._fs_long:
            return
        if not self.armed or self.on_ground or self._landing():
            return
        if silent > self.params["FS_LONG_TIMEOUT"]:
            self._fs_long = True
            self.failsafe_at = self.t
            self.text(SEV_WARNING, "Failsafe. Long event on: type=3/reason=5")  # FAILSAFE_GCS, GCS_FAILSAFE
            action = int(self.params["FS_LONG_ACTN"])
            if self.mode in (AUTO, GUIDED, LOITER, 14):
                if action == 1:
                    self.set_mode(RTL, "GCS_FAILSAFE")
                elif action == 2:
                    self.set_mode(FBWA, "GCS_FAILSAFE")
                    self._glide()
                # 0: continue what it is doing
            elif self.mode in STABILISED_MODES or self.mode == CIRCLE:
                if action == 2:
                    self.set_mode(FBWA, "GCS_FAILSAFE")
                    self._glide()
                else:
                    self.set_mode(RTL, "GCS_FAILSAFE")

    def _fence_step(self) -> None:
        """On a new breach: report it, then FENCE_ACTION (0 report, 6 GUIDED to the return pt, else RTL)."""
        x, y = self.east_north
        mask = fence.breaches(self.params, x, y, self.rel_alt, self._fence_shapes)
        new = mask & ~self.fence_breach
        self.fence_breach = mask
        if not new or not self.armed or self.on_ground or self._landing():
            return
        self.text(SEV_CRITICAL, f"Fence Breached: {fence.describe(new)}")
        action = int(self.params["FENCE_ACTION"])
        if action == 0:
            return
        if action == 6:
            point = fence.return_point(self.mission.items(FENCE)) or (self.home[0], self.home[1])
            self.set_mode(GUIDED, "FENCE_BREACHED")
            self.guided_target(point[0], point[1], self.rel_alt)
        elif self.mode != RTL:
            self.set_mode(RTL, "FENCE_BREACHED")

    def _gcs_heartbeat(self) -> None:
        self.gcs_seen_at = self.t
        if self._fs_long:
            self._fs_long = False
            self.text(SEV_WARNING, "Failsafe. Long event off: reason=5")

    def trigger_camera(self) -> None:
        """Take a picture: CAMERA_FEEDBACK if a camera is configured (CAM1_TYPE != 0)."""
        if self.params["CAM1_TYPE"] == 0:
            return
        self._camera_images += 1
        yaw = self.heading_deg
        self._send(mavlink.MAVLink_camera_feedback_message(
            int(self.t * 1e6), 0, 0, self._camera_images, round(self.lat * 1e7), round(self.lon * 1e7),
            self.alt_msl, self.rel_alt, math.degrees(self.roll), math.degrees(self.pitch), yaw, 0.0,
            mavlink.CAMERA_FEEDBACK_PHOTO, self._camera_images))

    def _camera_step(self) -> None:
        if self._cam_trigger_dist > 0 and not self.on_ground:
            if self.model.distance - self._cam_last_distance >= self._cam_trigger_dist:
                self._cam_last_distance = self.model.distance
                self.trigger_camera()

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

    # ---------------------------------------------------------------- params

    def _param_value(self, name: str):
        p = self.params
        return mavlink.MAVLink_param_value_message(name.encode(), p[name], p.type_of(name), len(p.names()),
                                                   p.index(name))

    def _on_param_request_list(self, msg) -> None:
        for name in self.params.names():
            self._send(self._param_value(name))

    def _on_param_request_read(self, msg) -> None:
        names = self.params.names()
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return
            name = names[msg.param_index]
        if name in self.params:
            self._send(self._param_value(name))

    def _on_param_set(self, msg) -> None:
        name = _param_name(msg.param_id)
        if not self.params.set(name, msg.param_value):
            return  # ArduPilot stays silent about unknown names
        if name == "SYSID_THISMAV":
            self.on_sysid(int(self.params[name]))
        if name in ("AIRSPEED_CRUISE", "TRIM_ARSPD_CM") and self.speed_cmd is None:
            self._apply_speed()
        self._send(self._param_value(name))

    # ---------------------------------------------------------------- mission

    def _on_mission_item_int(self, msg) -> None:
        if msg.current in (2, 3) and getattr(msg, "mission_type", MISSION) == MISSION:
            self._guided_item(msg)
        else:
            self.mission.handle(msg)

    def _on_mission_item(self, msg) -> None:
        self._on_mission_item_int(msg)

    def _guided_item(self, msg) -> None:
        """MISSION_ITEM(_INT) current=2 (go to) / 3 (change altitude): GUIDED only, no mode change."""
        if self.mode != GUIDED:
            self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                           mavlink.MAV_MISSION_ERROR, MISSION))
            return
        item = MissionItem.from_msg(msg)
        alt = self.rel_alt_of(item.frame, item.z)
        if msg.current == 3:
            self.model.set_altitude(alt)
            if self._guided:
                self._guided["alt"] = alt
        else:
            lat, lon = (item.lat, item.lon) if (item.x or item.y) else (self.lat, self.lon)
            self.guided_target(lat, lon, alt if item.z else self.rel_alt)
        self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                       mavlink.MAV_MISSION_ACCEPTED, MISSION))

    def _on_mission_set_current(self, msg) -> None:
        self._set_current(msg.seq)

    def _set_current(self, seq: int) -> bool:
        if self._mission_item(seq) is None:
            return False
        self.mission_current = seq
        if self.mode == AUTO and not self.on_ground:
            self._start_item(seq)
        else:
            self._set_mission_current(seq)
        return True

    # ---------------------------------------------------------------- modes

    def _on_set_mode(self, msg) -> None:
        self.set_mode(int(msg.custom_mode))

    def _on_set_position_target_global_int(self, msg) -> None:
        # a plane takes only the altitude from this message (lat/lon are ignored)
        if self.mode != GUIDED or msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE:
            return
        alt = msg.alt - self.home[2] if msg.coordinate_frame in ABSOLUTE_FRAMES else msg.alt
        self.model.set_altitude(alt)
        if self._guided:
            self._guided["alt"] = alt



def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "ignore")
    return raw.split("\x00", 1)[0]
