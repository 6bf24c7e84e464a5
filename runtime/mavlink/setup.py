"""The MAVLink vehicle's set-up before a flight: parameters, the geofence, the take-off and landing mission.

``VehicleSetup`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``).
"""

from __future__ import annotations

import math
import time

from .errors import CommandNotAcknowledged, ConnectError
from .modes import mavlink, result_name

# metres from home to the loiter that ends the take-off: NAV_TAKEOFF climbs to 100 m in
# about 10 s at 17-22 m/s (docs/flying.md), straight along the aircraft's heading
CLIMB_OUT = 300.0


class VehicleSetup:
    """Parameters, the fence and the take-off and landing mission (uploaded by ``MissionTransfer``)."""

    def fetch_params(self, timeout: float = 60.0) -> dict[str, float]:
        """Every parameter (PARAM_REQUEST_LIST, missing ones re-requested by index)."""
        link = self.link
        self._param_seen.clear()
        link.mav.param_request_list_send(link.sysid, link.compid)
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
                    link.mav.param_request_read_send(link.sysid, link.compid, b"", i)
                quiet_since = now
            if now - wall0 > timeout:
                if self.params:
                    self._say(f"only {len(self._param_seen)}/{self._param_count} parameters arrived")
                    return dict(self.params)
                raise ConnectError("the vehicle sent no parameters")

    def read_param(self, name: str) -> float | None:
        """One parameter (PARAM_REQUEST_READ by name, with retries); None if the vehicle has none of it."""
        if name in self.params:
            return self.params[name]
        link = self.link
        for _attempt in range(self.config.retries):
            link.mav.param_request_read_send(link.sysid, link.compid, name.encode(), -1)
            try:
                self._wait(lambda: name in self.params, self.config.ack_timeout, f"parameter {name}", setup=True)
            except ConnectError:
                continue
            return self.params[name]
        return None

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET, checked by the autopilot's PARAM_VALUE echo (with retries)."""
        link, cfg = self.link, self.config
        ptype = self._param_types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)
        for _attempt in range(cfg.retries):
            self.params.pop(name, None)
            link.mav.param_set_send(link.sysid, link.compid, name.encode(), float(value), ptype)
            try:
                self._wait(lambda: name in self.params, cfg.ack_timeout, f"the echo of {name}")
            except CommandNotAcknowledged:
                continue
            if abs(self.params[name] - float(value)) <= 1e-3 * max(1.0, abs(float(value))):
                return
            raise CommandNotAcknowledged(f"the autopilot kept {name} = {self.params[name]:g} (asked {value:g})")
        raise CommandNotAcknowledged(f"no echo of PARAM_SET {name} after {cfg.retries} tries")

    def upload_fence(self, fence) -> None:
        """Upload the geofence's polygons (mission_type FENCE), then FENCE_ENABLE = 1."""
        items = [(mavlink.MAV_FRAME_GLOBAL, it["command"], it["param1"], 0, 0, 0, it["lat"], it["lon"], 0.0)
                 for it in fence.mission_items()]
        self.upload(items, mavlink.MAV_MISSION_TYPE_FENCE)
        if "FENCE_ENABLE" in self.params:
            self.set_param("FENCE_ENABLE", 1)
        self.geofence = fence

    def wait_disarmed(self) -> bool:
        """An aircraft armed on the ground has just landed: wait for ArduPlane's own disarm
        (LAND_DISARMDELAY after the touchdown). True once disarmed; False if it stays armed or flies."""
        if not self.armed:
            return True
        if self._alt > 5.0 or self._groundspeed > 3.0:
            return False   # flying: nothing to wait for
        delay = self.read_param("LAND_DISARMDELAY")
        delay = 20.0 if delay is None else float(delay)
        self._say(f"the aircraft is armed on the ground: waiting for the autopilot to disarm "
                  f"(LAND_DISARMDELAY {delay:g} s)")
        try:
            self._wait(lambda: not self.armed or self._alt > 5.0, delay + 10.0, "the autopilot's disarm",
                       setup=True)
        except ConnectError:
            return False
        return not self.armed

    def landing_points(self) -> list[tuple[float, float]]:
        """Local (x, y) of the landing approach waypoints, far first, then home."""
        hx, hy = self.home_xy
        grid = self.spec.grid
        d = max(6.0 * self.spec.rho, 300.0)
        best = None
        centre = (grid.cols * grid.cell_size / 2.0, grid.rows * grid.cell_size / 2.0)
        u_col, u_row = grid.axes()
        cx = centre[0] * u_col[0] + centre[1] * u_row[0]
        cy = centre[0] * u_col[1] + centre[1] * u_row[1]
        for h in (self.home_heading, self.home_heading + math.pi):
            # approach flying along h: the approach points lie behind home
            pts = [(hx - 2 * d * math.cos(h), hy - 2 * d * math.sin(h)), (hx - d * math.cos(h), hy - d * math.sin(h))]
            score = math.hypot(pts[1][0] - cx, pts[1][1] - cy)
            if best is None or score < best[0]:
                best = (score, pts)
        return best[1] + [(hx, hy)]

    @property
    def takeoff_heading(self) -> float:
        """The heading the take-off climbs out on: the aircraft's own (NAV_TAKEOFF holds it), else home's."""
        if self._have_position and not self.armed:
            return self._pose.heading
        return self.home_heading

    def climb_out_points(self) -> list[tuple[float, float]]:
        """Local (x, y) of the climb-out along the take-off heading, to the loiter after it (the last)."""
        hx, hy = self.home_xy
        h = self.takeoff_heading
        return [(hx + d * math.cos(h), hy + d * math.sin(h)) for d in (150.0, CLIMB_OUT)]

    def prepare_mission(self) -> None:
        """Upload the take-off and landing mission (before arming)."""
        spec = self.spec
        lat, lon = self.latlon(*self.home_xy)
        rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        ahead = self.climb_out_points()[-1]
        far, near, home = self.landing_points()
        alt = spec.altitude
        items = [
            (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat, lon, 0.0),  # home
            (rel, mavlink.MAV_CMD_NAV_TAKEOFF, 10.0, 0, 0, 0, 0.0, 0.0, alt),
            (rel, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, spec.speed, -1, 0, 0.0, 0.0, 0.0),
            (rel, mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, spec.rho, 0, *self.latlon(*ahead), alt),
            (rel, mavlink.MAV_CMD_DO_LAND_START, 0, 0, 0, 0, lat, lon, 0.0),
            (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, *self.latlon(*far), min(alt, 60.0)),
            (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, *self.latlon(*near), min(alt, 30.0)),
            (rel, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, *self.latlon(*home), 0.0),
        ]
        self._landing_seq = 4
        self.upload(items, mavlink.MAV_MISSION_TYPE_MISSION)
        # After a landing the autopilot's current item is still in the landing sequence, and ArduPlane
        # refuses to arm there ("PreArm: In landing sequence"); a new upload does not move it.
        result = self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [1])
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandNotAcknowledged(f"the autopilot would not start its mission at the take-off "
                                         f"(DO_SET_MISSION_CURRENT 1: {result_name(result)})")
