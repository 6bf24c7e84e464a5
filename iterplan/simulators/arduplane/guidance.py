r"""The simulated ArduPlane's GUIDED guidance: ArduPlane's L1 loiter law, calibrated on SITL.

A plane in GUIDED (and in LOITER, RTL, a mission loiter) circles a point: ArduPlane runs
``AP_L1_Control::update_loiter`` on it, and so does this model (``L1LoiterModel._loiter_rate``)::

    capture (outside the circle, while it asks for the lesser turn):
        a = K_L1 V^2 / L1 sin(Nu)               Nu: velocity to the direction of the centre
    circle:
        a = dir (Kx e + Kv e' + Vt^2 / max(r / 2, r + e))
                                                e: distance outside the circle, e' its rate,
                                                Vt the speed along the circle
    L1 = NAVL1_PERIOD x NAVL1_DAMPING x V / pi,  omega = 2 pi / NAVL1_PERIOD,
    Kx = omega^2,  Kv = 2 NAVL1_DAMPING omega,  K_L1 = 4 NAVL1_DAMPING^2

The demand is a bank angle atan(a / g) within ROLL_LIMIT_DEG. What SITL's airframe turns for a
bank was measured (bench/guidance_replay.py over SITL flights, docs/flying.md "Turns"): a
``TURN_EFFICIENCY`` of the coordinated turn, which is why SITL flies every loiter about L1 / 4
wider than asked (64 m for 50 m at 17 m/s), and its ground speed is its airspeed times
``EAS2TAS`` (SITL's 684 m above sea level). The radius is scaled by EAS2TAS^2, as ArduPlane's
``loiter_radius`` does.

References: S. Park, J. Deyst, J. P. How, "A New Nonlinear Guidance Logic for Trajectory
Tracking", AIAA GNC 2004 (AIAA 2004-4900); ArduPilot, libraries/AP_L1_Control.
"""

from __future__ import annotations

import math

from iterplan.simulators.fixedwing import FixedWingModel

G = 9.80665
TURN_EFFICIENCY = 0.78   # turn rate flown / (g tan(bank) / V) on SITL's plane (fitted to its circles, docs/flying.md)
EAS2TAS = 1.065          # SITL's ground speed / airspeed in still air at its 684 m (VFR_HUD)
ROLL_TAU = 0.3           # s: SITL's bank follows the demanded bank with this lag (ATTITUDE vs NAV_CONTROLLER_OUTPUT)


class L1LoiterModel(FixedWingModel):
    """A FixedWingModel whose loiters (GUIDED targets) follow ArduPlane's L1 loiter law.

    ``speed`` is the ground speed (true airspeed, no wind). The turn is limited by
    ``roll_limit_deg`` and flown at ``efficiency`` of the coordinated turn; the bank lags
    the demand by ``roll_tau`` seconds.
    """

    def __init__(self, pose, speed, min_turn_radius=None, altitude=0.0, climb_rate=5.0, *,
                 period: float = 15.0, damping: float = 0.75, roll_limit_deg: float = 65.0,
                 efficiency: float = TURN_EFFICIENCY, eas2tas: float = EAS2TAS, roll_tau: float = ROLL_TAU):
        self.period, self.damping = float(period), float(damping)
        self.roll_limit = math.radians(max(5.0, min(float(roll_limit_deg), 85.0)))
        self.efficiency, self.eas2tas, self.roll_tau = float(efficiency), float(eas2tas), float(roll_tau)
        self._bank_rate = 0.0   # the lagged turn rate, rad/s
        super().__init__(pose, speed, self._tightest(speed), altitude, climb_rate,
                         l1_period=period, l1_damping=damping)

    def _tightest(self, speed: float) -> float:
        return speed * speed / (self.efficiency * G * math.tan(self.roll_limit))

    def set_speed(self, speed: float) -> None:
        """Change the ground speed; the tightest turn (roll limit) follows it."""
        self.min_turn_radius = self._tightest(speed)
        super().set_speed(speed)

    def loiter(self, centre, radius: float, clockwise: bool = True) -> None:
        """Circle ``centre`` at ``radius`` (any radius: the law and the roll limit decide what is flown)."""
        self._mode = "loiter"
        self._centre = (float(centre[0]), float(centre[1]))
        self._radius = max(1.0, float(radius)) * self.eas2tas ** 2
        self._clockwise = bool(clockwise)

    def step(self, dt: float) -> None:
        """As FixedWingModel.step; in a loiter the bank (turn rate) lags the demand by ``roll_tau``."""
        self._dt = dt
        super().step(dt)

    def _loiter_rate(self, x: float, y: float, c: float, s: float) -> float:
        v = self.speed
        cx, cy = self._centre
        r = self._radius
        d = 1 if self._clockwise else -1                   # ArduPlane's loiter_direction
        ax, ay = x - cx, y - cy                             # centre -> aircraft (ENU)
        dist = math.hypot(ax, ay)
        ux, uy = (ax / dist, ay / dist) if dist > 0.1 else (c, s)
        vx, vy = v * c, v * s
        xtrack_cap = -(ux * vy - uy * vx)                   # NED cross product (ENU's, negated)
        ltrack_cap = -(vx * ux + vy * uy)                   # speed towards the centre
        l1 = self.damping * self.period * v / math.pi
        omega = 2.0 * math.pi / self.period
        kx, kv, k_l1 = omega * omega, 2.0 * self.damping * omega, 4.0 * self.damping * self.damping
        nu = max(-math.pi / 2, min(math.pi / 2, math.atan2(xtrack_cap, ltrack_cap)))
        cap = k_l1 * v * v / l1 * math.sin(nu)
        err = dist - r
        pd = err * kx - ltrack_cap * kv
        tangent = xtrack_cap * d
        if ltrack_cap < 0.0 and tangent < 0.0:
            pd = max(pd, 0.0)
        circ = d * (pd + tangent * tangent / max(0.5 * r, r + err))
        lat = cap if (err > 0.0 and d * cap < d * circ) else circ   # right-positive, m/s^2
        bank = max(-self.roll_limit, min(self.roll_limit, math.atan(lat / G)))
        want = -self.efficiency * G * math.tan(bank) / v       # ENU turn rate, left-positive
        dt = getattr(self, "_dt", 0.1)
        self._bank_rate += (want - self._bank_rate) * (1.0 - math.exp(-dt / self.roll_tau))
        return self._bank_rate
