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

The game is built on numpy arrays (``ArrayGame``: CSR edges, boolean goal
matrices; the product's BFS is in synthesis/product.py) and solved there by
``solve``; ``Game`` is the same game as Python lists, for the per-state consumers
(counterplay, compatibility, the knowledge game, tests).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..lts import TAU, Formula, SynthesisProblem
from . import product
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


@dataclass
class ArrayGame:
    """The game of ``Game`` on numpy arrays: labelled edges and game successors as CSR.

    Edge e of state s (``out_ptr[s] <= e < out_ptr[s+1]``, sorted by label then
    target) has label ``labels[out_label[e]]`` and target ``out_dst[e]``;
    ``succ_dst[succ_ptr[s]:succ_ptr[s+1]]`` are the sorted distinct game successors.
    ``assumptions`` / ``guarantees`` are boolean matrices, one row per goal."""

    init: int
    plant_state: np.ndarray
    valuation: np.ndarray
    out_ptr: np.ndarray
    out_label: np.ndarray
    out_dst: np.ndarray
    labels: list[str]
    label_ctrl: np.ndarray
    succ_ptr: np.ndarray
    succ_dst: np.ndarray
    is_env: np.ndarray
    assumptions: np.ndarray
    guarantees: np.ndarray
    assumption_names: list[str]
    guarantee_names: list[str]
    alphabet: frozenset[str]
    controllable: frozenset[str]
    fluent_names: list[str]
    error: int | None = None
    free_actions: frozenset[str] = field(default_factory=frozenset)
    failures: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of game states."""
        return int(self.plant_state.size)

    def rank_game(self) -> ArrayGame:
        """``Game.rank_game``: a failure state counts as a visit of every guarantee."""
        if self.failures is None or not self.failures.any():
            return self
        return replace(self, guarantees=self.guarantees | self.failures[None, :])

    def to_game(self) -> Game:
        """The same game as Python lists (for the per-state consumers: counterplay, tests)."""
        n = self.n
        labels = [self.labels[c] for c in self.out_label.tolist()]
        dst = self.out_dst.tolist()
        ptr = self.out_ptr.tolist()
        out = [list(zip(labels[ptr[s]:ptr[s + 1]], dst[ptr[s]:ptr[s + 1]])) for s in range(n)]
        sp = self.succ_ptr.tolist()
        sd = self.succ_dst.tolist()
        succ = [sd[sp[s]:sp[s + 1]] for s in range(n)]
        pred: list[list[int]] = [[] for _ in range(n)]
        for g in range(n):
            for t in succ[g]:
                pred[t].append(g)
        failures = None
        if self.failures is not None:
            failures = self.failures.tolist()
        return Game(
            init=self.init, plant_state=self.plant_state.tolist(), valuation=self.valuation.tolist(),
            out=out, succ=succ, pred=pred, is_env=self.is_env.tolist(),
            assumptions=self.assumptions.tolist(), guarantees=self.guarantees.tolist(),
            assumption_names=list(self.assumption_names), guarantee_names=list(self.guarantee_names),
            alphabet=self.alphabet, controllable=self.controllable, fluent_names=list(self.fluent_names),
            error=self.error, free_actions=self.free_actions, failures=failures,
        )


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
    return build_array_game(problem, nondeterministic).to_game()


def build_array_game(problem: SynthesisProblem, nondeterministic: bool = False,
                     dense_limit: int | None = None, sequential: bool = False) -> ArrayGame:
    """``build_game`` on numpy arrays (synthesis/product.py): CSR edges, no object per state.

    ``sequential`` forces the one-state-at-a-time BFS (the reference numbering, also
    used when the packed state key does not fit 64 bits); ``dense_limit`` bounds the
    dense key table (tests use it to exercise the sorted-key lookup)."""
    _check_plant(problem, nondeterministic)
    plant = problem.plant
    names = goal_fluents(problem)
    fluents = [problem.fluents[f] for f in names]
    for fl in fluents:
        if fl.initiating & fl.terminating:
            raise SynthesisError(f"fluent {fl.name}: initiating and terminating sets intersect")
    alphabet, free, keep_mask, set_mask, init_val = _fluent_masks(plant, fluents)
    controllable = frozenset(problem.controllable)
    labels = sorted(alphabet)
    width = len(fluents)
    csr = product.plant_csr(plant, labels, sorted(free))
    if sequential or not product.key_fits(plant.n_states, width):
        ptr, lab, dst = (a.tolist() for a in csr)
        masks = [(keep_mask[a], set_mask[a]) for a in labels]
        moves = [[(c, t, *masks[c]) for c, t in zip(lab[ptr[p]:ptr[p + 1]], dst[ptr[p]:ptr[p + 1]])]
                 for p in range(plant.n_states)]
        explored = product.explore_sequential(plant.initial, init_val, width, moves)
    else:
        keep = np.array([keep_mask[a] for a in labels], dtype=np.int64)
        setm = np.array([set_mask[a] for a in labels], dtype=np.int64)
        explored = product.explore(plant.n_states, plant.initial, init_val, width, csr, keep, setm,
                                   dense_limit)
    plant_state, valuation, out_ptr, out_label, out_dst, error_id = explored
    n = plant_state.size
    label_ctrl = np.array([a in controllable for a in labels], dtype=bool)
    succ_ptr, succ_dst, is_env = _partition(n, out_ptr, out_label, out_dst, label_ctrl)

    def membership(goals, default_name):
        if not goals:
            return np.ones((1, n), dtype=bool), [default_name]
        return (np.array([_evaluate(goal.formula, names, valuation) for goal in goals], dtype=bool),
                [goal.name for goal in goals])

    a_sets, a_names = membership(problem.assumptions, "TRUE")
    g_sets, g_names = membership(problem.guarantees, "TRUE")
    failures = None
    if problem.failures:
        failures = np.array([_evaluate(goal.formula, names, valuation) for goal in problem.failures],
                            dtype=bool).any(axis=0)
    return ArrayGame(
        init=0, plant_state=plant_state, valuation=valuation, out_ptr=out_ptr, out_label=out_label,
        out_dst=out_dst, labels=labels, label_ctrl=label_ctrl, succ_ptr=succ_ptr, succ_dst=succ_dst,
        is_env=is_env, assumptions=a_sets, guarantees=g_sets, assumption_names=a_names,
        guarantee_names=g_names, alphabet=alphabet, controllable=controllable, fluent_names=names,
        error=error_id, free_actions=free, failures=failures,
    )


def _partition(n, out_ptr, out_label, out_dst, label_ctrl):
    """§5.1 on arrays: (successor CSR ptr, sorted distinct successors, is_env)."""
    src = np.repeat(np.arange(n, dtype=np.int32 if n < 1 << 31 else np.int64), np.diff(out_ptr))
    unc = ~label_ctrl[out_label]
    is_env = np.bincount(src[unc], minlength=n) > 0
    chosen = np.where(is_env[src], unc, True)
    pairs = src[chosen].astype(np.int64)
    del src, unc
    pairs *= max(n, 1)
    pairs += out_dst[chosen]
    del chosen
    # edges are grouped by source already: a stable sort (timsort on sorted runs) is cheap
    pairs.sort(kind="stable")
    if pairs.size > 1:
        pairs = pairs[np.concatenate(([True], pairs[1:] != pairs[:-1]))]
    succ_src, succ_dst = np.divmod(pairs, max(n, 1))
    del pairs
    succ_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(succ_src, minlength=n), out=succ_ptr[1:])
    return succ_ptr, succ_dst, is_env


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


def _evaluate(formula: Formula, names: list[str], valuation) -> list[bool]:
    """The formula at every valuation (evaluated once per distinct valuation)."""
    fn = compile_formula(formula, {f: k for k, f in enumerate(names)})
    if not isinstance(valuation, list) and valuation.dtype != object:
        values, inverse = np.unique(valuation, return_inverse=True)
        return np.array([fn(int(v)) for v in values], dtype=bool)[inverse]
    cache: dict[int, bool] = {}
    result = []
    for v in valuation:
        b = cache.get(v)
        if b is None:
            b = cache[v] = fn(v)
        result.append(b)
    return result
