"""Ready before arming: the autopilot's position, origin and home, an armable mode, arming with retries.

ArduPlane (measured on SITL, docs/flying.md "Readiness") reports a 3D fix about
9 s after boot, HOME_POSITION from that first fix, but sets its EKF origin only
about 10 s later (GPS_GLOBAL_ORIGIN, "EKF3 IMU0 origin set"), and reports the
pre-arm checks healthy (SYS_STATUS ``MAV_SYS_STATUS_PREARM_CHECK``) only after
that, and only in an armable mode. Before the origin, GLOBAL_POSITION_INT shows
lat/lon 0, 0. A fence enabled before the origin makes arming fail ("Fences
enabled, but none selected"); after a ground GCS failsafe the plane sits in
RTL, which cannot arm. So the flight waits, in vehicle time, for:

1. a 3D fix, the EKF origin and a non-zero position after it (``wait_ready``),
   and the autopilot's home (HOME_POSITION, re-requested after the origin);
2. at arming (``arm``): an armable mode (MANUAL when it is in one that is not),
   the pre-arm bit healthy when the autopilot reports one, then
   COMPONENT_ARM_DISARM, retried with back-off while the refusals are
   transient, up to ``arm_deadline``; never armable: ``ArmRefused`` (exit 2)
   with the autopilot's last PreArm/Arm messages.

``Readiness`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``).
"""

from __future__ import annotations

import time

from .errors import ArmRefused, ConnectError
from .modes import FBWA, MANUAL, MODES, mavlink, mode_name, result_name

PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
# Modes ArduPlane arms in (docs/flying.md "Armable modes"); RTL, and CIRCLE etc. are not.
ARMABLE = frozenset(MODES[n] for n in ("MANUAL", "STABILIZE", "TRAINING", "ACRO", "FBWA", "FBWB", "CRUISE",
                                         "AUTOTUNE", "LOITER", "TAKEOFF", "GUIDED", "AUTO"))
_PROGRESS_EVERY = 5.0   # vehicle seconds between progress lines


class Readiness:
    """Waiting until the autopilot can fly the plan, and arming it (see the module docstring)."""

    # ---- handlers (installed by the state machine's table) ---------------------------------------------

    def _on_origin(self, m) -> None:
        if m.latitude != 0 or m.longitude != 0:
            self._origin = (m.latitude * 1e-7, m.longitude * 1e-7)

    def _prearm_status(self, m) -> None:
        present = bool(m.onboard_control_sensors_present & PREARM_BIT)
        self._prearm = None if not present else bool(m.onboard_control_sensors_health & PREARM_BIT)

    # ---- waiting --------------------------------------------------------------------------------------

    def _ready_state(self) -> list[str]:
        """What the autopilot still lacks, in the order it comes."""
        missing = []
        if self._fix < 3:
            missing.append("a 3D GPS fix")
        if self._origin is None and not self._origin_text:
            missing.append("the EKF origin")
        elif not self._position_after_origin:
            missing.append("a position from the EKF")
        if self.home_latlon is None or not self._home_after_origin:
            missing.append("the autopilot's home")
        return missing

    def wait_ready(self, timeout: float | None = None) -> None:
        """Wait (vehicle time) for a 3D fix, the EKF origin, a real position and the home; say progress."""
        timeout = self.config.ready_timeout if timeout is None else timeout
        link = self.link
        vt0, wall0 = link.tboot, time.monotonic()
        said, asked = None, -1e9
        while True:
            missing = self._ready_state()
            if not missing:
                break
            if link.tboot - asked >= 2.0:
                asked = link.tboot
                for msg_id in (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, mavlink.MAVLINK_MSG_ID_HOME_POSITION):
                    self._send_async(mavlink.MAV_CMD_REQUEST_MESSAGE, [msg_id], critical=False)
            if said is None or link.tboot - said >= _PROGRESS_EVERY:
                said = link.tboot
                self._say(f"waiting for {', '.join(missing)} (vehicle time {link.tboot:.0f} s)")
            self._pump(0.02)
            if self._timed_out(vt0, wall0, timeout, wall_min=timeout / 20.0):
                raise ConnectError(f"the autopilot did not become ready in {timeout:g} s of vehicle time: no "
                                   f"{', '.join(missing)}{self._prearm_texts()}")
        self._say(f"autopilot ready: 3D fix, EKF origin, home {self.home_latlon[0]:.6f}, "
                  f"{self.home_latlon[1]:.6f} (vehicle time {link.tboot:.0f} s)")

    def _prearm_texts(self, n: int = 3) -> str:
        """The autopilot's last PreArm/Arm messages, for an error."""
        texts = [t for t in self._statustexts if t.startswith(("PreArm", "Arm"))]
        seen: list[str] = []
        for t in reversed(texts):
            if t not in seen:
                seen.append(t)
        return "" if not seen else "; the autopilot says: " + " | ".join(reversed(seen[:n]))

    # ---- arming ----------------------------------------------------------------------------------------

    def _armable_mode(self) -> None:
        """Put the aircraft in a mode it can arm in (after a ground GCS failsafe it sits in RTL)."""
        if self.mode in ARMABLE:
            return
        self._say(f"the aircraft is in {mode_name(self.mode)}, which cannot arm: switching to MANUAL")
        try:
            self.set_mode(MANUAL)
        except Exception:  # noqa: BLE001 -- try FBWA before giving up
            self.set_mode(FBWA)

    def arm(self, deadline: float | None = None) -> None:
        """Arm: an armable mode, the pre-arm checks healthy, COMPONENT_ARM_DISARM with back-off retries.

        ``deadline`` (vehicle seconds, default ``arm_deadline``) bounds the whole; past it, ArmRefused.
        """
        deadline = self.config.arm_deadline if deadline is None else deadline
        link = self.link
        vt0, wall0 = link.tboot, time.monotonic()
        backoff, said, tries = 1.0, None, 0
        while not self.armed:
            if self.mode not in ARMABLE:
                self._armable_mode()
            if self._prearm is False:
                if said is None or link.tboot - said >= _PROGRESS_EVERY:
                    said = link.tboot
                    self._say("waiting for the autopilot's pre-arm checks" + self._prearm_texts(1))
                self._pump(0.05)
            else:
                tries += 1
                result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1], critical=False)
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    self._wait(lambda: self.armed, self.config.ack_timeout * 2, "the armed state")
                    break
                self._say(f"arming refused ({result_name(result)}), try {tries}{self._prearm_texts(1)}; "
                          f"retrying in {backoff:g} s")
                end = link.tboot + backoff
                while link.tboot < end and time.monotonic() - wall0 < deadline * 20:
                    self._pump(0.05)
                backoff = min(backoff * 2.0, 10.0)
            if self._timed_out(vt0, wall0, deadline, wall_min=deadline / 20.0) and not self.armed:
                raise ArmRefused(f"the autopilot never became armable in {deadline:g} s of vehicle time"
                                 + (self._prearm_texts() or " (it gave no reason)"))
