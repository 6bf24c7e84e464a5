"""MTSA's controller construction from the GR(1) ranks.

References (docs/mtsa-semantics.md §6.1-6.2): ``GRGameSolver.buildStrategy``,
``isBetterThan``, ``getNextGuaranteeStrategy``, ``GameStrategyToMTSBuilder.buildMTSFrom``.

Strategy states are (game state s, guarantee index j being pursued); the memory
advances cyclically when leaving a state of G_j.  Every uncontrollable successor is
kept; a controllable successor is kept when it respects the ranks (also in mixed
states, which MTSA offers although it never relies on them).  Then every game edge
whose *target* is kept is copied, whatever its label, and only the part reachable
from (init, 1) is returned.  The plant is deterministic, so the result is too.
"""

from __future__ import annotations

from collections import deque

from ..lts import LTS
from .game import Game
from .gr1 import INF, Ranks

PERMISSIVE_PREFIX = "#w#_"


def worse_successors(game: Game, ranks: Ranks, s: int, j: int, kept: set[int]) -> set[int]:
    """``permissive``: winning controllable successors that do not respect the ranks
    (GRGameSolver.addControllableSuccesors' worseRank pairs)."""
    return {t for label, t in game.out[s]
            if label in game.controllable and t not in kept and ranks.r[0][t] != INF}


def kept_successors(game: Game, ranks: Ranks, s: int, j: int) -> set[int]:
    """Game successors of s that the strategy keeps while pursuing guarantee j."""
    n_g = len(game.guarantees)
    in_goal = game.guarantees[j][s]
    nxt = (j + 1) % n_g if in_goal else j
    # A failure state lets the rank increase but does not advance the memory
    # (GRGameSolver.buildStrategy: rankMayIncrease vs getNextGuaranteeStrategy).
    may_increase = in_goal or bool(game.failures and game.failures[s])
    r_s = ranks.r[j][s]
    kept: set[int] = set()
    for label, t in game.out[s]:
        if label not in game.controllable:
            kept.add(t)
        elif may_increase:
            if ranks.r[nxt][t] != INF:
                kept.add(t)
        else:
            r_t = ranks.r[j][t]
            if r_t < r_s or (r_t == r_s and not game.assumptions[ranks.watched(r_s)][s]):
                kept.add(t)
    return kept


def build_controller(game: Game, ranks: Ranks, name: str,
                     permissive: bool = False) -> tuple[LTS, list[tuple[int, int]]]:
    """The controller LTS and, per controller state, its (game state, guarantee) pair.
    With ``permissive`` the winning but rank-worse controllable moves are added too,
    relabelled ``#w#_a`` (GameStrategyToMTSBuilder.buildMTSFrom)."""
    n_g = len(game.guarantees)
    start = (game.init, 0)
    index = {start: 0}
    memory = [start]
    trans: list[dict[str, list[int]]] = [{}]
    queue = deque([start])
    while queue:
        s, j = queue.popleft()
        src = index[(s, j)]
        nxt = (j + 1) % n_g if game.guarantees[j][s] else j
        kept = kept_successors(game, ranks, s, j)
        worse = worse_successors(game, ranks, s, j, kept) if permissive else set()
        for label, t in game.out[s]:  # sorted by label: stable numbering
            if t in worse:
                label = PERMISSIVE_PREFIX + label
            elif t not in kept:
                continue
            key = (t, nxt)
            dst = index.get(key)
            if dst is None:
                dst = index[key] = len(memory)
                memory.append(key)
                trans.append({})
                queue.append(key)
            trans[src][label] = [dst]
    alphabet = game.alphabet | {a for row in trans for a in row if a.startswith(PERMISSIVE_PREFIX)}
    return LTS(name=name, alphabet=frozenset(alphabet), trans=trans, initial=0), memory
