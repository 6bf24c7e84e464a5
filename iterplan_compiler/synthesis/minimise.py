"""Minimal deterministic automaton of a deterministic LTS (same trace language).

Used for ``--minimise`` and for ``minimal ||X = C.`` composites: for a deterministic,
tau-free LTS, LTSA's bisimulation minimisation yields the minimal DFA of the
(prefix-closed) trace language (docs/mtsa-semantics.md §3.5).  Every state accepts,
so two states are equivalent iff they enable the same labels and go to equivalent
states on each; this is Moore partition refinement.  ERROR (-1) stays ERROR.
States are renumbered in breadth-first order from the initial state (labels
sorted), so the initial state is 0 and the output is canonical.
"""

from __future__ import annotations

from collections import deque

from ..lts import ERROR, LTS


def reachable(lts: LTS) -> LTS:
    """The part of ``lts`` reachable from its initial state, renumbered breadth-first."""
    index = {lts.initial: 0}
    order = [lts.initial]
    queue = deque(order)
    while queue:
        s = queue.popleft()
        for label in sorted(lts.trans[s]):
            for t in lts.trans[s][label]:
                if t != ERROR and t not in index:
                    index[t] = len(order)
                    order.append(t)
                    queue.append(t)
    trans = [
        {label: [t if t == ERROR else index[t] for t in ts] for label, ts in lts.trans[s].items()}
        for s in order
    ]
    return LTS(name=lts.name, alphabet=lts.alphabet, trans=trans, initial=0)


def minimise(lts: LTS, name: str | None = None) -> LTS:
    """Minimal deterministic LTS with the same traces as the deterministic ``lts``."""
    if not lts.is_deterministic():
        raise ValueError(f"{lts.name}: minimisation needs a deterministic, tau-free LTS")
    lts = reachable(lts)
    n = lts.n_states
    moves = [sorted((label, ts[0]) for label, ts in out.items()) for out in lts.trans]
    block = [0] * n
    n_blocks = 1
    while True:
        signatures: dict[tuple, int] = {}
        new_block = []
        for s in range(n):
            sig = (block[s], tuple((label, -1 if t == ERROR else block[t]) for label, t in moves[s]))
            new_block.append(signatures.setdefault(sig, len(signatures)))
        block = new_block
        if len(signatures) == n_blocks:
            break
        n_blocks = len(signatures)
    quotient: list[dict[str, list[int]]] = [{} for _ in range(n_blocks)]
    for s in range(n):
        for label, t in moves[s]:
            quotient[block[s]][label] = [ERROR if t == ERROR else block[t]]
    return reachable(
        LTS(name=name or lts.name, alphabet=lts.alphabet, trans=quotient, initial=block[lts.initial])
    )


def trace_equivalent(a: LTS, b: LTS) -> tuple[bool, list[str] | None]:
    """Synchronised walk of two deterministic LTSs; equal enabled-label sets everywhere.

    Returns (True, None) or (False, a trace leading to the first difference).
    """
    start = (a.initial, b.initial)
    parent: dict[tuple[int, int], tuple[tuple[int, int], str] | None] = {start: None}
    queue = deque([start])
    while queue:
        pair = queue.popleft()
        x, y = pair
        ex = set() if x == ERROR else set(a.trans[x])
        ey = set() if y == ERROR else set(b.trans[y])
        if ex != ey or (x == ERROR) != (y == ERROR):
            trace = []
            node = pair
            while parent[node] is not None:
                node, label = parent[node]
                trace.append(label)
            return False, trace[::-1]
        for label in sorted(ex):
            (tx,), (ty,) = a.trans[x][label], b.trans[y][label]
            nxt = (tx, ty)
            if nxt not in parent:
                parent[nxt] = (pair, label)
                queue.append(nxt)
    return True, None
