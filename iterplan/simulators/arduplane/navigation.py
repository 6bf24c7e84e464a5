"""Mission execution and navigation of the simulated ArduPlane: items, take-off, loiters, landing.

A mixin of :class:`iterplan.simulators.arduplane.autopilot.Autopilot` (its state and helpers).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import fence
from .mission import FENCE, MISSION, MissionItem
from .modes import AUTO
from .telemetry import SEV_INFO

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


class NavigationMixin:
    """Mission items and the navigation steps of :class:`Autopilot`."""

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
            if item.command == C.MAV_CMD_DO_LAND_START:
                self.in_landing_sequence = True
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
            # (ArduPlane flies its loiters wider than asked: guidance.py)
            if abs(dist - r) <= max(0.35 * r, 20.0) and along > math.cos(math.radians(25)):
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

