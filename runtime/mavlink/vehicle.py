r"""The runtime's vehicle over MAVLink, for an ArduPilot ArduPlane (SITL or hardware): the façade.

``MavlinkVehicle`` implements ``runtime.vehicle.FlightVehicle`` (the fast
simulator's ``Vehicle`` operations, plus the journal's and a flight's), so the
hybrid layer and the interpreter fly a real aircraft unchanged, as the paper's
hybrid layer did on the onboard computer. Its parts:

    link.py          connection, receive loop, heartbeats, tlog, vehicle clock
    commands.py      send, COMMAND_ACK matching, retries
    guidance.py      the carrot and the steering (pure functions)
    steering.py      sending the guided targets
    statemachine.py  the flight's phases (phases.py), mode changes, link loss, failsafes, battery
    setup.py         parameters, the fence, the take-off and landing mission
    transfer.py      the mission protocol: uploads and read-backs over a lossy link
    landing.py       waiting for the touchdown, faults during the landing kept

How each capability maps onto ArduPlane (observed on a 4.7-dev SITL)::

    takeoff  automatic: upload [home, NAV_TAKEOFF, DO_CHANGE_SPEED, LOITER_UNLIM,
             DO_LAND_START, approach WPs, NAV_LAND], arm, AUTO.  airborne = take-off
             altitude reached.  manual: the pilot takes off and hands over by
             switching to GUIDED; airborne = that switch while flying.
    go       the guided target follows the motion planner's Dubins path (steering.py).
    circle   stay over a location: a GUIDED loiter over it at the turn radius.
    wait     service the link until that much vehicle time has passed.
    land     automatic: DO_LAND_START (AUTO, the uploaded landing); manual: RTL and
             the pilot lands.  landed = on the ground (or disarmed).
    photo    DO_DIGICAM_CONTROL param5=1 and/or the plan's camera hook.
    speed    DO_CHANGE_SPEED after every mode change (a mode change resets it).

``now()`` is vehicle time (``time_boot_ms``) since the mission started. The
constructor does no I/O: ``connect()`` opens the link, waits for the first
heartbeat, checks the vehicle is a fixed-wing ArduPilot, requests the
telemetry streams and waits for a 3D fix and a position.
"""

from __future__ import annotations

import time
from collections import deque

from ..motion import ArrivalDetector
from ..plan import Plan
from ..vehicle import Pose
from .avoiding import AvoidingReturn
from .commands import OK_RESULTS, Commands, command_sender
from .config import MavlinkConfig, VehicleSpec, camera_hook
from .errors import (
    CommandNotAcknowledged,
    ConnectError,
    FlightError,
    LinkLost,
    NotAPlane,
    VehicleSetupError,
)
from .guidance import Carrot
from .landing import LandingWait
from .link import Link
from .modes import AUTO, GUIDED, RTL, mavlink, mode_name, result_name
from .phases import CIRCLING, IN_FLIGHT_PLAN, ON_GROUND, RETURNING, Phase
from .readiness import Readiness
from .setup import VehicleSetup
from .statemachine import FlightStateMachine
from .steering import Steering
from .transfer import MissionTransfer

_VTOL_TYPES = {19, 20, 21, 22, 23, 24, 25}
_COPTER_TYPES = {2, 3, 4, 13, 14, 15, 29, 35}
_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def check_autopilot(hb) -> None:
    """Refuse anything but a fixed-wing ArduPilot (its first heartbeat)."""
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


class MavlinkVehicle(AvoidingReturn, FlightStateMachine, Steering, VehicleSetup, MissionTransfer, LandingWait,
                     Readiness):
    """An ArduPlane behind the runtime's vehicle interface (see the module docstring).

    ``connect``: a connection string (``parse_connection``). ``plan``: the plan
    (read once, by ``VehicleSpec.from_plan``). ``rundir``: where ``flight.tlog``
    goes. ``status``: called with one-line messages worth telling the operator.
    """

    def __init__(self, connect: str, plan: Plan, *, config: MavlinkConfig | None = None, rundir=None,
                 status=None, geofence=None):
        self.config = cfg = config or MavlinkConfig()
        self.spec = spec = VehicleSpec.from_plan(plan)
        self.camera, self._camera_hook = camera_hook(spec.camera)
        self.link = Link(connect, cfg, rundir)
        self.commands = Commands(lambda: self.link.tboot, ack_timeout=cfg.ack_timeout, ack_wall_min=cfg.ack_wall_min,
                                 retries=cfg.retries, on_fault=self._set_fault, say=self._say)
        self.tune({})
        self.status = status or (lambda text: None)
        self.on_tick = None  # called on every pass of the receive loop (a progress display; keep it cheap)
        self.geofence = geofence
        self._init_avoiding(spec.rho)  # no-fly regions (AvoidingReturn)
        hx, hy, hh = spec.home
        self.home_xy, self.home_heading = (hx, hy), hh
        self.home_latlon: tuple[float, float] | None = None
        self._init_flight_state(Pose(hx, hy, hh))
        self._init_link_state()

    def _init_flight_state(self, home: Pose) -> None:
        self.events: deque[str] = deque()
        self.track: list[tuple[float, float, float, float, float]] = []
        self.distance = 0.0
        self.messages: list[tuple[float, str]] = []
        self.phase = Phase.GROUND
        self.detector: ArrivalDetector | None = None
        self.carrot: Carrot | None = None
        self.target_xy: tuple[float, float] | None = None
        self.radius = 0.0
        self._stay_centre: tuple[float, float] | None = None
        self.photos_sent = 0
        self.misses = 0
        self._fault: FlightError | None = None
        self.landing_faults: list[str] = []  # faults seen while landing (see wait_landed)
        self._pose = home
        self._alt = 0.0
        self._groundspeed = 0.0
        self._t0 = 0.0             # vehicle time at the mission start
        self._now_offset = 0.0     # mission time carried over by a resume
        self._next_sample = 0.0
        self._paused: str | None = None   # "link", "pilot", "failsafe", "operator", None
        self._operator: str | None = None  # a pause/resume/stop asked from another thread (MAVProxy)
        self._operator_stopped = False
        self._engaged = False             # GUIDED observed since the current go-to was issued
        self._expect_mode: int | None = None
        self._battery: str | None = None
        self._landing_seq: int | None = None
        self._landing_started_alt = 0.0   # highest altitude since the landing began (touchdown = below 1 m)
        self._high_since: float | None = None   # vehicle time the take-off reached its altitude
        self._arrival: float | None = None       # the current go-to's arrival heading, if fixed
        self._relanding = False
        self._segment = None
        self._last_carrot: tuple[float, float] | None = None
        self._carrot_refusals = 0
        self._carrot_along = 0.0
        self._carrot_hold = -1   # heartbeat count at the last refused carrot
        self._carrot_sent_vt = -1e9

    def _init_link_state(self) -> None:
        self.mode: int | None = None
        self.armed = False
        self.params: dict[str, float] = {}
        self._param_types: dict[str, int] = {}
        self._param_count = 0
        self._param_seen: set[int] = set()
        self._mission_inbox: deque = deque()
        self._transferring = False
        self._have_position = False
        self._origin: tuple[float, float] | None = None   # GPS_GLOBAL_ORIGIN
        self._origin_text = False          # "EKF3 IMU0 origin set"
        self._position_after_origin = False
        self._home_after_origin = False
        self._prearm: bool | None = None   # SYS_STATUS's pre-arm bit (None: not reported)
        self._fence_breaches = -1          # FENCE_STATUS breach_count (-1: none seen yet)
        self._pilot_switch: tuple[float, str] | None = None   # a pilot's switch not yet reported
        self._fence_breached_vt = -1e9
        self._fix = 0
        self._mission_current = 0
        self._link_lost = False
        self._lost_since = 0.0
        self._failsafe_vt = -1e9
        self._failsafe_active = False
        self._failsafe_pause_vt = 0.0
        self._hb_n = 0
        self._statustexts: deque[str] = deque(maxlen=20)
        self._handler_table = self._handlers()

    # ---- connection --------------------------------------------------------------------------

    def connect(self) -> None:
        """Open the link and the tlog (even a failed connection leaves its log), wait for the first
        heartbeat, check the vehicle, request the streams, wait until the autopilot is ready (``wait_ready``)."""
        link = self.link
        try:
            link.open()
            hb = link.wait_heartbeat()
            check_autopilot(hb)
            self._on_heartbeat(hb)
            link.request_streams()
            self.wait_ready()
        except VehicleSetupError:
            self.close()
            raise
        self._t0 = link.tboot
        self._next_sample = 0.0
        link.start_heartbeats()

    def close(self) -> None:
        """Close the link and the tlog (idempotent)."""
        self.link.close()

    @property
    def conn(self):
        """pymavlink's connection (None when closed)."""
        return self.link.conn

    @property
    def sysid(self) -> int:
        """The autopilot's MAVLink system id."""
        return self.link.sysid

    def latlon(self, x: float, y: float) -> tuple[float, float]:
        """The plan's local metres to latitude and longitude (``runtime.geometry.Grid``)."""
        lat, lon = self.spec.grid.to_latlon(x, y)
        return float(lat), float(lon)

    def local(self, lat: float, lon: float) -> tuple[float, float]:
        """Latitude and longitude to the plan's local metres."""
        x, y = self.spec.grid.to_local(lat, lon)
        return float(x), float(y)

    _local = local

    # ---- the receive loop and waiting ----------------------------------------------------------------

    def _pump(self, timeout: float = 0.0) -> int:
        """Read what has arrived (waiting up to ``timeout`` wall s for the first), then tick."""
        if self.link.conn is None:
            raise LinkLost("the link is closed")
        n = self.link.receive(self._handler_table, timeout)
        self._tick()
        return n

    def _timed_out(self, vt0: float, wall0: float, timeout: float, wall_min: float | None = None) -> bool:
        wall = time.monotonic() - wall0
        wall_min = self.commands.timer.rto if wall_min is None else max(wall_min, self.commands.timer.rto)
        return (self.link.tboot - vt0 >= timeout and wall >= wall_min) or wall >= max(timeout, 1.0) * 10

    def _wait(self, cond, timeout: float, what: str, setup: bool = False, wall_min: float | None = None) -> None:
        """Service the link until ``cond()``; ``timeout`` in vehicle seconds (a wall bound backs it up)."""
        vt0, wall0 = self.link.tboot, time.monotonic()
        while not cond():
            self._pump(0.01)
            if not setup:
                self._raise_fault()
            if self._link_lost and time.monotonic() - self._lost_since > self.config.link_give_up:
                raise LinkLost(f"no link while waiting for {what}")
            if self._timed_out(vt0, wall0, timeout, wall_min) and not cond():
                exc = ConnectError if setup else CommandNotAcknowledged
                raise exc(f"no {what} within {timeout:g} s of vehicle time")

    def _raise_fault(self) -> None:
        if self._fault is not None:
            fault, self._fault = self._fault, None
            self._say(str(fault))
            raise fault

    def _hold(self) -> None:
        """Block while the plan is paused (link lost, pilot in control)."""
        while self._paused is not None:
            self._pump(0.02)
            self._raise_fault()

    # ---- commands -------------------------------------------------------------------------------------

    def _send_async(self, command: int, params, *, use_int: bool = False, frame: int = 0, x: int = 0, y: int = 0,
                    z: float = 0.0, critical: bool = True, on_refused=None, supersede: bool = False):
        link = self.link
        send = command_sender(link.mav, (link.sysid, link.compid), command, params, use_int=use_int,
                              frame=frame, x=x, y=y, z=z)
        return self.commands.send(command, send, critical=critical, on_refused=on_refused, supersede=supersede)

    def command(self, command: int, params=(), *, use_int: bool = False, frame: int = 0, x: int = 0,
                y: int = 0, z: float = 0.0, critical: bool = True) -> int | None:
        """Send a command and wait (vehicle time, with retries) for its ACK; the MAV_RESULT or None."""
        cfg = self.config
        pend = self._send_async(command, params, use_int=use_int, frame=frame, x=x, y=y, z=z,
                                critical=critical, on_refused=lambda r: None)
        self._wait(lambda: pend.result is not None or not self.commands.outstanding(pend),
                   cfg.ack_timeout * (cfg.retries + 2), f"the acknowledgement of {pend.name}",
                   wall_min=cfg.ack_wall_min * (cfg.retries + 2))
        if pend.result is None and critical:
            raise CommandNotAcknowledged(f"{pend.name} was not acknowledged after {cfg.retries} tries")
        return pend.result

    def set_mode(self, mode: int, wait: bool = True) -> None:
        """DO_SET_MODE; with ``wait``, until the heartbeat reports the mode."""
        self._expect_mode = mode
        if not wait:
            self._send_async(_SET_MODE, [_CUSTOM, mode], critical=False)
            return
        result = self.command(_SET_MODE, [_CUSTOM, mode])
        if result not in OK_RESULTS:
            raise CommandNotAcknowledged(f"the autopilot refused mode {mode_name(mode)} ({result_name(result)})")
        self._wait(lambda: self.mode == mode, self.config.ack_timeout * 2, f"mode {mode_name(mode)}")

    # ---- the vehicle interface -----------------------------------------------------------------------------

    def now(self) -> float:
        """Mission time, seconds of vehicle time since the mission started."""
        return self.link.tboot - self._t0 + self._now_offset

    def pose(self) -> Pose:
        """Where the UAV is, in the plan's local frame."""
        return self._pose

    @property
    def altitude(self) -> float:
        """Height above home, metres."""
        return self._alt

    def start_clock(self, offset: float = 0.0) -> None:
        """Mission time 0 (plus ``offset``, a resumed mission's time) is now."""
        self._t0 = self.link.tboot
        self._now_offset = float(offset)
        self._next_sample = 0.0

    def takeoff(self) -> None:
        """Automatic: arm and fly the uploaded take-off (AUTO). Manual: wait for the pilot's GUIDED."""
        if self.spec.takeoff == "manual":
            self.phase = Phase.MANUAL_TAKEOFF
            self._say("manual take-off: take off and switch to GUIDED to hand over to the plan")
            if self.mode == GUIDED and self.armed and self._alt > 10.0:
                self._airborne_by_pilot()
            return
        if not self.armed:
            self.arm()
        self.phase = Phase.TAKEOFF
        self._expect_mode = AUTO
        if self.mode == AUTO:
            return  # armed in AUTO: ArduPlane starts the mission by itself (MISSION_START would be DENIED)
        # MISSION_START is accepted outside AUTO and switches to AUTO itself (docs/flying.md)
        result = self.command(mavlink.MAV_CMD_MISSION_START, [1, 0], critical=False)
        if result != mavlink.MAV_RESULT_ACCEPTED and self.mode != AUTO:
            self.set_mode(AUTO)

    def go(self, path, target, radius: float) -> None:
        """Fly ``path`` (carrot on it); ``arrived`` when passing within ``radius`` of ``target``."""
        self.target_xy = (float(target[0]), float(target[1]))
        self.radius = float(radius)
        # a missed approach is flown again onto the same arrival heading, so the plan's pattern
        # (rows, columns) goes on as planned
        self._arrival = path.end_pose.heading if getattr(path, "fixed_arrival", False) else None
        self.detector = ArrivalDetector(self.target_xy, self.radius)
        self.phase = Phase.GO
        self._fly(path)

    def land(self, path=None) -> None:
        """Automatic: the uploaded landing (DO_LAND_START, AUTO); manual: RTL, the pilot lands.

        With ``path`` (one round the no-fly regions to ``return_point()``), that path is flown in
        GUIDED first: the autopilot's own way to the landing is a straight line."""
        if path is not None:
            self._return_along(path)
            return
        self._land_on_arrival = False
        self.detector, self.carrot = None, None
        self._engaged = False
        self._landing_started_alt = self._alt
        if self.spec.landing == "manual":
            self.phase = Phase.RTL
            self._expect_mode = RTL
            self.set_mode(RTL)
            self._say("manual landing: returning home (RTL); land the aircraft")
            return
        self.phase = Phase.LANDING
        self._expect_mode = AUTO
        result = self.command(mavlink.MAV_CMD_DO_LAND_START, [])
        if result != mavlink.MAV_RESULT_ACCEPTED:
            if self._landing_seq is None:
                raise CommandNotAcknowledged(f"the autopilot has no landing sequence ({result_name(result)})")
            self.set_mode(AUTO)
            self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [self._landing_seq])

    def loiter(self) -> None:
        """Circle where the UAV is (a GUIDED target here)."""
        self.detector = None
        self.phase = Phase.LOITER
        p = self._pose
        self.carrot = Carrot([(p.x, p.y)], 0.0)
        self._send_carrot(p.x, p.y, change_mode=self.mode != GUIDED)

    def circle(self, centre) -> None:
        """Stay over ``centre`` (x, y): a GUIDED loiter over it at the aircraft's turn radius."""
        x, y = float(centre[0]), float(centre[1])
        self.detector = None
        self.phase = Phase.STAY
        self._stay_centre = (x, y)
        self.carrot = Carrot([(x, y)], 0.0)
        self._send_carrot(x, y, change_mode=self.mode != GUIDED)

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of vehicle time pass, servicing the link (the aircraft flies on)."""
        end = self.link.tboot + max(0.0, float(seconds))
        while self.link.tboot < end:
            self._pump(0.02)
            self._raise_fault()
            self._hold()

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
        if self._operator_stopped:
            return   # the operator took the aircraft: it circles where the runtime left it
        if self.phase in ON_GROUND or self.phase in RETURNING or self.link.conn is None:
            return
        self.phase = Phase.RTL
        self._expect_mode = RTL
        self._landing_started_alt = self._alt
        try:
            self._send_async(_SET_MODE, [_CUSTOM, RTL], critical=False)
            self.link.mav.set_mode_send(self.link.sysid, _CUSTOM, RTL)
        except OSError:
            pass

    def spend(self, seconds: float) -> None:
        """The runtime computed for ``seconds``: service the link (the aircraft flies by itself)."""
        self._pump(0.0)
        self._hold()
        self._raise_fault()

    def wait_event(self, deadline: float | None = None) -> None:
        """Service the link until the vehicle has an event for the plan, or mission time ``deadline``."""
        vt0 = self.link.tboot
        while not self.events:
            if deadline is not None and self.now() >= deadline:
                return
            self._pump(0.02)
            self._raise_fault()
            self._hold()
            if self.link.tboot - vt0 > self.config.max_wait:
                raise FlightError(f"no vehicle event in {self.config.max_wait:.0f} s of vehicle time (phase "
                                  f"{self.phase}): the plan waits for something that cannot happen")

    def finish(self) -> None:
        """Record the last pose, so the drawn track ends where the UAV is (as KinematicVehicle.finish)."""
        p = self._pose
        self.track.append((self.now(), p.x, p.y, self._alt, p.heading))

    # ---- end of flight ----------------------------------------------------------------------------------------------

    def return_home(self) -> None:
        """After the plan: bring the aircraft home as the plan says (automatic: land; manual: RTL)."""
        if self.link.conn is None or self.phase in RETURNING or self.phase is Phase.LANDED or (
                self.phase is Phase.GROUND and not self.armed):
            return
        self._paused = None
        try:
            self.land(self._path_home())  # round the no-fly regions, if any (AvoidingReturn)
        except FlightError as err:
            self.safe_state(str(err))

    def end_flight(self, timeout: float = 1800.0) -> str:
        """``return_home`` then ``wait_landed``."""
        self.return_home()
        return self.wait_landed(timeout)

    # ---- journal support --------------------------------------------------------------------------------------------

    def snapshot(self) -> dict:
        """What a resumed runtime needs to carry on with the vehicle (see runtime.journal)."""
        return {"phase": self.phase.value, "target": list(self.target_xy) if self.target_xy else None,
                "radius": self.radius, "armed_detector": self.detector is not None,
                "centre": list(self._stay_centre) if self._stay_centre else None,
                "vehicle_time": self.link.tboot, "mission_time": self.now(), "distance": self.distance,
                "returning": self._land_on_arrival}  # on the way back round no-fly regions (AvoidingReturn)

    def restore(self, snap: dict) -> None:
        """Carry on from a journal's snapshot: same mission clock, same go-to, same phase."""
        vt, tboot = snap.get("vehicle_time"), self.link.tboot
        if vt is not None and tboot >= vt:
            self.start_clock(snap["mission_time"] + (tboot - vt))  # the dead time counts
        else:
            self.start_clock(snap["mission_time"])
        self.distance = float(snap.get("distance", 0.0))
        phase = Phase(snap.get("phase", "ground"))
        flying = self.armed and self._alt > 5.0
        if not flying and phase in IN_FLIGHT_PLAN - {Phase.TAKEOFF}:
            self._take_off_again()
            flying = True
        if phase is Phase.GO and snap.get("returning"):
            self.land(self._path_home())
        elif phase is Phase.GO and snap.get("target") is not None:
            self.target_xy = tuple(snap["target"])
            self.radius = float(snap["radius"])
            self.phase = Phase.GO
            if snap.get("armed_detector", True):
                self.detector = ArrivalDetector(self.target_xy, self.radius)
            self._resume_go(retake=True)
        elif phase is Phase.STAY and snap.get("centre") is not None:
            self.circle(snap["centre"])
        elif phase in CIRCLING:
            self.loiter()
        elif phase is Phase.TAKEOFF:
            if flying:
                self.phase = Phase.FLYING
                self.events.append("airborne")
            else:
                self.takeoff()
        elif phase in RETURNING:
            if not self.armed or self._alt < 1.0:
                self._landed()
            else:
                self.land()
        else:
            self.phase = Phase.FLYING if flying and phase is not Phase.GROUND else phase

    def _take_off_again(self) -> None:
        """A flight resumed with the aircraft on the ground (a new simulator, a landing since): take off
        again and let the plan carry on from the air. The plan already had its ``airborne``: none is
        reported now."""
        self._say("the aircraft is on the ground: taking off again to resume the mission")
        if self.armed and self._alt < 1.0 and self.mode != AUTO:
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0], critical=False)  # disarmed before a new start
        self.takeoff()
        self._wait(lambda: self.phase is Phase.FLYING, 300.0, "the take-off to resume from")
        if "airborne" in self.events:
            self.events.remove("airborne")

    # ---- helpers --------------------------------------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        self.messages.append((self.now(), text))
        self.status(text)

    @property
    def mode_name(self) -> str:
        """The flight mode's name (ArduPlane numbering)."""
        return mode_name(self.mode)

    @property
    def paused(self) -> str | None:
        """Why the plan is paused ("link", "pilot", "failsafe", "operator") or None."""
        return self._paused

    @property
    def link_lost(self) -> bool:
        """Whether the link is down now."""
        return self._link_lost
