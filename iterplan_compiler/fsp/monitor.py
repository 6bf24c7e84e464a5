"""Deterministic safety monitors for ``ltl_property`` / ``constraint``
(docs/mtsa-semantics.md §3.3-3.4).

The monitor runs over alpha(phi) = fluent actions + action propositions + ``+{..}``.
Its state is (values of phi's fluents, progressed obligation). The obligation is kept
in DNF over "atomic" NNF subformulas (literals, X, U, R) and hash-consed as
frozensets, so the state space is finite. The initial position is not checked:
the first event moves from (initial values, phi) to prog(phi). An obligation that
becomes false sends the violating event to ERROR.
"""

from __future__ import annotations

from ..lts import ERROR, LTS, Fluent

TRUE = frozenset([frozenset()])
FALSE = frozenset()


class NotSafety(Exception):
    """The formula is not a safety formula for MTSA (``CompactState.isSafetyOnly`` fails)."""


def _check_safety_only(name: str, formula, fluents, extension) -> None:
    """Raise NotSafety unless MTSA takes this formula with an until as safety
    (``safety_check.py``); then progression to false is MTSA's automaton."""
    from .safety_check import TooLargeToCheck, is_safety_only
    try:
        ok = is_safety_only(formula, fluents, extension)
    except TooLargeToCheck:
        raise NotSafety(name, "its tableau is too large for the safety test") from None
    if not ok:
        raise NotSafety(name)


def nnf(f, positive: bool = True):
    """Negation normal form with R (release): W and [] and <> are desugared as MTSA does."""
    op = f[0]
    if op == "true":
        return ("true",) if positive else ("false",)
    if op == "false":
        return ("false",) if positive else ("true",)
    if op in ("fluent", "action"):
        return ("lit", f, positive)
    if op == "not":
        return nnf(f[1], not positive)
    if op in ("and", "or"):
        flip = {"and": "or", "or": "and"}
        return (op if positive else flip[op], nnf(f[1], positive), nnf(f[2], positive))
    if op == "implies":
        return nnf(("or", ("not", f[1]), f[2]), positive)
    if op == "iff":
        a, b = f[1], f[2]
        return nnf(("or", ("and", a, b), ("and", ("not", a), ("not", b))), positive)
    if op == "X":
        return ("X", nnf(f[1], positive))
    if op == "G":                               # []a = false R a
        return nnf(("R", ("false",), f[1]), positive) if positive else \
            ("U", ("true",), nnf(f[1], False))
    if op == "F":                               # <>a = true U a
        return ("U", ("true",), nnf(f[1], True)) if positive else \
            ("R", ("false",), nnf(f[1], False))
    if op == "W":                               # a W b = b R (a || b)
        return nnf(("R", f[2], ("or", f[1], f[2])), positive)
    if op == "U":
        if positive:
            return ("U", nnf(f[1]), nnf(f[2]))
        return ("R", nnf(f[1], False), nnf(f[2], False))
    if op == "R":
        if positive:
            return ("R", nnf(f[1]), nnf(f[2]))
        return ("U", nnf(f[1], False), nnf(f[2], False))
    raise ValueError(f"unknown formula operator {op}")


def has_until(g) -> bool:
    if g[0] == "U":
        return True
    if g[0] in ("lit", "true", "false"):
        return False
    return any(has_until(s) for s in g[1:])


# ------------------------------------------------------------------ DNF algebra
# NNF nodes are interned as ints (shallow tuples hash fast); an obligation is a
# frozenset of clauses, a clause a frozenset of node ids. Propositional subformulas
# stay single atoms and are evaluated directly at the next position.
def _and(x: frozenset, y: frozenset, nodes) -> frozenset:
    if not x or not y:
        return FALSE
    if x == TRUE:
        return y
    if y == TRUE:
        return x
    out = set()
    for c in x:
        for d in y:
            cd = c | d
            if not nodes.contradictory(cd):
                out.add(cd)
    return _absorb(out)


def _or(x: frozenset, y: frozenset) -> frozenset:
    if not x:
        return y
    if not y:
        return x
    if x == TRUE or y == TRUE:
        return TRUE
    return _absorb(set(x) | set(y))


def _absorb(clauses: set) -> frozenset:
    if len(clauses) <= 1:
        return frozenset(clauses)
    ordered = sorted(clauses, key=len)
    kept: list[frozenset] = []
    for c in ordered:
        if not any(k <= c for k in kept):
            kept.append(c)
    return frozenset(kept)


class Nodes:
    """Interned NNF nodes: ``op[n]``, ``args[n]``, ``prop[n]`` (no temporal operator)."""

    def __init__(self):
        self.op: list[str] = []
        self.args: list[tuple] = []
        self.prop: list[bool] = []
        self._index: dict[tuple, int] = {}
        self._neg: dict[int, int] = {}

    def intern(self, g) -> int:
        op = g[0]
        if op == "lit":
            key = g
        elif op in ("true", "false"):
            key = (op,)
        else:
            key = (op,) + tuple(self.intern(c) for c in g[1:])
        n = self._index.get(key)
        if n is None:
            n = self._index[key] = len(self.op)
            self.op.append(op)
            self.args.append(key[1:])
            if op in ("lit", "true", "false"):
                self.prop.append(True)
            elif op in ("and", "or"):
                self.prop.append(all(self.prop[c] for c in key[1:]))
            else:
                self.prop.append(False)
            if op == "lit":
                other = self._index.get(("lit", g[1], not g[2]))
                if other is not None:
                    self._neg[n], self._neg[other] = other, n
        return n

    def contradictory(self, clause) -> bool:
        # p and !p in one clause (what a tableau node would reject).
        neg = self._neg
        return any(neg.get(a) in clause for a in clause if a in neg)

    def holds(self, n: int, value) -> bool:
        op = self.op[n]
        if op == "lit":
            atom, positive = self.args[n]
            return value(atom) == positive
        if op == "and":
            return all(self.holds(c, value) for c in self.args[n])
        if op == "or":
            return any(self.holds(c, value) for c in self.args[n])
        return op == "true"

    def dnf(self, n: int) -> frozenset:
        """DNF with propositional subformulas, X, U and R as atoms (nothing evaluated)."""
        op = self.op[n]
        if op == "true":
            return TRUE
        if op == "false":
            return FALSE
        if self.prop[n] or op not in ("and", "or"):
            return frozenset([frozenset([n])])
        a, b = self.args[n]
        if op == "and":
            return _and(self.dnf(a), self.dnf(b), self)
        return _or(self.dnf(a), self.dnf(b))


class Progressor:
    """prog(obligation, valuation) with memoisation."""

    def __init__(self, nodes: Nodes):
        self.nodes = nodes
        self._atom_cache: dict = {}
        self._cache: dict = {}

    def prog_atom(self, n: int, value) -> frozenset:
        nodes = self.nodes
        if nodes.prop[n]:
            return TRUE if nodes.holds(n, value) else FALSE
        key = (n, value.key)
        hit = self._atom_cache.get(key)
        if hit is not None:
            return hit
        op = nodes.op[n]
        args = nodes.args[n]
        if op == "and":
            res = _and(self.prog_atom(args[0], value), self.prog_atom(args[1], value), nodes)
        elif op == "or":
            res = _or(self.prog_atom(args[0], value), self.prog_atom(args[1], value))
        elif op == "X":
            res = nodes.dnf(args[0])
        elif op == "U":
            res = _or(self.prog_atom(args[1], value),
                      _and(self.prog_atom(args[0], value), frozenset([frozenset([n])]), nodes))
        elif op == "R":
            res = _and(self.prog_atom(args[1], value),
                       _or(self.prog_atom(args[0], value), frozenset([frozenset([n])])), nodes)
        else:
            raise ValueError(op)
        self._atom_cache[key] = res
        return res

    def prog(self, obligation: frozenset, value) -> frozenset:
        key = (obligation, value.key)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        res = FALSE
        for clause in obligation:
            part = TRUE
            for atom in clause:
                part = _and(part, self.prog_atom(atom, value), self.nodes)
                if not part:
                    break
            res = _or(res, part)
            if res == TRUE:
                break
        self._cache[key] = res
        return res


class _Valuation:
    """Truth of atoms right after ``event``, given the fluent values."""

    __slots__ = ("event", "fluent_index", "key", "values")

    def __init__(self, fluent_index, values, event):
        self.fluent_index = fluent_index
        self.values = values
        self.event = event
        self.key = (values, event)

    def __call__(self, atom) -> bool:
        if atom[0] == "fluent":
            return self.values[self.fluent_index[atom[1]]]
        return self.event in atom[1]


def monitor_alphabet(formula, fluents: dict[str, Fluent], extension=()) -> frozenset:
    """alpha(phi): fluent actions, action propositions and the ``+{..}`` extension."""
    from .fltl import atoms
    alpha = set(extension)
    for a in atoms(formula):
        if a[0] == "fluent":
            fl = fluents[a[1]]
            alpha |= fl.initiating | fl.terminating
        else:
            alpha |= a[1]
    return frozenset(alpha)


class MonitorTooLarge(Exception):
    """Raised by ``Monitor.to_lts`` when the explicit monitor exceeds its cap."""


class Monitor:
    """A monitor whose states are created on demand.

    ``trans[s]`` computes state s's row the first time it is read, so the monitor can
    be composed with a plant on the fly (only the reachable pairs are ever built);
    ``to_lts()`` builds it explicitly. ``blocking`` drops ERROR moves (constraints).

    The formula need not be rooted in []: MTSA's automaton (``ltsa/lts/ltl/Converter``)
    completes every state of the Buchi automaton of !phi with the valuations it has no
    edge for, into an extra non-accepting node that loops on every valuation. So once phi
    holds for good (``(A W b)`` after ``b``), every action is allowed and none reaches
    ERROR: the obligation ``true`` of progression, which never blocks."""

    def __init__(self, name: str, formula, fluents: dict[str, Fluent], extension=(),
                 blocking: bool = False):
        from .fltl import atoms
        g = nnf(formula)
        if has_until(g):
            _check_safety_only(name, formula, fluents, extension)
        self.name = name
        self.blocking = blocking
        names = sorted({a[1] for a in atoms(formula) if a[0] == "fluent"})
        self._findex = {n: i for i, n in enumerate(names)}
        self._fluents = [fluents[n] for n in names]
        self.alphabet = monitor_alphabet(formula, fluents, extension)
        self._events = sorted(self.alphabet)
        # Per event: which fluents it sets / clears (the rest keep their value).
        self._effects = {e: tuple((i, e in f.initiating) for i, f in enumerate(self._fluents)
                                  if e in f.initiating or e in f.terminating)
                         for e in self._events}
        nodes = Nodes()
        self._prog = Progressor(nodes)
        init = (tuple(f.initially for f in self._fluents), nodes.dnf(nodes.intern(g)))
        self._index = {init: 0}
        self._states = [init]
        self._rows: dict[int, dict[str, list[int]]] = {}
        self.initial = 0
        self.trans = _LazyRows(self)

    def row(self, sid: int) -> dict[str, list[int]]:
        row = self._rows.get(sid)
        if row is not None:
            return row
        values, obligation = self._states[sid]
        row = {}
        for e in self._events:
            nv = values
            effects = self._effects[e]
            if effects:
                lst = list(values)
                for i, v in effects:
                    lst[i] = v
                nv = tuple(lst)
            nxt = self._prog.prog(obligation, _Valuation(self._findex, nv, e))
            if not nxt:
                if not self.blocking:
                    row[e] = [ERROR]
                continue
            key = (nv, nxt)
            t = self._index.get(key)
            if t is None:
                t = self._index[key] = len(self._states)
                self._states.append(key)
            row[e] = [t]
        self._rows[sid] = row
        return row

    def to_lts(self, cap: int | None = None) -> LTS:
        """The explicit monitor (all states reachable from the initial one)."""
        k = 0
        while k < len(self._states):
            if cap is not None and len(self._states) > cap:
                raise MonitorTooLarge(self.name)
            self.row(k)
            k += 1
        return LTS(self.name, self.alphabet, [self._rows[i] for i in range(len(self._states))], 0)

    @property
    def n_states(self) -> int:
        """States created so far."""
        return len(self._states)


class _LazyRows:
    """``trans``-like view of a Monitor: ``rows[s]`` builds the row on first access."""

    __slots__ = ("_monitor",)

    def __init__(self, monitor: Monitor):
        self._monitor = monitor

    def __getitem__(self, sid: int):
        return self._monitor.row(sid)

    def __len__(self):
        return self._monitor.n_states


def build_monitor(name: str, formula, fluents: dict[str, Fluent], extension=()) -> LTS:
    """The explicit deterministic safety monitor (with ERROR) of an expanded formula.

    Raises NotSafety for formulas with liveness obligations."""
    return Monitor(name, formula, fluents, extension).to_lts()
