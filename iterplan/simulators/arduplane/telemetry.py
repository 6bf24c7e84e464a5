"""Telemetry: the periodic messages ArduPlane streams, built from the autopilot state.

Rates are in vehicle time (so a 50x speed-up sends 50x as many per wall second,
as ArduPlane SITL does) and follow a MAVProxy-connected SITL's defaults closely
enough for a ground station.  SET_MESSAGE_INTERVAL changes them.
"""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# message name -> default interval, vehicle seconds
SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6   # STATUSTEXT severities

DEFAULT_INTERVALS = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 0.5,
    "GPS_RAW_INT": 0.5,
    "GLOBAL_POSITION_INT": 0.25,
    "ATTITUDE": 0.25,
    "VFR_HUD": 0.25,
    "BATTERY_STATUS": 1.0,
    "MISSION_CURRENT": 1.0,
    "NAV_CONTROLLER_OUTPUT": 0.5,
    "EKF_STATUS_REPORT": 1.0,
    "SYSTEM_TIME": 1.0,
    "FENCE_STATUS": 1.0,
}

MSG_IDS = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "BATTERY_STATUS": mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "NAV_CONTROLLER_OUTPUT": mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    "EKF_STATUS_REPORT": mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    "SYSTEM_TIME": mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
    "AUTOPILOT_VERSION": mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "GPS_GLOBAL_ORIGIN": mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    "FENCE_STATUS": mavlink.MAVLINK_MSG_ID_FENCE_STATUS,
}
NAMES_BY_ID = {v: k for k, v in MSG_IDS.items()}

_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER | mavlink.MAV_SYS_STATUS_AHRS
            | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY)

# ArduPlane reports its pre-arm checks in SYS_STATUS (healthy only when it could arm now).
_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_ARMABLE_MODES = {0, 2, 3, 4, 5, 6, 7, 8, 10, 12, 13, 15}  # all but CIRCLE, RTL, AVOID_ADSB, QuadPlane modes

_AUTO_MODES = {1, 10, 11, 12, 13, 14, 15}  # CIRCLE AUTO RTL LOITER TAKEOFF AVOID_ADSB GUIDED
_MANUAL_MODES = {0}


def base_mode(mode: int, armed: bool) -> int:
    """HEARTBEAT base_mode as ArduPlane computes it (RC present, as in SITL)."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode in _AUTO_MODES:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    elif mode not in _MANUAL_MODES:
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


class Telemetry:
    """Schedules and builds the streamed messages for one :class:`Autopilot`."""

    def __init__(self, ap):
        self.ap = ap
        self._unix_at_boot = time.time()  # SYSTEM_TIME: wall clock at boot plus vehicle time
        self.intervals = dict(DEFAULT_INTERVALS)
        self._due = {name: 0.0 for name in self.intervals}

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 stops, 0 restores the default; False if unknown."""
        name = NAMES_BY_ID.get(int(msg_id))
        if name is None or name in ("HOME_POSITION", "AUTOPILOT_VERSION") and interval_us <= 0:
            return name is not None
        if interval_us < 0:
            self.intervals.pop(name, None)
        elif interval_us == 0:
            if name in DEFAULT_INTERVALS:
                self.intervals[name] = DEFAULT_INTERVALS[name]
            else:
                self.intervals.pop(name, None)
        else:
            self.intervals[name] = interval_us / 1e6
        self._due[name] = self.ap.t
        return True

    def tick(self, t: float) -> list:
        """The messages due at vehicle time ``t``."""
        out = []
        for name, interval in self.intervals.items():
            if t + 1e-9 >= self._due.get(name, 0.0):
                out.append(self.build(name))
                # keep the phase; skip missed slots rather than burst
                due = self._due.get(name, t) + interval
                self._due[name] = due if due > t else t + interval
        return out

    def build(self, name: str):
        """One message by name (None for a name we cannot produce)."""
        return getattr(self, "_" + name.lower(), lambda: None)()

    # ------------------------------------------------------------ builders

    def _heartbeat(self):
        ap = self.ap
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode(ap.mode, ap.armed), ap.mode, ap.system_status(), 3)

    def _sys_status(self):
        ap = self.ap
        health = _SENSORS if ap.gps_fix else _SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
        if ap.battery.failsafe:
            health &= ~mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        if ap.gps_fix and ap.mode in _ARMABLE_MODES:
            health |= _PREARM
        b = ap.battery
        return mavlink.MAVLink_sys_status_message(
            _SENSORS | _PREARM, _SENSORS | _PREARM, health, 200, int(b.voltage * 1000), int(b.current * 100), b.remaining,
            0, 0, 0, 0, 0, 0)

    def _gps_raw_int(self):
        ap = self.ap
        fix = 3 if ap.gps_fix else 0
        return mavlink.MAVLink_gps_raw_int_message(
            int(ap.t * 1e6), fix, int(round(ap.lat * 1e7)), int(round(ap.lon * 1e7)), int(ap.alt_msl * 1000),
            121 if fix else 9999, 200 if fix else 9999, int(ap.groundspeed * 100),
            int(round(ap.heading_deg * 100)) % 36000, 10 if fix else 0)

    def _global_position_int(self):
        ap = self.ap
        # ArduPlane reports lat/lon 0, 0 until its EKF has an origin (here: the first fix)
        lat, lon = (ap.lat, ap.lon) if ap.gps_fix else (0.0, 0.0)
        return mavlink.MAVLink_global_position_int_message(
            ap.time_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(ap.alt_msl * 1000),
            int(ap.rel_alt * 1000), int(ap.vn * 100), int(ap.ve * 100), int(-ap.climb * 100),
            int(round(ap.heading_deg * 100)) % 36000)

    def _attitude(self):
        ap = self.ap
        yaw = math.radians(ap.heading_deg)
        if yaw > math.pi:
            yaw -= 2 * math.pi
        return mavlink.MAVLink_attitude_message(ap.time_boot_ms, ap.roll, ap.pitch, yaw,
                                                0.0, 0.0, -ap.turn_rate)

    def _vfr_hud(self):
        ap = self.ap
        return mavlink.MAVLink_vfr_hud_message(ap.airspeed, ap.groundspeed, int(round(ap.heading_deg)) % 360,
                                               ap.throttle, ap.alt_msl, ap.climb)

    def _battery_status(self):
        b = self.ap.battery
        cells = [65535] * 10
        cells[0] = int(b.voltage * 1000)
        return mavlink.MAVLink_battery_status_message(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells,
            int(b.current * 100), int(b.consumed_mah), -1, b.remaining)

    def _mission_current(self):
        return self.ap.mission_current_msg()

    def _nav_controller_output(self):
        ap = self.ap
        wp_dist, bearing = ap.nav_target_distance_bearing()
        alt_error = ap.model.target_altitude - ap.model.altitude
        hdg = int(round(ap.heading_deg)) % 360
        return mavlink.MAVLink_nav_controller_output_message(
            math.degrees(ap.roll), math.degrees(ap.pitch), hdg, int(round(bearing)) % 360,
            min(int(wp_dist), 65535), alt_error, 0.0, 0.0)

    def _ekf_status_report(self):
        flags = mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_VERT | mavlink.EKF_POS_VERT_ABS
        if self.ap.gps_fix:
            flags |= (mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_POS_HORIZ_ABS
                      | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS)
        else:
            flags |= mavlink.EKF_CONST_POS_MODE
        return mavlink.MAVLink_ekf_status_report_message(flags, 0.02, 0.02, 0.02, 0.02, 0.0, 0.0)

    def _system_time(self):
        ap = self.ap
        return mavlink.MAVLink_system_time_message(int((self._unix_at_boot + ap.t) * 1e6), ap.time_boot_ms)

    def _home_position(self):
        ap = self.ap
        lat, lon, alt, _ = ap.home
        return mavlink.MAVLink_home_position_message(
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(alt * 1000), 0.0, 0.0, 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(ap.t * 1e6))

    def _fence_status(self):
        ap = self.ap
        # breach_type: ArduPlane reports FENCE_BREACH_BOUNDARY (3) for a polygon or circle, 2 for the ceiling
        kind = 0 if not ap.fence_breach else (2 if ap.fence_breach == 1 else 3)
        return mavlink.MAVLink_fence_status_message(1 if ap.fence_breach else 0, ap.fence_breach_count, kind,
                                                    int(ap.t * 1000) & 0xFFFFFFFF, 0)

    def _gps_global_origin(self):
        ap = self.ap
        if not ap.gps_fix:
            return None  # no origin before the first fix
        lat, lon, alt, _ = ap.home
        return mavlink.MAVLink_gps_global_origin_message(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                          int(alt * 1000), int(ap.t * 1e6))

    def _autopilot_version(self):
        ap = self.ap
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
        # ArduPilot packs major.minor.patch.type; type 0 = dev, 255 = official
        major, minor, patch, vtype = (4, 3, 7, 255) if ap.params.legacy_firmware else (4, 7, 0, 0)
        version = (major << 24) | (minor << 16) | (patch << 8) | vtype
        return mavlink.MAVLink_autopilot_version_message(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18)
