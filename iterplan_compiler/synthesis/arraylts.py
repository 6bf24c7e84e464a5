"""A deterministic LTS kept as sorted transition arrays, with ``trans`` built on first use.

The engine's controllers have hundreds of thousands of states; a dict per state
costs about 1 kB each.  ``iterplan synth`` only writes the controller files and
counts its states, which ``synthesis/output.py`` does straight from the arrays, so
the dicts are built only for a consumer that reads ``trans`` (minimise, hide, the
checker, the tests).
"""

from __future__ import annotations

import numpy as np

from ..lts import LTS

_CHUNK = 1 << 16


class ArrayLTS(LTS):
    """An ``LTS`` whose transitions are arrays sorted by (source, label name).

    ``src``/``lab``/``dst``: one entry per transition, ``lab`` indexing ``labels``;
    one target per (source, label) (a later entry for the same pair wins, as a dict
    assignment would). Behaves as an ``LTS`` in every respect: ``trans`` is built
    from the arrays the first time it is read."""

    def __init__(self, name: str, alphabet: frozenset[str], trans=None, initial: int = 0, *,
                 count: int = 0, labels=(), src=None, lab=None, dst=None):
        self.name, self.alphabet, self.initial = name, alphabet, initial
        self._trans = trans
        if trans is not None:   # dataclasses.replace: a plain LTS from here on
            self.count, self.labels, self.src = len(trans), list(labels), None
            return
        self.count, self.labels = count, list(labels)
        rank = np.argsort(np.argsort(np.array(self.labels, dtype=object), kind="stable"), kind="stable")
        src, lab, dst = (np.asarray(x, dtype=np.int64) for x in (src, lab, dst))
        order = np.lexsort((rank[lab] if lab.size else lab, src))
        src, lab, dst = src[order], lab[order], dst[order]
        last = np.ones(src.size, dtype=bool)
        last[:-1] = (src[1:] != src[:-1]) | (lab[1:] != lab[:-1])
        self.src, self.lab, self.dst = src[last], lab[last].astype(np.int32), dst[last]
        self.ptr = np.searchsorted(self.src, np.arange(count + 1))

    @property
    def trans(self) -> list[dict[str, list[int]]]:
        """Per state ``{label: [target]}``, built from the arrays once."""
        if self._trans is None:
            trans: list[dict[str, list[int]]] = [{} for _ in range(self.count)]
            nodes = list(range(self.count))     # one int object per state, shared
            labels = self.labels
            for lo in range(0, self.src.size, _CHUNK):
                part = slice(lo, lo + _CHUNK)
                for s, a, t in zip(self.src[part].tolist(), self.lab[part].tolist(), self.dst[part].tolist()):
                    trans[s][labels[a]] = [nodes[t]]
            self._trans = trans
        return self._trans

    @trans.setter
    def trans(self, value) -> None:
        self._trans = value
        self.src = None

    def __eq__(self, other) -> bool:
        if not isinstance(other, LTS):
            return NotImplemented
        return (self.name, self.alphabet, self.trans, self.initial) == \
            (other.name, other.alphabet, other.trans, other.initial)

    __hash__ = None  # as LTS's: mutable

    @property
    def n_states(self) -> int:
        """Number of states (no ERROR state: every target is a state)."""
        return self.count if self._trans is None else len(self._trans)

    def has_arrays(self) -> bool:
        """True while the arrays are the transitions (``trans`` never assigned)."""
        return self.src is not None

    def is_canonical(self) -> bool:
        """True when the breadth-first renumbering from state 0 (labels sorted) is the identity."""
        if self.initial != 0:
            return False
        if self.count <= 1:
            return True
        seen, first = np.unique(self.dst, return_index=True)
        seen, first = seen[seen != 0], first[seen != 0]
        if seen.size != self.count - 1:
            return False  # some state other than 0 is never entered: unreachable
        # In the BFS, state t is discovered at the first transition entering it, from
        # a state already numbered: first entries in order 1, 2, ... from lower states.
        order = seen[np.argsort(first, kind="stable")]
        return bool(np.array_equal(order, np.arange(1, self.count))
                    and (self.src[np.sort(first)] < order).all())

    def rows(self, chunk: int = 4096):
        """Yield ``(lo, ptr, sources, labels, targets)`` per chunk of states ``lo..``:
        ``ptr`` offsets into the chunk's transitions (sorted by label name)."""
        labels = self.labels
        for lo in range(0, self.count, chunk):
            hi = min(lo + chunk, self.count)
            a, b = int(self.ptr[lo]), int(self.ptr[hi])
            yield (lo, (self.ptr[lo:hi + 1] - a).tolist(), self.src[a:b].tolist(),
                   [labels[i] for i in self.lab[a:b].tolist()], self.dst[a:b].tolist())
