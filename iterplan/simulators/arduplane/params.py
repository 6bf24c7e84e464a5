"""ArduPlane parameter table for the simulator.

Defaults are ArduPlane's, as an ArduPlane SITL loads them (the firmware
defaults overlaid with ``Tools/autotest/default_params/plane.parm``: cruise
22 m/s, WP_LOITER_RAD 80 m, WP_RADIUS 50 m...).  Only the parameters the
simulator acts on, plus a few a ground station commonly reads, are present.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32

# name -> (default, MAVLink type). Order is the PARAM_VALUE index order.
_DEFAULTS: dict[str, tuple[float, int]] = {
    "SYSID_THISMAV": (1, INT16),
    "SYSID_MYGCS": (255, INT16),
    "ARMING_CHECK": (1, INT32),
    "FS_SHORT_ACTN": (0, INT8),
    "FS_SHORT_TIMEOUT": (1.5, REAL32),
    "FS_LONG_ACTN": (0, INT8),
    "FS_LONG_TIMEOUT": (5.0, REAL32),
    "FS_GCS_ENABL": (0, INT8),
    "BATT_MONITOR": (4, INT8),
    "BATT_CAPACITY": (3300, INT32),
    "BATT_LOW_VOLT": (0.0, REAL32),
    "BATT_LOW_TIMER": (10, INT8),
    "BATT_LOW_MAH": (0.0, REAL32),
    "BATT_FS_LOW_ACT": (0, INT8),
    "BATT_CRT_VOLT": (0.0, REAL32),
    "BATT_CRT_MAH": (0.0, REAL32),
    "BATT_FS_CRT_ACT": (0, INT8),
    "AIRSPEED_CRUISE": (22.0, REAL32),
    "AIRSPEED_MIN": (10, INT16),
    "AIRSPEED_MAX": (30, INT16),
    "WP_LOITER_RAD": (80, INT16),
    "ROLL_LIMIT_DEG": (65.0, REAL32),
    "NAVL1_PERIOD": (15.0, REAL32),     # SITL's plane.parm (ArduPlane's own default is 17)
    "NAVL1_DAMPING": (0.75, REAL32),
    "WP_RADIUS": (50, INT16),
    "RTL_RADIUS": (0, INT16),
    "RTL_ALTITUDE": (100.0, REAL32),
    "RTL_AUTOLAND": (0, INT8),
    "TKOFF_ALT": (50.0, REAL32),
    "LAND_DISARMDELAY": (20, INT8),
    "LAND_FLARE_ALT": (3.0, REAL32),
    "FENCE_ENABLE": (0, INT8),
    "FENCE_TYPE": (6, INT8),
    "FENCE_ACTION": (1, INT8),
    "FENCE_ALT_MAX": (100.0, REAL32),
    "FENCE_RADIUS": (300.0, REAL32),
    "CAM1_TYPE": (0, INT8),
    "SIM_BATT_VOLTAGE": (12.6, REAL32),
    "SIM_SPEEDUP": (1.0, REAL32),
}

# Firmware older than ArduPlane 4.5 names the cruise airspeed TRIM_ARSPD_CM (cm/s)
# and the airspeed limits ARSPD_FBW_MIN / ARSPD_FBW_MAX.
_LEGACY_RENAMES = {
    "AIRSPEED_CRUISE": ("TRIM_ARSPD_CM", lambda v: v * 100.0, INT32),
    "AIRSPEED_MIN": ("ARSPD_FBW_MIN", lambda v: v, INT16),
    "AIRSPEED_MAX": ("ARSPD_FBW_MAX", lambda v: v, INT16),
    "RTL_ALTITUDE": ("ALT_HOLD_RTL", lambda v: v * 100.0, INT32),
    "ROLL_LIMIT_DEG": ("LIM_ROLL_CD", lambda v: v * 100.0, INT16),
}

# What `iterplan setup` writes on a stock plane for a plan (docs/flying.md), less the camera:
# the parameters with which `iterplan fly`'s pre-flight passes. `fly --sim` and
# `sim-vehicle --configured` start with them; the simulator's own defaults are stock, as SITL's.
CONFIGURED = {"FS_LONG_ACTN": 1, "FS_GCS_ENABL": 1, "BATT_FS_LOW_ACT": 1, "BATT_LOW_VOLT": 10.5,
              "RTL_AUTOLAND": 1, "FENCE_TYPE": 4}

_INT_TYPES = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(2**31), 2**31 - 1)}


class Params:
    """An ordered name -> value table with ArduPilot's type handling."""

    def __init__(self, legacy_firmware: bool = False, overrides: dict[str, float] | None = None):
        self.legacy_firmware = legacy_firmware
        self._values: dict[str, float] = {}
        self._types: dict[str, int] = {}
        for name, (value, ptype) in _DEFAULTS.items():
            if legacy_firmware and name in _LEGACY_RENAMES:
                name, conv, ptype = _LEGACY_RENAMES[name]
                value = conv(value)
            self._values[name] = float(value)
            self._types[name] = ptype
        for name, value in (overrides or {}).items():
            if not self.set(name, value):
                raise KeyError(f"unknown parameter {name}")

    def __contains__(self, name: str) -> bool:
        return name in self._values

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def get(self, name: str, default: float | None = None) -> float | None:
        """Value of ``name`` or ``default``."""
        return self._values.get(name, default)

    def names(self) -> list[str]:
        """Names in index order."""
        return list(self._values)

    def index(self, name: str) -> int:
        """Index of ``name`` in PARAM_VALUE order."""
        return self.names().index(name)

    def type_of(self, name: str) -> int:
        """MAV_PARAM_TYPE of ``name``."""
        return self._types[name]

    def set(self, name: str, value: float) -> bool:
        """Set a parameter (integers rounded and clamped to their type); False if unknown."""
        if name not in self._values:
            return False
        ptype = self._types[name]
        value = float(value)
        if ptype in _INT_TYPES:
            lo, hi = _INT_TYPES[ptype]
            value = float(min(hi, max(lo, round(value))))
        self._values[name] = value
        return True

    # Firmware-version independent accessors for the values the autopilot uses.
    def cruise_speed(self) -> float:
        """Cruise airspeed, m/s (AIRSPEED_CRUISE or TRIM_ARSPD_CM / 100)."""
        if "AIRSPEED_CRUISE" in self._values:
            return self._values["AIRSPEED_CRUISE"]
        return self._values["TRIM_ARSPD_CM"] / 100.0

    def airspeed_limits(self) -> tuple[float, float]:
        """(min, max) airspeed in m/s."""
        if "AIRSPEED_MIN" in self._values:
            return self._values["AIRSPEED_MIN"], self._values["AIRSPEED_MAX"]
        return self._values["ARSPD_FBW_MIN"], self._values["ARSPD_FBW_MAX"]

    def roll_limit(self) -> float:
        """Roll limit, degrees (ROLL_LIMIT_DEG or LIM_ROLL_CD / 100)."""
        if "ROLL_LIMIT_DEG" in self._values:
            return self._values["ROLL_LIMIT_DEG"]
        return self._values["LIM_ROLL_CD"] / 100.0

    def rtl_altitude(self) -> float:
        """RTL altitude above home, m."""
        if "RTL_ALTITUDE" in self._values:
            return self._values["RTL_ALTITUDE"]
        return self._values["ALT_HOLD_RTL"] / 100.0
