"""COMMAND_LONG / COMMAND_INT handling for the simulated ArduPlane, with ArduPlane's answers.

A mixin of :class:`iterplan.simulators.arduplane.autopilot.Autopilot`: it uses the autopilot's
state and helpers (``set_mode``, ``arm``, ``guided_target``...).  Replies that
ArduPilot sends after the COMMAND_ACK (a requested message, a camera picture)
are queued in ``_post_command``.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from runtime.geometry import Grid

from .modes import AUTO, GUIDED, LOITER, RTL, TAKEOFF
from .telemetry import NAMES_BY_ID

C = mavlink
ABSOLUTE_FRAMES = {C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT}
FORCE_MAGIC = 21196  # ARM_DISARM param2 that skips the checks
SPEED_MODES = {AUTO, GUIDED, RTL, LOITER, 6, 7, TAKEOFF}  # modes that fly at a commanded airspeed


class CommandsMixin:
    """The command handlers of :class:`Autopilot`."""

    def _on_command_long(self, msg) -> None:
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        self._command(msg, msg.command, params, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, msg.param5, msg.param6)

    def _on_command_int(self, msg) -> None:
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z]
        self._command(msg, msg.command, params, msg.frame, msg.x / 1e7, msg.y / 1e7)

    def _command(self, msg, cmd: int, p: list, frame: int, lat: float, lon: float) -> None:
        result = self._run_command(msg, cmd, p, frame, lat, lon)
        self._ack(msg, cmd, result)
        post = self._post_command
        if post is not None:
            self._post_command = None
            post()

    def _run_command(self, msg, cmd, p, frame, lat, lon) -> int:
        R = mavlink
        if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p)
        if cmd == C.MAV_CMD_DO_SET_MODE:
            return R.MAV_RESULT_ACCEPTED if self.set_mode(int(p[1])) else R.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            return R.MAV_RESULT_UNSUPPORTED  # quadplane only; planes take off from a mission or TAKEOFF mode
        if cmd == C.MAV_CMD_DO_REPOSITION:
            return self._reposition(p, frame, lat, lon)
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if self.mode not in SPEED_MODES:
                return R.MAV_RESULT_FAILED
            return R.MAV_RESULT_ACCEPTED if self._change_speed(p[1], int(p[0])) else R.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if int(round(p[4])) == 1:
                self._post_command = self.trigger_camera  # the picture (and feedback) follows the ACK
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            self._cam_trigger_dist = max(0.0, p[0])
            self._cam_last_distance = self.model.distance
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_MISSION_START:
            if self._mission_item(1) is None:
                return R.MAV_RESULT_FAILED
            first = int(p[0]) if int(p[0]) >= 1 else 1
            if self.mode == AUTO:
                return R.MAV_RESULT_DENIED  # as ArduPlane: in AUTO the mission runs already
            self.mission_current = first
            self.set_mode(AUTO)
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            return R.MAV_RESULT_ACCEPTED if self._set_current(int(p[0])) else R.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(RTL)
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
            self.set_mode(LOITER)
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_LAND_START:
            return R.MAV_RESULT_ACCEPTED if self._jump_to_land_start() else R.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_DO_SET_HOME:
            self._set_home(None if p[0] == 1 else (lat, lon, p[6] if frame in ABSOLUTE_FRAMES
                                                   else self.home[2] + p[6]))
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_FENCE_ENABLE:
            self.fence_breach = 0
            self.params.set("FENCE_ENABLE", 1 if p[0] == 1 else 0)
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_REQUEST_MESSAGE:
            name = NAMES_BY_ID.get(int(p[0]))
            if name is None:
                return R.MAV_RESULT_FAILED
            self._post_command = lambda: self._send(self.telemetry.build(name))
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._post_command = lambda: self._send(self.telemetry.build("AUTOPILOT_VERSION"))
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_GET_HOME_POSITION:
            self._post_command = lambda: self._send(self.telemetry.build("HOME_POSITION"))
            return R.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            return R.MAV_RESULT_ACCEPTED if self.telemetry.set_interval(p[0], p[1]) else R.MAV_RESULT_FAILED
        return R.MAV_RESULT_UNSUPPORTED

    def _arm_disarm(self, p: list) -> int:
        """COMPONENT_ARM_DISARM: arm (checked), disarm on the ground, or in flight only with the force magic."""
        R = mavlink
        force = int(round(p[1])) == FORCE_MAGIC
        if p[0] == 1:
            ok, reason = self.arm(force)
            if not ok:
                self.text(mavlink.MAV_SEVERITY_CRITICAL, reason)
                return R.MAV_RESULT_FAILED
            return R.MAV_RESULT_ACCEPTED
        if not self.armed:
            return R.MAV_RESULT_ACCEPTED
        if not self.on_ground and not force:
            # only the force magic disarms in flight
            self.text(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Disarm in flight refused")
            return R.MAV_RESULT_FAILED
        self._disarm()
        if not self.on_ground:
            self._glide()
        return R.MAV_RESULT_ACCEPTED

    def _set_home(self, new) -> None:
        """Move home (None: here), keeping the aircraft where it is; RTL re-aims at the new home."""
        here = (self.lat, self.lon)
        if new is None:
            new = (here[0], here[1], self.home[2])
        self.model.altitude += self.home[2] - new[2]
        self.model.target_altitude += self.home[2] - new[2]
        self.home = (float(new[0]), float(new[1]), float(new[2]), self.home[3])
        self.grid = Grid(self.home[0], self.home[1], 1.0, 1, 1)
        self.model.pose.x, self.model.pose.y = self.to_local(*here)
        if self.mode == RTL:
            self._enter_rtl()
        self._send(self.telemetry.build("HOME_POSITION"))

    def _change_speed(self, speed: float, speed_type: int = 0) -> bool:
        """DO_CHANGE_SPEED: airspeed (type 0) or groundspeed (1; same, no wind) in m/s; <= 0 keeps it."""
        if speed_type not in (0, 1):
            return False
        if speed == -2:
            self.speed_cmd = None
        elif speed > 0:
            lo, hi = self.params.airspeed_limits()
            self.speed_cmd = min(max(speed, lo), hi)
        self._apply_speed()
        return True

    def _reposition(self, p, frame, lat, lon) -> int:
        R = mavlink
        change_mode = int(p[1]) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not change_mode and self.mode != GUIDED:
            return R.MAV_RESULT_FAILED
        if math.isnan(lat) or math.isnan(lon) or abs(lat) > 90 or abs(lon) > 180:
            return R.MAV_RESULT_DENIED
        if lat == 0 and lon == 0:  # Location::sanitize: zero means "here"
            lat, lon = self.lat, self.lon
        alt = p[6]
        alt = self.rel_alt if (math.isnan(alt) or alt == 0) else self.rel_alt_of(frame, alt)
        # ArduPlane: param3 > 0 sets the radius, param4 its direction (0 or NaN clockwise, else
        # counter-clockwise); otherwise both stay as they were
        radius = p[2] if p[2] > 0 else 0.0
        if radius and not math.isnan(p[3]) and p[3] != 0:
            radius = -radius
        if self.mode != GUIDED:
            self.set_mode(GUIDED)
        self.guided_target(lat, lon, alt, radius)
        return R.MAV_RESULT_ACCEPTED
