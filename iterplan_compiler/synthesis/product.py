"""Breadth-first product of a plant with its goal-fluent valuations, on numpy arrays.

References (docs/mtsa-semantics.md §4.2, ``ControllerUtils.embedFluents``): a game
state is (plant state, valuation bitmask); an action clears the bits of the fluents
it terminates and sets those it initiates.  The exploration is breadth-first
frontier by frontier: a whole BFS level is expanded with array operations, and the
new states are numbered in order of first discovery (parent id, then the parent's
edges sorted by label and target), which is exactly the numbering of the one-state-
at-a-time BFS (``explore_sequential``, kept as the reference and for keys that do
not fit 64 bits).  Known states are found through a dense table indexed by the
packed key ``plant << width | valuation`` when that table is small, else through a
sorted key array (binary search).
"""

from __future__ import annotations

import numpy as np

from ..budget import exceeded as budget_exceeded
from ..budget import limit as state_budget
from ..lts import ERROR

DENSE_LIMIT = 1 << 25  # key-table entries (int64) up to which the dense table is used
_KEY_BITS = 62
_INT32 = 1 << 31


class Numbering:
    """Ids of packed integer keys, in order of first appearance (dense table or sorted keys)."""

    def __init__(self, space: int, dense_limit: int | None = None):
        limit = DENSE_LIMIT if dense_limit is None else dense_limit
        self.dense = space <= limit
        self.count = 0
        if self.dense:
            self.table = np.full(space, -1, dtype=np.int64)
        else:
            self.keys = np.zeros(0, dtype=np.int64)  # sorted
            self.ids = np.zeros(0, dtype=np.int64)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Id of every key, -1 for keys not numbered yet."""
        if self.dense:
            return self.table[keys]
        if self.keys.size == 0:
            return np.full(keys.size, -1, dtype=np.int64)
        pos = np.searchsorted(self.keys, keys)
        pos_c = np.minimum(pos, self.keys.size - 1)
        found = self.keys[pos_c] == keys
        return np.where(found, self.ids[pos_c], -1)

    def number(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids of ``keys``; unknown keys get new ids in order of first occurrence.

        Returns (ids, positions in ``keys`` of the first occurrences of the new keys)."""
        ids = self.lookup(keys)
        unknown = np.flatnonzero(ids < 0)
        if unknown.size == 0:
            return ids, unknown
        if self.dense:
            # first occurrences without sorting: the table holds -2 - (first position) meanwhile
            ku = keys[unknown]
            self.table[ku] = np.iinfo(np.int64).min
            np.maximum.at(self.table, ku, -2 - unknown)
            first_pos = unknown[self.table[ku] == -2 - unknown]
            self.table[keys[first_pos]] = np.arange(self.count, self.count + first_pos.size)
            self.count += first_pos.size
            ids[unknown] = self.table[ku]
            return ids, first_pos
        _, first = np.unique(keys[unknown], return_index=True)
        first_pos = unknown[np.sort(first)]
        new_keys = keys[first_pos]
        new_ids = np.arange(self.count, self.count + first_pos.size, dtype=np.int64)
        self.count += first_pos.size
        order = np.argsort(new_keys)
        at = np.searchsorted(self.keys, new_keys[order])
        self.keys = np.insert(self.keys, at, new_keys[order])
        self.ids = np.insert(self.ids, at, new_ids[order])
        ids[unknown] = self.lookup(keys[unknown])
        return ids, first_pos


def plant_csr(plant, labels: list[str], free: list[str]):
    """The plant's edges (free actions as self-loops) as CSR arrays sorted by (label, target).

    Returns (ptr, label code, target); ERROR keeps the code -1 as target."""
    code = {a: i for i, a in enumerate(labels)}
    free_codes = [code[a] for a in free]
    n_edges = sum(len(ts) for outs in plant.trans for ts in outs.values())
    # generators into fromiter: no Python list of a million ints in between
    src_a = np.fromiter((p for p, outs in enumerate(plant.trans) for ts in outs.values() for _ in ts),
                        dtype=np.int64, count=n_edges)
    lab_a = np.fromiter((code[a] for outs in plant.trans for a, ts in outs.items() for _ in ts),
                        dtype=np.int64, count=n_edges)
    dst_a = np.fromiter((t for outs in plant.trans for ts in outs.values() for t in ts),
                        dtype=np.int64, count=n_edges)
    n_free = len(free_codes)
    n_p = plant.n_states
    src_a = np.concatenate((src_a, np.repeat(np.arange(n_p), n_free)))
    lab_a = np.concatenate((lab_a, np.tile(np.array(free_codes, dtype=np.int64), n_p)))
    dst_a = np.concatenate((dst_a, np.repeat(np.arange(n_p), n_free)))
    order = np.lexsort((dst_a, lab_a, src_a))
    ptr = np.zeros(n_p + 1, dtype=np.int64)
    np.cumsum(np.bincount(src_a, minlength=n_p), out=ptr[1:])
    return ptr, lab_a[order], dst_a[order]


def gather(ptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row position of every entry, entry index) of CSR ``rows``, in row order."""
    lo = ptr[rows]
    lengths = ptr[rows + 1] - lo
    total = int(lengths.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    which = np.repeat(np.arange(rows.size), lengths)
    starts = np.cumsum(lengths) - lengths
    return which, lo[which] + (np.arange(total) - starts[which])


def explore(n_plant: int, initial: int, init_val: int, width: int, csr, keep: np.ndarray,
            setm: np.ndarray, dense_limit: int | None = None):
    """Vectorised BFS of the product; same numbering as ``explore_sequential``.

    Returns (plant_state, valuation, edge ptr, edge label, edge target, error id)."""
    ptr, plab, pdst = csr
    error_key = n_plant << width  # one key after every real one: the single ERROR state
    ids = Numbering(error_key + 1, dense_limit)
    ids.number(np.array([(initial << width) | init_val], dtype=np.int64))
    pstate = [np.array([initial], dtype=np.int64)]
    val = [np.array([init_val], dtype=np.int64)]
    e_ptr: list[np.ndarray] = []
    e_lab: list[np.ndarray] = []
    e_dst: list[np.ndarray] = []
    budget = state_budget()
    ptr = np.append(ptr, ptr[-1])  # row n_plant is empty: the ERROR state's
    lo, hi = 0, 1
    while lo < hi:
        p, v = pstate[-1], val[-1]
        which, edge = gather(ptr, np.where(p == ERROR, n_plant, p))
        lab = plab[edge]
        t = pdst[edge]
        keys = (t << width) | ((v[which] & keep[lab]) | setm[lab])
        keys[t == ERROR] = error_key
        tgt, first = ids.number(keys)
        _check_budget(hi, lo, which[first], budget)
        e_ptr.append(np.bincount(which, minlength=hi - lo))
        e_lab.append(lab.astype(np.int32))
        e_dst.append(tgt.astype(np.int32) if ids.count < _INT32 else tgt)  # int32 halves the edges
        new_keys = keys[first]
        is_err = new_keys == error_key
        pstate.append(np.where(is_err, ERROR, new_keys >> width))
        val.append(np.where(is_err, 0, new_keys & ((1 << width) - 1)))
        lo, hi = hi, hi + first.size
    del ids
    plant_state = np.concatenate(pstate)
    out_ptr = np.zeros(hi + 1, dtype=np.int64)
    np.cumsum(np.concatenate(e_ptr), out=out_ptr[1:])
    errors = np.flatnonzero(plant_state == ERROR)
    error_id = int(errors[0]) if errors.size else None
    out_label = _concatenate_freeing(e_lab)
    out_dst = _concatenate_freeing(e_dst)
    return plant_state, np.concatenate(val), out_ptr, out_label, out_dst, error_id


def _concatenate_freeing(parts: list[np.ndarray]) -> np.ndarray:
    """np.concatenate that drops each part once copied (the peak is one copy, not two)."""
    dtype = np.result_type(*parts) if parts else np.int64
    out = np.empty(sum(p.size for p in parts), dtype=dtype)
    at = 0
    parts.reverse()
    while parts:
        part = parts.pop()
        out[at:at + part.size] = part
        at += part.size
    return out


def _check_budget(hi: int, lo: int, new_parents: np.ndarray, budget: int) -> None:
    """Stop where the one-state-at-a-time BFS would: before expanding the first state
    at which more than ``budget`` states are known (the count it reports is the same)."""
    if hi + new_parents.size <= budget:
        return
    known = hi + np.searchsorted(new_parents, np.arange(hi - lo), side="left")
    over = np.flatnonzero(known > budget)
    if over.size:
        raise budget_exceeded("the game", int(known[over[0]]), budget)


def key_fits(n_plant: int, width: int) -> bool:
    """Whether the packed key plant << width | valuation fits a signed 64-bit integer."""
    return (n_plant + 1).bit_length() + width <= _KEY_BITS


def explore_sequential(initial: int, init_val: int, width: int, moves):
    """The one-state-at-a-time BFS (Python ints, any width): the reference numbering.

    ``moves[p]`` lists (label code, target, keep mask, set mask) of plant state p in
    edge order. Returns the same tuple as ``explore``."""
    ids: dict[int, int] = {(initial << width) | init_val: 0}
    plant_state: list[int] = [initial]
    valuation: list[int] = [init_val]
    deg: list[int] = []
    labs: list[int] = []
    dsts: list[int] = []
    error_id = None
    budget = state_budget()
    g = 0
    while g < len(plant_state):  # states are numbered in BFS order, so the list is the queue
        if len(plant_state) > budget:
            raise budget_exceeded("the game", len(plant_state), budget)
        p, v = plant_state[g], valuation[g]
        g += 1
        if p == ERROR:  # the one ERROR state has no successors
            deg.append(0)
            continue
        deg.append(len(moves[p]))
        for label, t, keep, setm in moves[p]:
            if t == ERROR:
                if error_id is None:
                    error_id = len(plant_state)
                    plant_state.append(ERROR)
                    valuation.append(0)
                tgt = error_id
            else:
                v2 = (v & keep) | setm
                key = (t << width) | v2
                tgt = ids.get(key)
                if tgt is None:
                    tgt = ids[key] = len(plant_state)
                    plant_state.append(t)
                    valuation.append(v2)
            labs.append(label)
            dsts.append(tgt)
    out_ptr = np.zeros(len(deg) + 1, dtype=np.int64)
    np.cumsum(deg, out=out_ptr[1:])
    return (np.array(plant_state, dtype=np.int64), np.array(valuation, dtype=object if width >= 63 else np.int64),
            out_ptr, np.array(labs, dtype=np.int64), np.array(dsts, dtype=np.int64), error_id)
