r"""Paths that fly round no-fly regions: a visibility graph over the grown regions, flown as Dubins legs.

The planned path must stay out of ``keep_out`` (the no-fly regions grown by the
tracking clearance, ``runtime.nofly``). The direct path of ``runtime.motion``
(the shortest of at most two turns and a straight) is kept whenever it does:
where the way is clear, nothing changes. Otherwise:

1. **Route**: the shortest polyline from the UAV to the target through the
   corners of ``margin`` (the no-fly regions grown by clearance + turn radius)
   that does not cross ``margin`` (Lozano-Perez and Wesley, "An algorithm for
   planning collision-free paths among polyhedral obstacles", CACM 22(10), 1979:
   the shortest path among polygons runs through their corners; Dijkstra on the
   visibility graph). The first and last straights may start and end inside
   ``margin`` but not inside ``keep_out``.
2. **Fly it**: leg by leg, a Dubins path from the pose the previous leg ends
   with to the next corner (free arrival first; if that leg enters
   ``keep_out``, the six words with the arrival heading along the next
   straight, shortest first), the last leg with the task's arrival heading. The
   legs join with the same heading, so the whole path has curvature at most
   1/rho: a fixed-wing can fly it (Dubins 1957). A plane turning at a corner of
   ``margin`` swings at most a turn radius off the route, so it stays out of
   ``keep_out``; every leg is checked, never assumed.
3. If no route is found or a leg cannot be made clear, the corners are pushed
   out once more (``margin`` + one and two more turn radii) and the search
   repeats; failing that, the target is unreachable (``None``).

``Path.length`` of an avoiding path is the sum of its legs: what the aircraft
flies, and what the distance sorter ranks by (``runtime.sorters``).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, fields

import numpy as np
import shapely

from runtime import dubins_reference as ref
from runtime.motion import Path, plan_path
from runtime.nofly import QUAD_SEGS, NoFlyMap
from runtime.vehicle import Pose

# Extra turn radii the corners are pushed out by on a retry (see the module docstring, 3.).
RETRY_GROWTH = (0.0, 1.0, 2.0)
# How close to a region a plane that tracking error took into keep_out may come on its way out.
ESCAPE_METRES = 0.5
# Straights flown before the hold circle (turn radii), tried in order (can_hold, hold_of).
HOLD_AHEAD = (0.0, 1.0, 2.0)
# The same for a path's hold (HeldPath): a turn radius straight on first where that is clear, so a
# follower passes the target on its arrival heading (an L1 follower turns L1 before a turn starts).
EXTENSION_AHEAD = (1.0, 0.5, 0.0, 2.0)
# Poses on one lap of the hold circle a path is searched from when none starts where the UAV is.
HOLD_DEPARTURES = 12


@dataclass
class HeldPath(Path):
    """A path round no-fly regions with the hold ``can_hold`` proved clear at its end: ``hold`` =
    (straight metres, +1 left / -1 right, turn radius).

    A follower flies on past the target until the next path comes (after a miss, or while the
    layer chooses the next location: seconds on a real link). The plain extension, a straight on
    the arrival heading (``extended``), may run at a region a turn radius ahead, as every path only
    has to leave room to turn; ``extended_into_hold`` flies the hold's straight and circle instead,
    out of ``keep_out`` however long the wait (``runtime.mavlink.avoiding``)."""

    hold: tuple[float, float, float] | None = None

    def extended_into_hold(self, distance: float) -> np.ndarray:
        """The waypoints, then the hold: its straight and circle, at least ``distance`` metres in all."""
        if self.hold is None:
            return self.extended(distance)
        ahead, side, rho = self.hold
        arc = max(float(distance) - ahead, 0.5 * math.pi * rho)
        return np.vstack([self.waypoints, hold_waypoints(self.end_pose, ahead, side, rho, ahead + arc)[1:]])


def hold_waypoints(pose, ahead: float, side: float, rho: float, length: float, step: float | None = None):
    """The first ``length`` metres of the hold from ``pose``: ``ahead`` metres straight on, then the
    circle of radius ``rho`` to the left (``side`` = 1) or right (-1), every ``step`` (rho / 4)."""
    x, y, h = _xyh(pose)
    step = rho / 4.0 if step is None else step
    s = np.linspace(0.0, length, max(2, int(math.ceil(length / step)) + 1))
    xs, ys, _ = _hold_at(x, y, h, ahead, side, rho, s)
    return np.stack([xs, ys], axis=1)


def _hold_at(x, y, h, ahead, side, rho, s):
    """Positions and headings at arc lengths ``s`` (array) along the hold from (x, y, h)."""
    s = np.asarray(s, dtype=float)
    c, sn = math.cos(h), math.sin(h)
    straight = np.minimum(s, ahead)
    turn = side * np.maximum(s - ahead, 0.0) / rho
    px, py = x + ahead * c, y + ahead * sn
    cx, cy = px - side * rho * sn, py + side * rho * c
    heading = h + turn
    xs = np.where(s <= ahead, x + straight * c, cx + side * rho * np.sin(heading))
    ys = np.where(s <= ahead, y + straight * sn, cy - side * rho * np.cos(heading))
    return xs, ys, heading


def _held(path: Path, hold) -> HeldPath:
    """``path`` as a ``HeldPath`` with ``hold`` = (ahead, side, rho) or None."""
    if isinstance(path, HeldPath):
        path.hold = hold
        return path
    return HeldPath(**{f.name: getattr(path, f.name) for f in fields(Path)}, hold=hold)


class VisibilityGraph:
    """Corners of a grown no-fly area and the straights between them that stay out of it."""

    def __init__(self, grown, block_distance: float):
        self.grown = grown
        # A straight along an edge of ``grown`` touches it: test against a slightly smaller
        # area so that edges and tangents count as clear, and chords through it do not.
        self.block = grown.buffer(-block_distance, quad_segs=QUAD_SEGS)
        shapely.prepare(self.block)
        corners = []
        for poly in getattr(grown, "geoms", [grown]):
            if poly.is_empty:
                continue
            for ring in [poly.exterior, *poly.interiors]:
                corners.append(np.asarray(ring.coords)[:-1, :2])
        self.nodes = np.concatenate(corners) if corners else np.empty((0, 2))
        n = len(self.nodes)
        self.weights = np.full((n, n), np.inf)
        if n:
            i, j = np.triu_indices(n, k=1)
            lines = shapely.linestrings(np.stack([self.nodes[i], self.nodes[j]], axis=1))
            ok = ~shapely.intersects(self.block, lines)
            d = np.hypot(*(self.nodes[i] - self.nodes[j]).T)
            self.weights[i[ok], j[ok]] = d[ok]
            self.weights[j[ok], i[ok]] = d[ok]

    def _visible_from(self, point, keep_out) -> np.ndarray:
        """Distances from the UAV or the target to every corner it sees (inf where hidden).

        These straights start or end near a region (a location next to it): they must keep out
        of ``keep_out`` only, and every leg flown on them is checked again.
        """
        n = len(self.nodes)
        if n == 0:
            return np.empty(0)
        p = np.broadcast_to(np.asarray(point, dtype=float), (n, 2))
        hidden = shapely.intersects(keep_out, shapely.linestrings(np.stack([p, self.nodes], axis=1)))
        return np.where(hidden, np.inf, np.hypot(*(self.nodes - np.asarray(point)).T))

    def route(self, start, target, keep_out, start_keep_out=None) -> list[tuple[float, float]] | None:
        """The shortest polyline start -> corners -> target, as the corners between (None if none).

        ``start_keep_out``: what the straights from the start must keep out of (default ``keep_out``;
        less for a start inside ``keep_out``, which must get out first)."""
        n = len(self.nodes)
        if n == 0:
            return None
        from_start = self._visible_from(start, keep_out if start_keep_out is None else start_keep_out)
        to_target = self._visible_from(target, keep_out)
        # Dijkstra over the n corners, from the start (n) to the target (n + 1).
        dist = np.full(n + 2, np.inf)
        prev = np.full(n + 2, -1, dtype=np.int64)
        dist[n] = 0.0
        heap = [(0.0, n)]
        done = np.zeros(n + 2, dtype=bool)
        while heap:
            d, u = heapq.heappop(heap)
            if done[u]:
                continue
            done[u] = True
            if u == n + 1:
                break
            # Edge weights from u to corners 0..n-1 and to the target n + 1 (the start has no way back).
            row = from_start if u == n else self.weights[u]
            last = np.inf if u == n else to_target[u]
            for v in np.flatnonzero(np.isfinite(row) & ~done[:n]):
                nd = d + float(row[v])
                if nd < dist[v]:
                    dist[v], prev[v] = nd, u
                    heapq.heappush(heap, (nd, int(v)))
            if np.isfinite(last) and d + last < dist[n + 1]:
                dist[n + 1], prev[n + 1] = d + last, u
                heapq.heappush(heap, (d + last, n + 1))
        if not np.isfinite(dist[n + 1]):
            return None
        corners, u = [], int(prev[n + 1])
        while u != n:
            corners.append(tuple(self.nodes[u]))
            u = int(prev[u])
        return corners[::-1]


class AvoidingPlanner:
    """``plan(pose, target, arrival)``: ``runtime.motion.plan_path`` that stays out of the no-fly map."""

    def __init__(self, nofly: NoFlyMap, rho: float, words="csc"):
        self.nofly = nofly
        self.rho = float(rho)
        self.words = words
        self._graphs: dict[float, VisibilityGraph] = {}
        self.detours = 0       # paths planned round a region (flown or only ranked)
        self.failures = 0      # targets no path reached
        self.last_detour = False  # whether the last plan() went round a region
        self._escape = None       # see _escape_area

    def graph(self, growth: float) -> VisibilityGraph:
        """The visibility graph of ``margin`` pushed out by ``growth`` turn radii more (cached)."""
        if growth not in self._graphs:
            nf = self.nofly
            grown = nf.margin if growth == 0.0 else nf.area.buffer(
                nf.clearance + (1.0 + growth) * self.rho, quad_segs=QUAD_SEGS)
            self._graphs[growth] = VisibilityGraph(grown, 0.05 * self.rho)
        return self._graphs[growth]

    def plan(self, pose, target, arrival) -> Path | None:
        """The direct path if clear, else an avoiding one (module docstring), else None."""
        self.last_detour = False
        start = _xyh(pose)
        self._escape = self._escape_area(start)
        direct = plan_path(pose, target, self.rho, arrival, words=self.words)
        if self._clear(direct.waypoints, first=True):
            hold = self.hold_of(direct.end_pose, EXTENSION_AHEAD)
            if hold is not None:
                return _held(direct, hold)
        # The straight way may be clear while the turns of the shortest path are not: other
        # words and arrival headings first, then the way round the corners.
        found = [self._leg(start, tuple(map(float, target)), arrival, None, first=True)]
        for growth in RETRY_GROWTH:
            corners = self.graph(growth).route(start[:2], tuple(map(float, target)), self.nofly.keep_out,
                                               None if self._escape is None else self._escape[1])
            path = None if corners is None else self._fly(start, corners, target, arrival)
            if path is not None:
                found.append(path)
                break
        found = [p for p in found if p is not None]
        if not found:
            self.failures += 1
            return None
        self.detours += 1
        self.last_detour = True
        best = min(found, key=lambda p: p.length)
        best.fixed_arrival = arrival is not None
        return _held(best, self.hold_of(best.end_pose, EXTENSION_AHEAD))

    def _escape_area(self, start):
        """For a start inside ``keep_out`` (tracking error took the plane there): (area it must keep
        out of until it is out of ``keep_out``, what its first straight must keep out of); else None.

        The plane must not come closer to a region than ``ESCAPE_METRES`` (nor than half the distance
        it is at, when that is less); once out of ``keep_out``, it must stay out as every path does."""
        nf = self.nofly
        x, y = start[0], start[1]
        if not bool(nf.in_keep_out(np.array([x]), np.array([y]))[0]):
            return None
        d = nf.distance(x, y)
        if d <= 0.0:
            return None  # inside a region: nothing to plan from (the fence has it)
        near = nf.area.buffer(min(ESCAPE_METRES, 0.5 * d), quad_segs=QUAD_SEGS)
        shapely.prepare(near)
        exit_disc = shapely.Point(x, y).buffer(nf.clearance + 1.0, quad_segs=QUAD_SEGS)
        first = shapely.union(near, shapely.difference(nf.keep_out, exit_disc))
        shapely.prepare(first)
        return near, first

    def _clear(self, waypoints, first: bool = False) -> bool:
        """``NoFlyMap.clear``; for the first leg from a start inside ``keep_out``, out of the escape area
        until the path leaves ``keep_out``, then clear."""
        if not first or self._escape is None:
            return self.nofly.clear(waypoints)
        pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        inside = self.nofly.in_keep_out(pts[:, 0], pts[:, 1])
        if inside.all():
            return False
        k = int(np.argmin(inside))  # the first point out of keep_out
        near = self._escape[0]
        if k > 0 and near.intersects(shapely.LineString(pts[:k + 1])):
            return False
        return self.nofly.clear(pts[k:])

    def can_hold(self, pose) -> bool:
        """True if a plane at ``pose`` can fly on straight (up to two turn radii) and then circle at its
        turn radius, left or right, out of ``keep_out``.

        Every path must end so: a path that arrives heading at a region a turn radius ahead
        leaves no way on (ahead is the region; either turn swings into it).
        """
        return self.hold_of(pose) is not None

    def hold_of(self, pose, aheads=HOLD_AHEAD) -> tuple[float, float, float] | None:
        """The hold ``can_hold`` finds from ``pose``: (straight metres, +1 left / -1 right, rho), or None;
        ``aheads``: the straights tried, in turn radii, in order."""
        keep_out = self.nofly.keep_out
        x, y, h = _xyh(pose)
        c, s = math.cos(h), math.sin(h)
        for k in aheads:
            ahead = k * self.rho
            px, py = x + ahead * c, y + ahead * s
            if ahead and keep_out.intersects(shapely.LineString([(x, y), (px, py)])):
                continue
            for side in (1.0, -1.0):
                cx, cy = px - side * self.rho * s, py + side * self.rho * c
                if keep_out.distance(shapely.Point(cx, cy)) > self.rho:
                    return ahead, side, self.rho
        return None

    def _escape_hold(self, pose) -> tuple[float, float, float] | None:
        """For a plane that cannot hold out of ``keep_out`` (tracking error took it too near a region):
        the hold that stays farthest from the regions themselves, if that is more than ``ESCAPE_METRES``."""
        area = self.nofly.area
        x, y, h = _xyh(pose)
        c, s = math.cos(h), math.sin(h)
        best, best_d = None, ESCAPE_METRES
        for k in (0.0, 0.25, 0.5, 1.0, 2.0):
            ahead = k * self.rho
            px, py = x + ahead * c, y + ahead * s
            line = area.distance(shapely.LineString([(x, y), (px, py)])) if ahead else area.distance(shapely.Point(x, y))
            for side in (1.0, -1.0):
                cx, cy = px - side * self.rho * s, py + side * self.rho * c
                d = min(line, area.distance(shapely.Point(cx, cy)) - self.rho)
                if d > best_d:
                    best, best_d = (ahead, side, self.rho), d
        return best

    def plan_from_here(self, pose, target, arrival) -> Path | None:
        """``plan`` for the UAV where it is; when no path starts there (a miss or a delay took it on
        towards a region), hold (``hold_of``, else ``_escape_hold``) and leave the hold circle, within
        one lap, from the pose whose path is shortest in all: the hold flown, then that path.
        None only if no pose of the lap has a path either."""
        path = self.plan(pose, target, arrival)
        if path is not None:
            return path
        start = _xyh(pose)
        hold = self.hold_of(start) or self._escape_hold(start)
        if hold is None:
            return None
        ahead, side, rho = hold
        lap = 2.0 * math.pi * rho
        best, failures = None, self.failures - 1   # the plan from here counted one
        departures = ahead + lap * np.arange(1, HOLD_DEPARTURES + 1) / HOLD_DEPARTURES
        xs, ys, hs = _hold_at(*start, ahead, side, rho, departures)
        for s_k, x, y, h in zip(departures, xs, ys, hs):
            rest = self.plan((float(x), float(y), float(h)), target, arrival)
            if rest is not None and (best is None or s_k + rest.length < best[0] + best[1].length):
                best = (float(s_k), rest)
        self.failures = failures + int(best is None)   # one target, one failure at most
        if best is None:
            return None
        s_k, rest = best
        prefix = hold_waypoints(start, ahead, side, rho, s_k)
        prefix[-1] = rest.waypoints[0]
        self.last_detour = True
        return HeldPath(waypoints=np.vstack([prefix, rest.waypoints[1:]]), length=s_k + rest.length,
                        word="hold+" + (rest.word or "-"), start_pose=Pose(*start), end_pose=rest.end_pose,
                        fixed_arrival=rest.fixed_arrival, hold=getattr(rest, "hold", None))

    def _fly(self, start, corners, target, arrival) -> Path | None:
        """Dubins legs through ``corners`` to ``target``; None if a leg cannot be kept clear."""
        pose = start
        legs: list[Path] = []
        points = [*corners, tuple(map(float, target))]
        for k, point in enumerate(points):
            last = k == len(points) - 1
            after = None if last else points[k + 1]
            leg = self._leg(pose, point, arrival if last else None, after, first=k == 0)
            if leg is None:
                return None
            legs.append(leg)
            end = leg.end_pose
            pose = (end.x, end.y, end.heading)
        waypoints = np.vstack([legs[0].waypoints] + [leg.waypoints[1:] for leg in legs[1:]])
        return Path(waypoints=waypoints, length=float(sum(leg.length for leg in legs)),
                    word="+".join(leg.word or "-" for leg in legs), start_pose=Pose(*start),
                    end_pose=legs[-1].end_pose, fixed_arrival=arrival is not None)

    def _leg(self, pose, point, arrival, after, first: bool = False) -> Path | None:
        """One clear leg to ``point``: the direct path, else a fixed heading along the next straight."""
        final = after is None

        def ok(path):
            return self._clear(path.waypoints, first) and (not final or self.can_hold(path.end_pose))

        leg = plan_path(pose, point, self.rho, arrival, words=self.words)
        if ok(leg):
            return leg
        if arrival is not None:
            headings = [arrival] if np.ndim(arrival) == 0 else list(arrival)
        else:
            # Free arrival: along the next straight if there is one, else along the way there,
            # then the eight compass headings.
            ahead = after if after is not None else point
            origin = point if after is not None else pose
            headings = [math.atan2(ahead[1] - origin[1], ahead[0] - origin[0])]
            headings += [k * math.pi / 4 for k in range(8)]
        # Lengths first (closed form), then sample and check the shortest candidates only.
        candidates = []
        for h in headings:
            goal = (float(point[0]), float(point[1]), float(h))
            for word in ref.ALL_WORDS:
                length = ref.shortest_path(pose, goal, self.rho, (word,))[0]
                if math.isfinite(length):
                    candidates.append((length, word, float(h)))
        for _, word, h in sorted(candidates):
            cand = plan_path(pose, point, self.rho, h, words=(word,))
            if ok(cand):
                return cand
        return None


def _xyh(pose) -> tuple[float, float, float]:
    if isinstance(pose, Pose):
        return pose.x, pose.y, pose.heading
    return float(pose[0]), float(pose[1]), float(pose[2])
