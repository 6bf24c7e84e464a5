"""Nonblocking supervisory control: controllerSpec ``marking`` with ``nonblocking``.

MTSA solves ``heuristic`` and ``monolithicDirector`` composites with a marking goal by
directed controller synthesis (DCS: Ciolek, D'Ippolito, Pozanco, Sardiña, "Multi-tier
automated planning for adaptive behavior", ICAPS 2020; docs/mtsa-dialect-extensions.md
§1). The objective is Ramadge and Wonham's nonblocking control (Ramadge, Wonham,
"Supervisory control of a class of discrete event processes", SIAM J. Control Optim.
1987): the controlled plant never reaches ERROR, never disables an uncontrollable
event, and from every reachable state a marked state stays *reachable* (a path exists;
the environment is not assumed to cooperate, but it is not assumed hostile about
loops either, unlike GR(1)'s []<>marked).

The builtin solves it monolithically with the classic fixpoint on the plant composed
with MTSA's ``Goal`` fluent (initiated by the marked actions, terminated by every other
action, initially false; a state is marked when it was entered by a marked action):

    Z := every state but ERROR
    repeat  Y := the states of Z from which a marked state of Z is reachable inside Z
            Z := the largest subset of Y closed under uncontrollable successors in which
                 every state keeps a move (a dead end loses, marked or not, as in DCS)
    until Z is stable;   realizable iff the initial state is in Z.

The controller is the supremal (maximally permissive) one: every transition inside Z.
DCS returns some other winning controller found by its search; the verdict is the same
(the supremal supervisor exists iff some nonblocking supervisor does), the controller
may differ, so compare by verdict and by the nonblocking property, not by traces.
"""

from __future__ import annotations

import time
from collections import deque

from ..lts import ERROR, LTS, SynthesisProblem
from .errors import SynthesisError


class NonblockingGame:
    """The plant x Goal-fluent product, explicit: state k is (plant state, marked bit)."""

    def __init__(self, problem: SynthesisProblem):
        plant = problem.plant
        marking = problem.marking or frozenset()
        self.controllable = frozenset(problem.controllable)
        self.key: list[tuple[int, bool]] = [(plant.initial, False)]
        ids = {self.key[0]: 0}
        self.out: list[list[tuple[str, int]]] = []
        k = 0
        while k < len(self.key):
            p, _ = self.key[k]
            k += 1
            row: list[tuple[str, int]] = []
            self.out.append(row)
            if p == ERROR:
                continue
            for label, targets in sorted(plant.trans[p].items()):
                if len(targets) != 1 or label == "tau":
                    raise SynthesisError(f"plant of {problem.name} is not deterministic and "
                                         f"tau-free at state {p} ({label!r})")
                nxt = (targets[0], label in marking)
                if nxt[0] == ERROR:
                    nxt = (ERROR, False)
                t = ids.get(nxt)
                if t is None:
                    t = ids[nxt] = len(self.key)
                    self.key.append(nxt)
                row.append((label, t))
        self.n = len(self.key)

    def marked(self, s: int) -> bool:
        return self.key[s][1]

    def is_error(self, s: int) -> bool:
        return self.key[s][0] == ERROR


def winning_region(game: NonblockingGame) -> list[bool]:
    """The supremal controllable nonblocking region Z (the fixpoint of the module doc)."""
    n = game.n
    preds: list[list[int]] = [[] for _ in range(n)]
    for s in range(n):
        for _, t in game.out[s]:
            preds[t].append(s)
    z = [not game.is_error(s) for s in range(n)]
    while True:
        # Y: backward reachability from the marked states of Z, inside Z.
        y = [False] * n
        queue = deque(s for s in range(n) if z[s] and game.marked(s))
        for s in queue:
            y[s] = True
        while queue:
            t = queue.popleft()
            for s in preds[t]:
                if z[s] and not y[s]:
                    y[s] = True
                    queue.append(s)
        # Largest subset of Y closed under uncontrollable successors and without dead
        # ends: a state left with no move inside the set is a deadlock of the controlled
        # plant, which loses even when marked (MTSA: test51DefensaTesis is unrealizable).
        def losing(s: int) -> bool:
            return not any(y[t] for _, t in game.out[s]) or any(
                not y[t] for a, t in game.out[s] if a not in game.controllable)

        bad = deque(s for s in range(n) if y[s] and losing(s))
        while bad:
            s = bad.popleft()
            if not y[s]:
                continue
            y[s] = False
            for p in preds[s]:
                if y[p] and losing(p):
                    bad.append(p)
        if y == z:
            return z
        z = y


def solve_nonblocking(problem: SynthesisProblem):
    """Verdict and supremal controller of a marking problem (``problem.marking`` set)."""
    from .api import SynthesisResult

    started = time.perf_counter()
    game = NonblockingGame(problem)
    z = winning_region(game)
    stats = {"plant_states": problem.plant.n_states, "game_states": game.n}
    warnings = list(problem.warnings)
    if not z[0]:
        stats["seconds"] = round(time.perf_counter() - started, 6)
        return SynthesisResult(problem.name, "unrealizable", None, frozenset(problem.controllable),
                               stats, failing_goal="nonblocking: a marked state stays reachable",
                               warnings=warnings)
    controller = _supervisor(game, z, problem)
    stats["seconds"] = round(time.perf_counter() - started, 6)
    return SynthesisResult(problem.name, "realizable", controller, frozenset(problem.controllable),
                           stats, warnings=warnings)


def _supervisor(game: NonblockingGame, z: list[bool], problem: SynthesisProblem) -> LTS:
    index = {0: 0}
    order = [0]
    trans: list[dict[str, list[int]]] = [{}]
    queue = deque([0])
    while queue:
        s = queue.popleft()
        for label, t in game.out[s]:
            if not z[t]:
                continue
            if t not in index:
                index[t] = len(order)
                order.append(t)
                trans.append({})
                queue.append(t)
            trans[index[s]][label] = [index[t]]
    return LTS(problem.name, problem.plant.alphabet, trans, 0)


def is_nonblocking(problem: SynthesisProblem, controller: LTS) -> bool:
    """From every reachable state of controller || plant a marked state is reachable
    (states entered by a marked action count as marked). An independent check."""
    plant, marking = problem.plant, problem.marking or frozenset()
    start = (controller.initial, plant.initial, False)
    seen = {start: []}
    order = [start]
    for c, p, _ in order:
        if p == ERROR:
            return False
        for label, (pt,) in plant.trans[p].items():
            ct = controller.trans[c].get(label) if label in controller.alphabet else [c]
            if not ct:
                continue
            nxt = (ct[0], pt, label in marking)
            seen[(c, p, _)].append(nxt)
            if nxt not in seen:
                seen[nxt] = []
                order.append(nxt)
    back: dict = {s: [] for s in order}
    for s in order:
        for t in seen[s]:
            back[t].append(s)
    can = {s for s in order if s[2]}
    queue = deque(can)
    while queue:
        t = queue.popleft()
        for s in back[t]:
            if s not in can:
                can.add(s)
                queue.append(s)
    return len(can) == len(order)
