"""The GR(1) game graph that MTSA solves for a deterministic plant.

References (docs/mtsa-semantics.md):
  §4.2  embedding: plant || one 2-state LTS per goal fluent, reachable part
        (``ControllerUtils.embedFluents``), including the t8 pitfall: an action of a
        goal fluent outside the plant alphabet is a free move of the fluent LTS, so
        it becomes a self-move of the plant at every non-ERROR state;
  §5.1  env/controller partition (``GRGameBuilder.initialiseSuccessors``): a state
        with an enabled uncontrollable action is an environment state whose game
        successors are its uncontrollable targets only; otherwise it is a controller
        state; a state without transitions (STOP, ERROR) is a dead end;
  §4.1  A_i / G_j as state sets, in spec order; no assumptions -> A_1 = all states,
        no liveness -> G_1 = all states.

A game state is (plant state, valuation of the goal fluents as a bitmask); the
single ERROR state of the product is one game state with no successors.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..budget import exceeded as budget_exceeded
from ..budget import limit as state_budget
from ..lts import ERROR, TAU, Formula, SynthesisProblem
from .errors import SynthesisError
from .formula import compile_formula, formula_fluents


@dataclass
class Game:
    """Explicit game graph; states are 0..n-1 and ``init`` is the initial state."""

    init: int
    plant_state: list[int]  # ERROR for the error state
    valuation: list[int]  # goal-fluent bitmask, bit k = fluent_names[k]
    out: list[list[tuple[str, int]]]  # labelled edges, sorted by label
    succ: list[list[int]]  # game successors (labels abstracted away)
    pred: list[list[int]]
    is_env: list[bool]
    assumptions: list[list[bool]]  # A_i membership, spec order (at least one)
    guarantees: list[list[bool]]  # G_j membership, spec order (at least one)
    assumption_names: list[str]
    guarantee_names: list[str]
    alphabet: frozenset[str]
    controllable: frozenset[str]
    fluent_names: list[str]
    error: int | None = None  # game index of ERROR when reachable
    free_actions: frozenset[str] = field(default_factory=frozenset)
    failures: list[bool] | None = None  # F membership (controllerSpec ``failure``), if any

    def rank_game(self) -> Game:
        """The game the ranks are computed on: a failure state counts as a visit of
        every guarantee (MTSA ``best``/``getNextGuarantee`` and the rank heights)."""
        if not self.failures:
            return self
        goals = [[g or f for g, f in zip(g_set, self.failures)] for g_set in self.guarantees]
        return replace(self, guarantees=goals)

    @property
    def n(self) -> int:
        return len(self.out)

    def is_dead(self, s: int) -> bool:
        return not self.succ[s]


def goal_fluents(problem: SynthesisProblem) -> list[str]:
    """Names of the fluents that occur in assumptions or guarantees, first-use order."""
    names: list[str] = []
    for goal in [*problem.assumptions, *problem.guarantees, *problem.failures]:
        for f in formula_fluents(goal.formula):
            if f not in problem.fluents:
                raise SynthesisError(f"goal {goal.name}: undefined fluent {f!r}")
            if f not in names:
                names.append(f)
    return names


def _check_plant(problem: SynthesisProblem, nondeterministic: bool) -> None:
    plant = problem.plant
    for s, outs in enumerate(plant.trans):
        for label, targets in outs.items():
            if label == TAU:
                raise SynthesisError(
                    f"plant of {problem.name} has a tau move at state {s}: MTSA would use "
                    "a partial-information algorithm (not supported)"
                )
            if len(targets) != 1 and not nondeterministic:
                raise SynthesisError(
                    f"plant of {problem.name} is nondeterministic at state {s} on {label!r}: "
                    "MTSA would use a different algorithm (not supported)"
                )


def build_game(problem: SynthesisProblem, nondeterministic: bool = False) -> Game:
    """Embed the goal fluents into the plant and partition the game (§4.2, §5.1).

    ``nondeterministic`` takes a plant with several targets per label, each a game
    successor (MTSA's ``GRGameBuilder`` on the plain state graph, as its compatibility
    check does); the controller is then not built from this game."""
    _check_plant(problem, nondeterministic)
    plant = problem.plant
    names = goal_fluents(problem)
    fluents = [problem.fluents[f] for f in names]
    for fl in fluents:
        if fl.initiating & fl.terminating:
            raise SynthesisError(f"fluent {fl.name}: initiating and terminating sets intersect")
    alphabet, free, keep_mask, set_mask, init_val = _fluent_masks(plant, fluents)
    controllable = frozenset(problem.controllable)
    moves = []
    free_sorted = sorted(free)
    for p, outs in enumerate(plant.trans):
        row = [(label, t) for label, ts in outs.items() for t in ts] + \
            [(label, p) for label in free_sorted]
        row.sort()
        moves.append([(label, t, keep_mask[label], set_mask[label], label not in controllable)
                      for label, t in row])
    plant_state, valuation, out, succ, is_env, error_id = _explore(plant.initial, init_val, len(fluents), moves)
    n = len(out)
    pred: list[list[int]] = [[] for _ in range(n)]
    for g in range(n):
        for t in succ[g]:
            pred[t].append(g)

    def membership(goals, default_name) -> tuple[list[list[bool]], list[str]]:
        if not goals:
            return [[True] * n], [default_name]
        return [_evaluate(goal.formula, names, valuation) for goal in goals], [goal.name for goal in goals]

    a_sets, a_names = membership(problem.assumptions, "TRUE")
    g_sets, g_names = membership(problem.guarantees, "TRUE")
    failures = None
    if problem.failures:
        f_sets = [_evaluate(goal.formula, names, valuation) for goal in problem.failures]
        failures = [any(col) for col in zip(*f_sets)]
    return Game(
        init=0,
        plant_state=plant_state,
        valuation=valuation,
        out=out,
        succ=succ,
        pred=pred,
        is_env=is_env,
        assumptions=a_sets,
        guarantees=g_sets,
        assumption_names=a_names,
        guarantee_names=g_names,
        alphabet=alphabet,
        controllable=controllable,
        fluent_names=names,
        error=error_id,
        free_actions=free,
        failures=failures,
    )


def _fluent_masks(plant, fluents):
    """(alphabet, free actions, keep and set bit masks per action, initial valuation).

    Fluent k is bit k of a valuation; an action clears the bits of the fluents it
    terminates and sets those it initiates. Fluent actions outside the plant are
    free moves: self-loops in every plant state."""
    fluent_actions = frozenset().union(*(fl.initiating | fl.terminating for fl in fluents))
    free = frozenset(fluent_actions - plant.alphabet)
    alphabet = frozenset(plant.alphabet | free)
    set_mask = {a: 0 for a in alphabet}
    clr_mask = {a: 0 for a in alphabet}
    for k, fl in enumerate(fluents):
        for a in fl.initiating:
            set_mask[a] |= 1 << k
        for a in fl.terminating:
            clr_mask[a] |= 1 << k
    keep_mask = {a: ~clr_mask[a] for a in alphabet}
    init_val = sum(1 << k for k, fl in enumerate(fluents) if fl.initially)
    return alphabet, free, keep_mask, set_mask, init_val


def _explore(initial: int, init_val: int, width: int, moves):
    """Breadth-first product of the plant with the fluent valuations.

    Returns (plant_state, valuation, out, succ, is_env, error id) per game state,
    numbered in BFS order from 0, the initial state."""
    # Game state key: plant state and valuation packed in one int (fast dict lookups).
    ids: dict[int, int] = {(initial << width) | init_val: 0}
    plant_state: list[int] = [initial]
    valuation: list[int] = [init_val]
    out: list[list[tuple[str, int]]] = []
    succ: list[list[int]] = []
    is_env: list[bool] = []
    error_id = None
    budget = state_budget()
    g = 0
    while g < len(plant_state):  # states are numbered in BFS order, so the list is the queue
        if len(plant_state) > budget:
            raise budget_exceeded("the game", len(plant_state), budget)
        p, v = plant_state[g], valuation[g]
        g += 1
        edges: list[tuple[str, int]] = []
        unc: list[int] = []
        ctrl: list[int] = []
        out.append(edges)
        if p == ERROR:  # the one ERROR state has no successors
            succ.append(ctrl)
            is_env.append(False)
            continue
        for label, t, keep, setm, uncontrollable in moves[p]:
            if t == ERROR:
                if error_id is None:
                    error_id = len(plant_state)
                    plant_state.append(ERROR)
                    valuation.append(0)
                tgt = error_id
            else:
                v2 = (v & keep) | setm
                key = (t << width) | v2
                tgt = ids.get(key)
                if tgt is None:
                    tgt = ids[key] = len(plant_state)
                    plant_state.append(t)
                    valuation.append(v2)
            edges.append((label, tgt))
            (unc if uncontrollable else ctrl).append(tgt)
        # §5.1: an enabled uncontrollable action makes this an environment state whose
        # game successors are its uncontrollable targets only
        chosen = unc or ctrl
        succ.append(sorted(set(chosen)) if len(chosen) > 1 else chosen)
        is_env.append(bool(unc))
    return plant_state, valuation, out, succ, is_env, error_id


def _evaluate(formula: Formula, names: list[str], valuation: list[int]) -> list[bool]:
    fn = compile_formula(formula, {f: k for k, f in enumerate(names)})
    cache: dict[int, bool] = {}
    result = []
    for v in valuation:
        b = cache.get(v)
        if b is None:
            b = cache[v] = fn(v)
        result.append(b)
    return result
