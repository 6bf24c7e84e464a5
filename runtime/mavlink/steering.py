"""The MAVLink vehicle's guidance glue: sending the guided targets that ``guidance`` chooses.

First target: COMMAND_INT DO_REPOSITION with the change-mode flag (switches to
GUIDED from any mode); later ones without the flag, which ArduPlane accepts
only in GUIDED, so a pilot who took over is never overridden. ``arrived`` =
the track passes within the acceptance radius of the target (ArrivalDetector
on the reported positions), never MISSION_ITEM_REACHED (a stale one follows
every entry into GUIDED). A missed target (the plane past it, outside the
radius) is approached again on a new path.

``Steering`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``).
"""

from __future__ import annotations

from dataclasses import replace

from ..motion import plan_path
from ..vehicle import Pose
from . import guidance
from .errors import CommandNotAcknowledged, GeofenceViolation
from .guidance import Carrot
from .modes import GUIDED, mavlink, result_name
from .phases import Phase


class Steering:
    """Guided targets along the carrot's path (see the module docstring)."""

    def tune(self, params: dict) -> None:
        """Set the carrot's knobs (``guidance.tuning``) for the autopilot's ``params`` (its L1 guidance)."""
        t = guidance.tuning(self.spec.rho, self.spec.speed, params, self.config.carrot_lead)
        self.lead, self.carrot_step, self.anticipation = t.lead, t.step, t.anticipation
        # a plane that reaches its carrot circles it, overshooting on capture: keep that inside the fence
        self.carrot_clearance = t.clearance
        self.arc_radius = t.arc_radius
        self.carrot_radius = t.carrot_radius
        self._tuned_for = len(params)

    def set_turn_radius(self, rho: float) -> None:
        """Plan and steer with turn radius ``rho`` (the tightest the aircraft flies, when the task asked for less)."""
        self.spec = replace(self.spec, rho=float(rho))
        self.tune(self.params)

    def _fly(self, path) -> None:
        if self._tuned_for != len(self.params):   # the parameters arrived (fetch_params) since
            self.tune(self.params)
        pts = path.extended(2.0 * self.lead)
        self.carrot = Carrot(pts, self.lead, self.spec.rho)
        self._engaged = self.mode == GUIDED
        self._expect_mode = GUIDED
        p = self._pose
        self._carrot_along = self.carrot.project(p.x, p.y)
        self._segment = None
        self._steer(self._carrot_along, change_mode=self.mode != GUIDED, force=True)

    def _steer(self, along: float, change_mode: bool = False, force: bool = False) -> None:
        """Send the guided target for the Dubins segment the aircraft is on.

        The next segment is taken a little early (``anticipation``), as an
        aircraft must roll into a turn before the tangent point.
        """
        seg = self.carrot.segment(along + self.anticipation)
        new = seg is not self._segment
        self._segment = seg
        since = self.link.tboot - self._carrot_sent_vt
        if not guidance.due(seg, new, force, along - self._carrot_along, since, self.carrot_step):
            return
        if seg[0] == "S":
            self._carrot_along = along
            xy = guidance.line_carrot(seg, along, self.lead, self.geofence, self.carrot_clearance)
            x, y = xy if xy is not None else self._path_carrot()
            self._send_carrot(x, y, change_mode=change_mode, radius=self.carrot_radius)
            return
        target = guidance.arc_target(seg, self.spec.rho, self.geofence, self.arc_radius)
        if target is None:
            x, y = self._path_carrot()  # an arc too close to the fence: a (shortened) carrot instead
            self._send_carrot(x, y, change_mode=change_mode)
            return
        self._send_carrot(target.x, target.y, change_mode=change_mode, radius=target.radius)

    def _path_carrot(self) -> tuple[float, float]:
        p = self._pose
        x, y, leaves = guidance.path_carrot(self.carrot, self.geofence, self.carrot_clearance, (p.x, p.y))
        if leaves:
            self._set_fault(GeofenceViolation(f"the path leaves the geofence at ({x:.0f}, {y:.0f}) m"))
        return x, y

    def _send_carrot(self, x: float, y: float, change_mode: bool = False, radius: float | None = None) -> None:
        """DO_REPOSITION to (x, y): circle there at ``radius`` (signed: > 0 clockwise, ArduPlane's convention)."""
        lat, lon = self.latlon(x, y)
        flags = mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if change_mode else 0
        self._last_carrot = (x, y)
        self._carrot_sent_vt = self.link.tboot
        r = self.spec.rho if radius is None else radius
        # ArduPlane takes param3 only when > 0 (else it keeps the last radius AND direction) and the
        # direction from param4: 0 clockwise, any other number counter-clockwise
        # (GCS_MAVLINK_Plane::handle_command_int_do_reposition)
        self._send_async(mavlink.MAV_CMD_DO_REPOSITION, [-1, flags, abs(r), 1.0 if r < 0 else 0.0], use_int=True,
                         frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, x=round(lat * 1e7),
                         y=round(lon * 1e7), z=self.spec.altitude, on_refused=self._carrot_refused,
                         supersede=True)

    def _carrot_refused(self, result: int) -> None:
        # Refused without the change-mode flag = not in GUIDED any more. The ACK can overtake the
        # heartbeat that shows the new mode, so hold the carrots until the next heartbeat tells; only
        # refusals over several heartbeats that all say GUIDED are a fault.
        if self.mode != GUIDED or self._carrot_hold == self._hb_n:
            return
        self._carrot_hold = self._hb_n
        self._carrot_refusals += 1
        if self._carrot_refusals >= self.config.retries:
            self._set_fault(CommandNotAcknowledged(f"the autopilot refused the guided target "
                                                   f"{self._carrot_refusals} times ({result_name(result)}): "
                                                   "returning home"))

    def _guide(self, prev: Pose, pose: Pose) -> None:
        det = self.detector
        if det is not None and det.update(prev, pose):
            self.detector = None
            self.events.append("arrived")
        c = self.carrot
        if c is None or c.lead <= 0.0:
            return
        along = c.project(pose.x, pose.y)
        if self.detector is not None and self.phase is Phase.GO and guidance.missed(
                along, c.length, self.lead, (pose.x, pose.y), self.target_xy, self.radius):
            # missed the acceptance circle: re-plan from here rather than fly the extension away
            self.misses += 1
            self._say(f"missed the target by more than {self.radius:g} m: re-planning the approach")
            self._replan()
            return
        if self.mode == GUIDED and self._carrot_hold != self._hb_n:
            self._steer(along)

    def _replan(self) -> None:
        """A fresh path from where the aircraft is to the current target, on the go-to's arrival heading."""
        if self.target_xy is None:
            return
        self._fly(plan_path(self._pose, self.target_xy, self.spec.rho, self._arrival))

    def _change_speed(self) -> None:
        self._send_async(mavlink.MAV_CMD_DO_CHANGE_SPEED, [0, self.spec.speed, -1], critical=False)
