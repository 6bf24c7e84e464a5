"""The Iterator of iterator-based task plans (paper section III-B.1).

An iterator is a triple <D, n, R>: D (Done) the locations the plan has
processed, n the next location to process, R (Remaining) the rest. It starts
with n = one element of L, R = L \\ {n}, D = {} and offers:

    has_next()     true iff n is not null                        (has.next?)
    remove_next()  D += {n}; n = a location of R (removed from R),
                   or null if R is empty                         (remove.next)
    reset()        back to the initial state: D = {}, all locations offered again

        D (done mask)         n            R (lazy order of keys)
     [x x . x . . x ...]    next      [k k k | k k k k k k k k ...]
                                       sorted   partitioned/unsorted

Which location of R becomes n is the Sorter's choice (``runtime.sorters``);
``resort(pose)`` recomputes the order of R for the pose the UAV will have on
``arrived`` (the runtime calls it while the UAV flies to n, so n itself stays).

Locations are ids 0..N-1 (``row * cols + col``); their positions live in the
sorter's numpy arrays. No Python object per location: D is a bool mask (1 byte
per location) and R a uint64 key array (8 bytes per remaining location), so 10^7
locations fit in ~90 MB plus the positions.

With a *metric* sorter (``distance``, ``euclidean``: the rank is a length of a
path from the pose) R is a ``runtime.spatial.SpatialOrder`` instead: buckets
around the pose, searched outwards until the bounds d <= length <= d + C rho
prove the best, so a resort costs what the neighbourhood costs, not |R|, and
the offers are exactly those of a full sort. A sorter whose order does not
depend on the pose (``last``, ``given``, ``id``) is not re-ranked at all by a
resort: the remaining keys are already in that order.

``skip_run(mask)`` is the vectorised "skip fast" of the runtime: it removes the
maximal run of upcoming locations (n first, then R in offer order) for which a
boolean mask is true, exactly as calling remove_next() while has_next() and
mask[n], but with numpy passes instead of one Python call per location. With a
lazy order it does not even sort the part of R it skips (see
``LazyOrder.take_while``).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sorters import MAX_LOCATIONS, IdSorter, LazyOrder, pack_keys
from runtime.spatial import BucketGrid, SpatialOrder


class Iterator:
    """<Done, next, Remaining> over locations 0..n_locations-1.

    ``sorter``: object with ``rank(ids, pose) -> uint32`` (default: by id).
    ``pose``: (x, y, heading) used for the initial order. ``lazy``: sort R only
    as far as it is consumed (same order as a full sort); ``chunk``: first lazy
    chunk size. ``spatial``: order R with a bucket grid (``runtime.spatial``);
    None (the default) does so for a metric sorter with a pose when ``lazy``.
    ``lazy=False`` is the reference: every key, fully sorted, at every sort.
    """

    def __init__(self, n_locations: int, sorter=None, pose=None, *, lazy: bool = True, chunk: int = 4096,
                 spatial: bool | None = None):
        if not 0 < n_locations <= MAX_LOCATIONS:
            raise ValueError(f"need 1..{MAX_LOCATIONS} locations")
        self.n_locations = int(n_locations)
        self.sorter = sorter if sorter is not None else IdSorter()
        self.pose = pose
        self.chunk = chunk if lazy else None
        self.done = np.zeros(self.n_locations, dtype=bool)
        self._next: int | None = None
        self._order = LazyOrder(np.empty(0, dtype=np.uint64))
        if spatial is None:
            spatial = lazy and pose is not None and getattr(self.sorter, "metric", False)
        self._spatial = None
        if spatial:
            s = self.sorter
            self._spatial = SpatialOrder(BucketGrid(s.x, s.y), s.x, s.y, s, getattr(s, "slack", 0.0))
        self.reset(pose)

    # ------------------------------------------------------------ the paper's ops

    @property
    def next(self) -> int | None:
        """The location n the plan is processing, or None (null)."""
        return self._next

    def has_next(self) -> bool:
        """has.next?: true iff n is not null."""
        return self._next is not None

    def remove_next(self) -> None:
        """remove.next: add n to Done; n = next location of R in offer order, or None."""
        if self._next is None:
            raise RuntimeError("remove_next with no next location")
        self.done[self._next] = True
        self._next = self._order.pop()

    def reset(self, pose=None) -> None:
        """reset: D = {}, every location remaining; n = first in the sorter's order."""
        if pose is not None:
            self.pose = pose
        self.done[:] = False
        self._next = None
        if self._spatial is not None:
            self._order = self._spatial
            self._spatial.reset(self.pose)
            self._next = self._order.pop()
            return
        self._order = LazyOrder(np.empty(0, dtype=np.uint64))  # free the old keys first
        ids = np.arange(self.n_locations, dtype=np.int64)
        self._order = LazyOrder(pack_keys(self.sorter.rank(ids, self.pose), ids), self.chunk)
        self._next = self._order.pop()

    # ----------------------------------------------------------- hybrid layer ops

    def resort(self, pose) -> None:
        """Re-order R for ``pose`` (the pose on arrival at n); n is kept.

        Computes every key and sorts the first chunk (lazy) or everything (full),
        so the following remove_next() costs no sorting; a spatial order finds
        the best remaining location instead, and a pose-free sorter keeps R.
        """
        self.pose = pose
        if self._spatial is not None:
            self._spatial.repose(pose)
            self._spatial.prepare()
            return
        if getattr(self.sorter, "pose_free", False) and self.chunk is not None:
            self._order.prepare()  # R is already in this sorter's order, whatever the pose
            return
        ids = self.remaining_ids()
        self._order = LazyOrder(np.empty(0, dtype=np.uint64))
        self._order = LazyOrder(pack_keys(self.sorter.rank(ids, pose), ids), self.chunk)
        self._order.prepare()  # all sorting happens here, while the UAV flies

    def restore(self, done: np.ndarray, nxt: int | None, pose) -> None:
        """Put back a saved state (a resumed flight): Done, next, and R = the rest sorted for ``pose``."""
        self.done[:] = done
        self._next = None if nxt is None else int(nxt)
        if self._next is not None:
            self.done[self._next] = False
        if self._spatial is not None:
            self._spatial.set_remaining(self.remaining_ids(), pose)
            self._order = self._spatial
        elif getattr(self.sorter, "pose_free", False):
            self._order = LazyOrder(np.empty(0, dtype=np.uint64))  # rebuilt below, whatever the sorter
            ids = self.remaining_ids()
            self._order = LazyOrder(pack_keys(self.sorter.rank(ids, pose), ids), self.chunk)
        self.resort(pose)

    def skip_run(self, mask: np.ndarray) -> tuple[int, int, int]:
        """Remove the upcoming locations while ``mask[location]`` is true.

        Same Done set and next as ``while has_next() and mask[next]:
        remove_next()``. Returns ``(count, first, last)``: how many were removed
        and the first/last removed in offer order (-1, -1 when none).
        """
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n_locations,):
            raise ValueError("mask must have one entry per location")
        if self._next is None or not mask[self._next]:
            return 0, -1, -1
        first = self._next
        self.done[first] = True
        ids, last = self._order.take_while(mask)
        self.done[ids] = True
        self._next = self._order.pop()
        return 1 + len(ids), first, (first if last < 0 else last)

    def best_first(self, cost, bound, limit: int = 64) -> list[int]:
        """Make the upcoming location of least ``cost`` next, exactly while fewer than ``limit`` are looked at.

        ``bound(id)`` must be a lower bound of ``cost(id)`` that grows along the offer order (the
        sorter's key: a Dubins length without obstacles, below any flown path's): candidates are
        taken in offer order until the next one's bound reaches the least cost found (A*-style
        best-first search with an admissible bound). A cost of inf is a location no path reaches:
        it is removed (added to Done) and returned. Needs a spatial order (the others keep theirs).
        """
        if self._next is None or self._spatial is None:
            return []
        unreachable: list[int] = []
        held: list[int] = []
        best_id, best = None, math.inf
        cand = self._next
        looked = 0
        while cand is not None:
            if best_id is not None and (bound(cand) >= best or looked >= limit):
                held.append(cand)
                break
            looked += 1
            c = cost(cand)
            if math.isinf(c):
                unreachable.append(cand)
                self.done[cand] = True
            elif c < best:
                if best_id is not None:
                    held.append(best_id)
                best_id, best = cand, c
            else:
                held.append(cand)
            cand = self._order.pop()
        if held:
            self._spatial.put_back(held)
        self._next = best_id if best_id is not None else self._order.pop()
        return unreachable

    # ------------------------------------------------------------------ inspection

    def remaining_ids(self) -> np.ndarray:
        """Ids in R (neither done nor next), ascending."""
        todo = ~self.done
        if self._next is not None:
            todo[self._next] = False
        return np.flatnonzero(todo)

    @property
    def lengths_evaluated(self) -> int:
        """Keys the spatial order computed since it was built (all of them for the other orders: None)."""
        return None if self._spatial is None else self._spatial.total_evaluated

    @property
    def done_count(self) -> int:
        return int(np.count_nonzero(self.done))

    @property
    def remaining_count(self) -> int:
        """|R|."""
        return len(self._order)

    @property
    def nbytes(self) -> int:
        """Bytes held by the iterator's arrays (done mask + order keys + spatial index)."""
        extra = 0
        if self._spatial is not None:
            sp = self._spatial
            extra = sp.grid.nbytes + sp.alive.nbytes + sp.live.nbytes
        return self.done.nbytes + self._order.keys.nbytes + extra
