r"""Motion planner of the hybrid layer: ``go(n)`` becomes a Dubins path to fly.

Paper section V-A, "Motion Planning and Iterator Sorting": assuming constant
speed and at most two turns, find the trajectory from the current pose of the
UAV to location n with a given arrival direction, "parallel to a given fixed
direction (e.g. grid axis ...)". The Sorter ranks locations with the same
lengths (``runtime.dubins``), from the pose the UAV will have on arrival, which
is ``Path.end_pose`` here.

Reference
    L. E. Dubins, American Journal of Mathematics 79(3), 1957 (fixed heading);
    X.-N. Bui, J.-D. Boissonnat, P. Soueres, J.-P. Laumond, "Shortest path
    synthesis for Dubins non-holonomic robot", ICRA 1994 (free heading).

Three kinds of arrival::

    arrival=None (free)            arrival=h (fixed)          arrival=(h, h+pi)
                                                              (a grid axis, either way)
        turn, then straight          turn, straight, turn       the shorter of the two
      .-.                          .-.         .-.
     (   )-------->* n            (   )------>(   )         ----> * n  or  * n <----
      '-'                          '-'         '-'->* n
      LS or RS (or, for a          a CSC word (LSL, RSR,
      point inside a turning       LSR, RSL), or any of the
      circle, two arcs LR / RL)    six with words="all"

Free arrival: with the arrival heading free, the shortest path is the last
arc of a CSC path dropped: a turn on one start circle then the tangent line
to the point (LS or RS). A point inside a start circle has no tangent from it;
then the candidates are the tangent from the other circle and two arcs (a turn
on the start circle, then the opposite turn on a circle through the point),
computed by the Sorter's own kernel (``runtime.dubins.free_arrival_path``).
Every such path is a CSC word with one segment of length 0, so it is sampled
with the same code as the fixed-heading words.

Arrival detection: the controller's ``arrived`` event fires when the UAV's
track passes within the acceptance radius of the target (the closest approach
of the segment flown during a simulation step, so a step longer than the
radius cannot jump over it) and, for a grid-axis arrival, when it is heading
along the axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime import dubins
from runtime import dubins_reference as ref
from runtime.vehicle import Pose

TWO_PI = 2.0 * math.pi
WORD_SETS = {"csc": ref.CSC_WORDS, "all": ref.ALL_WORDS, "dubins": ref.ALL_WORDS}
DEFAULT_HEADING_TOLERANCE = math.radians(30.0)
# A planned path reaches its target within a few degrees of the arrival heading: an arrival the
# task fixed is reported only that close to it, not on the final turn 30 degrees earlier.
FIXED_ARRIVAL_TOLERANCE = math.radians(10.0)


@dataclass
class Path:
    """A planned flight: waypoints ``step`` metres apart, from the start to the target.

    ``word``: the Dubins word flown (``"LS"``, ``"RS"``, ``"LR"``, ``"RL"`` for a
    free arrival, ``"LSL"`` ... ``"RLR"`` otherwise, ``""`` for a zero-length
    path). ``end_pose``: the target with the arrival heading. ``fixed_arrival``:
    the arrival heading was asked for (a heading or a grid axis), so a vehicle
    must report ``arrived`` only on that heading (``ArrivalDetector``).
    """

    waypoints: np.ndarray
    length: float
    word: str
    start_pose: Pose
    end_pose: Pose
    fixed_arrival: bool = False

    def extended(self, distance: float) -> np.ndarray:
        """The waypoints plus a point ``distance`` metres past the target on the arrival heading.

        A follower that runs past the target then keeps the arrival heading
        rather than the direction of the last chord (which, on a final arc
        sampled every rho/4, is off by up to 7 degrees).
        """
        h = self.end_pose.heading
        lead = [self.end_pose.x + distance * math.cos(h), self.end_pose.y + distance * math.sin(h)]
        return np.vstack([self.waypoints, lead])

    def nearest_pose(self, x: float, y: float, back: float, ahead: float) -> tuple[Pose, float]:
        """The pose on the path nearest (x, y) and its distance, looking only at the last ``back``
        metres before the target and ``ahead`` metres past it (on the arrival heading).

        The pose's heading is the path's there (of the chord, on an arc within step / rho of it).
        """
        pts = self.extended(ahead)
        seg = np.diff(pts, axis=0)
        lens = np.hypot(seg[:, 0], seg[:, 1])
        s_end = np.cumsum(lens)
        keep = (s_end >= s_end[-1] - ahead - back) & (lens > 1e-9)
        a, d, n = pts[:-1][keep], seg[keep], lens[keep]
        u = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / (n * n), 0.0, 1.0)
        px, py = a[:, 0] + u * d[:, 0], a[:, 1] + u * d[:, 1]
        dist = np.hypot(px - x, py - y)
        i = int(np.argmin(dist))
        return Pose(float(px[i]), float(py[i]), math.atan2(float(d[i, 1]), float(d[i, 0]))), float(dist[i])


# --------------------------------------------------------------- free arrival
# One kernel for the free arrival: runtime.dubins (the sorter's), on one target.
free_arrival_path = dubins.free_arrival_path


def _end_heading(start_heading: float, word: str, params) -> float:
    turn = {"L": 1.0, "R": -1.0, "S": 0.0}
    return start_heading + sum(turn[letter] * angle for letter, angle in zip(word, params))


def _short_word(word: str, params) -> str:
    """The word without its zero-length segments (``"LSL"`` with q = 0 is ``"LS"``)."""
    return "".join(letter for letter, value in zip(word, params) if value > ref.ANGLE_EPS)


# ----------------------------------------------------------------- public API


def _word_set(words):
    if isinstance(words, str):
        if words.lower() not in WORD_SETS:
            raise ValueError(f"words must be one of {sorted(WORD_SETS)} or a list of words")
        return WORD_SETS[words.lower()]
    return tuple(words)


def plan_path(pose, target, rho: float, arrival, words="csc", step=None) -> Path:
    """Shortest path of at most two turns and a straight from ``pose`` to ``target``.

    ``arrival``: None (free arrival heading), a heading in radians, or a
    tuple of candidate headings (the shortest wins, first on ties).
    ``words``: ``"csc"`` (the paper's four), ``"all"``/``"dubins"`` (six) or a
    list such as ``("LSL", "RSR")``. ``step``: waypoint spacing, default rho/4.
    """
    start = (float(pose[0]), float(pose[1]), float(pose[2])) if not isinstance(pose, Pose) else (
        pose.x, pose.y, pose.heading)
    tx, ty = float(target[0]), float(target[1])
    rho = float(rho)
    step = rho / 4.0 if step is None else float(step)
    if arrival is None:
        length, word, params = free_arrival_path(start, (tx, ty), rho)
    else:
        headings = (float(arrival),) if np.ndim(arrival) == 0 else tuple(float(a) for a in arrival)
        word_set = _word_set(words)
        length, word, params = math.inf, None, None
        for heading in headings:
            candidate = ref.shortest_path(start, (tx, ty, heading), rho, word_set)
            if candidate[0] < length:
                length, word, params = candidate
        if word is None:
            raise ValueError(f"no path among the words {word_set} reaches the target")
    end_heading = _end_heading(start[2], word, params)
    if arrival is not None:
        # the word ends on the requested heading up to rounding: report the requested one
        end_heading = min(headings, key=lambda a: abs(ref.mod2pi(end_heading - a + math.pi) - math.pi))
    if length > 0.0:
        waypoints = np.ascontiguousarray(ref.sample_word(start, word, params, rho, step)[:, :2])
    else:  # already there: the reference's angle slack can even make this -1e-9 m
        waypoints = np.array([start[:2]])
    if len(waypoints) == 1 and (tx, ty) != start[:2]:
        # a target the reference rounds to length 0 (< 1e-7 rho away): still start -> target
        waypoints = np.vstack([waypoints, (tx, ty)])
    waypoints[-1] = (tx, ty)  # exactly at the target, not rounding-close
    return Path(
        waypoints=waypoints,
        length=max(0.0, float(length)),  # the reference's angle slack can give -1e-10 for "no path"
        word=_short_word(word, params),
        start_pose=Pose(*start),
        end_pose=Pose(tx, ty, _wrap_2pi(end_heading)),
        fixed_arrival=arrival is not None,
    )


def _wrap_2pi(angle: float) -> float:
    """Angle in [0, 2 pi) (Python's % gives 2 pi itself for -1e-17)."""
    angle %= TWO_PI
    return 0.0 if angle >= TWO_PI else angle


def arrival_headings(arrival_spec, grid_heading_bearing_deg: float = 90.0):
    """The task's ``iterator.arrival`` as plan_path's ``arrival`` (ENU radians).

    ``"free"`` (or None) -> None. ``"cols"``: along the column axis, the axis
    along which the column index grows (bearing = the grid's ``heading``;
    east for the default 90), i.e. flying along a row of cells, either way.
    ``"rows"``: along the row axis (bearing ``heading - 90``; north for the
    default), i.e. along a column of cells, either way. ``{"heading": deg}``:
    that bearing. Bearings are degrees clockwise from north; the ENU heading
    is pi/2 - radians(bearing).
    """

    def enu(bearing_deg: float) -> float:
        return ref.mod2pi(0.5 * math.pi - math.radians(bearing_deg))

    if arrival_spec is None or arrival_spec == "free":
        return None
    if arrival_spec == "cols":
        h = enu(grid_heading_bearing_deg)
        return h, ref.mod2pi(h + math.pi)
    if arrival_spec == "rows":
        h = enu(grid_heading_bearing_deg - 90.0)
        return h, ref.mod2pi(h + math.pi)
    if isinstance(arrival_spec, dict) and set(arrival_spec) == {"heading"}:
        return enu(float(arrival_spec["heading"]))
    raise ValueError(f"arrival must be 'free', 'rows', 'cols' or {{heading: deg}}, not {arrival_spec!r}")


def _xyh(pose):
    if isinstance(pose, Pose):
        return pose.x, pose.y, pose.heading
    return float(pose[0]), float(pose[1]), float(pose[2])


class ArrivalDetector:
    """Fires ``arrived`` when the UAV passes within ``radius`` of ``target``.

    ``heading``: None (any), a heading or a tuple of headings (radians): then
    the UAV's heading at the closest approach must also be within
    ``heading_tolerance`` of one of them (default 30 degrees: flying planned
    paths the heading is within 10 degrees of the arrival heading at the
    target, but the acceptance circle is entered up to ``radius`` earlier, on
    the final turn), so it fires at the first step inside the radius with the
    heading right. ``arrived`` stays True once fired.
    """

    def __init__(self, target, radius: float, heading=None,
                 heading_tolerance: float = DEFAULT_HEADING_TOLERANCE):
        self.target = (float(target[0]), float(target[1]))
        self.radius = float(radius)
        if heading is None:
            self.headings = None
        else:
            self.headings = (float(heading),) if np.ndim(heading) == 0 else tuple(float(h) for h in heading)
        self.heading_tolerance = float(heading_tolerance)
        self.arrived = False

    def closest_approach(self, prev_pose, pose) -> tuple[float, float]:
        """``(distance, u)``: closest approach of the segment prev -> pose, at fraction u along it."""
        x0, y0, _ = _xyh(prev_pose)
        x1, y1, _ = _xyh(pose)
        dx, dy = x1 - x0, y1 - y0
        ex, ey = self.target[0] - x0, self.target[1] - y0
        seg_sq = dx * dx + dy * dy
        u = 0.0 if seg_sq == 0.0 else min(1.0, max(0.0, (ex * dx + ey * dy) / seg_sq))
        return math.hypot(ex - u * dx, ey - u * dy), u

    def update(self, prev_pose, pose) -> bool:
        """True if the step from ``prev_pose`` to ``pose`` arrives (see the class doc)."""
        distance, u = self.closest_approach(prev_pose, pose)
        if distance > self.radius:
            return False
        if self.headings is not None:
            h0, h1 = _xyh(prev_pose)[2], _xyh(pose)[2]
            h = h0 + u * (ref.mod2pi(h1 - h0 + math.pi) - math.pi)  # heading at the closest approach
            errors = (abs(ref.mod2pi(h - a + math.pi) - math.pi) for a in self.headings)
            if min(errors) > self.heading_tolerance:
                return False
        self.arrived = True
        return True
