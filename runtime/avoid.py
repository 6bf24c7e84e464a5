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
        if self._clear(direct.waypoints, first=True) and self.can_hold(direct.end_pose):
            return direct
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
        return best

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
        keep_out = self.nofly.keep_out
        x, y, h = _xyh(pose)
        c, s = math.cos(h), math.sin(h)
        for ahead in (0.0, self.rho, 2.0 * self.rho):
            px, py = x + ahead * c, y + ahead * s
            if ahead and keep_out.intersects(shapely.LineString([(x, y), (px, py)])):
                return False
            for side in (1.0, -1.0):
                cx, cy = px - side * self.rho * s, py + side * self.rho * c
                if keep_out.distance(shapely.Point(cx, cy)) > self.rho:
                    return True
        return False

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
