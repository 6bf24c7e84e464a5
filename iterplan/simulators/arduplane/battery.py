"""The simulated battery: charge, voltage, and ArduPilot's low / critical detection."""

from __future__ import annotations

from dataclasses import dataclass

# The current drawn in flight, calibrated against ArduPlane SITL's `plane` model (its
# BATTERY_STATUS current_battery over six tlogs of tests/test_sitl.py flights, 17 m/s, December 2026):
# 4.4 A mean in level flight (1761 samples), 38.6 A climbing at 8.4 m/s on the take-off (240
# samples), so about 4 A more per m/s of climb. Before, 12 A level drained the pack 2.7x faster than SITL's.
LEVEL_AMPS = 4.4
CLIMB_AMPS = 4.0


@dataclass
class Battery:
    """A LiPo whose voltage falls linearly with the charge used, plus a forced-low state for tests.

    The full voltage is SIM_BATT_VOLTAGE (as in ArduPilot SITL: lower it to drain the pack at once).
    """

    capacity_mah: float = 3300.0
    consumed_mah: float = 0.0
    current: float = 0.0
    voltage: float = 12.6
    forced_low: bool = False
    failsafe: str = ""  # "", "low", "critical"
    below_since: float | None = None

    @property
    def remaining(self) -> int:
        """Percent remaining (as BATTERY_STATUS.battery_remaining)."""
        if self.forced_low:
            return 10
        if self.capacity_mah <= 0:
            return -1
        return int(max(0.0, min(100.0, 100.0 * (1.0 - self.consumed_mah / self.capacity_mah))))

    def update(self, dt, t, params, armed, on_ground, gliding, climb) -> str:
        """Drain for ``dt`` s; return "low" / "critical" when that failsafe newly triggers, else ""."""
        self.capacity_mah = params.get("BATT_CAPACITY", self.capacity_mah)
        if not armed:
            self.current = 0.4
        elif on_ground:
            self.current = 1.0
        else:  # calibrated on ArduPlane SITL's plane (see LEVEL_AMPS); almost none when gliding
            self.current = 0.5 if gliding else max(1.0, LEVEL_AMPS + CLIMB_AMPS * climb)
        self.consumed_mah += self.current * dt / 3.6
        full = params.get("SIM_BATT_VOLTAGE", 12.6)
        used = self.consumed_mah / self.capacity_mah if self.capacity_mah > 0 else 0.0
        self.voltage = full * (1.0 - 0.17 * min(used, 1.0)) - 0.01 * self.current
        low_volt, crt_volt = params["BATT_LOW_VOLT"], params["BATT_CRT_VOLT"]
        if self.forced_low:
            self.voltage = min(10.0, low_volt - 0.3) if low_volt > 0 else 10.0
        # ArduPilot's voltage test: below the threshold continuously for BATT_LOW_TIMER seconds
        below = (low_volt > 0 and self.voltage < low_volt) or (crt_volt > 0 and self.voltage < crt_volt)
        if not below or not armed:
            self.below_since = None
        elif self.below_since is None:
            self.below_since = t
        if not armed or self.failsafe == "critical":
            return ""
        timed = self.below_since is not None and t - self.below_since >= params["BATT_LOW_TIMER"]
        left = self.capacity_mah - self.consumed_mah
        for level, volt, mah in (("critical", crt_volt, params["BATT_CRT_MAH"]),
                                 ("low", low_volt, params["BATT_LOW_MAH"])):
            if level == "low" and self.failsafe == "low":
                break
            if (timed and volt > 0 and self.voltage < volt) or (mah > 0 and left < mah):
                self.failsafe = level
                return level
        return ""
