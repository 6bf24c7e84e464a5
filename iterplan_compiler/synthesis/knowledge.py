"""MTSA's nonblocking control of a nondeterministic plant: the knowledge game.

MTSA (``TransitionSystemDispatcher.synthesise``, "Checking for Nonblocking LTS
controllers.") solves a ``controller`` composite whose plant is nondeterministic and whose
controllerSpec says ``nonblocking`` with ``NondetControlProblem``:

* the goal fluents are embedded into the plant (``ControllerUtils.embedFluents``);
* ``SubsetConstructionBuilder``: a game state is the set of plant states the controller
  cannot tell apart (its knowledge) after the trace so far; a label enabled in one of them
  leads to the set of all its targets; a set with a member that has no move at all (a
  deadlock or ERROR) has no successor: it is a dead end, losing;
* ``KnowledgeGRGameSolver``: MTSA's GR(1) ranks (one per guarantee, assumptions counted as
  in ``gr1.py``) with another ``best``: the controller must enable, in every member of the
  set, an action (nonblocking in each state it may be in), and the environment takes any
  enabled action. The uncontrollable successors all count; among the controllable ones the
  cheapest are enabled, in rank order, until every member has an enabled action. So
  best = max(rank of every uncontrollable successor,
             max over the members with no uncontrollable action of the least rank of
             their controllable actions' successors);
* the strategy keeps every uncontrollable successor and the rank-respecting controllable
  ones (``KnowledgeGRGameSolver.buildStrategy`` = ``strategy.kept_successors``).

On a deterministic plant every set is a singleton and this is the GR(1) game of
``gr1.py``. The fluent valuation is the same for every member of a set (it depends on the
trace only), so goal membership is per set.
"""

from __future__ import annotations

from collections import deque

from ..budget import exceeded as budget_exceeded
from ..budget import limit as state_budget
from ..lts import ERROR, TAU, SynthesisProblem
from .errors import SynthesisError
from .game import Game, _evaluate, _fluent_masks, goal_fluents
from .gr1 import INF, Ranks, heights


class KnowledgeGame:
    """The subset game: ``game`` (labelled edges, goals) plus, per set, the members'
    controllable labels for the members that have no uncontrollable move."""

    def __init__(self, game: Game, needy: list[list[frozenset[str]]], preds: list[list[int]]):
        self.game = game
        self.needy = needy
        self.preds = preds
        self.embedded_states = 0


def build_knowledge_game(problem: SynthesisProblem) -> KnowledgeGame:
    """Embed the goal fluents into the plant and build the subset construction."""
    plant = problem.plant
    if any(TAU in row for row in plant.trans):
        raise SynthesisError(f"plant of {problem.name} has tau moves: the knowledge game "
                             "takes a tau-free plant")
    names = goal_fluents(problem)
    fluents = [problem.fluents[f] for f in names]
    alphabet, free, keep, setm, init_val = _fluent_masks(plant, fluents)
    controllable = frozenset(problem.controllable)
    free_sorted = sorted(free)

    def moves(small):
        """{label: targets} of one small state (plant state, valuation)."""
        p, v = small
        if p == ERROR:
            return {}
        out: dict[str, set] = {}
        for label, ts in plant.trans[p].items():
            v2 = (v & keep[label]) | setm[label]
            out[label] = {(t, 0) if t == ERROR else (t, v2) for t in ts}
        for label in free_sorted:
            out.setdefault(label, set()).add((p, (v & keep[label]) | setm[label]))
        return out

    start = frozenset([(plant.initial, init_val)])
    ids = {start: 0}
    sets = [start]
    out: list[list[tuple[str, int]]] = []
    needy: list[list[frozenset[str]]] = []
    budget = state_budget()
    k = 0
    while k < len(sets):
        if len(sets) > budget:
            raise budget_exceeded("the knowledge game", len(sets), budget)
        members = [moves(small) for small in sorted(sets[k])]
        k += 1
        edges: list[tuple[str, int]] = []
        out.append(edges)
        if any(not m for m in members):
            needy.append([])
            continue          # isDeadlockSet: a member that cannot move
        needy.append([frozenset(m) for m in members
                      if all(label in controllable for label in m)])
        for label in sorted(set().union(*members)):
            target = frozenset().union(*(m.get(label, ()) for m in members))
            t = ids.get(target)
            if t is None:
                t = ids[target] = len(sets)
                sets.append(target)
            edges.append((label, t))
    kg = _as_game(problem, names, sets, out, needy, alphabet, controllable, free)
    kg.embedded_states = _count_embedded(start, moves)
    return kg


def _count_embedded(start: frozenset, moves) -> int:
    """States of the plant with the goal fluents embedded (what MTSA reports as its
    "Game states" on this path, before the subset construction)."""
    seen = set(start)
    todo = list(start)
    while todo:
        for targets in moves(todo.pop()).values():
            for t in targets:
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
    return len(seen)


def _as_game(problem, names, sets, out, needy, alphabet, controllable, free) -> KnowledgeGame:
    n = len(sets)
    valuation = [next(iter(s))[1] for s in sets]
    preds: list[list[int]] = [[] for _ in range(n)]
    succ, is_env = [], []
    for s, edges in enumerate(out):
        unc = sorted({t for a, t in edges if a not in controllable})
        ctrl = sorted({t for a, t in edges if a in controllable})
        succ.append(unc or ctrl)
        is_env.append(bool(unc))
        for t in {t for _, t in edges}:
            preds[t].append(s)
    pred_game: list[list[int]] = [[] for _ in range(n)]
    for s in range(n):
        for t in succ[s]:
            pred_game[t].append(s)

    def membership(goals, default_name):
        if not goals:
            return [[True] * n], [default_name]
        return [_evaluate(g.formula, names, valuation) for g in goals], [g.name for g in goals]

    a_sets, a_names = membership(problem.assumptions, "TRUE")
    g_sets, g_names = membership(problem.guarantees, "TRUE")
    failures = None
    if problem.failures:
        f_sets = [_evaluate(g.formula, names, valuation) for g in problem.failures]
        failures = [any(col) for col in zip(*f_sets)]
    errors = [s for s, members in enumerate(sets) if any(p == ERROR for p, _ in members)]
    game = Game(init=0, plant_state=[min(p for p, _ in m) for m in sets], valuation=valuation,
                out=out, succ=succ, pred=pred_game, is_env=is_env, assumptions=a_sets,
                guarantees=g_sets, assumption_names=a_names, guarantee_names=g_names,
                alphabet=alphabet, controllable=controllable, fluent_names=names,
                error=errors[0] if errors else None, free_actions=free, failures=failures)
    return KnowledgeGame(game, needy, preds)


def solve_knowledge_ranks(kg: KnowledgeGame) -> Ranks:
    """The least fixpoint of ``KnowledgeGRGameSolver.best`` (worklist, as ``gr1.py``)."""
    game = kg.game.rank_game()          # a failure counts as a visit of every guarantee
    n, n_g, m = game.n, len(game.guarantees), len(game.assumptions)
    tops = [h * m for h in heights(game)]
    g_sets, a_sets = game.guarantees, game.assumptions
    ctrl_target = [{a: t for a, t in edges if a in game.controllable} for edges in game.out]
    unc_targets = [[t for a, t in edges if a not in game.controllable] for edges in game.out]
    r = [[0] * n for _ in range(n_g)]
    queued = [bytearray(n) for _ in range(n_g)]
    work: deque[tuple[int, int]] = deque()

    def push(s: int, j: int) -> None:
        if not queued[j][s]:
            queued[j][s] = 1
            work.append((s, j))

    def make_losing(s: int) -> None:
        for j in range(n_g):
            r[j][s] = INF
        for p in kg.preds[s]:
            for j in range(n_g):
                push(p, j)

    def value(s: int, rank: list[int]) -> int:
        b = max((rank[t] for t in unc_targets[s]), default=0)
        targets = ctrl_target[s]
        for labels in kg.needy[s]:
            b = max(b, min(rank[targets[a]] for a in labels))
        return b

    for s in range(n):
        if not game.out[s]:
            make_losing(s)
    for s in range(n):
        if game.out[s] and a_sets[0][s]:
            for j in range(n_g):
                if not g_sets[j][s]:
                    push(s, j)
    while work:
        s, j = work.popleft()
        queued[j][s] = 0
        current = r[j][s]
        if current == INF:
            continue
        if g_sets[j][s]:
            b = value(s, r[(j + 1) % n_g])
            b = INF if b == INF else 0
        else:
            b = value(s, r[j])
            if b != INF and a_sets[b % m][s]:
                b += 1
                if b >= tops[j]:
                    b = INF
        if b > current:
            if b == INF:
                make_losing(s)
            else:
                r[j][s] = b
                for p in kg.preds[s]:
                    push(p, j)
    return Ranks(r=r, heights=heights(game), m=m)


def solve_knowledge(problem: SynthesisProblem) -> tuple[Game, Ranks, int]:
    """(the subset game, its ranks, the embedded plant's size): r[0][init] finite means
    realizable, and ``strategy.build_controller`` on the game gives MTSA's controller."""
    kg = build_knowledge_game(problem)
    return kg.game, solve_knowledge_ranks(kg), kg.embedded_states
