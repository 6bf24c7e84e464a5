"""LTSA operations on explicit LTSs: composition, relabelling, hiding,
property completion, reachability, determinisation and minimisation.

ERROR (-1) is the single error state; it has no successors. tau never synchronises.
"""

from __future__ import annotations

import gc
from collections import deque

from ..budget import exceeded as budget_exceeded
from ..budget import limit as state_budget
from ..lts import ERROR, LTS, TAU

LAZY_BITS = 40   # bits for an on-the-fly component (e.g. a Monitor) in packed states


def reachable(lts: LTS) -> LTS:
    """Keep only the states reachable from the initial one, renumbered in BFS order."""
    if lts.initial == ERROR:
        return LTS(lts.name, lts.alphabet, [], ERROR)
    order = {lts.initial: 0}
    queue = deque([lts.initial])
    new_trans: list[dict[str, list[int]]] = []
    while queue:
        s = queue.popleft()
        out = {}
        for label, targets in lts.trans[s].items():
            mapped = []
            for t in targets:
                if t != ERROR and t not in order:
                    order[t] = len(order)
                    queue.append(t)
                mapped.append(order[t] if t != ERROR else ERROR)
            out[label] = mapped
        new_trans.append(out)
    return LTS(lts.name, lts.alphabet, new_trans, 0)


def compose(machines: list[LTS], name: str) -> LTS:
    """LTSA parallel composition (reachable part): shared labels synchronise,
    others interleave, tau never synchronises, any ERROR component gives ERROR."""
    # The product allocates many small containers and no cycles: pausing the cyclic
    # garbage collector roughly halves the time on large products.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _compose(machines, name)
    finally:
        if enabled:
            gc.enable()


def _compose(machines: list[LTS], name: str) -> LTS:
    alphabet = frozenset().union(*(m.alphabet for m in machines)) if machines else frozenset()
    if len(machines) == 1:
        m = machines[0]
        return LTS(name, m.alphabet, m.trans, m.initial)
    init = tuple(m.initial for m in machines)
    if ERROR in init:
        return LTS(name, alphabet, [], ERROR)
    owners: dict[str, tuple[int, ...]] = {}
    for i, m in enumerate(machines):
        for a in m.alphabet:
            owners[a] = owners.get(a, ()) + (i,)
    tables = [m.trans for m in machines]
    # Per component and state: the moves this component is responsible for. A shared
    # label is handled by its first owner, which checks the other owners.
    def moves_of(i, row):
        items = []
        for a, tgts in row.items():
            if a == TAU:
                items.append((TAU, tgts, None))
                continue
            own = owners.get(a, (i,))
            if own[0] == i:
                items.append((a, tgts, own[1:]))
        return items

    moves = [[moves_of(i, row) for row in m.trans] if isinstance(m.trans, list)
             else _LazyMoves(i, m.trans, moves_of) for i, m in enumerate(machines)]
    # Product states are packed into one int (a bit field per component), so a move
    # is an integer add instead of building a tuple.
    widths = [max(1, len(m.trans).bit_length()) if isinstance(m.trans, list) else LAZY_BITS
              for m in machines]
    shifts = [sum(widths[:i]) for i in range(len(machines))]
    masks = [(1 << w) - 1 for w in widths]
    decode = list(zip(shifts, masks))
    n = len(machines)
    code0 = sum(s << sh for s, sh in zip(init, shifts))
    index = {code0: 0}
    codes = [code0]
    trans: list[dict[str, list[int]]] = []
    budget = state_budget()
    k = 0
    while k < len(codes):
        if len(codes) > budget:
            raise budget_exceeded(f"the composition {name}", len(codes), budget)
        code = codes[k]
        k += 1
        st = [(code >> sh) & mk for sh, mk in decode]
        out: dict[str, list[int]] = {}
        for i in range(n):
            si = st[i]
            shi = shifts[i]
            for a, tgts, others in moves[i][si]:
                if others:
                    combos = [None if t == ERROR else code + ((t - si) << shi) for t in tgts]
                    for j in others:
                        tj = tables[j][st[j]].get(a)
                        if not tj:
                            combos = None
                            break
                        sj, shj = st[j], shifts[j]
                        combos = [None if (c is None or t == ERROR) else c + ((t - sj) << shj)
                                  for c in combos for t in tj]
                    if combos is None:
                        continue
                else:
                    combos = [None if t == ERROR else code + ((t - si) << shi) for t in tgts]
                lst = out.get(a)
                if lst is None:
                    lst = out[a] = []
                for c in combos:
                    if c is None:
                        t = ERROR
                    else:
                        t = index.get(c)
                        if t is None:
                            t = index[c] = len(codes)
                            codes.append(c)
                    if t not in lst:
                        lst.append(t)
        trans.append(out)
    return LTS(name, alphabet, trans, 0)


class _LazyMoves:
    """Moves of an on-the-fly machine (e.g. a Monitor), computed per state on demand."""

    def __init__(self, i, rows, moves_of):
        self._i, self._rows, self._moves_of, self._cache = i, rows, moves_of, {}

    def __getitem__(self, s):
        hit = self._cache.get(s)
        if hit is None:
            hit = self._cache[s] = self._moves_of(self._i, self._rows[s])
        return hit


def prefix_match(label: str, pattern: str) -> bool:
    """LTSA prefix matching: ``a`` matches ``a`` and ``a.x...``."""
    return label == pattern or label.startswith(pattern + ".")


def relabel(lts: LTS, pairs: list[tuple[str, str]]) -> LTS:
    """Apply ``/{new/old, ...}``: every label with prefix ``old`` gets prefix ``new``.
    An old label mapped to several new ones gives one transition per new label."""
    def images(label: str) -> list[str]:
        if label == TAU:
            return [label]
        out = []
        for new, old in pairs:
            if prefix_match(label, old):
                out.append(new + label[len(old):])
        return out or [label]

    cache = {a: images(a) for a in lts.alphabet}
    trans = []
    for row in lts.trans:
        out: dict[str, list[int]] = {}
        for a, tgts in row.items():
            for b in cache.get(a) or images(a):
                lst = out.setdefault(b, [])
                lst.extend(t for t in tgts if t not in lst)
        trans.append(out)
    alphabet = frozenset(b for a in lts.alphabet for b in cache[a])
    return LTS(lts.name, alphabet, trans, lts.initial)


def hide(lts: LTS, patterns: list[str], expose: bool = False) -> LTS:
    """``\\{S}`` (hide S) or ``@{S}`` (keep only S): hidden labels become tau
    and leave the alphabet. Matching is by LTSA prefix."""
    def hidden(a: str) -> bool:
        hit = any(prefix_match(a, p) for p in patterns)
        return hit != expose

    gone = {a for a in lts.alphabet if hidden(a)}
    if not gone:
        return lts
    trans = []
    for row in lts.trans:
        out: dict[str, list[int]] = {}
        for a, tgts in row.items():
            b = TAU if a in gone else a
            lst = out.setdefault(b, [])
            lst.extend(t for t in tgts if t not in lst)
        trans.append(out)
    return LTS(lts.name, lts.alphabet - gone, trans, lts.initial)


def make_property(lts: LTS) -> LTS:
    """``property P``: every alphabet action not enabled in a state leads to ERROR."""
    trans = []
    for row in lts.trans:
        out = {a: list(t) for a, t in row.items()}
        for a in lts.alphabet:
            if a not in out:
                out[a] = [ERROR]
        trans.append(out)
    return LTS(lts.name, lts.alphabet, trans, lts.initial)


def remove_errors(lts: LTS) -> LTS:
    """Drop every transition into ERROR (MTSA ``removeErrors`` for constraints)."""
    trans = []
    for row in lts.trans:
        out = {}
        for a, tgts in row.items():
            kept = [t for t in tgts if t != ERROR]
            if kept:
                out[a] = kept
        trans.append(out)
    return reachable(LTS(lts.name, lts.alphabet, trans, lts.initial))


def prioritise(lts: LTS, labels: frozenset[str], high: bool) -> LTS:
    """LTSA priority: with ``high`` (``<<{S}``) a state that enables an action of S
    loses its other moves; otherwise (``>>{S}``) a state that enables an action outside
    S loses its moves on S (tau counts as outside S)."""
    trans = []
    for row in lts.trans:
        preferred = {a for a in row if (a in labels) == high}
        trans.append({a: t for a, t in row.items() if a in preferred} if preferred else dict(row))
    return reachable(LTS(lts.name, lts.alphabet, trans, lts.initial))


def drop_tau(lts: LTS) -> LTS:
    """The LTS without its tau transitions (the alphabet is kept): what MTSA's DCS
    sees of a component, since it never takes tau steps."""
    if not has_tau(lts):
        return lts
    trans = [{a: t for a, t in row.items() if a != TAU} for row in lts.trans]
    return reachable(LTS(lts.name, lts.alphabet, trans, lts.initial))


def fluent_lts(fluent) -> LTS:
    """A fluent as a 2-state LTS over I and T (state 1 = true), as MTSA embeds it."""
    alpha = fluent.initiating | fluent.terminating
    row = {a: [1 if a in fluent.initiating else 0] for a in alpha}
    return LTS(fluent.name, alpha, [dict(row), dict(row)], 1 if fluent.initially else 0)


CONTROL_MARKER = "-1"
MU_MARKER = "-2"


def tau_removal(lts: LTS) -> LTS:
    """MTSA's partial-observability preprocessing (TauRemoval.muAddition with ``-2``,
    then TauRemoval.apply): the initial state gets a ``-2`` step to each of its tau
    successors; a state is *conducing* when it has no move or a non-tau one; taus(s) is
    the set of conducing states tau-reachable from s (s included when conducing), or
    {ERROR} when a tau path diverges (a tau cycle); every move is replaced, from each
    conducing state s, by s -a-> d for every non-tau s' -a-> t with s' in {s} | taus(s)
    and d in taus(t). Non-conducing states keep no moves. The result may be
    nondeterministic and has no tau."""
    trans = [{a: list(t) for a, t in row.items()} for row in lts.trans]
    alphabet = set(lts.alphabet)
    first = trans[lts.initial].get(TAU, [])
    if first:
        trans[lts.initial][MU_MARKER] = list(first)
        alphabet.add(MU_MARKER)

    def row(s):
        return trans[s] if s != ERROR else {}

    conducing = {s for s in [*range(len(trans)), ERROR]
                 if not row(s) or any(a != TAU for a in row(s))}
    taus: dict[int, frozenset | None] = {}
    sink = frozenset([ERROR])

    def reach(s: int) -> frozenset:
        if s in taus:
            return sink if taus[s] is None else taus[s]   # None: still open, a tau cycle
        taus[s] = None
        result: set[int] = set()
        for t in row(s).get(TAU, ()):
            sub = reach(t)
            if sub is sink:
                taus[s] = sink
                return sink
            result |= sub
        if s in conducing:
            result.add(s)
        taus[s] = frozenset(result)
        return taus[s]

    def steps(s: int) -> dict[str, set[int]]:
        out: dict[str, set[int]] = {}
        for a, targets in row(s).items():
            if a != TAU:
                for t in targets:
                    out.setdefault(a, set()).update(reach(t))
        return out

    new = [dict() for _ in trans]
    for s in conducing:
        if s == ERROR:
            continue
        walk: dict[str, set[int]] = {}
        for r in {s} | set(reach(s)):
            if r == ERROR:
                continue
            for a, ds in steps(r).items():
                walk.setdefault(a, set()).update(ds)
        new[s] = {a: sorted(ds) for a, ds in walk.items()}
    return reachable(LTS(lts.name, frozenset(alphabet - {TAU}), new, lts.initial))


def controlled_determinisation(lts: LTS, controllable) -> LTS:
    """MTSA's controlled determinisation of a tau-free nondeterministic plant
    (``ControllerUtils.getControllableDeterminisationFor``): a subset construction in
    which, from a set Q, an uncontrollable action leads to the union of its successors
    from the states of Q that enable some uncontrollable action; when not every state of
    Q does, an (uncontrollable) marker step ``-1`` leads to a copy of Q where the
    controller may act; a controllable action is enabled only if every state of Q enables
    it and leads to the union. ERROR, an element like any other, enables nothing."""
    controllable = frozenset(controllable)

    def row(s):
        return lts.trans[s] if s != ERROR else {}

    start = (frozenset([lts.initial]), False)
    index = {start: 0}
    order = [start]
    trans: list[dict[str, list[int]]] = []

    def target(key) -> int:
        t = index.get(key)
        if t is None:
            t = index[key] = len(order)
            order.append(key)
        return t

    k = 0
    while k < len(order):
        states, marked = order[k]
        k += 1
        out: dict[str, list[int]] = {}
        trans.append(out)
        if marked:            # the copy after -1: only the controllable moves
            acting = sorted({a for s in states for a in row(s) if a in controllable})
            for a in acting:
                if all(a in row(s) for s in states):
                    out[a] = [target((frozenset(t for s in states for t in row(s)[a]), False))]
            continue
        mixed = [s for s in states if any(a not in controllable for a in row(s))]
        for a in sorted({a for s in mixed for a in row(s) if a not in controllable}):
            out[a] = [target((frozenset(t for s in mixed for t in row(s).get(a, ())), False))]
        if len(mixed) != len(states):
            out[CONTROL_MARKER] = [target((states, True))]
        else:
            for a in sorted({a for s in states for a in row(s) if a in controllable}):
                if all(a in row(s) for s in states):
                    out[a] = [target((frozenset(t for s in states for t in row(s)[a]), False))]
    return LTS(lts.name, lts.alphabet | {CONTROL_MARKER}, trans, 0)


def has_tau(lts: LTS) -> bool:
    return any(TAU in row for row in lts.trans)


def is_deterministic(lts: LTS) -> bool:
    """No tau and at most one target per label in every state."""
    return all(len(t) == 1 and a != TAU for row in lts.trans for a, t in row.items())


def determinise(lts: LTS) -> LTS:
    """Subset construction over tau closures; a subset holding ERROR is ERROR."""
    def closure(states):
        stack, seen = list(states), set(states)
        while stack:
            s = stack.pop()
            if s == ERROR:
                continue
            for t in lts.trans[s].get(TAU, ()):
                if t not in seen:
                    seen.add(t)
                    stack.append(t)
        return frozenset(seen)

    if lts.initial == ERROR:
        return lts
    start = closure([lts.initial])
    if ERROR in start:
        return LTS(lts.name, lts.alphabet, [], ERROR)
    index = {start: 0}
    subsets = [start]
    trans = []
    k = 0
    while k < len(subsets):
        cur = subsets[k]
        k += 1
        moves: dict[str, set[int]] = {}
        for s in cur:
            for a, tgts in lts.trans[s].items():
                if a != TAU:
                    moves.setdefault(a, set()).update(tgts)
        out = {}
        for a in sorted(moves):
            sub = closure(moves[a])
            if ERROR in sub:
                out[a] = [ERROR]
                continue
            if sub not in index:
                index[sub] = len(subsets)
                subsets.append(sub)
            out[a] = [index[sub]]
        trans.append(out)
    return LTS(lts.name, lts.alphabet, trans, 0)


def minimise(lts: LTS) -> LTS:
    """Strong bisimulation minimisation (partition refinement by signatures).
    For a deterministic LTS this is the minimal automaton of its traces
    (with ERROR kept as its own class). tau is treated as an ordinary label:
    callers refuse ``minimal`` on LTSs with tau."""
    lts = reachable(lts)
    n = lts.n_states
    if n == 0:
        return lts
    # Per state, once: its labels (as an interned key) and its targets in label order.
    shapes: dict[tuple, int] = {}
    shape = [0] * n
    targets: list[list] = [None] * n
    deterministic = True
    for s in range(n):
        items = sorted(lts.trans[s].items())
        shape[s] = shapes.setdefault(tuple(a for a, _ in items), len(shapes))
        targets[s] = [t for _, t in items]
        if any(len(t) != 1 for _, t in items):
            deterministic = False
    if deterministic:
        targets = [[t[0] for t in ts] for ts in targets]
    # ERROR is block -1 throughout.
    block = shape[:]
    count = len(shapes)
    enabled = gc.isenabled()
    gc.disable()
    try:
        while True:
            blk = block
            sigs: dict[tuple, int] = {}
            if deterministic:
                new_block = [sigs.setdefault((blk[s], *[-1 if t == ERROR else blk[t]
                                                         for t in targets[s]]), len(sigs))
                             for s in range(n)]
            else:
                new_block = [sigs.setdefault((blk[s], *[frozenset(-1 if t == ERROR else blk[t]
                                                                   for t in ts)
                                                         for ts in targets[s]]), len(sigs))
                             for s in range(n)]
            if len(sigs) == count:
                break
            block, count = new_block, len(sigs)
    finally:
        if enabled:
            gc.enable()
    trans: list[dict[str, list[int]]] = [{} for _ in range(count)]
    rep = {}
    for s in range(n):
        rep.setdefault(block[s], s)
    for b, s in rep.items():
        trans[b] = {a: sorted({ERROR if t == ERROR else block[t] for t in tgts})
                    for a, tgts in lts.trans[s].items()}
    return reachable(LTS(lts.name, lts.alphabet, trans, block[lts.initial]))


def prefix_labels(lts: LTS, prefix: str) -> LTS:
    """Process labelling ``p:P``: every label ``a`` becomes ``p.a`` (tau stays)."""
    return relabel_fn(lts, lambda a: [a if a == TAU else f"{prefix}.{a}"])


def share_labels(lts: LTS, prefixes: list[str]) -> LTS:
    """Process sharing ``{a,b}::P``: every transition ``x`` becomes ``a.x`` and ``b.x``."""
    return relabel_fn(lts, lambda a: [a] if a == TAU else [f"{p}.{a}" for p in prefixes])


def relabel_fn(lts: LTS, images) -> LTS:
    cache = {a: images(a) for a in lts.alphabet}
    trans = []
    for row in lts.trans:
        out: dict[str, list[int]] = {}
        for a, tgts in row.items():
            for b in cache[a] if a in cache else images(a):
                lst = out.setdefault(b, [])
                lst.extend(t for t in tgts if t not in lst)
        trans.append(out)
    return LTS(lts.name, frozenset(b for a in lts.alphabet for b in cache[a]), trans, lts.initial)


def renamed(lts: LTS, name: str) -> LTS:
    return LTS(name, lts.alphabet, lts.trans, lts.initial)
