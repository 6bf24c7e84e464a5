"""Sorters: the order in which the Iterator offers the remaining locations.

Paper section IV ("Location Sorting") and V-D: the Sorter re-orders the
remaining locations while the UAV flies from ``go.next`` to ``arrived``, on the
pose it will have on arrival. Five criteria:

    distance   Dubins path length from the arrival pose (``runtime.dubins``)
    euclidean  straight-line distance
    random     a fresh seeded random order at every sort
    last       locations the static sensors answer "yes" for are offered last
               (the paper's adversarial case), the others first
    given      an explicit order

Every sorter maps the ids to sort to a 31-bit unsigned *rank* (uint32 with the
top bit clear); the offer order is ascending rank, ties broken by location id.
A non-negative float32 has the same order as its bit pattern, so a length is a
rank without any conversion. Packing ``rank << 32 | id`` into one uint64 makes
every key unique, so sorting the keys gives the (rank, id) order directly and a
partial order (partition + sort of a chunk) can never disagree with the full
sort: that is what makes ``LazyOrder`` exact.

    keys:  [ rank (31 bits) | id (32 bits) ]   one uint64 per remaining location
            ^ the ``last`` sorter uses bit 63 for its "yes" group

``LazyOrder`` sorts only as far as the plan consumes: argpartition-like
``np.partition`` of the keys in chunks that double in size, then a sort of each
chunk; a plan that goes to a nearby location after a few offers costs one
length pass and one partition instead of a full n log n sort.

The two metric sorters (``distance``, ``euclidean``: ``metric = True``, the rank
is a path length from the pose, at least the straight-line distance) are not
ranked in full by the Iterator at all: ``runtime.spatial`` finds their next
location from a grid of buckets, with the same keys and so the same offers.
Sorters whose order ignores the pose (``pose_free``: ``given``, ``id``, ``last``
without a base) are not re-ranked by a resort.
"""

from __future__ import annotations

import numpy as np

from runtime.dubins import dubins_lengths

ID_MASK = np.uint64(0xFFFFFFFF)
MAX_RANK = (1 << 31) - 1
MAX_LOCATIONS = 1 << 32


# ----------------------------------------------------------------- key helpers


def pack_keys(rank: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """uint64 keys ``rank << 32 | id``: sorting them sorts by (rank, id)."""
    keys = rank.astype(np.uint64)
    keys <<= np.uint64(32)
    ids = np.asarray(ids)
    keys |= ids.view(np.uint64) if ids.dtype == np.int64 else ids.astype(np.uint64)  # ids >= 0
    return keys


def key_ids(keys: np.ndarray) -> np.ndarray:
    """Location ids held in the low 32 bits of packed keys (as int64)."""
    return (keys & ID_MASK).view(np.int64)  # < 2**32, so the same bits: no copy


def full_order(keys: np.ndarray) -> np.ndarray:
    """Location ids in offer order (a full sort of the keys)."""
    return key_ids(np.sort(keys))


def length_rank(lengths: np.ndarray) -> np.ndarray:
    """Ranks of non-negative float32 lengths: their bit patterns (order preserving)."""
    lengths = np.asarray(lengths, dtype=np.float32)
    return lengths.view(np.uint32)


# -------------------------------------------------------------------- sorters


def _need_pose(pose, name):
    if pose is None:
        raise ValueError(f"the {name} sorter needs the pose (x, y, heading) to sort from")


class DistanceSorter:
    """Offer the location with the shortest Dubins path from the arrival pose first.

    ``x``, ``y``: location positions (float32 arrays, metres, ENU). ``rho``: minimum
    turn radius. ``arrival_heading``: radians CCW from east, a float, an array per
    location or None (free). ``bidirectional``: also accept ``heading + pi``.
    ``words``: ``"csc"`` or ``"all"`` (see ``runtime.dubins.dubins_lengths``).
    """

    #: The rank is the float32 length of a path from the pose: ``runtime.spatial`` applies.
    metric = True

    def __init__(self, x, y, rho, arrival_heading=0.0, *, bidirectional=False, words="csc"):
        self.x, self.y, self.rho = x, y, float(rho)
        self.arrival_heading = arrival_heading
        self.bidirectional, self.words = bidirectional, words
        # how far below a real path's length the kernel may come: tangent circles within
        # EPS (runtime.dubins) count as touching, which moves the end by ~sqrt(EPS) * 2 rho
        self.slack = 1e-4 * self.rho

    @property
    def shift_invariant(self) -> bool:
        """True when a rank depends only on the float64 offset ``(x[id] - pose x, y[id] - pose y)``
        and the pose's heading (the kernel's whole input): one arrival heading for all, or none.
        ``runtime.spatial`` then remembers ranks by offset."""
        return self.arrival_heading is None or np.ndim(self.arrival_heading) == 0

    def lengths(self, ids: np.ndarray, pose) -> np.ndarray:
        """float32 Dubins lengths from ``pose`` to the locations ``ids``."""
        _need_pose(pose, "distance")
        heading = self.arrival_heading
        x, y = self.x, self.y
        if len(ids) != len(x):  # a subset (ids ascending and unique): gather it
            x, y = x[ids], y[ids]
            if heading is not None and np.ndim(heading) > 0:
                heading = np.asarray(heading)[ids]
        return dubins_lengths(
            pose, x, y, self.rho, heading,
            words=self.words, bidirectional=self.bidirectional,
        )

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        return length_rank(self.lengths(ids, pose))


class EuclideanSorter:
    """Offer the location closest (straight line) to the arrival position first."""

    metric = True
    slack = 0.0
    #: The rank is a function of the float64 offset from the pose (see DistanceSorter).
    shift_invariant = True

    def __init__(self, x, y):
        self.x, self.y = x, y

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        _need_pose(pose, "euclidean")
        dx = self.x[ids].astype(np.float64) - float(pose[0])
        dy = self.y[ids].astype(np.float64) - float(pose[1])
        return length_rank(np.sqrt(dx * dx + dy * dy))


class RandomSorter:
    """A fresh random order at every sort, reproducible from ``seed``."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        return self.rng.integers(0, MAX_RANK + 1, size=len(ids), dtype=np.uint32)


class GivenSorter:
    """Offer the locations in an explicit order; ids not listed come after, by id."""

    #: The order does not depend on the pose: a resort keeps it.
    pose_free = True

    def __init__(self, order, n_locations: int):
        order = np.asarray(order, dtype=np.int64)
        if len(np.unique(order)) != len(order):
            raise ValueError("given order repeats a location")
        self.ranks = np.full(n_locations, len(order), dtype=np.uint32)
        self.ranks[order] = np.arange(len(order), dtype=np.uint32)

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        return self.ranks[ids]


class LastSorter:
    """Offer the locations with ``yes_mask`` true last (paper V-D, the adversarial case).

    Within each group the order is ``base``'s (another sorter) or, without one,
    by id.
    """

    def __init__(self, yes_mask, base=None):
        self.yes_mask = np.asarray(yes_mask, dtype=bool)
        self.base = base
        self.pose_free = base is None or getattr(base, "pose_free", False)

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        if self.base is None:
            rank = np.zeros(len(ids), dtype=np.uint32)
        else:
            rank = np.array(self.base.rank(ids, pose), dtype=np.uint32)
        rank |= self.yes_mask[ids].astype(np.uint32) << np.uint32(31)
        return rank


class IdSorter:
    """Offer the locations by id (the order of the grid: row-major cells)."""

    pose_free = True

    def rank(self, ids: np.ndarray, pose) -> np.ndarray:
        return np.zeros(len(ids), dtype=np.uint32)


def make_sorter(name: str, **kwargs):
    """Build a sorter by name: distance, euclidean, random, last, given, id."""
    classes = {
        "distance": DistanceSorter, "euclidean": EuclideanSorter, "random": RandomSorter,
        "last": LastSorter, "given": GivenSorter, "id": IdSorter,
    }
    if name not in classes:
        raise ValueError(f"unknown sorter {name!r}; choose from {sorted(classes)}")
    return classes[name](**kwargs)


# ----------------------------------------------------------------- lazy order


class LazyOrder:
    """Remaining locations in key order, sorted only as far as they are consumed.

    ``keys[:sorted_end]`` is sorted and no key after it is smaller; ``pos`` is
    how many of those have been handed out. ``chunk=None`` sorts everything at
    once (the "full" order).
    """

    def __init__(self, keys: np.ndarray, chunk: int | None = 4096):
        self.keys = keys
        self.pos = 0
        self.sorted_end = 0
        self.chunk = chunk

    def __len__(self) -> int:
        """How many locations have not been handed out yet."""
        return len(self.keys) - self.pos

    def _extend(self) -> None:
        """Sort the next chunk of keys into place (doubling the chunk each time)."""
        rest = self.keys[self.sorted_end:]
        k = len(rest) if self.chunk is None else min(len(rest), self.chunk)
        if k < len(rest):
            rest.partition(k - 1)  # in place on the view: k smallest first
        rest[:k].sort()
        self.sorted_end += k
        if self.chunk is not None:
            self.chunk *= 2  # a plan that keeps consuming soon needs everything

    def prepare(self) -> None:
        """Sort the first chunk now (during the flight) so that pop() is instant."""
        if self.pos == self.sorted_end < len(self.keys):
            self._extend()

    def pop(self) -> int | None:
        """Next location id in order (removing it), or None when exhausted."""
        if self.pos == len(self.keys):
            return None
        if self.pos == self.sorted_end:
            self._extend()
        key = self.keys[self.pos]
        self.pos += 1
        return int(key & ID_MASK)

    def take_while(self, mask: np.ndarray):
        """Remove the maximal run of upcoming locations with ``mask[id]`` true.

        Returns ``(ids, last)``: the removed ids (not in offer order) and the id
        of the last one removed in offer order (-1 if none). The sorted part is
        scanned in growing slices (a short run stays cheap); if the run reaches
        the unsorted part, no sorting is needed: the run ends just before the
        smallest key whose mask is false, so it is every key below that one.
        """
        removed = []
        last = -1
        step = 1024
        while self.pos < self.sorted_end:  # 1. the sorted prefix
            ids = key_ids(self.keys[self.pos:min(self.sorted_end, self.pos + step)])
            ok = mask[ids]
            stop = int(np.argmin(ok)) if not ok.all() else len(ids)
            if stop:
                removed.append(ids[:stop])
                last = int(ids[stop - 1])
            self.pos += stop
            if stop < len(ids):
                return _concat(removed), last
            step *= 4
        rest = self.keys[self.sorted_end:]  # 2. the unsorted rest, by threshold
        if len(rest) == 0:
            return _concat(removed), last
        ids = key_ids(rest)
        ok = mask[ids]
        if ok.all():  # the run exhausts the iterator
            removed.append(ids)
            last = int(rest.max() & ID_MASK)
            self.keys = rest[:0]
        else:
            below = rest < rest[~ok].min()
            if below.any():
                removed.append(ids[below])
                last = int(rest[below].max() & ID_MASK)
            self.keys = rest[~below]  # unsorted again; the consumed prefix is dropped
        self.pos = self.sorted_end = 0
        return _concat(removed), last


def _concat(parts):
    return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)
