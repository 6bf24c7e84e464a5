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

1. the tableau as MTSA's is built, on the propositions themselves: each edge requires a set
   of literals (its guard) and leads to a clause of obligations; an edge is dropped when
   another one from the same clause has a subset of its guard, of its obligations and of
   the untils it postpones (LTL2Buchi's redundancy removal; per concrete valuation this
   would drop more than MTSA does: in ``[](a -> (b U c))`` the edge that keeps ``!b R !c``
   pending only needs ``a && !c`` and so survives, and MTSA refuses the formula);
2. an accepting strongly connected component has an inner edge and, for each until of
   !phi, an inner edge that does not postpone it (generalised Buchi acceptance); the empty
   clause (true) is the sink and does not count;
3. the clauses the fluents' runs over alpha(phi) reach from !phi, an edge taken when the
   valuation after the event satisfies its guard (MTSA's composition);
4. phi is safety-only when no reached clause lies in an accepting component of 2.

When it is, the monitor of ``monitor.py`` (progression of phi to false) is MTSA's
automaton (makeSafety: the sink becomes ERROR): its game sizes are MTSA's on the corpus.
"""

from __future__ import annotations

from itertools import product

from ..graphs import sccs
from ..lts import Fluent
from .monitor import Nodes, monitor_alphabet, nnf

# Beyond this many tableau edges the test is not attempted (the formula is refused).
MAX_EDGES = 400_000


class TooLargeToCheck(Exception):
    """The tableau of !phi is too large for the test: the formula stays refused."""


class _Tableau:
    """The tableau of !phi as MTSA's is built: edges labelled with the literals they
    require (a guard, a partial valuation), each leading to a clause of obligations and
    telling which untils it postpones."""

    def __init__(self, nodes: Nodes):
        self.nodes = nodes
        self._cache: dict = {}

    def guards(self, n: int) -> list[frozenset]:
        """The literal sets whose disjunction is propositional node ``n``."""
        nodes = self.nodes
        op = nodes.op[n]
        if op == "lit":
            return [frozenset([n])]
        if op == "true":
            return [frozenset()]
        if op == "false":
            return []
        a, b = nodes.args[n]
        if op == "or":
            return self.guards(a) + self.guards(b)
        return [g | h for g in self.guards(a) for h in self.guards(b)
                if not nodes.contradictory(g | h)]

    def branches(self, n: int) -> list[tuple[frozenset, frozenset, frozenset]]:
        """(clause, postponed untils, guard) for each way node ``n`` can hold from here."""
        nodes = self.nodes
        if nodes.prop[n]:
            return [(frozenset(), frozenset(), g) for g in self.guards(n)]
        op, args = nodes.op[n], nodes.args[n]
        if op == "and":
            return self._conj([self.branches(args[0]), self.branches(args[1])])
        if op == "or":
            return self.branches(args[0]) + self.branches(args[1])
        if op == "X":
            return [(c, frozenset(), frozenset()) for c in nodes.dnf(args[0])]
        if op == "U":
            # a U b: b now (fulfilled), or a now and a U b again (postponed).
            later = [(c | {n}, p | {n}, g) for c, p, g in self.branches(args[0])]
            return self.branches(args[1]) + later
        if op == "R":
            # a R b: b now, and either a now (released) or a R b again.
            again = [(frozenset([n]), frozenset(), frozenset())]
            return self._conj([self.branches(args[1]), self.branches(args[0]) + again])
        raise ValueError(op)

    def _conj(self, parts: list) -> list[tuple[frozenset, frozenset, frozenset]]:
        out = []
        contradictory = self.nodes.contradictory
        for combo in product(*parts):
            clause = frozenset().union(*(c for c, _, _ in combo))
            guard = frozenset().union(*(g for _, _, g in combo))
            if not contradictory(clause) and not contradictory(guard):
                out.append((clause, frozenset().union(*(p for _, p, _ in combo)), guard))
        return out

    def successors(self, clause: frozenset) -> list[tuple[frozenset, frozenset, frozenset]]:
        """Every edge out of ``clause``: (next clause, postponed untils, guard)."""
        hit = self._cache.get(clause)
        if hit is None:
            hit = self._cache[clause] = _absorb(self._conj([self.branches(a) for a in clause]))
        return hit


def _absorb(edges: list) -> list:
    """Drop an edge when another one is enabled whenever it is (a subset of its guard) and
    leads to a subset of its obligations postponing a subset of its untils: it accepts
    every word the dropped one does (the redundancy LTL2Buchi removes: syntactic
    implication in the tableau, SuperSetReduction; Giannakopoulou and Lerda, FORTE 2002)."""
    unique = sorted(set(edges), key=lambda e: (len(e[0]) + len(e[1]) + len(e[2])))
    kept: list = []
    for c, p, g in unique:
        if not any(kc <= c and kp <= p and kg <= g for kc, kp, kg in kept):
            kept.append((c, p, g))
    return kept


class _FluentValuation:
    """The propositions right after ``event``, given the fluent values."""

    __slots__ = ("_event", "_values", "_index")

    def __init__(self, index, values, event):
        self._index, self._values, self._event = index, values, event

    def __call__(self, atom) -> bool:
        if atom[0] == "fluent":
            return self._values[self._index[atom[1]]]
        return self._event in atom[1]


def is_safety_only(formula, fluents: dict[str, Fluent], extension=()) -> bool:
    """MTSA's ``isSafetyOnly`` for the automaton of !formula (see the module docstring).

    Raises TooLargeToCheck when the tableau has too many edges."""
    nodes = Nodes()
    root = nodes.intern(nnf(formula, False))
    tableau = _Tableau(nodes)
    start = list(nodes.dnf(root))
    accepting = _accepting_clauses(tableau, start)
    if not accepting:
        return True
    return not (_reached_clauses(tableau, start, formula, fluents, extension) & accepting)


def _accepting_clauses(tableau: _Tableau, start) -> set[frozenset]:
    """Clauses in accepting components of !phi's tableau (every guard allowed)."""
    edges: dict[frozenset, list[tuple[frozenset, frozenset, frozenset]]] = {}
    todo = list(dict.fromkeys(start))
    count = 0
    while todo:
        c = todo.pop()
        if c in edges:
            continue
        out = edges[c] = tableau.successors(c)
        count += len(out)
        if count > MAX_EDGES:
            raise TooLargeToCheck()
        todo.extend(t for t, _, _ in out if t not in edges)
    untils = {a for c in edges for a in c if tableau.nodes.op[a] == "U"}
    result: set[frozenset] = set()
    for scc in _sccs(edges):
        if scc == {frozenset()}:
            continue                      # the sink (true): MTSA's one terminal accepting state
        inner = [(t, p) for c in scc for t, p, _ in edges[c] if t in scc]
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
            value = _FluentValuation(index, nv, e)
            for succ, _, guard in tableau.successors(clause):
                if not all(tableau.nodes.holds(lit, value) for lit in guard):
                    continue
                if (nv, succ) not in seen:
                    seen.add((nv, succ))
                    todo.append((nv, succ))
                    if len(seen) > MAX_EDGES:
                        raise TooLargeToCheck()
    return {c for _, c in seen}


def _sccs(edges: dict) -> list[set]:
    """Strongly connected components of the tableau (``edges``: node -> [(target, ...), ...])."""
    return [set(c) for c in sccs(edges, lambda v: [t for t, *_ in edges[v]])]

