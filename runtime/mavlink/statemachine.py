"""The MAVLink vehicle's flight state machine: what each message does to the flight, and the faults.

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

``FlightStateMachine`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``),
whose constructor sets the state it reads.
"""

from __future__ import annotations

import math
import re
import time

from ..vehicle import Pose, wrap_pi
from .errors import BatteryLow, GeofenceViolation, LandedWhilePaused, LinkLost, OperatorStopped
from .modes import AUTO, GUIDED, RTL, TAKEOFF, mavlink, mode_name
from .phases import GUIDED_PHASES, IN_FLIGHT_PLAN, ON_GROUND, RETURNING, Phase

_BATTERY_TEXT = re.compile(r"batt\w*\s.*\b(low|critical|failsafe)\b|low batt|battery failsafe", re.IGNORECASE)
_FAILSAFE_TEXT = re.compile(r"failsafe", re.IGNORECASE)
SETTLE = 20.0   # vehicle s after reaching the altitude: the most the first path waits for the speed to settle
_FENCE_TEXT = re.compile(r"fence breach", re.IGNORECASE)
_FAILSAFE_OFF = re.compile(r"\boff\b|clear|ended|resolved", re.IGNORECASE)
_ORIGIN_TEXT = re.compile(r"origin set", re.IGNORECASE)
_PLAN_MODES = (AUTO, TAKEOFF, GUIDED)


class FlightStateMachine:
    """Message handlers, mode changes, link loss, failsafes and the battery (see the module docstring)."""

    def _handlers(self) -> dict:
        return {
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
            "MISSION_COUNT": self._on_mission_msg,
            "MISSION_ITEM_INT": self._on_mission_msg,
            "MISSION_ITEM": self._on_mission_msg,
            "MISSION_CURRENT": self._on_mission_current,
            "HOME_POSITION": self._on_home,
            "GPS_GLOBAL_ORIGIN": self._on_origin,
            "FENCE_STATUS": self._on_fence_status,
            "ATTITUDE": self._on_timed,
            "SYSTEM_TIME": self._on_timed,
        }

    def _set_fault(self, err) -> None:
        """Remember the first fault; the plan's next call raises it."""
        if self._fault is None:
            self._fault = err

    def _failsafe_recent(self, during_link_loss: bool) -> bool:
        """A mode change now is the autopilot's failsafe, not the pilot."""
        return during_link_loss or self.link.tboot - self._failsafe_vt < 5.0

    # ---- the receive loop's tick ------------------------------------------------------------------------

    def _tick(self) -> None:
        wall = time.monotonic()
        link = self.link
        link.tick(wall)
        if not self._link_lost:
            silent = link.silent(wall)
            if silent is not None:
                self._lose_link(wall, silent)
        elif wall - self._lost_since > self.config.link_give_up:
            self._set_fault(LinkLost(f"no link for {self.config.link_give_up:g} s: the autopilot's failsafe has "
                                     "the aircraft; the mission is abandoned"))
        if self._paused == "failsafe" and link.tboot - self._failsafe_pause_vt > self.config.failsafe_wait:
            # no "failsafe off" came (a lost STATUSTEXT): try to take GUIDED back anyway
            self._paused = None
            self._failsafe_active = False
            self._say("no end of the autopilot's failsafe reported: taking GUIDED back")
            self.commands.refresh()
            if self.phase in GUIDED_PHASES:
                self._resume_go(retake=True)
        if self._pilot_switch is not None and link.tboot - self._pilot_switch[0] >= 1.0:
            text, self._pilot_switch = self._pilot_switch[1], None
            self._say(text)
        if self._operator is not None:
            self._operator_request()
        if self.commands and not self._link_lost and self._paused != "failsafe":
            self.commands.check(wall)
        if self.on_tick is not None:
            self.on_tick()

    def request_pause(self) -> None:
        """Ask the plan to pause (from any thread): the aircraft circles where it is."""
        self._operator = "pause"

    def request_resume(self) -> None:
        """Ask a paused plan to go on (from any thread): the current go-to is re-issued."""
        self._operator = "resume"

    def request_stop(self) -> None:
        """Stop the runtime (from any thread): the aircraft circles where it is, the plan ends."""
        self._operator = "stop"

    def _operator_request(self) -> None:
        # Handled here, on the runtime's own thread, so no other thread touches the guidance state.
        request, self._operator = self._operator, None
        if request == "stop":
            if self.phase in IN_FLIGHT_PLAN:
                p = self._pose
                self._send_carrot(p.x, p.y, change_mode=self.mode != GUIDED)
            self._operator_stopped = True
            self._set_fault(OperatorStopped("stopped by the operator: the aircraft circles where it was; "
                                            "it is the ground station's now"))
        elif request == "pause" and self._paused is None:
            self._paused = "operator"
            p = self._pose
            self._send_carrot(p.x, p.y, change_mode=self.mode != GUIDED)
            self._say("paused by the operator: circling here")
        elif request == "resume" and self._paused == "operator":
            self._paused = None
            self._resume_go(retake=True)
            self._say("resumed by the operator")

    # ---- handlers (hot path: keep them cheap) ---------------------------------------------------------------

    def _on_timed(self, m) -> None:
        ms = getattr(m, "time_boot_ms", None)
        if ms is not None:
            self.link.clock(ms)

    def _on_heartbeat(self, m) -> None:
        if m.get_srcComponent() != self.link.compid or m.type == mavlink.MAV_TYPE_GCS:
            return
        self.link.last_hb_vt = self.link.tboot
        self._hb_n += 1
        was_lost = self._link_lost
        armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = m.custom_mode
        if armed != self.armed:
            self.armed = armed
            if not armed and self.phase in RETURNING and "landed" not in self.events:
                self._landed()
            elif not armed and self._paused is not None and self.phase in IN_FLIGHT_PLAN:
                self._landed_while_paused()
        if mode != self.mode:
            old, self.mode = self.mode, mode
            if old is not None:
                self._mode_changed(old, mode, was_lost)
        if was_lost:
            self._restore_link()

    def _on_position(self, m) -> None:
        self.link.clock(m.time_boot_ms)
        if m.lat == 0 and m.lon == 0:
            return  # before the EKF has an origin ArduPlane reports 0, 0: no position at all
        if self._origin is not None or self._origin_text:
            self._position_after_origin = True
        x, y = self._local(m.lat * 1e-7, m.lon * 1e-7)
        vx, vy = m.vy * 0.01, m.vx * 0.01  # east, north
        gs = math.hypot(vx, vy)
        prev = self._pose
        if m.hdg != 65535:
            h = wrap_pi(math.radians(90.0 - m.hdg * 0.01))
        elif gs > 1.0:
            h = math.atan2(vy, vx)
        else:
            h = prev.heading
        pose = Pose(x, y, h)
        self._pose, self._alt, self._groundspeed = pose, m.relative_alt * 0.001, gs
        if not self._have_position:
            self._have_position = True
            return
        if self.phase not in ON_GROUND:
            self._record_track(prev, pose)
        self._position_events(prev, pose, gs)

    def _record_track(self, prev: Pose, pose: Pose) -> None:
        self.distance += math.hypot(pose.x - prev.x, pose.y - prev.y)
        t = self.link.tboot - self._t0
        if t >= self._next_sample:
            self.track.append((self.now(), pose.x, pose.y, self._alt, pose.heading))
            self._next_sample = t + self.config.track_every

    def _position_events(self, prev: Pose, pose: Pose, gs: float) -> None:
        phase = self.phase
        if phase in GUIDED_PHASES:
            if self._paused is None and self._engaged:
                self._guide(prev, pose)
        elif phase is Phase.TAKEOFF and self._paused is None:
            alt = self.spec.altitude
            if self._alt >= alt - max(3.0, 0.05 * alt) or (
                    self._mission_current > 1 and self.mode == AUTO and self._alt > 10.0):
                # ArduPlane climbs out at full throttle (27 m/s on SITL for a 17 m/s plan) and slows
                # down over some 6 s: the first path, planned at the plan's speed, waits for it
                # (turns grow with the square of the speed), at most ``SETTLE`` s
                high = self._high_since = self.link.tboot if self._high_since is None else self._high_since
                if gs <= 1.25 * self.spec.speed or self.link.tboot - high >= SETTLE:
                    self.phase = Phase.FLYING
                    self.events.append("airborne")
        elif phase in RETURNING and self._alt < 1.0 and gs < 1.0 and self._landing_started_alt > 5.0:
            self._landed()
        if phase in RETURNING and self._alt > self._landing_started_alt:
            self._landing_started_alt = self._alt

    def _on_gps(self, m) -> None:
        self._fix = m.fix_type

    def _on_home(self, m) -> None:
        self.home_latlon = (m.latitude * 1e-7, m.longitude * 1e-7)
        if self._origin is not None or self._origin_text:
            self._home_after_origin = True

    def _on_mission_current(self, m) -> None:
        self._mission_current = m.seq

    def _on_sys_status(self, m) -> None:
        self._prearm_status(m)
        cfg = self.config
        if 0 <= m.battery_remaining < cfg.battery_low_percent:
            self._battery_low(f"battery at {m.battery_remaining}%")
        elif cfg.battery_low_voltage > 0 and 0 < m.voltage_battery < cfg.battery_low_voltage * 1000:
            self._battery_low(f"battery at {m.voltage_battery / 1000:.2f} V")

    def _on_battery_status(self, m) -> None:
        if 0 <= m.battery_remaining < self.config.battery_low_percent:
            self._battery_low(f"battery at {m.battery_remaining}%")

    def _on_statustext(self, m) -> None:
        text = m.text if isinstance(m.text, str) else m.text.decode("ascii", "ignore")
        text = text.rstrip("\x00")
        self._statustexts.append(text)
        if _ORIGIN_TEXT.search(text):
            self._origin_text = True
        if _FENCE_TEXT.search(text):
            self._say(f"autopilot: {text}")
            self._fence_breach(text)
            return
        if _BATTERY_TEXT.search(text):
            self._failsafe_vt = self.link.tboot  # the autopilot may act on it (BATT_FS_LOW_ACT)
            self._battery_low(f"autopilot: {text}")
        elif _FAILSAFE_TEXT.search(text):
            self._failsafe_vt = self.link.tboot
            self._say(f"autopilot: {text}")
            if _FAILSAFE_OFF.search(text):
                self._failsafe_active = False
                if self._paused == "failsafe":
                    self._say("the autopilot's failsafe is over: the plan resumes")
                    self._paused = None
                    if self.phase in GUIDED_PHASES:
                        self._resume_go(retake=True)
            else:
                self._failsafe_active = True
        elif m.severity <= mavlink.MAV_SEVERITY_WARNING:
            self._say(f"autopilot: {text}")

    def _on_fence_status(self, m) -> None:
        count = int(m.breach_count)
        if self._fence_breaches < 0:
            self._fence_breaches = count  # breaches before this flight are not ours
        elif m.breach_status and count > self._fence_breaches:
            self._fence_breaches = count
            self._fence_breach(f"FENCE_STATUS breach type {int(m.breach_type)}, {count} so far")

    def _fence_breach(self, what: str) -> None:
        """The autopilot reports a fence breach: its FENCE_ACTION (RTL) has the aircraft, not the pilot."""
        self._failsafe_vt = self.link.tboot
        self._pilot_switch = None  # the RTL that came with the breach was the fence's
        if self.link.tboot - self._fence_breached_vt < 5.0:
            return  # the same breach (FENCE_STATUS and the STATUSTEXT both report it)
        self._fence_breached_vt = self.link.tboot
        if self.phase in IN_FLIGHT_PLAN:
            self._set_fault(GeofenceViolation(f"the aircraft breached the geofence ({what}): the autopilot's "
                                              "FENCE_ACTION has it; the mission stops"))

    def _pilot_switched(self, text: str) -> None:
        """A mode change nobody else explains: the pilot, unless a fence breach follows within 1 s.

        ArduPlane reports a breach's RTL in the heartbeat first and its STATUSTEXT ~0.1 s later
        (docs/flying.md "Fence"), so the verdict waits a second of vehicle time.
        """
        self._paused = "pilot"
        self._pilot_switch = (self.link.tboot, text)

    def _on_param_value(self, m) -> None:
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "ignore")
        name = name.rstrip("\x00")
        self.params[name] = float(m.param_value)
        self._param_types[name] = m.param_type
        self._param_count = m.param_count
        if 0 <= m.param_index < 65535:
            self._param_seen.add(m.param_index)

    def _on_mission_msg(self, m) -> None:
        if self._transferring:
            self._mission_inbox.append(m)

    def _on_command_ack(self, m) -> None:
        if m.command == mavlink.MAV_CMD_DO_REPOSITION and m.result == mavlink.MAV_RESULT_ACCEPTED:
            self._carrot_refusals = 0
        self.commands.acknowledge(m.command, m.result)

    # ---- mode changes ---------------------------------------------------------------------------------------

    def _mode_changed(self, old: int, new: int, during_link_loss: bool) -> None:
        if new in (GUIDED, AUTO):
            self._change_speed()  # every mode change resets DO_CHANGE_SPEED
        phase = self.phase
        if phase is Phase.MANUAL_TAKEOFF:
            if new == GUIDED and self.armed and self._alt > 10.0:
                self._airborne_by_pilot()
        elif phase in GUIDED_PHASES:
            self._mode_changed_guided(new, during_link_loss)
        elif phase in (Phase.TAKEOFF, Phase.FLYING):
            self._mode_changed_auto(old, new, during_link_loss)
        elif phase is Phase.LANDING and old == AUTO and new != AUTO:
            self._mode_changed_landing(new, during_link_loss)

    def _mode_changed_guided(self, new: int, during_link_loss: bool) -> None:
        """The mode changed while the plan flies in GUIDED."""
        name = mode_name(new)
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
        if self._failsafe_recent(during_link_loss):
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
        self._pilot_switched(f"the pilot switched to {name}: the plan pauses until GUIDED is back")

    def _mode_changed_auto(self, old: int, new: int, during_link_loss: bool) -> None:
        """The mode changed during the take-off, or flying between go-tos (AUTO's loiter)."""
        name = mode_name(new)
        if self.phase is Phase.TAKEOFF and new == GUIDED and self._alt > 10.0:
            self._paused = None
            self._airborne_by_pilot()  # the pilot handed over in GUIDED: as a manual take-off
        elif new in _PLAN_MODES:
            if self._paused == "pilot":
                self._paused = None
                self._say(f"{name} is back: the plan resumes")
        elif old in _PLAN_MODES:
            if self._failsafe_recent(during_link_loss):
                self._say(f"the autopilot's failsafe switched to {name}")
            else:
                self._pilot_switched(f"the pilot switched to {name}: the plan pauses until AUTO or GUIDED is back")

    def _mode_changed_landing(self, new: int, during_link_loss: bool) -> None:
        """The landing left AUTO."""
        name = mode_name(new)
        if self._failsafe_recent(during_link_loss):
            # a failsafe RTL in the middle of our landing: land, as planned, once we can
            self._say(f"the autopilot's failsafe switched to {name} during the landing: landing again")
            if self._link_lost:
                self._relanding = True
            else:
                self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False)
        else:
            self._say(f"the pilot switched to {name} during the landing")

    def _airborne_by_pilot(self) -> None:
        self.phase = Phase.FLYING
        self._engaged = True
        self.events.append("airborne")

    def _resume_go(self, retake: bool = False) -> None:
        """Re-issue the current go-to (from where the aircraft is now), loiter or stay."""
        if self.phase is Phase.GO and self.target_xy is not None and self.detector is not None:
            self._replan()
        elif self.phase is Phase.GO:
            # arrived already: keep flying the extension beyond the target
            if self.carrot is not None:
                self._steer(self.carrot.along, change_mode=self.mode != GUIDED, force=True)
        elif self.phase is Phase.LOITER:
            self.loiter()
        elif self.phase is Phase.STAY:
            self.circle(self._stay_centre)
        if retake:
            self._engaged = self.mode == GUIDED

    # ---- link and failsafes ---------------------------------------------------------------------------------

    def _pause_failsafe(self) -> None:
        self._paused = "failsafe"
        self._failsafe_pause_vt = self.link.tboot
        self._say("the plan pauses until the autopilot's failsafe is over")
        # our guided targets went unheard: they are re-issued on resuming, not retried now
        self.commands.drop(mavlink.MAV_CMD_DO_REPOSITION)

    def _lose_link(self, wall: float, silent: float) -> None:
        self._link_lost = True
        self._lost_since = wall
        if self.phase not in ON_GROUND:
            self._paused = "link"
        self._say(f"link lost (nothing for {silent:.1f} s): the plan pauses; the autopilot's failsafe "
                  "has the aircraft")

    def _restore_link(self) -> None:
        self._link_lost = False
        self._say("link restored")
        self.commands.refresh()
        if self._relanding and self.phase is Phase.LANDING:
            self._relanding = False
            self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False)
        if self._paused == "link":
            self._paused = None
            if self.phase in GUIDED_PHASES:
                self._resume_go(retake=True)
        if self.phase in GUIDED_PHASES and self.mode != GUIDED:
            self._engaged = False

    def _battery_low(self, why: str) -> None:
        if self._battery is not None or self.phase in ON_GROUND:
            return
        self._battery = why
        self._say(f"battery low ({why}): returning to land")
        self.detector, self.carrot = None, None
        self._paused = None
        try:
            if self.phase not in RETURNING:
                self._landing_started_alt = self._alt
                if self.spec.landing == "manual":
                    self.phase, self._expect_mode = Phase.RTL, RTL
                    self._send_async(mavlink.MAV_CMD_DO_SET_MODE,
                                     [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL], critical=False)
                else:
                    self.phase, self._expect_mode = Phase.LANDING, AUTO
                    self._send_async(mavlink.MAV_CMD_DO_LAND_START, [], critical=False,
                                     on_refused=lambda r: self._send_async(
                                         mavlink.MAV_CMD_DO_SET_MODE,
                                         [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL], critical=False))
        finally:
            self._set_fault(BatteryLow(f"battery low ({why}): the aircraft returns to land"))

    def _landed(self) -> None:
        self.phase = Phase.LANDED
        self.events.append("landed")

    # Who had the aircraft while the plan was paused (``_paused``), for the message.
    _PAUSED_BY = {"pilot": "the pilot had the aircraft", "failsafe": "the autopilot's failsafe had the aircraft",
                  "operator": "the operator had paused the plan", "link": "the link was down"}

    def _landed_while_paused(self) -> None:
        """Disarmed while the plan waited for GUIDED: a pilot's or a failsafe's RTL (RTL_AUTOLAND) landed
        the aircraft. Waiting on would wait for ever; the mission stops, and ``--resume`` can go on."""
        why = self._PAUSED_BY.get(self._paused, "the plan was paused")
        self.phase = Phase.LANDED
        self._paused = None
        self._set_fault(LandedWhilePaused(f"the aircraft landed and disarmed while {why}: the mission stops "
                                          "here (iterplan fly --resume RUNDIR goes on from where it was)"))
