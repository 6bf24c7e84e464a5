"""Battery, failsafes, fence and camera of the simulated ArduPlane.

A mixin of :class:`iterplan.simulators.arduplane.autopilot.Autopilot` (its state and helpers).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import fence
from .mission import FENCE, MISSION
from .modes import AUTO, CIRCLE, FBWA, GUIDED, LOITER, RTL, STABILISED_MODES
from .telemetry import SEV_CRITICAL, SEV_WARNING

C = mavlink


class FailsafesMixin:
    """Battery, GCS failsafe, fence and camera of :class:`Autopilot`."""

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
        self.fence_breach_count += 1
        # as ArduPlane (docs/flying.md "Fence"): the mode change and FENCE_STATUS first, the text after
        action = int(self.params["FENCE_ACTION"])
        if action == 6:
            point = fence.return_point(self.mission.items(FENCE)) or (self.home[0], self.home[1])
            self.set_mode(GUIDED, "FENCE_BREACHED")
            self.guided_target(point[0], point[1], self.rel_alt)
        elif action != 0 and self.mode != RTL:
            self.set_mode(RTL, "FENCE_BREACHED")
        self._send(self.telemetry.build("HEARTBEAT"))
        self._send(self.telemetry.build("FENCE_STATUS"))
        self.text(SEV_CRITICAL, f"{fence.describe(new)} fence breached")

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

