"""Guidance of a plane in GUIDED along a planned path: the carrot and the steering, as pure functions.

A plane in GUIDED circles its target, so the guided target follows the motion
planner's Dubins path segment by segment as the plane progresses (its
projection on the path tells where it is)::

    straight:  a carrot ``lead`` metres ahead on the straight's line
       >  . . . . * ================ o - - - -> (the plane flies at it and
    plane  projection            carrot       never reaches its circle)
    arc:       the arc's centre, radius rho, the arc's direction: the
               autopilot's loiter controller flies the arc itself

No target is chosen whose circle would leave the geofence: the lead is
shortened until the circle fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tuning:
    """The carrot's knobs, metres: ``lead`` ahead on a straight, a new carrot every ``step``, its
    circle kept ``clearance`` inside the fence, the next segment taken ``anticipation`` early, and
    the radius ``arc_radius`` commanded for an arc of the plan's radius; a straight's carrot is circled at
    ``carrot_radius``."""

    lead: float
    step: float
    clearance: float
    anticipation: float
    arc_radius: float
    carrot_radius: float


def l1_distance(params: dict, speed: float) -> float | None:
    """ArduPlane's L1 look-ahead NAVL1_PERIOD x NAVL1_DAMPING x V / pi (None without NAVL1_PERIOD)."""
    if "NAVL1_PERIOD" not in params:
        return None
    return float(params["NAVL1_PERIOD"]) * float(params.get("NAVL1_DAMPING", 0.75)) * speed / math.pi


def tuning(rho: float, speed: float, params: dict, lead: float | None = None) -> Tuning:
    """The carrot's knobs for a plan of turn radius ``rho`` at ``speed`` on an autopilot with ``params``.

    Tuned to ArduPlane's GUIDED guidance, ``AP_L1_Control::update_loiter`` (docs/flying.md "Turns"):

    * straight: a carrot ``lead`` = 2.5 rho ahead, circled at a small ``carrot_radius`` (0.3 rho).
      The loiter law flies straight at a target (its capture mode) only while the aircraft is more
      than about L1 outside the target's circle; nearer, it turns to join the circle tangentially,
      up to a circle's radius beside the path. With a circle of rho (as before) the plane left the
      path whenever the carrot came within L1 + rho (111 m at 17 m/s) of it;
    * arc: the arc's centre at ``arc_radius`` = rho - L1 / 4 (at least L1 / 2), as SITL flies every
      GUIDED circle about L1 / 4 wider than asked (64 m for 50 m at 17 m/s, 50-54 m for 35 m).

    Measured on SITL (cover: 15 missed approaches in 61 arrivals and 16.4 km before, 0 and 6.3 km with
    both and the DO_REPOSITION direction fix). Without NAVL1_PERIOD (another autopilot) arcs are
    asked at rho.
    """
    l1 = l1_distance(params, speed)
    arc = rho if l1 is None else max(rho - 0.25 * l1, 0.5 * l1)
    return Tuning(lead=float(lead) if lead else 2.5 * rho, step=max(5.0, 0.2 * rho), clearance=2.0 * rho,
                  anticipation=0.25 * rho, arc_radius=arc, carrot_radius=0.3 * rho)


class Carrot:
    """The path to fly: the plane's projection on it, a point ``lead`` metres ahead, its Dubins segments.

    The projection is searched forward from the last one (a window of points),
    so a path that passes near itself is followed in order: of the nearest points of the window
    (within a quarter lead of the nearest), the first. A path that loops round to arrive on its
    heading crosses its own extension; a projection that jumped there steered the plane along
    the extension, away from the target (and, on SITL, into a no-fly pond); the polyline is
    the planned path extended past the target on the arrival heading, so the
    carrot never stops at the target (a plane that reached its guided target
    would start circling it).
    """

    def __init__(self, waypoints, lead: float, rho: float | None = None):
        pts = [(float(x), float(y)) for x, y in waypoints]
        xs, ys, s = [pts[0][0]], [pts[0][1]], [0.0]
        for x, y in pts[1:]:
            d = math.hypot(x - xs[-1], y - ys[-1])
            if d > 1e-6:
                xs.append(x)
                ys.append(y)
                s.append(s[-1] + d)
        self.xs, self.ys, self.s = xs, ys, s
        self.lead = float(lead)
        self.i = 0          # segment of the last projection
        self.along = 0.0    # arc length of the last projection
        self.segments = self._segments(float(rho)) if rho else []
        self.k = 0          # current Dubins segment

    def _segments(self, rho: float) -> list[tuple]:
        """The polyline as Dubins segments: ("S", s0, s1, x, y, ux, uy, s_xy) or ("L"/"R", s0, s1, cx, cy).

        A point of the sampled path turns left, right or not at all by the angle
        between its chords (step / rho on an arc, 0 on a straight); runs of equal
        turns are the segments. An arc's centre is the mean over its points of
        the point moved rho along the normal of the chords' bisector.
        """
        xs, ys, s = self.xs, self.ys, self.s
        n = len(xs)
        if n < 2:
            return [("S", 0.0, 0.0, xs[0], ys[0], 1.0, 0.0, 0.0)]
        heads = [math.atan2(ys[i + 1] - ys[i], xs[i + 1] - xs[i]) for i in range(n - 1)]
        kinds = []
        for i in range(1, n - 1):
            turn = (heads[i] - heads[i - 1] + math.pi) % (2 * math.pi) - math.pi
            chord = 0.5 * (s[i + 1] - s[i - 1])
            curv = turn / chord * rho if chord > 0 else 0.0
            kinds.append("L" if curv > 0.5 else "R" if curv < -0.5 else "S")
        runs = []  # (kind, first point, last point)
        for i, kind in enumerate(kinds, start=1):
            if runs and runs[-1][0] == kind:
                runs[-1][2] = i
            else:
                runs.append([kind, i, i])
        out = []
        for kind, a, b in runs:
            s0 = s[a - 1] if not out else out[-1][2]
            s1 = s[b + 1] if b + 1 < n - 1 else s[-1]
            if kind == "S":
                # the line through the straight's first point, along its chord
                i = min(a, n - 2)
                out.append(("S", s0, s1, xs[a - 1], ys[a - 1], math.cos(heads[i]), math.sin(heads[i]), s[a - 1]))
            else:
                sign = 1.0 if kind == "L" else -1.0
                cx = cy = 0.0
                for i in range(a, b + 1):
                    h = heads[i - 1] + 0.5 * ((heads[i] - heads[i - 1] + math.pi) % (2 * math.pi) - math.pi)
                    cx += xs[i] - sign * rho * math.sin(h)
                    cy += ys[i] + sign * rho * math.cos(h)
                k = b - a + 1
                out.append((kind, s0, s1, cx / k, cy / k))
        # the first segment starts at 0, the last one runs to the end (and on: a straight extension)
        first = out[0]
        out[0] = (first[0], 0.0) + first[2:]
        last = out[-1]
        out[-1] = (last[0], last[1], s[-1]) + last[3:]
        return out

    def segment(self, along: float) -> tuple:
        """The Dubins segment at arc length ``along`` (monotone: never goes back)."""
        segs = self.segments
        while self.k + 1 < len(segs) and along >= segs[self.k][2]:
            self.k += 1
        return segs[self.k]

    @property
    def length(self) -> float:
        """Arc length of the whole polyline, metres."""
        return self.s[-1]

    def project(self, x: float, y: float, window: int = 40) -> float:
        """Arc length of the closest point to (x, y), at or after the last projection."""
        xs, ys, s = self.xs, self.ys, self.s
        n = len(xs)
        if n == 1:
            return 0.0
        found = []   # (distance, segment, arc length) of the window's segments, in order
        for i in range(self.i, min(n - 1, self.i + window)):
            ax, ay = xs[i], ys[i]
            dx, dy = xs[i + 1] - ax, ys[i + 1] - ay
            seg = s[i + 1] - s[i]
            u = ((x - ax) * dx + (y - ay) * dy) / (seg * seg)
            u = 0.0 if u < 0.0 else min(u, 1.0)
            found.append((math.hypot(ax + u * dx - x, ay + u * dy - y), i, s[i] + u * seg))
        if not found:
            return self.along
        near = min(f[0] for f in found) + 0.25 * self.lead
        # the first local minimum of the distance that is about as near as the nearest
        k = next(k for k, f in enumerate(found)
                 if f[0] <= near and (k + 1 == len(found) or f[0] <= found[k + 1][0]))
        _, best_i, best = found[k]
        if best >= self.along:
            self.i, self.along = best_i, best
        return self.along

    def point(self, along: float) -> tuple[float, float]:
        """The path point at arc length ``along`` (clamped to the ends)."""
        xs, ys, s = self.xs, self.ys, self.s
        if along <= 0.0 or len(xs) == 1:
            return xs[0], ys[0]
        if along >= s[-1]:
            return xs[-1], ys[-1]
        i = self.i if s[self.i] <= along else 0
        while s[i + 1] < along:
            i += 1
        u = (along - s[i]) / (s[i + 1] - s[i])
        return xs[i] + u * (xs[i + 1] - xs[i]), ys[i] + u * (ys[i + 1] - ys[i])


# ---- steering: which guided target, and when ----------------------------------------------------


@dataclass(frozen=True)
class Target:
    """A guided target: circle (x, y) at ``radius`` (signed: > 0 clockwise; None: the default radius)."""

    x: float
    y: float
    radius: float | None = None


def due(segment: tuple, new: bool, force: bool, moved: float, since_sent: float, step: float) -> bool:
    """Whether the guided target needs sending again.

    On a straight: a new segment, ``step`` metres of progress since the last
    carrot, or 2 s of vehicle time. On an arc (its centre does not move): a new
    segment, or 5 s (a lost target is re-sent).
    """
    if force or new:
        return True
    if segment[0] == "S":
        return moved >= step or since_sent >= 2.0
    return since_sent >= 5.0


def line_carrot(segment: tuple, along: float, lead: float, fence, clearance: float) -> tuple[float, float] | None:
    """The carrot ``lead`` ahead on a straight's line (past its end too), shortened to keep its circle
    (``clearance``) inside ``fence``; None when even a short one would not fit."""
    x0, y0, ux, uy, sx = segment[3:]
    for _ in range(5):
        d = along + lead - sx
        x, y = x0 + ux * d, y0 + uy * d
        if fence is None or fence.contains_disc(x, y, clearance):
            return x, y
        lead *= 0.5
    return None


def path_carrot(carrot: Carrot, fence, clearance: float, pose_xy: tuple[float, float]) -> tuple[float, float, bool]:
    """A carrot on the path itself, shortened to keep its circle inside ``fence``.

    Returns (x, y, leaves): ``leaves`` is True when even the projection is
    outside the fence while the aircraft is inside (the path leaves the fence:
    a fault). An aircraft already outside (a pilot or a failsafe took it there)
    is let back in along its path.
    """
    lead = carrot.lead
    for _ in range(5):
        x, y = carrot.point(carrot.along + lead)
        if fence is None or fence.contains_disc(x, y, clearance):
            return x, y, False
        lead *= 0.5
    x, y = carrot.point(carrot.along)
    leaves = fence is not None and not fence.contains_xy(x, y) and fence.contains_xy(*pose_xy)
    return x, y, leaves


def arc_target(segment: tuple, rho: float, fence, radius: float | None = None) -> Target | None:
    """An arc's guided target: its centre, ``radius`` (default rho), its direction; None if that circle
    is too close to the fence."""
    cx, cy = segment[3], segment[4]
    if fence is not None and not fence.contains_disc(cx, cy, rho * 1.5):
        return None
    r = rho if radius is None else radius
    return Target(cx, cy, r if segment[0] == "R" else -r)


def missed(along: float, length: float, lead: float, pose_xy, target_xy, radius: float) -> bool:
    """The aircraft is on the path's extension past the target, outside the acceptance radius."""
    return along > length - 1.5 * lead and math.hypot(pose_xy[0] - target_xy[0], pose_xy[1] - target_xy[1]) > radius
