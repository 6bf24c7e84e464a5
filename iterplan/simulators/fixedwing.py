r"""A simulated fixed-wing UAV: constant speed, bounded turn rate, L1 guidance.

Used by the fast mission simulator and by the built-in MAVLink ArduPlane
simulator. The aircraft is a Dubins vehicle (it always flies forward at
``speed``; its turn rate is at most ``speed / min_turn_radius``) steered by the
nonlinear L1 guidance law, the path-following law of ArduPlane.

Reference
    S. Park, J. Deyst, J. P. How, "A New Nonlinear Guidance Logic for
    Trajectory Tracking", AIAA Guidance, Navigation and Control Conference,
    2004 (AIAA 2004-4900).
    ArduPilot, libraries/AP_L1_Control (L1 = damping * period * V / pi).

The L1 law: pick the reference point R on the desired path at distance L1
ahead of the aircraft; with eta the angle from the velocity vector to R,
command the lateral acceleration

    a = 2 V^2 sin(eta) / L1            (clipped to V^2 / rho)

::

                       R  (on the path, |AR| = L1)
       path  ---------*------------------------>
                    .'
           L1     .'  eta
                .'  )
               A ------> V      a = 2 V^2 sin(eta) / L1, towards R

On a circle of radius r the chord to R has length L1 = 2 r sin(eta), so the
law commands exactly V^2 / r: it tracks straight lines and circles (r >= L1/2)
with no steady-state error, and anticipates the turn where a line meets an arc.

Look-ahead: L1 = damping * period * V / pi as in ArduPilot, with ArduPlane's
default NAVL1_DAMPING = 0.75 and a period of 8 s. ArduPlane's default
NAVL1_PERIOD is 17 s (tuned airframes use 12-17), conservative because a real
aircraft's roll response lags and a short L1 makes it weave; this model turns
without lag, so nothing weaves, and the look-ahead only sets how early the
aircraft anticipates a turn. Flying random CSC paths of radius rho
(17 m/s, rho = 50 m) the worst cross-track error is 0.10 rho at 8 s, 0.20 rho
at 12 s and 0.46 rho at 17 s; hence 8 s (L1 = 32.5 m = 0.65 rho there). L1 is
also capped at 1.6 rho: a circle of radius r is trackable only if L1 <= 2 r.

Integration: within a step the commanded turn rate is held constant (the
guidance runs once per step, like an autopilot's navigation loop), and the
pose is advanced along that exact circular arc, so the only error at dt = 0.1 s
is the zero-order hold of the command (V dt = 1.7 m against L1 ~ 50 m), not
the integrator. The speed never changes along a step and the turn rate never
exceeds V / rho: the track's curvature is at most 1 / rho by construction.

Following a polyline: the reference point is the first point at distance L1
from the aircraft along the polyline, searched forward from the closest point
(so a path that loops back near itself is followed in order). The first segment
is extended backwards and the last one forwards: past the last waypoint the
aircraft keeps tracking the last segment's line (a plane never stops).
Capture: the L1 point lies d' = sqrt(L1^2 - d^2) ahead of the closest point
when the aircraft is d from the path; beyond d = L1 / sqrt(2) the reference
point is instead taken d ahead (along the path), a 45 degree intercept, as
ArduPilot caps its intercept angle. The two agree at d = L1 / sqrt(2), so the
command is continuous; Park et al.'s perpendicular intercept (aim at the
closest point when d > L1) overshoots the path by ~0.4 rho when L1 < rho.

Speed: the hot loop uses only ``math`` on floats and caches the heading's sine
and cosine between steps (see ``bench/bench_vehicle.py``).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.vehicle import Pose, wrap_pi

L1_DAMPING = 0.75  # ArduPlane's NAVL1_DAMPING default
L1_PERIOD = 8.0  # seconds; see the module docstring for the choice
L1_MAX_RADII = 1.6  # L1 <= 1.6 rho: arcs of radius rho need L1 <= 2 rho, keep a margin


class FixedWingModel:
    """A Dubins aeroplane: constant speed, turn rate <= speed / min_turn_radius.

    Modes: ``"heading"`` (fly a heading; the initial mode, with the initial
    heading), ``"follow"`` (track a polyline with L1 guidance), ``"loiter"``
    (circle a point with the same law). ``l1_period`` / ``l1_damping`` set the
    look-ahead L1 = damping * period * speed / pi (capped at 1.6 rho).
    """

    def __init__(
        self,
        pose: Pose,
        speed: float,
        min_turn_radius: float,
        altitude: float = 0.0,
        climb_rate: float = 5.0,
        *,
        l1_period: float = L1_PERIOD,
        l1_damping: float = L1_DAMPING,
    ):
        if speed <= 0.0 or min_turn_radius <= 0.0:
            raise ValueError("speed and min_turn_radius must be positive")
        self.pose = Pose(float(pose.x), float(pose.y), float(pose.heading))
        self.min_turn_radius = float(min_turn_radius)
        self.l1_period = float(l1_period)
        self.l1_damping = float(l1_damping)
        self.altitude = float(altitude)
        self.target_altitude = float(altitude)
        self.climb_rate = float(climb_rate)
        self.t = 0.0
        self.distance = 0.0
        self.turn_rate = 0.0  # last commanded turn rate, rad/s (positive = left)
        self.set_speed(speed)
        self._mode = "heading"
        self._target_heading = self.pose.heading
        self._cache_heading = None  # heading whose cos/sin are cached below
        self._cos = self._sin = 0.0
        # follow: polyline as lists of floats (no numpy on scalars in the loop)
        self._wx: list[float] = []
        self._wy: list[float] = []
        self._ux: list[float] = []  # unit direction of each segment
        self._uy: list[float] = []
        self._len: list[float] = []  # segment lengths
        self._s0: list[float] = []  # along-track distance at each segment start
        self._seg = 0  # segment of the closest point
        self._ref = 0  # segment of the L1 reference point (search starts here)
        self._along = 0.0  # along-track distance of the closest point
        # loiter
        self._centre = (0.0, 0.0)
        self._radius = 0.0
        self._clockwise = True

    # ------------------------------------------------------------ commands

    @property
    def mode(self) -> str:
        """``"follow"``, ``"loiter"`` or ``"heading"``."""
        return self._mode

    @property
    def max_turn_rate(self) -> float:
        """speed / min_turn_radius, rad/s."""
        return self.speed / self.min_turn_radius

    def set_speed(self, speed: float) -> None:
        """Change the airspeed at once (and the look-ahead, which scales with it)."""
        if speed <= 0.0:
            raise ValueError("a fixed-wing cannot stop: speed must be positive")
        self.speed = float(speed)
        self.l1_distance = min(
            self.l1_damping * self.l1_period * self.speed / math.pi, L1_MAX_RADII * self.min_turn_radius
        )

    def set_altitude(self, altitude: float) -> None:
        """Climb or descend to ``altitude`` at ``climb_rate``."""
        self.target_altitude = float(altitude)

    def fly_heading(self, heading: float) -> None:
        """Turn the short way at the maximum rate onto ``heading``, then fly straight."""
        self._mode = "heading"
        self._target_heading = float(heading)

    def loiter(self, centre: tuple[float, float], radius: float, clockwise: bool = True) -> None:
        """Circle ``centre`` at ``radius`` (>= min_turn_radius), clockwise by default."""
        if radius < self.min_turn_radius * (1.0 - 1e-9):
            raise ValueError(f"loiter radius {radius} is below the minimum turn radius "
                             f"{self.min_turn_radius}")
        self._mode = "loiter"
        self._centre = (float(centre[0]), float(centre[1]))
        self._radius = float(radius)
        self._clockwise = bool(clockwise)

    def follow(self, waypoints) -> None:
        """Track the ``(n, 2)`` ENU polyline ``waypoints``; past its end, keep its last line.

        Repeated points are dropped. A single point is joined to the current
        position by a straight segment (a "go to" that then flies on).
        """
        pts = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        xs, ys = [], []
        for px, py in pts.tolist():
            if not xs or math.hypot(px - xs[-1], py - ys[-1]) > 1e-9:
                xs.append(px)
                ys.append(py)
        if len(xs) == 1:
            p = self.pose
            if math.hypot(xs[0] - p.x, ys[0] - p.y) <= 1e-9:
                self.fly_heading(p.heading)  # already there: nothing to track, fly on
                return
            xs.insert(0, p.x)
            ys.insert(0, p.y)
        if not xs:
            raise ValueError("follow needs at least one waypoint")
        self._wx, self._wy = xs, ys
        self._ux, self._uy, self._len, self._s0 = [], [], [], []
        s = 0.0
        for i in range(len(xs) - 1):
            dx, dy = xs[i + 1] - xs[i], ys[i + 1] - ys[i]
            length = math.hypot(dx, dy)
            self._ux.append(dx / length)
            self._uy.append(dy / length)
            self._len.append(length)
            self._s0.append(s)
            s += length
        self._seg = self._ref = 0
        self._mode = "follow"
        self._update_closest(self.pose.x, self.pose.y)

    @property
    def waypoints(self) -> np.ndarray:
        """The polyline being followed, ``(n, 2)`` (empty outside follow mode)."""
        if self._mode != "follow":
            return np.empty((0, 2))
        return np.column_stack([self._wx, self._wy])

    def progress(self) -> tuple[int, float]:
        """``(i, s)``: tracking segment i (waypoints[i] -> waypoints[i+1]) at along-track distance s.

        Indices refer to ``self.waypoints`` (the polyline given to follow(),
        repeated points dropped). ``s`` is measured along the whole polyline from waypoints[0] to the
        aircraft's closest point (negative before the start, beyond the
        length past the end, where the last line is extended). ``(0, 0.0)``
        outside follow mode.
        """
        if self._mode != "follow":
            return 0, 0.0
        return self._seg, self._along

    def path_point(self, s: float, start_segment: int = 0) -> tuple[float, float]:
        """The point at along-track distance ``s`` on the followed polyline (end lines extended)."""
        i = start_segment
        last = len(self._len) - 1
        while i < last and s > self._s0[i + 1]:
            i += 1
        u = s - self._s0[i]
        return self._wx[i] + u * self._ux[i], self._wy[i] + u * self._uy[i]

    # ------------------------------------------------------------ simulation

    def advance(self, duration: float, dt: float = 0.1, on_step=None) -> None:
        """Simulate ``duration`` seconds in steps of ``dt`` (the last one shorter if needed).

        ``on_step(model)`` runs after every step; returning True stops early.
        """
        n = int(duration / dt + 1e-9)
        rest = duration - n * dt
        step = self.step
        for _ in range(n):
            step(dt)
            if on_step is not None and on_step(self):
                return
        if rest > 1e-9 * dt:
            step(rest)
            if on_step is not None:
                on_step(self)

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds: guidance once, then the exact arc at that turn rate."""
        if dt <= 0.0:
            return
        p = self.pose
        x, y, h = p.x, p.y, p.heading
        if h != self._cache_heading:
            self._cos, self._sin, self._cache_heading = math.cos(h), math.sin(h), h
        c, s = self._cos, self._sin
        v = self.speed
        w_max = v / self.min_turn_radius
        mode = self._mode
        if mode == "follow":
            w = self._follow_rate(x, y, c, s)
        elif mode == "loiter":
            w = self._loiter_rate(x, y, c, s)
        else:  # heading: the turn that lands exactly on the heading, rate-limited
            w = wrap_pi(self._target_heading - h) / dt
        if w > w_max:
            w = w_max
        elif w < -w_max:
            w = -w_max
        self.turn_rate = w
        dh = w * dt
        vdt = v * dt
        if dh == 0.0:
            x += vdt * c
            y += vdt * s
            h2, c2, s2 = h, c, s
        else:
            h2 = h + dh
            if h2 >= math.pi or h2 < -math.pi:
                h2 = wrap_pi(h2)
            c2, s2 = math.cos(h2), math.sin(h2)
            if -1e-6 < dh < 1e-6:
                # nearly straight: the chord along the mid heading (the exact arc
                # formula below would divide a rounding error by dh; this is exact
                # to O(vdt dh^2) < 1e-12 m)
                x += vdt * (c - 0.5 * dh * s)
                y += vdt * (s + 0.5 * dh * c)
            else:  # the exact circular arc of radius v / w
                r = v / w
                x += r * (s2 - s)
                y += r * (c - c2)
        p.x, p.y, p.heading = x, y, h2
        self._cos, self._sin, self._cache_heading = c2, s2, h2
        self.t += dt
        self.distance += v * dt
        if self.altitude != self.target_altitude:
            dz = self.target_altitude - self.altitude
            climb = self.climb_rate * dt
            if abs(dz) <= climb:
                self.altitude = self.target_altitude
            else:
                self.altitude += math.copysign(climb, dz)

    # ------------------------------------------------------------ guidance

    def _l1_rate(self, rx: float, ry: float, c: float, s: float) -> float:
        """Turn rate a / V = 2 V sin(eta) / L1 towards the vector (rx, ry) from the aircraft."""
        dist = math.sqrt(rx * rx + ry * ry)
        if dist < 1e-9:
            return 0.0
        sin_eta = (c * ry - s * rx) / dist
        if c * rx + s * ry < 0.0:  # reference behind: turn at full rate, the side it is on
            sin_eta = 1.0 if sin_eta >= 0.0 else -1.0
        return 2.0 * self.speed * sin_eta / max(dist, self.l1_distance)

    def _update_closest(self, x: float, y: float) -> float:
        """Move the closest-point segment forward; return the squared distance to the path."""
        i = self._seg
        last = len(self._len) - 1
        wx, wy, ux, uy, length = self._wx, self._wy, self._ux, self._uy, self._len
        while True:
            dx, dy = x - wx[i], y - wy[i]
            t = dx * ux[i] + dy * uy[i]
            if i < last and t > length[i]:
                i += 1
                continue
            break
        self._seg = i
        self._along = self._s0[i] + t
        return dx * dx + dy * dy - t * t

    def _follow_rate(self, x: float, y: float, c: float, s: float) -> float:
        l1 = self.l1_distance
        l1_sq = l1 * l1
        d_sq = self._update_closest(x, y)
        i = self._seg
        wx, wy, ux, uy = self._wx, self._wy, self._ux, self._uy
        if 2.0 * d_sq > l1_sq:  # farther than L1 / sqrt(2): intercept the path at 45 degrees
            self._ref = i
            qx, qy = self.path_point(self._along + math.sqrt(d_sq), i)
            return self._l1_rate(qx - x, qy - y, c, s)
        # the L1 point: first exit from the disk of radius L1, from the closest point on
        last = len(self._len) - 1
        j = self._ref if self._ref > i else i
        while j > i:  # the exit moved back (aircraft drifting off the path)
            dx, dy = wx[j] - x, wy[j] - y
            if dx * dx + dy * dy < l1_sq:
                break
            j -= 1
        while j < last:  # a segment with both ends inside the disk is inside it
            dx, dy = wx[j + 1] - x, wy[j + 1] - y
            if dx * dx + dy * dy >= l1_sq:
                break
            j += 1
        self._ref = j
        # |A + u U - P| = L1 with A = waypoint j: the larger root is the exit
        ax, ay = wx[j] - x, wy[j] - y
        b = ax * ux[j] + ay * uy[j]
        disc = b * b - (ax * ax + ay * ay) + l1_sq
        u = -b + math.sqrt(disc if disc > 0.0 else 0.0)
        return self._l1_rate(ax + u * ux[j], ay + u * uy[j], c, s)

    def _loiter_rate(self, x: float, y: float, c: float, s: float) -> float:
        cx, cy = self._centre
        r = self._radius
        l1 = self.l1_distance
        dx, dy = x - cx, y - cy
        dist = math.sqrt(dx * dx + dy * dy)
        if dist < 1e-9:  # at the centre: any direction will do, aim straight ahead
            dx, dy, dist = c, s, 1.0
        ex, ey = dx / dist, dy / dist  # unit vector centre -> aircraft
        # the circle's tangent direction at the aircraft's bearing, in the loiter sense
        tx, ty = (ey, -ex) if self._clockwise else (-ey, ex)
        if l1 >= dist + r:  # the whole circle inside the L1 disk: aim at its farthest point
            qx, qy = cx - r * ex, cy - r * ey
        elif abs(dist - r) >= l1:  # farther than L1 from the circle: aim at its closest point
            qx, qy = cx + r * ex, cy + r * ey
        else:  # intersection of the L1 circle and the loiter circle, ahead in the loiter sense
            a = (r * r - l1 * l1 + dist * dist) / (2.0 * dist)  # along centre -> aircraft
            hh = r * r - a * a
            hh = math.sqrt(hh) if hh > 0.0 else 0.0
            qx, qy = cx + a * ex + hh * tx, cy + a * ey + hh * ty
        return self._l1_rate(qx - x, qy - y, c, s)
