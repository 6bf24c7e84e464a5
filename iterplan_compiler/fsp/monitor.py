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
    """The formula has a liveness obligation (an U/<> in negation normal form)."""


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


def is_box_rooted(g) -> bool:
    """NNF formula is a conjunction of [] formulas (false R ...)."""
    if g[0] == "and":
        return is_box_rooted(g[1]) and is_box_rooted(g[2])
    return g[0] == "R" and g[1] == ("false",)


# ------------------------------------------------------------------ DNF algebra
def _and(x: frozenset, y: frozenset) -> frozenset:
    if not x or not y:
        return FALSE
    out = set()
    for c in x:
        for d in y:
            cd = c | d
            if not _contradictory(cd):
                out.add(cd)
    return _absorb(out)


def _or(x: frozenset, y: frozenset) -> frozenset:
    return _absorb(set(x) | set(y))


def _contradictory(clause) -> bool:
    # p and !p for the same atom in one clause (what a tableau node would reject).
    for a in clause:
        if a[0] == "lit" and ("lit", a[1], not a[2]) in clause:
            return True
    return False


def _absorb(clauses: set) -> frozenset:
    if len(clauses) <= 1:
        return frozenset(clauses)
    ordered = sorted(clauses, key=len)
    kept: list[frozenset] = []
    for c in ordered:
        if not any(k <= c for k in kept):
            kept.append(c)
    return frozenset(kept)


def dnf(g) -> frozenset:
    """DNF of an NNF formula with literals/X/U/R as atoms (nothing evaluated)."""
    op = g[0]
    if op == "true":
        return TRUE
    if op == "false":
        return FALSE
    if op == "and":
        return _and(dnf(g[1]), dnf(g[2]))
    if op == "or":
        return _or(dnf(g[1]), dnf(g[2]))
    return frozenset([frozenset([g])])


class Progressor:
    """prog(obligation, valuation) with memoisation."""

    def __init__(self):
        self._atom_cache: dict = {}
        self._cache: dict = {}

    def prog_atom(self, g, value) -> frozenset:
        key = (g, value.key)
        hit = self._atom_cache.get(key)
        if hit is not None:
            return hit
        op = g[0]
        if op == "lit":
            res = TRUE if value(g[1]) == g[2] else FALSE
        elif op == "true":
            res = TRUE
        elif op == "false":
            res = FALSE
        elif op == "and":
            res = _and(self.prog_atom(g[1], value), self.prog_atom(g[2], value))
        elif op == "or":
            res = _or(self.prog_atom(g[1], value), self.prog_atom(g[2], value))
        elif op == "X":
            res = dnf(g[1])
        elif op == "U":
            res = _or(self.prog_atom(g[2], value),
                      _and(self.prog_atom(g[1], value), frozenset([frozenset([g])])))
        elif op == "R":
            res = _and(self.prog_atom(g[2], value),
                       _or(self.prog_atom(g[1], value), frozenset([frozenset([g])])))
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
                part = _and(part, self.prog_atom(atom, value))
                if not part:
                    break
            res = _or(res, part)
        self._cache[key] = res
        return res


class _Valuation:
    """Truth of atoms right after ``event``, given the fluent values."""

    __slots__ = ("fluent_index", "values", "event", "key")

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


def build_monitor(name: str, formula, fluents: dict[str, Fluent], extension=(),
                  require_box: bool = True) -> LTS:
    """The deterministic safety monitor (with ERROR) of an expanded formula.

    Raises NotSafety for formulas with liveness obligations, and ValueError
    (message for the user) for non-[]-rooted ltl_property formulas."""
    from .fltl import atoms
    g = nnf(formula)
    if has_until(g):
        raise NotSafety(name)
    if require_box and not is_box_rooted(g):
        raise ValueError(
            f"ltl_property {name} is not of the form [](...): MTSA's automaton for such a "
            "formula blocks some actions instead of reaching ERROR, which iterplan does not "
            "reproduce; write it as [](...)")
    names = sorted({a[1] for a in atoms(formula) if a[0] == "fluent"})
    findex = {n: i for i, n in enumerate(names)}
    fl = [fluents[n] for n in names]
    alpha = sorted(monitor_alphabet(formula, fluents, extension))
    prog = Progressor()
    init = (tuple(f.initially for f in fl), dnf(g))
    index = {init: 0}
    states = [init]
    trans: list[dict[str, list[int]]] = []
    k = 0
    while k < len(states):
        values, obligation = states[k]
        k += 1
        out = {}
        for e in alpha:
            nv = tuple(True if e in f.initiating else False if e in f.terminating else v
                       for f, v in zip(fl, values))
            nxt = prog.prog(obligation, _Valuation(findex, nv, e))
            if not nxt:
                out[e] = [ERROR]
                continue
            key = (nv, nxt)
            sid = index.get(key)
            if sid is None:
                sid = index[key] = len(states)
                states.append(key)
            out[e] = [sid]
        trans.append(out)
    return LTS(name, frozenset(alpha), trans, 0)
