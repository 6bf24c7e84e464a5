r"""The runtime's vehicle interface over MAVLink, for an ArduPilot ArduPlane (SITL or hardware).

``MavlinkVehicle`` implements exactly the interface of the fast simulator's
``iterplan.simulators.kinematic.KinematicVehicle`` (``takeoff``, ``go``, ``land``, ``loiter``,
``photo``, ``safe_state``, ``pose``, ``now``, ``altitude``, ``events``,
``spend``, ``wait_event``, ``track``, ``distance``), so the hybrid layer and
the interpreter fly a real aircraft unchanged, as the paper's hybrid layer did
on the onboard computer.

How each capability maps onto ArduPlane (observed on a 4.7-dev SITL)::

    takeoff  automatic: upload [home, NAV_TAKEOFF, DO_CHANGE_SPEED, LOITER_UNLIM,
             DO_LAND_START, approach WPs, NAV_LAND], arm, AUTO.  airborne = take-off
             altitude reached.  manual: the pilot takes off and hands over by
             switching to GUIDED; airborne = that switch while flying.
    go       a plane in GUIDED circles its target, so the guided target follows the
             motion planner's Dubins path segment by segment as the plane progresses
             (its projection on the path tells where it is):

                 straight:  a carrot ``lead`` metres ahead on the straight's line
                    >  . . . . * ================ o - - - -> (the plane flies at it and
                 plane  projection            carrot       never reaches its circle)
                 arc:       the arc's centre, radius rho, the arc's direction: the
                            autopilot's loiter controller flies the arc itself

             first target: COMMAND_INT DO_REPOSITION with the change-mode flag
             (switches to GUIDED from any mode); later ones without the flag, which
             ArduPlane accepts only in GUIDED, so a pilot who took over is never
             overridden.  No target is sent whose circle would leave the geofence.
             arrived = the track passes within the acceptance radius of the target
             (ArrivalDetector on the reported positions), never MISSION_ITEM_REACHED
             (a stale one follows every entry into GUIDED).  A missed target (the
             plane past it, outside the radius) is approached again on a new path.
    land     automatic: DO_LAND_START (AUTO, the uploaded landing); manual: RTL and
             the pilot lands.  landed = on the ground (or disarmed).
    photo    DO_DIGICAM_CONTROL param5=1 and/or the plan's camera hook.
    speed    DO_CHANGE_SPEED after every mode change (a mode change resets it).

Time: every wait is timed in *vehicle* time (``time_boot_ms`` of the vehicle's
messages), since a SITL runs up to 100x faster than the wall clock; only the
first heartbeat and a silent link are timed by the wall clock (nothing else
ticks then).  ``now()`` is vehicle time since the mission started.

Faults: link loss (nothing received for ``link_timeout`` wall seconds, or no
heartbeat for ``heartbeat_loss`` vehicle seconds) pauses the plan until the
link is back, then re-issues the current go-to (re-taking GUIDED if the
autopilot's own failsafe switched to RTL meanwhile); a lost uplink only (the
autopilot reports its GCS failsafe while we still hear it) pauses the plan
until the autopilot reports the failsafe over; a pilot leaving GUIDED pauses
the plan until GUIDED is back; a command not acknowledged after ``retries``
tries, a geofence breach, a guided target that would leave the fence, or a low
battery raise a ``FlightError`` (a ``LayerError``: the mission runner puts the
vehicle in its safe state -- RTL, or the landing already under way -- and ends
the mission with an error).

Threads: the receive loop runs whenever the interpreter calls ``spend``
or ``wait_event``; a small heartbeat thread only keeps our GCS heartbeats going
(in vehicle time) while the plan computes or writes its outputs, and stops if
this loop has not run for ``stall_limit`` wall seconds, so that a hung runtime
does trigger the autopilot's failsafe.
"""

from __future__ import annotations

import math
import os
import re
import struct
import threading
import time
from collections import deque
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # mission_type and other MAVLink 2 fields

from pymavlink import mavutil

from .layer import LayerError
from .motion import ArrivalDetector, plan_path
from .vehicle import Pose
from .workspace import grid_of, home_pose

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier without MAVLINK20
    mavutil.set_dialect("ardupilotmega")
mavlink = mavutil.mavlink

# ArduPlane flight modes (custom_mode)
MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "TRAINING": 3, "ACRO": 4, "FBWA": 5, "FBWB": 6,
         "CRUISE": 7, "AUTOTUNE": 8, "AUTO": 10, "RTL": 11, "LOITER": 12, "TAKEOFF": 13, "AVOID_ADSB": 14,
         "GUIDED": 15, "QSTABILIZE": 17, "QHOVER": 18, "QLOITER": 19, "QLAND": 20, "QRTL": 21}
MODE_NAMES = {v: k for k, v in MODES.items()}
AUTO, RTL, TAKEOFF, GUIDED = 10, 11, 13, 15

EARTH_RADIUS = 6_371_000.0
_NET = re.compile(r"^(udp|udpin|udpout|tcp|tcpin):([A-Za-z0-9_.\-]+):(\d{1,5})$")
_SERIAL = re.compile(r"^(/dev/[^,\s]+|COM\d+)(,(\d+))?$")
_BATTERY_TEXT = re.compile(r"batt\w*\s.*\b(low|critical|failsafe)\b|low batt|battery failsafe", re.IGNORECASE)
_FAILSAFE_TEXT = re.compile(r"failsafe", re.IGNORECASE)
_FENCE_TEXT = re.compile(r"fence breach", re.IGNORECASE)
_FAILSAFE_OFF = re.compile(r"\boff\b|clear|ended|resolved", re.IGNORECASE)

_VTOL_TYPES = {19, 20, 21, 22, 23, 24, 25}
_COPTER_TYPES = {2, 3, 4, 13, 14, 15, 29, 35}


# ---- errors ------------------------------------------------------------------------


class VehicleSetupError(Exception):
    """The flight cannot start: bad link, no heartbeat, not a plane, refused arm (exit 2)."""


class ConnectError(VehicleSetupError):
    """The connection string is bad or nothing answers on it."""


class NotAPlane(VehicleSetupError):
    """The vehicle is not a fixed-wing ArduPilot."""


class ArmRefused(VehicleSetupError):
    """The autopilot refused to arm (its STATUSTEXT says why)."""


class FlightError(LayerError):
    """The flight cannot go on as planned; the runner puts the vehicle in its safe state (exit 1)."""


class CommandNotAcknowledged(FlightError):
    """A command got no acknowledgement after every retry, or was refused."""


class BatteryLow(FlightError):
    """The battery is low: the vehicle returns and lands."""


class LinkLost(FlightError):
    """The link stayed down longer than the runtime waits for it."""


class GeofenceViolation(FlightError):
    """A guided target would leave the geofence."""


# ---- connection strings ----------------------------------------------------------------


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


# ---- the carrot ------------------------------------------------------------------------------


class Carrot:
    """The path to fly: the plane's projection on it, a point ``lead`` metres ahead, its Dubins segments.

    The projection is searched forward from the last one (a window of points),
    so a path that passes near itself is followed in order; the polyline is
    the planned path extended past the target on the arrival heading, so the
    carrot never stops at the target (a plane that reached its guided target
    would start circling it).
    """

    def __init__(self, waypoints, lead: float, rho: float | None = None):
        pts = [(float(x), float(y)) for x, y in waypoints]
        xs, ys, s = [pts[0][0]], [pts[0][1]], [0.0]
        for x, y in pts[1:]:
            d = math.hypot(x - xs[-1], y - ys[-1])
            if d > 1e-6:
                xs.append(x)
                ys.append(y)
                s.append(s[-1] + d)
        self.xs, self.ys, self.s = xs, ys, s
        self.lead = float(lead)
        self.i = 0          # segment of the last projection
        self.along = 0.0    # arc length of the last projection
        self.segments = self._segments(float(rho)) if rho else []
        self.k = 0          # current Dubins segment

    def _segments(self, rho: float) -> list[tuple]:
        """The polyline as Dubins segments: ("S", s0, s1, x, y, ux, uy, s_xy) or ("L"/"R", s0, s1, cx, cy).

        A point of the sampled path turns left, right or not at all by the angle
        between its chords (step / rho on an arc, 0 on a straight); runs of equal
        turns are the segments. An arc's centre is the mean over its points of
        the point moved rho along the normal of the chords' bisector.
        """
        xs, ys, s = self.xs, self.ys, self.s
        n = len(xs)
        if n < 2:
            return [("S", 0.0, 0.0, xs[0], ys[0], 1.0, 0.0, 0.0)]
        heads = [math.atan2(ys[i + 1] - ys[i], xs[i + 1] - xs[i]) for i in range(n - 1)]
        kinds = []
        for i in range(1, n - 1):
            turn = (heads[i] - heads[i - 1] + math.pi) % (2 * math.pi) - math.pi
            chord = 0.5 * (s[i + 1] - s[i - 1])
            curv = turn / chord * rho if chord > 0 else 0.0
            kinds.append("L" if curv > 0.5 else "R" if curv < -0.5 else "S")
        runs = []  # (kind, first point, last point)
        for i, kind in enumerate(kinds, start=1):
            if runs and runs[-1][0] == kind:
                runs[-1][2] = i
            else:
                runs.append([kind, i, i])
        out = []
        for kind, a, b in runs:
            s0 = s[a - 1] if not out else out[-1][2]
            s1 = s[b + 1] if b + 1 < n - 1 else s[-1]
            if kind == "S":
                # the line through the straight's first point, along its chord
                i = min(a, n - 2)
                out.append(("S", s0, s1, xs[a - 1], ys[a - 1], math.cos(heads[i]), math.sin(heads[i]), s[a - 1]))
            else:
                sign = 1.0 if kind == "L" else -1.0
                cx = cy = 0.0
                for i in range(a, b + 1):
                    h = heads[i - 1] + 0.5 * ((heads[i] - heads[i - 1] + math.pi) % (2 * math.pi) - math.pi)
                    cx += xs[i] - sign * rho * math.sin(h)
                    cy += ys[i] + sign * rho * math.cos(h)
                k = b - a + 1
                out.append((kind, s0, s1, cx / k, cy / k))
        # the first segment starts at 0, the last one runs to the end (and on: a straight extension)
        first = out[0]
        out[0] = (first[0], 0.0) + first[2:]
        last = out[-1]
        out[-1] = (last[0], last[1], s[-1]) + last[3:]
        return out

    def segment(self, along: float) -> tuple:
        """The Dubins segment at arc length ``along`` (monotone: never goes back)."""
        segs = self.segments
        while self.k + 1 < len(segs) and along >= segs[self.k][2]:
            self.k += 1
        return segs[self.k]

    @property
    def length(self) -> float:
        return self.s[-1]

    def project(self, x: float, y: float, window: int = 40) -> float:
        """Arc length of the closest point to (x, y), at or after the last projection."""
        xs, ys, s = self.xs, self.ys, self.s
        n = len(xs)
        if n == 1:
            return 0.0
        best, best_d, best_i = self.along, math.inf, self.i
        for i in range(self.i, min(n - 1, self.i + window)):
            ax, ay = xs[i], ys[i]
            dx, dy = xs[i + 1] - ax, ys[i + 1] - ay
            seg = s[i + 1] - s[i]
            u = ((x - ax) * dx + (y - ay) * dy) / (seg * seg)
            u = 0.0 if u < 0.0 else min(u, 1.0)
            d = math.hypot(ax + u * dx - x, ay + u * dy - y)
            if d < best_d:
                best_d, best_i, best = d, i, s[i] + u * seg
        if best >= self.along:
            self.i, self.along = best_i, best
        return self.along

    def point(self, along: float) -> tuple[float, float]:
        """The path point at arc length ``along`` (clamped to the ends)."""
        xs, ys, s = self.xs, self.ys, self.s
        if along <= 0.0 or len(xs) == 1:
            return xs[0], ys[0]
        if along >= s[-1]:
            return xs[-1], ys[-1]
        i = self.i if s[self.i] <= along else 0
        while s[i + 1] < along:
            i += 1
        u = (along - s[i]) / (s[i + 1] - s[i])
        return xs[i] + u * (xs[i + 1] - xs[i]), ys[i] + u * (ys[i + 1] - ys[i])


# ---- the vehicle ---------------------------------------------------------------------------------


class _Pending:
    """A command sent and not yet acknowledged."""

    __slots__ = ("attempts", "critical", "name", "on_refused", "result", "send", "vt", "wall")

    def __init__(self, name, send, vt, wall, critical, on_refused=None):
        self.name, self.send, self.vt, self.wall = name, send, vt, wall
        self.attempts, self.critical, self.result, self.on_refused = 1, critical, None, on_refused


class MavlinkVehicle:
    """An ArduPlane behind the runtime's vehicle interface (see the module docstring).

    ``connect``: a connection string (``parse_connection``). ``plan``: the plan
    (speed, altitude, turn radius, take-off/landing, camera). ``rundir``: where
    ``flight.tlog`` goes (appended to, so a resumed flight keeps one log).
    ``status``: called with one-line messages worth telling the operator.
    The constructor connects, waits for the first heartbeat (``heartbeat_timeout``
    wall seconds), checks the vehicle is a fixed-wing ArduPilot, requests the
    telemetry streams and waits for a 3D fix and a position.
    """

    def __init__(self, connect: str, plan: dict, *, rundir=None, baud: int | None = None,
                 source_system: int = 255, source_component: int = 190, heartbeat_timeout: float = 15.0,
                 ready_timeout: float = 120.0, link_timeout: float = 2.0, heartbeat_loss: float = 5.0,
                 link_give_up: float = 300.0, ack_timeout: float = 3.0, ack_wall_min: float = 0.3,
                 retries: int = 3, battery_low_percent: float = 15.0, battery_low_voltage: float = 0.0,
                 carrot_lead: float | None = None, position_rate: float = 10.0, track_every: float = 1.0,
                 max_wait: float = 6 * 3600, stall_limit: float = 10.0, failsafe_wait: float = 120.0,
                 status=None, geofence=None):
        self.plan = plan
        v = plan.vehicle
        self.speed = float(v.speed)
        self.rho = float(v.min_turn_radius)
        self.cruise_altitude = float(v.altitude)
        self.takeoff_mode = v.takeoff.value
        self.landing_mode = v.landing.value
        self.lead = float(carrot_lead) if carrot_lead else 2.5 * self.rho
        self.carrot_step = max(5.0, self.rho / 5.0)
        # a plane that reaches its carrot circles it, overshooting on capture: keep that inside the fence
        self.carrot_clearance = 2.0 * self.rho
        self.anticipation = 0.25 * self.rho
        self._segment = None
        self.link_timeout, self.heartbeat_loss, self.link_give_up = link_timeout, heartbeat_loss, link_give_up
        self.ack_timeout, self.ack_wall_min, self.retries = ack_timeout, ack_wall_min, int(retries)
        self.battery_low_percent, self.battery_low_voltage = battery_low_percent, battery_low_voltage
        self.track_every, self.max_wait = float(track_every), float(max_wait)
        self.position_rate = float(position_rate)
        self.status = status or (lambda text: None)
        self.on_tick = None  # called on every pass of the receive loop (a progress display; keep it cheap)
        self.geofence = geofence
        cam = self._camera_config(plan)
        self.camera, self._camera_hook = cam
        # plan frame (ENU metres about the grid origin), as plain floats for the hot path
        g = grid_of(plan)
        self.grid = g
        self._lat0, self._lon0 = g.lat0, g.lon0
        self._k_lat = math.radians(1.0) * EARTH_RADIUS
        self._k_lon = self._k_lat * math.cos(math.radians(g.lat0))
        hx, hy, hh = home_pose(plan)
        self.home_xy = (hx, hy)
        self.home_heading = hh
        # the interface's state
        self.events: deque[str] = deque()
        self.track: list[tuple[float, float, float, float, float]] = []
        self.distance = 0.0
        self.messages: list[tuple[float, str]] = []
        self.phase = "ground"   # ground, takeoff, manual_takeoff, flying, go, loiter, landing, rtl, landed
        self.detector: ArrivalDetector | None = None
        self.carrot: Carrot | None = None
        self.target_xy: tuple[float, float] | None = None
        self.radius = 0.0
        self.photos_sent = 0
        self.misses = 0
        # link state
        self.sysid, self.compid = 0, 1
        self.mode: int | None = None
        self.armed = False
        self.params: dict[str, float] = {}
        self._param_types: dict[str, int] = {}
        self._param_count = 0
        self._param_seen: set[int] = set()
        self._mission_inbox: deque = deque()
        self._uploading = False
        self._pending: dict[int, _Pending] = {}
        self._fault: FlightError | None = None
        self._pose = Pose(hx, hy, hh)
        self._alt = 0.0
        self._groundspeed = 0.0
        self._have_position = False
        self._fix = 0
        self._tboot = 0.0          # vehicle time, s (time_boot_ms, unwrapped across reboots)
        self._tboot_offset = 0.0
        self._t0 = 0.0             # vehicle time at the mission start
        self._now_offset = 0.0     # mission time carried over by a resume
        self._last_rx_wall = time.monotonic()
        self._last_hb_vt = 0.0
        self._hb_sent_vt = -1e9
        self._hb_sent_wall = 0.0
        self._next_sample = 0.0
        self._link_lost = False
        self._lost_since = 0.0
        self._paused: str | None = None   # "link", "pilot", "failsafe", "operator", None
        self._operator: str | None = None  # a pause/resume asked from another thread (MAVProxy)
        self._engaged = False             # GUIDED observed since the current go-to was issued
        self._expect_mode: int | None = None
        self._failsafe_vt = -1e9
        self._failsafe_active = False
        self._failsafe_pause_vt = 0.0
        self._battery: str | None = None
        self._mission_current = 0
        self._landing_seq: int | None = None
        self._landing_started_alt = 0.0   # highest altitude since the landing began (touchdown = below 1 m)
        self._relanding = False
        self._last_carrot: tuple[float, float] | None = None
        self._carrot_refusals = 0
        self._carrot_along = 0.0
        self._carrot_hold = -1   # heartbeat count at the last refused carrot
        self._hb_n = 0
        self._carrot_sent_vt = -1e9
        self._statustexts: deque[str] = deque(maxlen=20)
        self._flush_wall = 0.0
        self.home_latlon: tuple[float, float] | None = None
        # tlog first: even a failed connection leaves its log
        self._tlog = None
        if rundir is not None:
            Path(rundir).mkdir(parents=True, exist_ok=True)
            self._tlog = open(Path(rundir) / "flight.tlog", "ab")  # noqa: SIM115 -- closed by close()
        device, baud_rate = parse_connection(connect, baud)
        try:
            self.conn = mavutil.mavlink_connection(device, baud=baud_rate, source_system=source_system,
                                                   source_component=source_component, autoreconnect=False)
        except Exception as err:  # noqa: BLE001 -- socket and serial errors of every kind
            self.close()
            raise ConnectError(f"cannot open {connect!r}: {err}") from None
        self.source_system = source_system
        self.conn.mav.set_send_callback(self._log_sent)
        sock = getattr(self.conn, "port", None)
        if hasattr(sock, "setsockopt"):
            # a 100x SITL sends ~1000 messages a wall second: room for a few seconds of them
            # while the plan computes or writes its outputs, rather than dropped ACKs
            try:
                import socket
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
            except OSError:
                pass
        # Sends come from this thread and the heartbeat thread: serialise them (sequence numbers, socket).
        self._send_lock = threading.Lock()
        raw_send = self.conn.mav.send

        def locked_send(msg, *args, **kwargs):
            with self._send_lock:
                raw_send(msg, *args, **kwargs)
        self.conn.mav.send = locked_send
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "GLOBAL_POSITION_INT": self._on_position,
            "GPS_RAW_INT": self._on_gps,
            "SYS_STATUS": self._on_sys_status,
            "BATTERY_STATUS": self._on_battery_status,
            "COMMAND_ACK": self._on_command_ack,
            "STATUSTEXT": self._on_statustext,
            "PARAM_VALUE": self._on_param_value,
            "MISSION_REQUEST_INT": self._on_mission_msg,
            "MISSION_REQUEST": self._on_mission_msg,
            "MISSION_ACK": self._on_mission_msg,
            "MISSION_CURRENT": self._on_mission_current,
            "HOME_POSITION": self._on_home,
            "ATTITUDE": self._on_timed,
            "SYSTEM_TIME": self._on_timed,
        }
        self.stall_limit = float(stall_limit)
        self.failsafe_wait = float(failsafe_wait)
        self._last_pump_wall = time.monotonic()
        self._rate = 1.0               # vehicle seconds per wall second, measured
        self._rate_mark = (time.monotonic(), 0.0)
        self._hb_stop = threading.Event()
        self._hb_thread: threading.Thread | None = None
        try:
            self._connect(heartbeat_timeout, ready_timeout)
        except VehicleSetupError:
            self.close()
            raise
        self._hb_thread = threading.Thread(target=self._heartbeat_loop, name="mavlink-heartbeat", daemon=True)
        self._hb_thread.start()

    # ---- configuration helpers ------------------------------------------------------------

    @staticmethod
    def _camera_config(plan):
        from .plan import Action

        actions = plan.actions
        spec = actions.get("take_photo") or next((a for a in actions.values() if a != Action()), None) or Action()
        camera = spec.camera.value if spec.camera else "mavlink"
        hook = None
        if camera in ("hook", "both"):
            if not spec.hook:
                raise VehicleSetupError(f"actions: camera '{camera}' needs a hook (module:function)")
            from .sensors import SensorError, load_hook
            try:
                hook = load_hook(spec.hook)
            except SensorError as err:
                raise VehicleSetupError(str(err).replace("sensor hook", "camera hook")) from None
        return camera, hook

    # ---- connection --------------------------------------------------------------------------

    def _connect(self, heartbeat_timeout: float, ready_timeout: float) -> None:
        wall0 = time.monotonic()
        hb = None
        while hb is None:
            if time.monotonic() - wall0 > heartbeat_timeout:
                raise ConnectError(f"no heartbeat from a vehicle in {heartbeat_timeout:g} s: check the "
                                   "connection string, the cable or the vehicle's MAVLink port")
            self._send_heartbeat(time.monotonic())
            self.conn.select(0.2)
            for _ in range(200):
                try:
                    msg = self.conn.recv_msg()
                except (OSError, ConnectionError) as err:
                    raise ConnectError(f"link error: {err}") from None
                if msg is None:
                    break
                self._log_received(msg)
                if msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS \
                        and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                    hb = msg
                    break
        self._check_type(hb)
        self.sysid, self.compid = hb.get_srcSystem(), hb.get_srcComponent()
        self.conn.target_system, self.conn.target_component = self.sysid, self.compid
        self._last_rx_wall = time.monotonic()
        self._on_heartbeat(hb)
        self._request_streams()
        self._wait(lambda: self._fix >= 3 and self._have_position, ready_timeout,
                   "a 3D GPS fix and a position estimate", setup=True)
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, [mavlink.MAVLINK_MSG_ID_HOME_POSITION], critical=False)
        self._t0 = self._tboot
        self._next_sample = 0.0

    @staticmethod
    def _check_type(hb) -> None:
        if hb.autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            raise NotAPlane(f"the vehicle's autopilot is not ArduPilot (MAV_AUTOPILOT {hb.autopilot}): "
                            "iterplan flies ArduPlane")
        if hb.type == mavlink.MAV_TYPE_FIXED_WING:
            return
        if hb.type in _VTOL_TYPES:
            raise NotAPlane(f"the vehicle is a VTOL/quadplane (MAV_TYPE {hb.type}): iterplan flies "
                            "fixed-wing ArduPlane only (Q_ENABLE=0)")
        if hb.type in _COPTER_TYPES:
            raise NotAPlane(f"the vehicle is a multicopter/helicopter (MAV_TYPE {hb.type}): iterplan's "
                            "plans need a fixed-wing ArduPlane")
        raise NotAPlane(f"the vehicle is not a fixed-wing (MAV_TYPE {hb.type}): iterplan flies ArduPlane")

    def _request_streams(self) -> None:
        mav = self.conn.mav
        mav.request_data_stream_send(self.sysid, self.compid, mavlink.MAV_DATA_STREAM_ALL, 4, 1)
        interval = int(1e6 / self.position_rate)
        for msg_id, us in ((mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, interval),
                           (mavlink.MAVLINK_MSG_ID_HEARTBEAT, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 1_000_000)):
            mav.command_long_send(self.sysid, self.compid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us,
                                  0, 0, 0, 0, 0)

    def _heartbeat_loop(self) -> None:
        """Keep the autopilot's GCS failsafe quiet while the plan computes (a long sort, the outputs).

        The autopilot counts heartbeats in its own time, so at a 100x SITL they
        must go out every few wall milliseconds. If this runtime stops servicing
        the link for ``stall_limit`` wall seconds (hung), the heartbeats stop too,
        so that the failsafe does fire.
        """
        while not self._hb_stop.wait(max(0.005, min(0.5, 0.3 / max(self._rate, 1e-3)))):
            if self.conn is None:
                return
            if time.monotonic() - self._last_pump_wall > self.stall_limit:
                continue
            self._send_heartbeat(time.monotonic())

    def close(self) -> None:
        """Close the link and the tlog (idempotent)."""
        hb_stop = getattr(self, "_hb_stop", None)
        if hb_stop is not None:
            hb_stop.set()
            if self._hb_thread is not None:
                self._hb_thread.join(2.0)
        conn = getattr(self, "conn", None)
        if conn is not None:
            try:
                conn.close()
            except Exception:  # noqa: BLE001, S110 -- closing a dead socket must not mask the real error
                pass
            self.conn = None
        if self._tlog is not None:
            self._tlog.flush()
            self._tlog.close()
            self._tlog = None

    # ---- tlog ------------------------------------------------------------------------------------

    def _log_received(self, msg) -> None:
        if self._tlog is not None and msg.get_type() != "BAD_DATA":
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())

    def _log_sent(self, msg, *args, **kwargs) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())

    # ---- the receive loop (hot path: keep every handler cheap) ------------------------------------

    def _pump(self, timeout: float = 0.0) -> int:
        """Read what has arrived (waiting up to ``timeout`` wall s for the first), then tick."""
        conn = self.conn
        if conn is None:
            raise LinkLost("the link is closed")
        if timeout > 0:
            conn.select(timeout)
        n = 0
        sysid = self.sysid
        handlers = self._handlers
        tlog = self._tlog
        while n < 5000:
            try:
                msg = conn.recv_msg()
            except (OSError, ConnectionError):
                msg = None
            if msg is None:
                break
            n += 1
            if tlog is not None:
                self._log_received(msg)
            if msg.get_srcSystem() != sysid:
                continue
            h = handlers.get(msg.get_type())
            if h is not None:
                h(msg)
        if n:
            self._last_rx_wall = time.monotonic()
        self._tick()
        return n

    def _tick(self) -> None:
        wall = time.monotonic()
        self._last_pump_wall = wall
        w0, v0 = self._rate_mark
        if wall - w0 >= 0.5:
            self._rate = max(1e-3, (self._tboot - v0) / (wall - w0)) if self._tboot > v0 else self._rate
            self._rate_mark = (wall, self._tboot)
        if self._tboot - self._hb_sent_vt >= 1.0 or wall - self._hb_sent_wall >= 1.0:
            self._send_heartbeat(wall)
        if not self._link_lost:
            silent = wall - self._last_rx_wall
            if silent > self.link_timeout or self._tboot - self._last_hb_vt > self.heartbeat_loss:
                self._lose_link(wall, silent)
        elif wall - self._lost_since > self.link_give_up and self._fault is None:
            self._fault = LinkLost(f"no link for {self.link_give_up:g} s: the autopilot's failsafe has the "
                                   "aircraft; the mission is abandoned")
        if self._paused == "failsafe" and self._tboot - self._failsafe_pause_vt > self.failsafe_wait:
            # no "failsafe off" came (a lost STATUSTEXT): try to take GUIDED back anyway
            self._paused = None
            self._failsafe_active = False
            self._say("no end of the autopilot's failsafe reported: taking GUIDED back")
            self._refresh_pending()
            if self.phase in ("go", "loiter"):
                self._resume_go(retake=True)
        if self._operator is not None:
            self._operator_request()
        if self._pending and not self._link_lost and self._paused != "failsafe":
            self._check_pending(wall)
        if self._tlog is not None and wall - self._flush_wall > 0.5:
            self._flush_wall = wall
            self._tlog.flush()
        if self.on_tick is not None:
            self.on_tick()

    def request_pause(self) -> None:
        """Ask the plan to pause (from any thread): the aircraft circles where it is."""
        self._operator = "pause"

    def request_resume(self) -> None:
        """Ask a paused plan to go on (from any thread): the current go-to is re-issued."""
        self._operator = "resume"

    def _operator_request(self) -> None:
        # Handled here, on the runtime's own thread, so no other thread touches the guidance state.
        request, self._operator = self._operator, None
        if request == "pause" and self._paused is None:
            self._paused = "operator"
            p = self._pose
            self._send_carrot(p.x, p.y, change_mode=self.mode != GUIDED)
            self._say("paused by the operator: circling here")
        elif request == "resume" and self._paused == "operator":
            self._paused = None
            self._resume_go(retake=True)
            self._say("resumed by the operator")

    def _send_heartbeat(self, wall: float) -> None:
        self._hb_sent_vt, self._hb_sent_wall = self._tboot, wall
        conn = self.conn
        if conn is None:
            return
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                    mavlink.MAV_STATE_ACTIVE)
        except (OSError, AttributeError):
            pass  # a link that is down: the loss is detected on the receive side

    def _time(self, ms: int) -> None:
        t = ms / 1000.0 + self._tboot_offset
        if self._tboot == 0.0:  # the first timed message: the clocks start here
            self._tboot = self._last_hb_vt = self._hb_sent_vt = t
        if t < self._tboot - 10.0:  # the autopilot rebooted: keep the clock monotonic
            self._tboot_offset += self._tboot - t
            t = self._tboot
        self._tboot = max(self._tboot, t)

    # ---- handlers ------------------------------------------------------------------------------------

    def _on_timed(self, m) -> None:
        ms = getattr(m, "time_boot_ms", None)
        if ms is not None:
            self._time(ms)

    def _on_heartbeat(self, m) -> None:
        if m.get_srcComponent() != self.compid or m.type == mavlink.MAV_TYPE_GCS:
            return
        self._last_hb_vt = self._tboot
        self._hb_n += 1
        was_lost = self._link_lost
        armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = m.custom_mode
        if armed != self.armed:
            self.armed = armed
            if not armed and self.phase in ("landing", "rtl") and "landed" not in self.events:
                self._landed()
        if mode != self.mode:
            old, self.mode = self.mode, mode
            if old is not None:
                self._mode_changed(old, mode, was_lost)
        if was_lost:
            self._restore_link()

    def _on_position(self, m) -> None:
        self._time(m.time_boot_ms)
        x = (m.lon * 1e-7 - self._lon0) * self._k_lon
        y = (m.lat * 1e-7 - self._lat0) * self._k_lat
        vx, vy = m.vy * 0.01, m.vx * 0.01  # east, north
        gs = math.hypot(vx, vy)
        prev = self._pose
        if m.hdg != 65535:
            h = math.radians(90.0 - m.hdg * 0.01)
            h = (h + math.pi) % (2 * math.pi) - math.pi
        elif gs > 1.0:
            h = math.atan2(vy, vx)
        else:
            h = prev.heading
        pose = Pose(x, y, h)
        self._pose, self._alt, self._groundspeed = pose, m.relative_alt * 0.001, gs
        if not self._have_position:
            self._have_position = True
            return
        t = self._tboot - self._t0
        if self.phase not in ("ground", "landed"):
            self.distance += math.hypot(x - prev.x, y - prev.y)
            if t >= self._next_sample:
                self.track.append((self.now(), x, y, self._alt, h))
                self._next_sample = t + self.track_every
        phase = self.phase
        if phase in ("go", "loiter"):
            if self._paused is None and self._engaged:
                self._guide(prev, pose)
        elif phase == "takeoff" and self._paused is None:
            if self._alt >= self.cruise_altitude - max(3.0, 0.05 * self.cruise_altitude) or (
                    self._mission_current > 1 and self.mode == AUTO and self._alt > 10.0):
                self.phase = "flying"
                self.events.append("airborne")
        elif phase in ("landing", "rtl") and self._alt < 1.0 and gs < 1.0 and self._landing_started_alt > 5.0:
            self._landed()
        if phase in ("landing", "rtl") and self._alt > self._landing_started_alt:
            self._landing_started_alt = self._alt

    def _on_gps(self, m) -> None:
        self._fix = m.fix_type

    def _on_home(self, m) -> None:
        self.home_latlon = (m.latitude * 1e-7, m.longitude * 1e-7)

    def _on_mission_current(self, m) -> None:
        self._mission_current = m.seq

    def _on_sys_status(self, m) -> None:
        if m.battery_remaining >= 0 and m.battery_remaining < self.battery_low_percent:
            self._battery_low(f"battery at {m.battery_remaining}%")
        elif self.battery_low_voltage > 0 and 0 < m.voltage_battery < self.battery_low_voltage * 1000:
            self._battery_low(f"battery at {m.voltage_battery / 1000:.2f} V")

    def _on_battery_status(self, m) -> None:
        if m.battery_remaining >= 0 and m.battery_remaining < self.battery_low_percent:
            self._battery_low(f"battery at {m.battery_remaining}%")

    def _on_statustext(self, m) -> None:
        text = m.text if isinstance(m.text, str) else m.text.decode("ascii", "ignore")
        text = text.rstrip("\x00")
        self._statustexts.append(text)
        if _FENCE_TEXT.search(text):
            self._failsafe_vt = self._tboot  # the autopilot's FENCE_ACTION, not the pilot
            self._say(f"autopilot: {text}")
            if self.phase in ("takeoff", "flying", "go", "loiter") and self._fault is None:
                self._fault = GeofenceViolation(f"the aircraft breached the geofence ({text}): the autopilot's "
                                                "FENCE_ACTION has it; the mission stops")
            return
        if _BATTERY_TEXT.search(text):
            self._failsafe_vt = self._tboot  # the autopilot may act on it (BATT_FS_LOW_ACT)
            self._battery_low(f"autopilot: {text}")
        elif _FAILSAFE_TEXT.search(text):
            self._failsafe_vt = self._tboot
            self._say(f"autopilot: {text}")
            if _FAILSAFE_OFF.search(text):
                self._failsafe_active = False
                if self._paused == "failsafe":
                    self._say("the autopilot's failsafe is over: the plan resumes")
                    self._paused = None
                    if self.phase in ("go", "loiter"):
                        self._resume_go(retake=True)
            else:
                self._failsafe_active = True
        elif m.severity <= mavlink.MAV_SEVERITY_WARNING:
            self._say(f"autopilot: {text}")

    def _on_param_value(self, m) -> None:
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "ignore")
        name = name.rstrip("\x00")
        self.params[name] = float(m.param_value)
        self._param_types[name] = m.param_type
        self._param_count = m.param_count
        if 0 <= m.param_index < 65535:
            self._param_seen.add(m.param_index)

    def _on_mission_msg(self, m) -> None:
        if self._uploading:
            self._mission_inbox.append(m)

    def _on_command_ack(self, m) -> None:
        if m.command == mavlink.MAV_CMD_DO_REPOSITION and m.result == mavlink.MAV_RESULT_ACCEPTED:
            self._carrot_refusals = 0
        p = self._pending.get(m.command)
        if p is None:
            return
        del self._pending[m.command]
        p.result = m.result
        if m.result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            return
        if p.on_refused is not None:
            p.on_refused(m.result)
        elif p.critical and self._fault is None:
            self._fault = CommandNotAcknowledged(f"the autopilot refused {p.name} ({_result_name(m.result)}): "
                                                 "returning home")

    # ---- commands -------------------------------------------------------------------------------------

    def _send_async(self, command: int, params, *, use_int: bool = False, frame: int = 0, x: int = 0, y: int = 0,
                    z: float = 0.0, critical: bool = True, on_refused=None) -> _Pending:
        p = list(params) + [0.0] * (7 - len(params))
        ts, tc = self.sysid, self.compid
        mav = self.conn.mav
        if use_int:
            def send():
                mav.command_int_send(ts, tc, frame, command, 0, 0, p[0], p[1], p[2], p[3], x, y, z)
        else:
            def send():
                mav.command_long_send(ts, tc, command, 0, *p)
        name = _command_name(command)
        pend = _Pending(name, send, self._tboot, time.monotonic(), critical, on_refused)
        # one outstanding command per id: ArduPilot's ACK names only the command
        self._pending[command] = pend
        send()
        return pend

    def command(self, command: int, params=(), *, use_int: bool = False, frame: int = 0, x: int = 0,
                y: int = 0, z: float = 0.0, critical: bool = True) -> int | None:
        """Send a command and wait (vehicle time, with retries) for its ACK; the MAV_RESULT or None."""
        pend = self._send_async(command, params, use_int=use_int, frame=frame, x=x, y=y, z=z,
                                critical=critical, on_refused=lambda r: None)
        self._wait(lambda: pend.result is not None or self._pending.get(command) is not pend,
                   self.ack_timeout * (self.retries + 2), f"the acknowledgement of {pend.name}",
                   wall_min=self.ack_wall_min * (self.retries + 2))
        if pend.result is None and critical:
            raise CommandNotAcknowledged(f"{pend.name} was not acknowledged after {self.retries} tries")
        return pend.result

    def _check_pending(self, wall: float) -> None:
        vt = self._tboot
        for cmd, p in list(self._pending.items()):
            if (vt - p.vt >= self.ack_timeout and wall - p.wall >= self.ack_wall_min) \
                    or wall - p.wall >= max(self.ack_timeout, self.ack_wall_min) * 5:
                if p.attempts < self.retries:
                    p.attempts += 1
                    p.vt, p.wall = vt, wall
                    self._say(f"no acknowledgement of {p.name}: retry {p.attempts}/{self.retries}")
                    p.send()
                else:
                    del self._pending[cmd]
                    if p.critical and self._fault is None:
                        self._fault = CommandNotAcknowledged(
                            f"the autopilot did not acknowledge {p.name} after {self.retries} tries: "
                            "putting the aircraft in its safe state (RTL)")

    def set_mode(self, mode: int, wait: bool = True) -> None:
        """DO_SET_MODE; with ``wait``, until the heartbeat reports the mode."""
        self._expect_mode = mode
        if not wait:
            self._send_async(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode],
                             critical=False)
            return
        result = self.command(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode])
        if result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            raise CommandNotAcknowledged(f"the autopilot refused mode {MODE_NAMES.get(mode, mode)} "
                                         f"({_result_name(result)})")
        self._wait(lambda: self.mode == mode, self.ack_timeout * 2, f"mode {MODE_NAMES.get(mode, mode)}")

    def _change_speed(self) -> None:
        self._send_async(mavlink.MAV_CMD_DO_CHANGE_SPEED, [0, self.speed, -1], critical=False)

    # ---- parameters and missions ------------------------------------------------------------------------

    def fetch_params(self, timeout: float = 60.0) -> dict[str, float]:
        """Every parameter (PARAM_REQUEST_LIST, missing ones re-requested by index)."""
        self._param_seen.clear()
        self.conn.mav.param_request_list_send(self.sysid, self.compid)
        wall0 = time.monotonic()
        quiet_since = wall0
        last = -1
        while True:
            self._pump(0.05)
            self._raise_fault()
            now = time.monotonic()
            if self._param_count and len(self._param_seen) >= self._param_count:
                return dict(self.params)
            if len(self._param_seen) != last:
                last, quiet_since = len(self._param_seen), now
            elif now - quiet_since > 1.0 and self._param_count:
                for i in sorted(set(range(self._param_count)) - self._param_seen)[:20]:
                    self.conn.mav.param_request_read_send(self.sysid, self.compid, b"", i)
                quiet_since = now
            if now - wall0 > timeout:
                if self.params:
                    self._say(f"only {len(self._param_seen)}/{self._param_count} parameters arrived")
                    return dict(self.params)
                raise ConnectError("the vehicle sent no parameters")

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET, checked by the autopilot's PARAM_VALUE echo (with retries)."""
        ptype = self._param_types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)
        for _attempt in range(self.retries):
            self.params.pop(name, None)
            self.conn.mav.param_set_send(self.sysid, self.compid, name.encode(), float(value), ptype)
            try:
                self._wait(lambda: name in self.params, self.ack_timeout, f"the echo of {name}")
            except CommandNotAcknowledged:
                continue
            if abs(self.params[name] - float(value)) <= 1e-3 * max(1.0, abs(float(value))):
                return
            raise CommandNotAcknowledged(f"the autopilot kept {name} = {self.params[name]:g} (asked {value:g})")
        raise CommandNotAcknowledged(f"no echo of PARAM_SET {name} after {self.retries} tries")

    def upload(self, items: list[tuple], mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> None:
        """Upload mission-protocol items (frame, command, p1, p2, p3, p4, lat, lon, z)."""
        what = {0: "mission", 1: "fence", 2: "rally points"}.get(mission_type, "list")
        self._mission_inbox.clear()
        self._uploading = True
        try:
            for _attempt in range(self.retries):
                self.conn.mav.mission_count_send(self.sysid, self.compid, len(items), mission_type)
                vt0, wall0 = self._tboot, time.monotonic()
                while True:
                    self._pump(0.02)
                    self._raise_fault()
                    if self._mission_inbox:
                        m = self._mission_inbox.popleft()
                        if getattr(m, "mission_type", mission_type) != mission_type:
                            continue
                        vt0, wall0 = self._tboot, time.monotonic()
                        if m.get_type() == "MISSION_ACK":
                            if m.type == mavlink.MAV_MISSION_ACCEPTED:
                                return
                            raise CommandNotAcknowledged(f"the autopilot refused the {what} upload "
                                                         f"({_mission_result_name(m.type)})")
                        if not 0 <= m.seq < len(items):
                            continue
                        frame, cmd, p1, p2, p3, p4, lat, lon, z = items[m.seq]
                        self.conn.mav.mission_item_int_send(
                            self.sysid, self.compid, m.seq, frame, cmd, 0, 1, p1, p2, p3, p4,
                            round(lat * 1e7), round(lon * 1e7), float(z), mission_type)
                    elif self._timed_out(vt0, wall0, self.ack_timeout):
                        break
            raise CommandNotAcknowledged(f"the {what} upload got no answer after {self.retries} tries")
        finally:
            self._uploading = False

    def upload_fence(self, fence) -> None:
        """Upload the geofence's polygons (mission_type FENCE), then FENCE_ENABLE = 1."""
        items = [(mavlink.MAV_FRAME_GLOBAL, it["command"], it["param1"], 0, 0, 0, it["lat"], it["lon"], 0.0)
                 for it in fence.mission_items()]
        self.upload(items, mavlink.MAV_MISSION_TYPE_FENCE)
        if "FENCE_ENABLE" in self.params:
            self.set_param("FENCE_ENABLE", 1)
        self.geofence = fence

    def landing_points(self) -> list[tuple[float, float]]:
        """Local (x, y) of the landing approach waypoints, far first, then home."""
        hx, hy = self.home_xy
        d = max(6.0 * self.rho, 300.0)
        best = None
        centre = (self.grid.cols * self.grid.cell_size / 2.0, self.grid.rows * self.grid.cell_size / 2.0)
        u_col, u_row = self.grid.axes()
        cx = centre[0] * u_col[0] + centre[1] * u_row[0]
        cy = centre[0] * u_col[1] + centre[1] * u_row[1]
        for h in (self.home_heading, self.home_heading + math.pi):
            # approach flying along h: the approach points lie behind home
            pts = [(hx - 2 * d * math.cos(h), hy - 2 * d * math.sin(h)), (hx - d * math.cos(h), hy - d * math.sin(h))]
            score = math.hypot(pts[1][0] - cx, pts[1][1] - cy)
            if best is None or score < best[0]:
                best = (score, pts)
        return best[1] + [(hx, hy)]

    def prepare_mission(self) -> None:
        """Upload the take-off and landing mission (before arming)."""
        lat, lon = self._latlon(*self.home_xy)
        rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        ahead = (self.home_xy[0] + 300.0 * math.cos(self.home_heading),
                 self.home_xy[1] + 300.0 * math.sin(self.home_heading))
        far, near, home = self.landing_points()
        items = [
            (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat, lon, 0.0),  # home
            (rel, mavlink.MAV_CMD_NAV_TAKEOFF, 10.0, 0, 0, 0, 0.0, 0.0, self.cruise_altitude),
            (rel, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, self.speed, -1, 0, 0.0, 0.0, 0.0),
            (rel, mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, self.rho, 0, *self._latlon(*ahead), self.cruise_altitude),
            (rel, mavlink.MAV_CMD_DO_LAND_START, 0, 0, 0, 0, lat, lon, 0.0),
            (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, *self._latlon(*far), min(self.cruise_altitude, 60.0)),
            (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, *self._latlon(*near), min(self.cruise_altitude, 30.0)),
            (rel, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, *self._latlon(*home), 0.0),
        ]
        self._landing_seq = 4
        self.upload(items, mavlink.MAV_MISSION_TYPE_MISSION)

    # ---- waiting -------------------------------------------------------------------------------------------

    def _timed_out(self, vt0: float, wall0: float, timeout: float, wall_min: float | None = None) -> bool:
        wall = time.monotonic() - wall0
        wall_min = self.ack_wall_min if wall_min is None else wall_min
        return (self._tboot - vt0 >= timeout and wall >= wall_min) or wall >= max(timeout, 1.0) * 10

    def _wait(self, cond, timeout: float, what: str, setup: bool = False, wall_min: float | None = None) -> None:
        """Service the link until ``cond()``; ``timeout`` in vehicle seconds (a wall bound backs it up)."""
        vt0, wall0 = self._tboot, time.monotonic()
        while not cond():
            self._pump(0.01)
            if not setup:
                self._raise_fault()
            if self._link_lost and time.monotonic() - self._lost_since > self.link_give_up:
                raise LinkLost(f"no link while waiting for {what}")
            if self._timed_out(vt0, wall0, timeout, wall_min) and not cond():
                exc = ConnectError if setup else CommandNotAcknowledged
                raise exc(f"no {what} within {timeout:g} s of vehicle time")

    def _raise_fault(self) -> None:
        if self._fault is not None:
            fault, self._fault = self._fault, None
            self._say(str(fault))
            raise fault

    # ---- the vehicle interface -----------------------------------------------------------------------------

    def now(self) -> float:
        """Mission time, seconds of vehicle time since the mission started."""
        return self._tboot - self._t0 + self._now_offset

    def pose(self) -> Pose:
        """Where the UAV is, in the plan's local frame."""
        return self._pose

    @property
    def altitude(self) -> float:
        """Height above home, metres."""
        return self._alt

    def start_clock(self, offset: float = 0.0) -> None:
        """Mission time 0 (plus ``offset``, a resumed mission's time) is now."""
        self._t0 = self._tboot
        self._now_offset = float(offset)
        self._next_sample = 0.0

    def takeoff(self) -> None:
        """Automatic: arm and fly the uploaded take-off (AUTO). Manual: wait for the pilot's GUIDED."""
        if self.takeoff_mode == "manual":
            self.phase = "manual_takeoff"
            self._say("manual take-off: take off and switch to GUIDED to hand over to the plan")
            if self.mode == GUIDED and self.armed and self._alt > 10.0:
                self._airborne_by_pilot()
            return
        if not self.armed:
            result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1], critical=False)
            if result != mavlink.MAV_RESULT_ACCEPTED:
                why = next((t for t in reversed(self._statustexts) if "arm" in t.lower()), "")
                raise ArmRefused("the autopilot refused to arm" + (f": {why}" if why else
                                                                    f" ({_result_name(result)})"))
            self._wait(lambda: self.armed, self.ack_timeout * 2, "the armed state")
        self.phase = "takeoff"
        self._expect_mode = AUTO
        if self.mode != AUTO:
            self.set_mode(AUTO)
        self.command(mavlink.MAV_CMD_MISSION_START, [1, 0])

    def go(self, path, target, radius: float) -> None:
        """Fly ``path`` (carrot on it); ``arrived`` when passing within ``radius`` of ``target``."""
        self.target_xy = (float(target[0]), float(target[1]))
        self.radius = float(radius)
        self.detector = ArrivalDetector(self.target_xy, self.radius)
        self.phase = "go"
        self._fly(path)

    def land(self) -> None:
        """Automatic: the uploaded landing (DO_LAND_START, AUTO); manual: RTL, the pilot lands."""
        self.detector, self.carrot = None, None
        self._engaged = False
        self._landing_started_alt = self._alt
        if self.landing_mode == "manual":
            self.phase = "rtl"
            self._expect_mode = RTL
            self.set_mode(RTL)
            self._say("manual landing: returning home (RTL); land the aircraft")
            return
        self.phase = "landing"
        self._expect_mode = AUTO
        result = self.command(mavlink.MAV_CMD_DO_LAND_START, [])
        if result != mavlink.MAV_RESULT_ACCEPTED:
            if self._landing_seq is None:
                raise CommandNotAcknowledged(f"the autopilot has no landing sequence ({_result_name(result)})")
            self.set_mode(AUTO)
            self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [self._landing_seq])

    def loiter(self) -> None:
        """Circle where the UAV is (a GUIDED target here)."""
        self.detector = None
        self.phase = "loiter"
        p = self._pose
        self.carrot = Carrot([(p.x, p.y)], 0.0)
        self._send_carrot(p.x, p.y, change_mode=self.mode != GUIDED)

    def photo(self) -> None:
        """Trigger the camera (DO_DIGICAM_CONTROL shoot) if the plan's camera is mavlink or both."""
        if self.camera in ("mavlink", "both"):
            self.photos_sent += 1
            self._send_async(mavlink.MAV_CMD_DO_DIGICAM_CONTROL, [0, 0, 0, 0, 1, 0, 0])

    def photo_taken(self, record: dict) -> None:
        """The layer's photo record: hand it to the camera hook if the plan has one."""
        if self._camera_hook is not None:
            try:
                self._camera_hook(dict(record))
            except Exception as err:
                raise FlightError(f"camera hook raised {type(err).__name__}: {err}") from err

    def safe_state(self, why: str) -> None:
        """Stop acting on the plan: RTL (unless already returning, landing or on the ground)."""
        self.messages.append((self.now(), f"safe state: {why}"))
        self.detector, self.carrot = None, None
        self._say(f"safe state: {why}")
        if self.phase in ("ground", "landed", "landing", "rtl") or self.conn is None:
            return
        self.phase = "rtl"
        self._expect_mode = RTL
        self._landing_started_alt = self._alt
        try:
            self._send_async(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL],
                             critical=False)
            self.conn.mav.set_mode_send(self.sysid, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL)
        except OSError:
            pass

    def spend(self, seconds: float) -> None:
        """The runtime computed for ``seconds``: service the link (the aircraft flies by itself)."""
        self._pump(0.0)
        self._hold()
        self._raise_fault()

    def wait_event(self, deadline: float | None = None) -> None:
        """Service the link until the vehicle has an event for the plan, or mission time ``deadline``."""
        vt0 = self._tboot
        while not self.events:
            if deadline is not None and self.now() >= deadline:
                return
            self._pump(0.02)
            self._raise_fault()
            self._hold()
            if self._tboot - vt0 > self.max_wait:
                raise FlightError(f"no vehicle event in {self.max_wait:.0f} s of vehicle time (phase "
                                  f"{self.phase}): the plan waits for something that cannot happen")

    def _hold(self) -> None:
        """Block while the plan is paused (link lost, pilot in control)."""
        while self._paused is not None:
            self._pump(0.02)
            self._raise_fault()

    # ---- guidance ------------------------------------------------------------------------------------------------

    def _fly(self, path) -> None:
        pts = path.extended(2.0 * self.lead) if hasattr(path, "extended") else path.waypoints
        self.carrot = Carrot(pts, self.lead, self.rho)
        self._engaged = self.mode == GUIDED
        self._expect_mode = GUIDED
        p = self._pose
        self._carrot_along = self.carrot.project(p.x, p.y)
        self._segment = None
        self._steer(self._carrot_along, change_mode=self.mode != GUIDED, force=True)

    def _steer(self, along: float, change_mode: bool = False, force: bool = False) -> None:
        """Send the guided target for the Dubins segment the aircraft is on.

        On an arc the target is the arc's centre with the arc's radius and
        direction: the autopilot's own loiter controller then flies the arc
        exactly. On a straight it is a carrot ``lead`` metres ahead on the
        straight's line (extended past its end, so the turn that follows is not
        cut). The next segment is taken a little early (``anticipation``), as
        an aircraft must roll into a turn before the tangent point.
        """
        c = self.carrot
        seg = c.segment(along + self.anticipation)
        new = seg is not self._segment
        self._segment = seg
        if seg[0] == "S":
            if not force and not new and along - self._carrot_along < self.carrot_step \
                    and self._tboot - self._carrot_sent_vt < 2.0:
                return
            self._carrot_along = along
            x, y = self._line_carrot(seg, along)
            self._send_carrot(x, y, change_mode=change_mode)
            return
        if not force and not new and self._tboot - self._carrot_sent_vt < 5.0:
            return
        cx, cy = seg[3], seg[4]
        if self.geofence is not None and not self.geofence.contains_disc(cx, cy, self.rho * 1.5):
            x, y = self._carrot_point()  # an arc too close to the fence: a (shortened) carrot instead
            self._send_carrot(x, y, change_mode=change_mode)
            return
        self._send_carrot(cx, cy, change_mode=change_mode, radius=self.rho if seg[0] == "R" else -self.rho)

    def _line_carrot(self, seg, along: float) -> tuple[float, float]:
        x0, y0, ux, uy, sx = seg[3:]
        fence = self.geofence
        lead = self.lead
        for _ in range(5):  # never aim where circling would leave the fence: shorten the lead until inside
            d = along + lead - sx
            x, y = x0 + ux * d, y0 + uy * d
            if fence is None or fence.contains_disc(x, y, self.carrot_clearance):
                return x, y
            lead *= 0.5
        return self._carrot_point()

    def _carrot_point(self) -> tuple[float, float]:
        c = self.carrot
        lead = c.lead
        fence = self.geofence
        for _ in range(5):  # never aim where circling would leave the fence: shorten the lead until inside
            x, y = c.point(c.along + lead)
            if fence is None or fence.contains_disc(x, y, self.carrot_clearance):
                return x, y
            lead *= 0.5
        x, y = c.point(c.along)
        p = self._pose
        # An aircraft already outside (a pilot or a failsafe took it there) must be let back in along
        # its path; one inside must never be sent out.
        if fence is not None and not fence.contains_xy(x, y) and fence.contains_xy(p.x, p.y) \
                and self._fault is None:
            self._fault = GeofenceViolation(f"the path leaves the geofence at ({x:.0f}, {y:.0f}) m")
        return x, y

    def _send_carrot(self, x: float, y: float, change_mode: bool = False, radius: float | None = None) -> None:
        """DO_REPOSITION to (x, y): circle there at ``radius`` (signed: > 0 clockwise, ArduPlane's convention)."""
        lat, lon = self._latlon(x, y)
        flags = mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if change_mode else 0
        self._last_carrot = (x, y)
        self._carrot_sent_vt = self._tboot
        r = self.rho if radius is None else radius
        self._send_async(mavlink.MAV_CMD_DO_REPOSITION, [-1, flags, r, math.nan], use_int=True,
                         frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, x=round(lat * 1e7),
                         y=round(lon * 1e7), z=self.cruise_altitude, on_refused=self._carrot_refused)

    def _carrot_refused(self, result: int) -> None:
        # Refused without the change-mode flag = not in GUIDED any more. The ACK can overtake the
        # heartbeat that shows the new mode, so hold the carrots until the next heartbeat tells; only
        # refusals over several heartbeats that all say GUIDED are a fault.
        if self.mode != GUIDED or self._carrot_hold == self._hb_n:
            return
        self._carrot_hold = self._hb_n
        self._carrot_refusals += 1
        if self._carrot_refusals >= self.retries and self._fault is None:
            self._fault = CommandNotAcknowledged(f"the autopilot refused the guided target "
                                                 f"{self._carrot_refusals} times ({_result_name(result)}): "
                                                 "returning home")

    def _guide(self, prev: Pose, pose: Pose) -> None:
        det = self.detector
        if det is not None and det.update(prev, pose):
            self.detector = None
            self.events.append("arrived")
        c = self.carrot
        if c is None or c.lead <= 0.0:
            return
        along = c.project(pose.x, pose.y)
        if self.detector is not None and self.phase == "go":
            # missed the acceptance circle: re-plan from here rather than fly the extension away
            tx, ty = self.target_xy
            if along > c.length - 1.5 * self.lead and math.hypot(pose.x - tx, pose.y - ty) > self.radius:
                self.misses += 1
                self._say(f"missed the target by more than {self.radius:g} m: re-planning the approach")
                self._replan()
                return
        if self.mode == GUIDED and self._carrot_hold != self._hb_n:
            self._steer(along)

    def _replan(self) -> None:
        """A fresh path from where the aircraft is to the current target (free arrival)."""
        if self.target_xy is None:
            return
        path = plan_path(self._pose, self.target_xy, self.rho, None)
        self._fly(path)

    # ---- faults: modes, link, battery -----------------------------------------------------------------------------

    def _mode_changed(self, old: int, new: int, during_link_loss: bool) -> None:
        name = MODE_NAMES.get(new, str(new))
        if new in (GUIDED, AUTO):
            self._change_speed()  # every mode change resets DO_CHANGE_SPEED
        phase = self.phase
        if phase == "manual_takeoff":
            if new == GUIDED and self.armed and self._alt > 10.0:
                self._airborne_by_pilot()
            return
        if phase in ("go", "loiter"):
            if new == GUIDED:
                if not self._engaged:
                    self._engaged = True
                    return
                if self._paused == "pilot":
                    self._say("GUIDED is back: the plan resumes")
                    self._paused = None
                    self._resume_go()
                return
            if not self._engaged:
                return  # not in GUIDED yet (our DO_REPOSITION is on its way)
            failsafe = during_link_loss or self._tboot - self._failsafe_vt < 5.0
            if failsafe:
                self._say(f"the autopilot's failsafe switched to {name}")
                self._engaged = False
                if self._link_lost:
                    return  # _restore_link takes GUIDED back
                if self._failsafe_active:
                    # the autopilot no longer hears us (our uplink is down): wait for its failsafe to end
                    self._pause_failsafe()
                else:
                    self._resume_go(retake=True)
                return
            self._paused = "pilot"
            self._say(f"the pilot switched to {name}: the plan pauses until GUIDED is back")
        elif phase in ("takeoff", "flying"):
            plan_modes = (AUTO, TAKEOFF, GUIDED)
            if phase == "takeoff" and new == GUIDED and self._alt > 10.0:
                self._paused = None
                self._airborne_by_pilot()  # the pilot handed over in GUIDED: as a manual take-off
            elif new in plan_modes:
                if self._paused == "pilot":
                    self._paused = None
                    self._say(f"{name} is back: the plan resumes")
            elif old in plan_modes:
                if during_link_loss or self._tboot - self._failsafe_vt < 5.0:
                    self._say(f"the autopilot's failsafe switched to {name}")
                else:
                    self._paused = "pilot"
                    self._say(f"the pilot switched to {name}: the plan pauses until AUTO or GUIDED is back")
        elif phase == "landing" and old == AUTO and new != AUTO:
            if during_link_loss or self._tboot - self._failsafe_vt < 5.0:
                # a failsafe RTL in the middle of our landing: land, as planned, once we can
                self._say(f"the autopilot's failsafe switched to {name} during the landing: landing again")
                if self._link_lost:
                    self._relanding = True
                else:
                    self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False)
            else:
                self._say(f"the pilot switched to {name} during the landing")

    def _airborne_by_pilot(self) -> None:
        self.phase = "flying"
        self._engaged = True
        self.events.append("airborne")

    def _resume_go(self, retake: bool = False) -> None:
        """Re-issue the current go-to (from where the aircraft is now) or loiter."""
        if self.phase == "go" and self.target_xy is not None and self.detector is not None:
            path = plan_path(self._pose, self.target_xy, self.rho, None)
            self._fly(path)
        elif self.phase == "go":
            # arrived already: keep flying the extension beyond the target
            if self.carrot is not None:
                self._steer(self.carrot.along, change_mode=self.mode != GUIDED, force=True)
        elif self.phase == "loiter":
            self.loiter()
        if retake:
            self._engaged = self.mode == GUIDED

    def _pause_failsafe(self) -> None:
        self._paused = "failsafe"
        self._failsafe_pause_vt = self._tboot
        self._say("the plan pauses until the autopilot's failsafe is over")
        # our guided targets went unheard: they are re-issued on resuming, not retried now
        self._pending.pop(mavlink.MAV_CMD_DO_REPOSITION, None)

    def _lose_link(self, wall: float, silent: float) -> None:
        self._link_lost = True
        self._lost_since = wall
        if self.phase not in ("ground", "landed"):
            self._paused = "link"
        self._say(f"link lost (nothing for {silent:.1f} s): the plan pauses; the autopilot's failsafe "
                  "has the aircraft")

    def _restore_link(self) -> None:
        self._link_lost = False
        self._say("link restored")
        self._refresh_pending()
        if self._relanding and self.phase == "landing":
            self._relanding = False
            self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False)
        if self._paused == "link":
            self._paused = None
            if self.phase in ("go", "loiter"):
                self._resume_go(retake=True)
        if self.phase in ("go", "loiter") and self.mode != GUIDED:
            self._engaged = False

    def _refresh_pending(self) -> None:
        """Send the unacknowledged commands again, with fresh timers (the link just came back)."""
        wall, vt = time.monotonic(), self._tboot
        for p in self._pending.values():
            p.vt, p.wall = vt, wall
            p.send()

    def _battery_low(self, why: str) -> None:
        if self._battery is not None or self.phase in ("ground", "landed"):
            return
        self._battery = why
        self._say(f"battery low ({why}): returning to land")
        self.detector, self.carrot = None, None
        self._paused = None
        try:
            if self.phase not in ("landing", "rtl"):
                if self.landing_mode == "manual":
                    self.phase = "rtl"
                    self._expect_mode = RTL
                    self._landing_started_alt = self._alt
                    self._send_async(mavlink.MAV_CMD_DO_SET_MODE,
                                     [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL], critical=False)
                else:
                    self.phase = "landing"
                    self._expect_mode = AUTO
                    self._landing_started_alt = self._alt
                    self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False,
                                     on_refused=lambda r: self._send_async(
                                         mavlink.MAV_CMD_DO_SET_MODE,
                                         [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL], critical=False))
        finally:
            if self._fault is None:
                self._fault = BatteryLow(f"battery low ({why}): the aircraft returns to land")

    def _landed(self) -> None:
        self.phase = "landed"
        self.events.append("landed")

    # ---- end of flight ----------------------------------------------------------------------------------------------

    def finish(self) -> None:
        """Record the last pose, so the drawn track ends where the UAV is (as KinematicVehicle.finish)."""
        p = self._pose
        self.track.append((self.now(), p.x, p.y, self._alt, p.heading))

    def return_home(self) -> None:
        """After the plan: bring the aircraft home as the plan says (automatic: land; manual: RTL)."""
        if self.conn is None or self.phase in ("landing", "rtl", "landed") or (
                self.phase == "ground" and not self.armed):
            return
        self._paused = None
        try:
            self.land()
        except FlightError as err:
            self.safe_state(str(err))

    def wait_landed(self, timeout: float = 1800.0) -> str:
        """Wait (``timeout`` vehicle seconds) for an automatic landing to touch down.

        Returns "landed", "on the ground", "returning (RTL)", "landing timed out" or "link closed".
        """
        if self.conn is None:
            return "link closed"
        if self.phase == "landed":
            return "landed"
        if self.phase == "ground" and not self.armed:
            return "on the ground"
        if self.phase != "landing":
            return "returning (RTL)" if self.phase == "rtl" else f"still flying ({self.phase})"
        self._fault = None
        vt0 = self._tboot
        not_auto_since = None
        while self.phase != "landed":
            self._pump(0.02)
            self._fault = None  # nothing left to abort: the landing is the safe state
            if self.mode != AUTO:
                not_auto_since = self._tboot if not_auto_since is None else not_auto_since
                if self._tboot - not_auto_since > 30.0:
                    return f"the pilot has it ({self.mode_name})"
            else:
                not_auto_since = None
            if self._tboot - vt0 > timeout or (self._link_lost and time.monotonic() - self._lost_since >
                                               self.link_give_up):
                return "landing timed out"
        return "landed"

    def end_flight(self, timeout: float = 1800.0) -> str:
        """``return_home`` then ``wait_landed``."""
        self.return_home()
        return self.wait_landed(timeout)

    # ---- journal support --------------------------------------------------------------------------------------------

    def snapshot(self) -> dict:
        """What a resumed runtime needs to carry on with the vehicle (see runtime.journal)."""
        return {"phase": self.phase, "target": list(self.target_xy) if self.target_xy else None,
                "radius": self.radius, "armed_detector": self.detector is not None,
                "vehicle_time": self._tboot, "mission_time": self.now(), "distance": self.distance}

    def restore(self, snap: dict) -> None:
        """Carry on from a journal's snapshot: same mission clock, same go-to, same phase."""
        vt = snap.get("vehicle_time")
        if vt is not None and self._tboot >= vt:
            self.start_clock(snap["mission_time"] + (self._tboot - vt))  # the dead time counts
        else:
            self.start_clock(snap["mission_time"])
        self.distance = float(snap.get("distance", 0.0))
        phase = snap.get("phase", "ground")
        flying = self.armed and self._alt > 5.0
        if phase == "go" and snap.get("target") is not None:
            self.target_xy = tuple(snap["target"])
            self.radius = float(snap["radius"])
            self.phase = "go"
            if snap.get("armed_detector", True):
                self.detector = ArrivalDetector(self.target_xy, self.radius)
            self._resume_go(retake=True)
        elif phase == "loiter":
            self.loiter()
        elif phase == "takeoff":
            if flying:
                self.phase = "flying"
                self.events.append("airborne")
            else:
                self.takeoff()
        elif phase in ("landing", "rtl"):
            if not self.armed or self._alt < 1.0:
                self._landed()
            else:
                self.land()
        else:
            self.phase = "flying" if flying and phase != "ground" else phase

    # ---- helpers --------------------------------------------------------------------------------------------------------

    def _latlon(self, x: float, y: float) -> tuple[float, float]:
        return self._lat0 + y / self._k_lat, self._lon0 + x / self._k_lon

    def _say(self, text: str) -> None:
        self.messages.append((self.now(), text))
        self.status(text)

    @property
    def mode_name(self) -> str:
        """The flight mode's name (ArduPlane numbering)."""
        return MODE_NAMES.get(self.mode, str(self.mode))

    @property
    def paused(self) -> str | None:
        """Why the plan is paused ("link", "pilot") or None."""
        return self._paused

    @property
    def link_lost(self) -> bool:
        return self._link_lost


def _command_name(cmd: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(cmd)
    return entry.name if entry is not None else f"command {cmd}"


def _result_name(result) -> str:
    if result is None:
        return "no answer"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


def _mission_result_name(result) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else str(result)
