"""Is an ``ltl_property`` with an until a safety property the way MTSA decides it?

MTSA (``ltsa/lts/ltl/AssertDefinition.compile``) builds the Buchi automaton of !phi (its
tableau, then the LTL2Buchi reductions, among them ``SCCReduction``, which keeps the
accepting mark only on states of accepting strongly connected components), composes it
with the fluents' processes (only the states the fluents' runs reach are kept), minimises
it and accepts the formula as safety when ``CompactState.isSafetyOnly`` holds: the
automaton has no accepting state, or exactly one, and that one is terminal (it only loops:
the "true" sink of the tableau). Any other accepting state means that some infinite run
violates phi without ever reaching the sink (the violation has no finite witness), and
MTSA stops with "LTL constraint must be safety".

The same test on iterplan's own tableau of !phi (Gerth, Peled, Vardi, Wolper, "Simple
on-the-fly automatic verification of linear temporal logic", PSTV 1995, by formula
progression on the DNF obligations of ``monitor.py``):

1. over every valuation of phi's propositions (the level where MTSA's tableau and its
   reductions work), the clauses of !phi and their successors; an accepting strongly
   connected component is one with an inner edge and, for each until of !phi, an inner edge
   that does not postpone it (generalised Buchi acceptance); the empty clause (true) is the
   sink and does not count;
2. the clauses the fluents' runs over alpha(phi) reach from !phi (MTSA's composition);
3. phi is safety-only when no reached clause lies in an accepting component of 1.

When it is, the monitor of ``monitor.py`` (progression of phi to false) is MTSA's
automaton (makeSafety: the sink becomes ERROR): its game sizes are MTSA's on the corpus.
"""

from __future__ import annotations

from itertools import product

from ..lts import Fluent
from .monitor import Nodes, monitor_alphabet, nnf

# Beyond this many propositions (2**n valuations per clause) the test is not attempted.
MAX_PROPOSITIONS = 12
# Beyond this many tableau edges the test is not attempted (the formula is refused).
MAX_EDGES = 400_000


class TooLargeToCheck(Exception):
    """The tableau of !phi is too large for the test: the formula stays refused."""


class _Tableau:
    """Successor clauses of !phi's clauses, with the untils each edge postpones."""

    def __init__(self, nodes: Nodes):
        self.nodes = nodes
        self._cache: dict = {}

    def branches(self, n: int, value) -> list[tuple[frozenset, frozenset]]:
        """(clause, postponed untils) for each way node ``n`` can hold from this position."""
        nodes = self.nodes
        if nodes.prop[n]:
            return [(frozenset(), frozenset())] if nodes.holds(n, value) else []
        op, args = nodes.op[n], nodes.args[n]
        if op == "and":
            return self._conj([self.branches(args[0], value), self.branches(args[1], value)])
        if op == "or":
            return self.branches(args[0], value) + self.branches(args[1], value)
        if op == "X":
            return [(c, frozenset()) for c in nodes.dnf(args[0])]
        if op == "U":
            # a U b: b now (fulfilled), or a now and a U b again (postponed).
            later = [(c | {n}, p | {n}) for c, p in self.branches(args[0], value)]
            return self.branches(args[1], value) + later
        if op == "R":
            # a R b: b now, and either a now (released) or a R b again.
            return self._conj([self.branches(args[1], value),
                               self.branches(args[0], value) + [(frozenset([n]), frozenset())]])
        raise ValueError(op)

    def _conj(self, parts: list) -> list[tuple[frozenset, frozenset]]:
        out = []
        for combo in product(*parts):
            clause = frozenset().union(*(c for c, _ in combo))
            if not self.nodes.contradictory(clause):
                out.append((clause, frozenset().union(*(p for _, p in combo))))
        return out

    def successors(self, clause: frozenset, value) -> list[tuple[frozenset, frozenset]]:
        """Every successor of ``clause`` under the valuation, with its postponed untils."""
        key = (clause, value.key)
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = _absorb(self._conj([self.branches(a, value)
                                                         for a in clause]))
        return hit


def _absorb(succs: list[tuple[frozenset, frozenset]]) -> list[tuple[frozenset, frozenset]]:
    """Drop a successor when another one has a subset of its obligations and of its
    postponed untils: it accepts every word the dropped one does, no later (the superset
    reduction of LTL2Buchi, Giannakopoulou and Lerda, FORTE 2002)."""
    unique = sorted(set(succs), key=lambda s: (len(s[0]), len(s[1])))
    kept: list[tuple[frozenset, frozenset]] = []
    for c, p in unique:
        if not any(kc <= c and kp <= p for kc, kp in kept):
            kept.append((c, p))
    return kept


class _Assignment:
    """A valuation of the propositions themselves (MTSA's tableau level)."""

    __slots__ = ("key", "_true")

    def __init__(self, true_atoms: frozenset):
        self._true = true_atoms
        self.key = ("p", true_atoms)

    def __call__(self, atom) -> bool:
        return atom in self._true


class _FluentValuation:
    """The propositions right after ``event``, given the fluent values."""

    __slots__ = ("key", "_event", "_values", "_index")

    def __init__(self, index, values, event):
        self._index, self._values, self._event = index, values, event
        self.key = ("f", values, event)

    def __call__(self, atom) -> bool:
        if atom[0] == "fluent":
            return self._values[self._index[atom[1]]]
        return self._event in atom[1]


def is_safety_only(formula, fluents: dict[str, Fluent], extension=()) -> bool:
    """MTSA's ``isSafetyOnly`` for the automaton of !formula (see the module docstring).

    Raises TooLargeToCheck when the formula has too many propositions or clauses."""
    from .fltl import atoms
    props = sorted(set(atoms(formula)), key=repr)
    if len(props) > MAX_PROPOSITIONS:
        raise TooLargeToCheck()
    nodes = Nodes()
    root = nodes.intern(nnf(formula, False))
    tableau = _Tableau(nodes)
    start = list(nodes.dnf(root))
    accepting = _accepting_clauses(tableau, start, props)
    if not accepting:
        return True
    return not (_reached_clauses(tableau, start, formula, fluents, extension) & accepting)


def _accepting_clauses(tableau: _Tableau, start, props) -> set[frozenset]:
    """Clauses in accepting components of !phi's tableau over every valuation."""
    valuations = [_Assignment(frozenset(p for p, bit in zip(props, bits) if bit))
                  for bits in product((False, True), repeat=len(props))]
    edges: dict[frozenset, list[tuple[frozenset, frozenset]]] = {}
    todo = list(dict.fromkeys(start))
    count = 0
    while todo:
        c = todo.pop()
        if c in edges:
            continue
        out = edges[c] = []
        for v in valuations:
            for succ in tableau.successors(c, v):
                out.append(succ)
                if succ[0] not in edges:
                    todo.append(succ[0])
            count += len(out)
            if count > MAX_EDGES:
                raise TooLargeToCheck()
    untils = {a for c in edges for a in c if tableau.nodes.op[a] == "U"}
    result: set[frozenset] = set()
    for scc in _sccs(edges):
        if scc == {frozenset()}:
            continue                      # the sink (true): MTSA's one terminal accepting state
        inner = [(t, p) for c in scc for t, p in edges[c] if t in scc]
        if not inner:
            continue                      # transient: SCCReduction clears its mark
        if all(any(u not in p for _, p in inner) for u in untils):
            result |= scc
    return result


def _reached_clauses(tableau, start, formula, fluents, extension) -> set[frozenset]:
    """The clauses of !phi the fluents' runs over alpha(phi) reach (MTSA's composition)."""
    from .fltl import atoms
    names = sorted({a[1] for a in atoms(formula) if a[0] == "fluent"})
    index = {n: i for i, n in enumerate(names)}
    fl = [fluents[n] for n in names]
    events = sorted(monitor_alphabet(formula, fluents, extension))
    effects = {e: tuple((i, e in f.initiating) for i, f in enumerate(fl)
                        if e in f.initiating or e in f.terminating) for e in events}
    init = tuple(f.initially for f in fl)
    seen = {(init, c) for c in start}
    todo = list(seen)
    while todo:
        values, clause = todo.pop()
        for e in events:
            nv = list(values)
            for i, v in effects[e]:
                nv[i] = v
            nv = tuple(nv)
            for succ, _ in tableau.successors(clause, _FluentValuation(index, nv, e)):
                if (nv, succ) not in seen:
                    seen.add((nv, succ))
                    todo.append((nv, succ))
                    if len(seen) > MAX_EDGES:
                        raise TooLargeToCheck()
    return {c for _, c in seen}


def _sccs(edges: dict) -> list[set]:
    """Strongly connected components (Tarjan, iterative)."""
    index: dict = {}
    low: dict = {}
    on_stack: set = set()
    stack: list = []
    out: list[set] = []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            advanced = False
            for w, _ in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(edges[w])))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                out.append(comp)
    return out

