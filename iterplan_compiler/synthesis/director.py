"""MTSA's monolithic nonblocking director, used for ``monolithicDirector`` with ``disturbances``.

MTSA (``DirectedControllerSynthesisMonolithicDirector``) implements Huang and Kumar,
"Directed control of discrete event systems for safety and nonblocking", IEEE T-ASE 2008:
a *director* enables at most one controllable event per state, and in the states of X_e it
must enable one. With ``disturbances`` (uncontrollable events that may or may not happen),
X_e also holds the states whose only uncontrollable events are disturbances: there the
director must still act. The builtin's supervisor fixpoint (``nonblocking.py``) has no X_e,
so a spec with disturbances is solved here, step by step as MTSA does:

* X_e = marked, non-terminal states without uncontrollable events, and states with a
  controllable event whose uncontrollable events are all disturbances;
* ``forcedToLeave(s, G)``: an uncontrollable event of s leaves G, or s is in X_e and no
  controllable event of s stays in G;
* SLINs (algorithm 5): the greatest subset of the legal states where no state is forced to
  leave, split into strongly connected components; a component with a marked state that no
  state is forced to leave is a SLIN, one with a marked state that is not is split again;
* SLAs (algorithm 6): the states that controllably stay in X and reach the attracting set
  X_r, by components, each attractable one an SLA, the others split again;
* algorithm 4: the SLINs, then layers of SLAs attracted to what is already solved, until
  the director acts in the initial state (realizable) or no SLA is left (unrealizable).

The director picks one controllable event per state: MTSA takes the last one its hash set
yields, this port the first by label, so the director may differ from MTSA's; the verdict
does not depend on that choice. States are those of ``NonblockingGame`` (the plant with the
marked bit); the plant's unreachable states never change the initial state's outcome.
"""

from __future__ import annotations

import time

from ..graphs import sccs
from ..lts import LTS, SynthesisProblem
from .nonblocking import NonblockingGame


class _Director:
    def __init__(self, game: NonblockingGame, controllable: frozenset[str],
                 disturbances: frozenset[str]):
        self.g = game
        self.ctrl = controllable
        n = game.n
        self.preds: list[set[int]] = [set() for _ in range(n)]
        for s in range(n):
            for _, t in game.out[s]:
                self.preds[t].add(s)
        self.illegal = {s for s in range(n) if game.is_error(s)}
        self.x_e = set()
        for s in range(n):
            unc = [a for a, _ in game.out[s] if a not in controllable]
            has_ctrl = any(a in controllable for a, _ in game.out[s])
            if (game.marked(s) and game.out[s] and not unc) or \
                    (has_ctrl and unc and all(a in disturbances for a in unc)):
                self.x_e.add(s)
        self.moves: dict[int, dict[str, int]] = {}

    # ------------------------------------------------------------------ predicates
    def forced_to_leave(self, s: int, good: set[int]) -> bool:
        ctrl_in = False
        for a, t in self.g.out[s]:
            if a not in self.ctrl:
                if t not in good:
                    return True
            elif t in good:
                ctrl_in = True
        return s in self.x_e and not ctrl_in

    def reaching(self, targets: set[int], stay: set[int]) -> set[int]:
        """``predecesorsOfIn``: the targets and the states of ``stay`` that reach them
        inside ``stay``."""
        seen = set(targets)
        todo = list(targets)
        while todo:
            t = todo.pop()
            for p in self.preds[t]:
                if p in stay and p not in seen:
                    seen.add(p)
                    todo.append(p)
        return seen

    def sccs(self, states: set[int]) -> list[set[int]]:
        """Strongly connected components of the subgraph on ``states`` (Tarjan)."""
        out = self.g.out
        return [set(c) for c in sccs(sorted(states), lambda v: [t for _, t in out[v]])]

    # ------------------------------------------------------------------ SLINs and SLAs
    def slins(self, states: set[int], found: list[set[int]]) -> None:
        """Algorithm 5 (``getSLINsof``)."""
        states -= self.illegal
        changed = True
        while changed:
            changed = False
            for s in sorted(states):
                if self.forced_to_leave(s, states):
                    states.discard(s)
                    changed = True
        for comp in self.sccs(states):
            if any(self.g.marked(s) for s in comp):
                if not any(self.forced_to_leave(s, comp) for s in comp):
                    found.append(comp)
                else:
                    self.slins(comp, found)

    def slas(self, x: set[int], x_r: set[int], found: list[set[int]]) -> None:
        """Algorithm 6 (``getSLAsof``)."""
        x -= self.illegal
        previous = -1
        while previous != len(x):
            previous = len(x)
            x &= self.reaching(x_r, x)
            stay = x | x_r
            for s in sorted(x):
                if self.forced_to_leave(s, stay):
                    stay.discard(s)
                    x.discard(s)
        for comp in self.sccs(x):
            aux = comp | x_r
            if not any(self.forced_to_leave(s, aux) for s in comp) and \
                    comp <= self.reaching(x_r, aux):
                found.append(comp)
            else:
                self.slas(comp, x_r, found)

    # ------------------------------------------------------------------ the director
    def add(self, s: int, label: str, t: int) -> None:
        self.moves.setdefault(s, {})[label] = t

    def layers(self, mono: set[int], x_k: set[int], x_prev: set[int], x_pico: set[int]) -> None:
        """``fromSupervisorToDirector``: one controllable event per state, towards the
        previous layer if it can, else inside the component."""
        mono = set(mono)
        while mono:
            for s in sorted(x_k):
                to_prev = to_pico = None
                for a, t in self.g.out[s]:
                    if a in self.ctrl:
                        if t in x_pico and to_pico is None:
                            to_pico = (a, t)
                        if t in x_prev and to_prev is None:
                            to_prev = (a, t)
                choice = to_prev or to_pico
                if choice is not None:
                    self.add(s, *choice)
            mono -= x_k
            x_prev = x_k
            x_k = {p for t in x_k for p in self.preds[t] if p in mono}

    def algorithm2(self, slin: set[int]) -> None:
        for s in slin:
            self.moves.setdefault(s, {})
            for a, t in self.g.out[s]:
                if a not in self.ctrl:
                    self.add(s, a, t)
        self.layers(slin, {s for s in slin if self.g.marked(s)}, set(), slin)

    def algorithm3(self, sla: set[int], x_r: set[int]) -> None:
        x_k = set()
        for s in sla:
            self.moves.setdefault(s, {})
            for a, t in self.g.out[s]:
                if a not in self.ctrl:
                    self.add(s, a, t)
                if t in x_r:
                    x_k.add(s)
        self.layers(sla, x_k, x_r, sla)

    def algorithm4(self) -> bool:
        """True when a nonblocking director exists (it acts in the initial state)."""
        found: list[set[int]] = []
        self.slins(set(range(self.g.n)), found)
        if not found:
            return False
        solved: set[int] = set()
        for slin in found:
            self.algorithm2(slin)
            solved |= slin
        rest = set(range(self.g.n))
        while True:
            if self.moves.get(0):
                return True
            rest -= solved
            slas: list[set[int]] = []
            self.slas(set(rest), solved, slas)
            if not slas:
                return False
            for sla in slas:
                self.algorithm3(sla, solved)
            for sla in slas:
                solved |= sla


def solve_director(problem: SynthesisProblem, disturbances: frozenset[str]):
    """Verdict and director of a ``monolithicDirector`` marking problem with disturbances."""
    from .api import SynthesisResult

    started = time.perf_counter()
    game = NonblockingGame(problem)
    director = _Director(game, frozenset(problem.controllable), frozenset(disturbances))
    realizable = director.algorithm4()
    stats = {"plant_states": problem.plant.n_states, "game_states": game.n,
             "seconds": round(time.perf_counter() - started, 6)}
    warnings = list(problem.warnings) + [
        "monolithicDirector with disturbances: MTSA's director algorithm (Huang and Kumar); "
        "the director picks one controllable event per state, maybe another than MTSA's"]
    if not realizable:
        return SynthesisResult(problem.name, "unrealizable", None, frozenset(problem.controllable),
                               stats, failing_goal="nonblocking director: none exists",
                               warnings=warnings)
    return SynthesisResult(problem.name, "realizable", _as_lts(director, problem),
                           frozenset(problem.controllable), stats, warnings=warnings)


def _as_lts(director: _Director, problem: SynthesisProblem) -> LTS:
    """The director's moves reachable from the initial state, renumbered."""
    index = {0: 0}
    order = [0]
    trans: list[dict[str, list[int]]] = [{}]
    k = 0
    while k < len(order):
        s = order[k]
        for label, t in sorted(director.moves.get(s, {}).items()):
            if t not in index:
                index[t] = len(order)
                order.append(t)
                trans.append({})
            trans[index[s]][label] = [index[t]]
        k += 1
    return LTS(problem.name, problem.plant.alphabet, trans, 0)
