r"""The exact next location without ranking every remaining one: a grid of buckets.

``LazyOrder`` (``runtime.sorters``) computes the key of every remaining location
after every ``go.next``: a cover of n cells then costs n^2 / 2 Dubins lengths.
For the two *metric* sorters (``distance`` and ``euclidean``), whose rank is a
length of a path from the arrival pose, the best location can be proven
without looking far, because of the bounds below.

The bounds (start pose S, target position P, d = |SP|, rho the turn radius)::

    d  <=  Dubins length  <=  d + C rho

* Lower bound, every mode: every path from S to P, of any shape, is at least
  as long as the segment SP.
* Upper bound, a fixed arrival heading (the ``csc`` words, all six words, a
  heading per location, and a grid axis "either way", which is the shorter of
  two fixed headings): LSL always exists (the outer tangent of two circles of
  the same radius, even coincident ones). Its straight is |Cs Cg| <= |Cs S| +
  |SP| + |P Cg| = d + 2 rho and its two arcs are each below a full turn, so
  LSL < d + (2 + 4 pi) rho. The shortest of the four CSC words, or of all six,
  is at most LSL: C = 2 + 4 pi (about 14.6).
* Upper bound, a free arrival heading: P lies outside at least one of the two
  start circles (their open disks are disjoint), and from that circle a turn
  of less than a full circle then the tangent of length sqrt(|Cs P|^2 - rho^2)
  <= |Cs P| <= d + rho reaches it (LS or RS): C = 1 + 2 pi (about 7.3).
* The Euclidean sorter: length = d, C = 0.

How the index uses them: the buckets are a uniform grid over the locations'
bounding box (about four locations per bucket), each holding its location
ids contiguously (``order``, ``starts``) and a count of the remaining ones
(``live``). After a new pose the search evaluates the lengths of the remaining
locations in a disk of radius r around the pose, keeping them sorted by key
(the same ``rank << 32 | id`` keys as ``LazyOrder``) in a small *pool*.
Everything outside the disk is at least r away, hence at least r long, so the
pool's smallest key is the global smallest as soon as its length is below r
(with a margin for rounding, see ``_proven``); otherwise the disk grows to
that length (which settles it: every location that could beat it is then
inside) or doubles while nothing remains in it. The upper bound is why this
stops early: the nearest remaining location at distance d0 has a length of
at most d0 + C rho, so no search goes beyond that radius, and a cover of
neighbouring cells looks at a handful of buckets per visit.

Exactness: the keys are computed by the sorter itself (the same kernel on a
subset of the ids: elementwise, so the same bits), and the pool hands them out
in key order, ties by id, so the sequence of offers is exactly that of a full
sort of all remaining keys. ``take_while`` (skipping fast) removes the
remaining locations below the smallest key whose mask is false, the same
threshold rule as ``LazyOrder.take_while``. When a search would evaluate more
than a quarter of the remaining locations at one pose (a sweep that skips
most of a large universe, say; the next step's count is known beforehand from
the buckets' counts) it *materialises* instead: every remaining key into a
``LazyOrder``, which is what a full sort costs today, and goes on from there.

Small steps in plain Python: a cover's search step looks at a handful of
buckets and a dozen locations, where numpy's call overhead (about a microsecond
a call, some 150 calls for the bucket search and the Dubins kernel) is nearly
all the cost. A step whose box holds at most ``SMALL_BUCKETS`` buckets and
``SMALL_IDS`` remaining locations runs on memoryviews of the same arrays with
the same float64 operations in the same order (the same buckets, distances and
candidates), and its keys come from a memo: a sorter that is
``shift_invariant`` ranks a location from its offset ``(x[id] - px, y[id] -
py)`` in float64 and the pose's heading alone (that is the whole input of its
kernel), so the key computed once for an offset and heading is, bit for bit,
the key of any location at that offset from any pose with that heading. On a
grid the offsets repeat; the misses go through the sorter, in one call.

Memory: an int32 id per location in bucket order and an ``alive`` byte per
location, plus per bucket an int64 start and an int32 count; no Python object
per location (the memo holds at most ``MEMO_SIZE`` offsets, the small steps'
pool a few hundred keys).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from runtime.sorters import ID_MASK, LazyOrder, pack_keys

#: Locations per bucket aimed at (the bucket side is sqrt(4 * area / n)).
PER_BUCKET = 4.0
#: Relative slack of the lower bound (kernel and float32 rounding are far below it).
REL_SLACK = 1e-6
#: At one pose, evaluating more than this fraction of the remaining locations materialises.
MATERIALISE_FRACTION = 0.25
#: A search step over at most this many buckets (its bounding box) holding at most SMALL_IDS
#: remaining locations runs in plain Python (see the module docstring).
SMALL_BUCKETS = 256
SMALL_IDS = 512
#: Offsets (and headings) whose keys the memo keeps; it is emptied when full.
MEMO_SIZE = 1 << 16

_U32, _F32 = struct.Struct("<I"), struct.Struct("<f")


def key_length(key: int) -> float:
    """The float32 length held in the rank bits of a packed key (``rank << 32 | id``)."""
    return _F32.unpack(_U32.pack(key >> 32))[0]


def _float_view(a):
    """A memoryview of a 1-D float32/float64 array (reads give the exact Python float), else None."""
    if isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype in (np.float32, np.float64):
        return memoryview(a)
    return None


def upper_bound_term(rho: float, arrival_heading, words: str = "csc") -> float:
    """C rho of ``Dubins length <= d + C rho`` (see the module docstring)."""
    if arrival_heading is None:
        return (1.0 + 2.0 * math.pi) * float(rho)
    return (2.0 + 4.0 * math.pi) * float(rho)  # the same for "csc" and "all": both are <= LSL


class BucketGrid:
    """Location ids grouped by a uniform grid of square buckets (built once, never changed)."""

    def __init__(self, x, y, side: float | None = None):
        x64 = np.asarray(x, dtype=np.float64)
        y64 = np.asarray(y, dtype=np.float64)
        n = len(x64)
        self.x0, self.y0 = float(x64.min()), float(y64.min())
        span_x, span_y = float(x64.max()) - self.x0, float(y64.max()) - self.y0
        if side is None:
            side = math.sqrt(PER_BUCKET * max(span_x * span_y, 1e-12) / n)
            side = max(side, span_x / (4 * n + 16), span_y / (4 * n + 16), 1e-6)  # at most ~4n buckets a side
        self.side = float(side)
        self.nx = int(span_x // self.side) + 1
        self.ny = int(span_y // self.side) + 1
        bucket = self.bucket_of(x64, y64)
        counts = np.bincount(bucket, minlength=self.nx * self.ny)
        self.starts = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=self.starts[1:])
        self.order = np.argsort(bucket, kind="stable").astype(np.int32 if n < 2**31 else np.int64)
        self.counts = counts.astype(np.int32)
        # the same memory, read element by element without numpy scalars (the small steps)
        self.starts_mv, self.order_mv = memoryview(self.starts), memoryview(self.order)

    def bucket_of(self, x, y) -> np.ndarray:
        """Bucket index (row-major, ``iy * nx + ix``) of positions."""
        ix = np.floor((np.asarray(x, dtype=np.float64) - self.x0) / self.side).astype(np.int64)
        iy = np.floor((np.asarray(y, dtype=np.float64) - self.y0) / self.side).astype(np.int64)
        np.clip(ix, 0, self.nx - 1, out=ix)
        np.clip(iy, 0, self.ny - 1, out=iy)
        return iy * self.nx + ix

    def bucket_of_one(self, x: float, y: float) -> int:
        """``bucket_of`` for one position, in plain floats (the same IEEE operations)."""
        ix = min(max(math.floor((float(x) - self.x0) / self.side), 0), self.nx - 1)
        iy = min(max(math.floor((float(y) - self.y0) / self.side), 0), self.ny - 1)
        return iy * self.nx + ix

    def distance_to_box(self, px: float, py: float) -> float:
        """Distance from a point to the rectangle the buckets cover (0 inside)."""
        x1, y1 = self.x0 + self.nx * self.side, self.y0 + self.ny * self.side
        dx = max(self.x0 - px, 0.0, px - x1)
        dy = max(self.y0 - py, 0.0, py - y1)
        return math.hypot(dx, dy)

    def annulus_buckets(self, px: float, py: float, r_in: float, r_out: float, live: np.ndarray) -> np.ndarray:
        """Buckets with remaining locations that may hold a point at distance in (r_in, r_out]."""
        s = self.side
        tol = 1e-9 * (abs(px) + abs(py) + r_out + s) + 1e-9  # bucket edges are computed, not exact
        ix0 = max(0, int(math.floor((px - r_out - self.x0) / s)))
        ix1 = min(self.nx - 1, int(math.floor((px + r_out - self.x0) / s)))
        iy0 = max(0, int(math.floor((py - r_out - self.y0) / s)))
        iy1 = min(self.ny - 1, int(math.floor((py + r_out - self.y0) / s)))
        if ix0 > ix1 or iy0 > iy1:
            return np.empty(0, dtype=np.int64)
        ix = np.arange(ix0, ix1 + 1)
        iy = np.arange(iy0, iy1 + 1)
        left, bottom = self.x0 + ix * s, self.y0 + iy * s
        dx_near = np.maximum(np.maximum(left - px, px - (left + s)), 0.0)
        dy_near = np.maximum(np.maximum(bottom - py, py - (bottom + s)), 0.0)
        dx_far = np.maximum(np.abs(left - px), np.abs(left + s - px))
        dy_far = np.maximum(np.abs(bottom - py), np.abs(bottom + s - py))
        near = dy_near[:, None] ** 2 + dx_near[None, :] ** 2
        far = dy_far[:, None] ** 2 + dx_far[None, :] ** 2
        index = iy[:, None] * self.nx + ix[None, :]
        r_out_t, r_in_t = r_out + tol, max(r_in - tol, 0.0)
        keep = near <= r_out_t * r_out_t
        if r_in > 0.0:
            keep &= far > r_in_t * r_in_t
        index = index[keep]
        return index[live[index] > 0]

    def small_annulus(self, px: float, py: float, r_in: float, r_out: float, live) -> list[int] | None:
        """``annulus_buckets`` in plain floats, or None when the box has over SMALL_BUCKETS buckets.

        The same IEEE operations in the same order as the numpy version, so the same buckets (in
        any order: the pool is sorted). ``live`` is a memoryview of the remaining counts.
        """
        s = self.side
        tol = 1e-9 * (abs(px) + abs(py) + r_out + s) + 1e-9
        ix0 = max(0, int(math.floor((px - r_out - self.x0) / s)))
        ix1 = min(self.nx - 1, int(math.floor((px + r_out - self.x0) / s)))
        iy0 = max(0, int(math.floor((py - r_out - self.y0) / s)))
        iy1 = min(self.ny - 1, int(math.floor((py + r_out - self.y0) / s)))
        if ix0 > ix1 or iy0 > iy1:
            return []
        if (ix1 - ix0 + 1) * (iy1 - iy0 + 1) > SMALL_BUCKETS:
            return None
        r_out_t, r_in_t = r_out + tol, max(r_in - tol, 0.0)
        out_sq, in_sq, ring = r_out_t * r_out_t, r_in_t * r_in_t, r_in > 0.0
        columns = []
        for ix in range(ix0, ix1 + 1):
            left = self.x0 + ix * s
            near = max(left - px, px - (left + s), 0.0)
            far = max(abs(left - px), abs(left + s - px))
            columns.append((ix, near * near, far * far))
        found = []
        for iy in range(iy0, iy1 + 1):
            bottom = self.y0 + iy * s
            near = max(bottom - py, py - (bottom + s), 0.0)
            far = max(abs(bottom - py), abs(bottom + s - py))
            near_y, far_y, row = near * near, far * far, iy * self.nx
            for ix, near_x, far_x in columns:
                if near_y + near_x <= out_sq and (not ring or far_y + far_x > in_sq) and live[row + ix] > 0:
                    found.append(row + ix)
        return found

    def ids_in(self, buckets: np.ndarray) -> np.ndarray:
        """Every location id held by ``buckets`` (concatenated, as int64)."""
        lo, hi = self.starts[buckets], self.starts[buckets + 1]
        lengths = hi - lo
        total = int(lengths.sum())
        if total == 0:
            return np.empty(0, dtype=np.int64)
        # position k of the output reads order[lo[b] + (k - offset of b)]
        shift = np.repeat(lo - (np.cumsum(lengths) - lengths), lengths)
        return self.order[shift + np.arange(total)].astype(np.int64)

    @property
    def nbytes(self) -> int:
        """Bytes of the index arrays."""
        return self.order.nbytes + self.starts.nbytes + self.counts.nbytes


class SpatialOrder:
    """The remaining locations in key order, found near the pose instead of sorted.

    Same interface as ``LazyOrder`` (``pop``, ``take_while``, ``prepare``,
    ``len``) plus ``reset`` (everything remaining again) and ``repose`` (a new
    pose, the same remaining set). ``sorter`` must be metric: ``rank(ids,
    pose)`` is the float32 bit pattern of a length >= the Euclidean distance;
    ``slack`` (metres) is how far below it the sorter's rounding may go.
    ``small=False`` runs every step with numpy (the reference for the small steps).
    """

    def __init__(self, grid: BucketGrid, x, y, sorter, slack: float = 0.0, *, small: bool = True):
        self.grid, self.x, self.y, self.sorter = grid, x, y, sorter
        self.slack = float(slack) + 1e-6
        n = len(x)
        # alive and live are only ever changed in place: the memoryviews below read the same memory
        self.alive = np.zeros(n, dtype=bool)
        self.live = np.zeros_like(grid.counts)
        self._alive_mv, self._live_mv = memoryview(self.alive), memoryview(self.live)
        self._x_mv, self._y_mv = _float_view(x), _float_view(y)
        self._small = small and self._x_mv is not None and self._y_mv is not None
        self._memo = {} if self._small and getattr(sorter, "shift_invariant", False) else None
        self.count = 0
        self.total_evaluated = 0  # keys computed over the order's life (a measure of its work)
        self.pose = None
        self._fallback: LazyOrder | None = None
        self._clear_pool()

    # ---- state ------------------------------------------------------------

    def reset(self, pose) -> None:
        """Every location remaining, ordered from ``pose``."""
        self.alive[:] = True
        self.live[:] = self.grid.counts
        self.count = len(self.alive)
        self.repose(pose)

    def repose(self, pose) -> None:
        """A new pose: forget the evaluated keys (the remaining set stays)."""
        if pose is None:
            raise ValueError("a spatial order needs the pose (x, y, heading) to order from")
        self.pose = (float(pose[0]), float(pose[1]), float(pose[2]))
        self._fallback = None
        self._clear_pool()

    def _clear_pool(self) -> None:
        # evaluated keys, sorted: a list of ints after small steps, a uint64 array after numpy ones;
        # pool[head:] not handed out
        self.pool: list[int] | np.ndarray = []
        self.head = 0
        self.radius = 0.0  # every remaining location closer than this is in the pool
        self.evaluated = 0

    def __len__(self) -> int:
        """How many locations remain."""
        return self.count

    @property
    def keys(self) -> np.ndarray:
        """The evaluated keys held (for memory accounting)."""
        return np.asarray(self.pool, dtype=np.uint64) if self._fallback is None else self._fallback.keys

    # ---- the search -------------------------------------------------------

    def _lengths(self, keys: np.ndarray) -> np.ndarray:
        return (keys >> np.uint64(32)).astype(np.uint32).view(np.float32)

    def _proven(self, length: float) -> bool:
        """No unevaluated remaining location can have a key below one of this length.

        Those are at least ``radius`` away, so at least that long; the sorter's
        float64 lengths are within ``slack`` of a real path and float32 rounds
        monotonically, so a relative 1e-6 below the radius is safely below.
        """
        return length < self.radius * (1.0 - REL_SLACK) - self.slack

    def _radius_proving(self, length: float) -> float:
        return (length + self.slack) / (1.0 - 2.0 * REL_SLACK) + 1e-9

    def _grow(self, radius: float) -> None:
        """Evaluate the remaining locations at distance in (self.radius, radius]."""
        px, py, _ = self.pose
        if self.radius == 0.0:
            radius = max(radius, self.grid.distance_to_box(px, py) + self.grid.side)
        small = self.grid.small_annulus(px, py, self.radius, radius, self._live_mv) if self._small else None
        if small is None:
            buckets = self.grid.annulus_buckets(px, py, self.radius, radius, self.live)
            held = int(self.live[buckets].sum())
        else:
            live = self._live_mv
            held = sum([live[b] for b in small])
        if self.evaluated + held > self._budget():
            self._materialise()  # this step alone would cost about what a full sort costs
            return
        if small is not None and held <= SMALL_IDS:
            keys = self._keys_small(small, radius)
        else:
            keys = self._keys_numpy(np.asarray(small, dtype=np.int64) if small is not None else buckets, radius)
        self.radius = radius
        if len(keys) == 0:
            return
        self.evaluated += len(keys)
        self.total_evaluated += len(keys)
        rest = self.pool[self.head:]
        if isinstance(keys, list) and isinstance(rest, list):
            rest.extend(keys)
            rest.sort()
            self.pool = rest
        else:
            self.pool = np.sort(np.concatenate([np.asarray(rest, dtype=np.uint64), np.asarray(keys, dtype=np.uint64)]))
        self.head = 0

    def _keys_numpy(self, buckets: np.ndarray, radius: float) -> np.ndarray:
        """Keys of the remaining locations of ``buckets`` at distance in (self.radius, radius]."""
        px, py, _ = self.pose
        ids = self.grid.ids_in(buckets)
        ids = ids[self.alive[ids]]
        dx = self.x[ids].astype(np.float64) - px
        dy = self.y[ids].astype(np.float64) - py
        d = np.sqrt(dx * dx + dy * dy)
        ids = ids[(d > self.radius) & (d <= radius)] if self.radius > 0.0 else ids[d <= radius]
        if len(ids) == 0:
            return np.empty(0, dtype=np.uint64)
        ids.sort()  # the sorter takes ascending ids
        return pack_keys(self.sorter.rank(ids, self.pose), ids)

    def _keys_small(self, buckets: list[int], radius: float) -> list[int]:
        """``_keys_numpy`` on memoryviews (the same float64 operations, so the same candidates),
        the ranks from the memo where it holds the offset, from the sorter for the rest."""
        px, py, heading = self.pose
        starts, order = self.grid.starts_mv, self.grid.order_mv
        alive, xs, ys = self._alive_mv, self._x_mv, self._y_mv
        r_in, sqrt, memo = self.radius, math.sqrt, self._memo
        keys: list[int] = []
        misses: list[tuple[int, tuple]] = []
        for b in buckets:
            for j in range(starts[b], starts[b + 1]):
                i = order[j]
                if not alive[i]:
                    continue
                dx, dy = xs[i] - px, ys[i] - py
                d = sqrt(dx * dx + dy * dy)
                if not (d <= radius and (d > r_in or r_in <= 0.0)):  # a nan is out, as in numpy
                    continue
                if memo is None:
                    misses.append((i, None))
                    continue
                # 0.0 and -0.0 are equal keys but not the same input (atan2 tells them apart)
                offset = (dx, dy, heading) if dx and dy else (dx, dy, heading, math.copysign(1.0, dx),
                                                              math.copysign(1.0, dy))
                rank = memo.get(offset)
                if rank is None:
                    misses.append((i, offset))
                else:
                    keys.append(rank << 32 | i)
        if misses:
            misses.sort()  # the sorter takes ascending ids
            ids = np.array([i for i, _ in misses], dtype=np.int64)
            ranks = self.sorter.rank(ids, self.pose).tolist()
            if memo is not None and len(memo) + len(misses) > MEMO_SIZE:
                memo.clear()
            for (i, offset), rank in zip(misses, ranks):
                keys.append(rank << 32 | i)
                if memo is not None:
                    memo[offset] = rank
        return keys

    def _everything_in(self) -> bool:
        g = self.grid
        px, py, _ = self.pose
        corners_x = (g.x0 - px, g.x0 + g.nx * g.side - px)
        corners_y = (g.y0 - py, g.y0 + g.ny * g.side - py)
        far = math.sqrt(max(a * a for a in corners_x) + max(b * b for b in corners_y))
        return self.radius > far * (1.0 + REL_SLACK) + self.slack

    def _step(self, length: float | None = None) -> None:
        """Grow the disk: far enough to prove a key of ``length``, or twice as far without one.

        A search that keeps going at one pose (many removals there) grows by at
        least a quarter each time, so it evaluates geometrically more per step.
        """
        radius = 2.0 * self.radius
        if length is not None:
            radius = self._radius_proving(length)
            if self.evaluated > 64:
                radius = max(radius, 1.25 * self.radius)
            if radius <= self.radius:
                radius = 2.0 * self.radius
        self._grow(max(radius, self.grid.side))

    def _budget(self) -> float:
        """Keys one pose may compute before a full sort is the cheaper way on."""
        return max(4096.0, MATERIALISE_FRACTION * self.count)

    def _materialise(self) -> None:
        """Every remaining key into a LazyOrder (the cost of one full sort), handed on from here."""
        ids = np.flatnonzero(self.alive)
        self.total_evaluated += len(ids)
        self._fallback = LazyOrder(pack_keys(self.sorter.rank(ids, self.pose), ids), 4096)

    def _settle(self) -> bool:
        """Make pool[head] the global minimum; False if nothing remains."""
        while self._fallback is None:
            if self.head < len(self.pool):
                best = key_length(int(self.pool[self.head]))
                if self._proven(best) or self._everything_in():
                    return True
                self._step(best)
            elif self.count == 0 or self._everything_in():
                return False
            else:
                self._step()
        return len(self._fallback) > 0

    def _remove(self, ids: np.ndarray) -> None:
        self.alive[ids] = False
        self.count -= len(ids)
        buckets = self.grid.bucket_of(self.x[ids], self.y[ids])
        np.subtract.at(self.live, buckets, 1)

    def prepare(self) -> None:
        """Find the next location now (during the flight) so that pop() is instant."""
        if self.pose is not None and self.count:
            self._settle()

    def pop(self) -> int | None:
        """Next location id in key order (removing it), or None when none remains."""
        if self.count == 0 or not self._settle():
            return None
        if self._fallback is not None:
            i = self._fallback.pop()
        else:
            i = int(self.pool[self.head]) & 0xFFFFFFFF
            self.head += 1
        # _remove for one id, without numpy calls on 1-element arrays
        self.count -= 1
        if self._small:
            self._alive_mv[i] = False
            self._live_mv[self.grid.bucket_of_one(self._x_mv[i], self._y_mv[i])] -= 1
        else:
            self.alive[i] = False
            self.live[self.grid.bucket_of_one(self.x[i], self.y[i])] -= 1
        return i

    def take_while(self, mask: np.ndarray):
        """Remove the maximal run of upcoming locations with ``mask[id]`` true: ``(ids, last)``."""
        while self._fallback is None:
            rest = np.asarray(self.pool[self.head:], dtype=np.uint64)
            ids = (rest & ID_MASK).view(np.int64)
            ok = mask[ids]
            stop = len(ids) if ok.all() else int(np.argmin(ok))
            if stop < len(ids):  # the first false in the pool: is anything outside smaller?
                length = float(self._lengths(rest[stop:stop + 1])[0])
                if self._proven(length) or self._everything_in():
                    return self._take_pool(stop)
                self._step(length)
            elif self._everything_in() or len(ids) == self.count:
                return self._take_pool(stop)
            else:
                self._step()
        ids, last = self._fallback.take_while(mask)
        if len(ids):
            self._remove(ids)
        return ids, last

    def _take_pool(self, stop: int):
        taken = np.asarray(self.pool[self.head:self.head + stop], dtype=np.uint64)
        self.head += stop
        if stop == 0:
            return np.empty(0, dtype=np.int64), -1
        ids = (taken & ID_MASK).view(np.int64).copy()
        self._remove(ids)
        return ids, int(ids[-1])

    def put_back(self, ids) -> None:
        """Popped locations remain again (a caller looked ahead: ``Iterator.best_first``); the order
        is searched afresh from the same pose, so it stays exact."""
        ids = np.asarray(ids, dtype=np.int64)
        ids = ids[~self.alive[ids]]
        if len(ids) == 0:
            return
        self.alive[ids] = True
        self.count += len(ids)
        np.add.at(self.live, self.grid.bucket_of(self.x[ids], self.y[ids]), 1)
        self.repose(self.pose)

    def set_remaining(self, ids: np.ndarray, pose) -> None:
        """Exactly ``ids`` remain (a restored run), ordered from ``pose``."""
        self.alive[:] = False
        self.alive[ids] = True
        self.count = len(ids)
        buckets = self.grid.bucket_of(self.x[ids], self.y[ids])
        self.live[:] = np.bincount(buckets, minlength=len(self.live))
        self.repose(pose)
