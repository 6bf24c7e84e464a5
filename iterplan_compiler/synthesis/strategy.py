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

import numpy as np

from ..lts import LTS
from .arraylts import ArrayLTS
from .errors import SynthesisError
from .game import ArrayGame, Game
from .gr1 import INF, Ranks
from .product import Numbering, gather

PERMISSIVE_PREFIX = "#w#_"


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


def _lazy_targets(game: Game, ranks: Ranks, s: int, j: int, laz: int, max_laz: int,
                  permissive: bool) -> dict[int, tuple[int, bool]]:
    """Per kept successor t: its lazyness and whether it is a ``#w#_`` (worse) move.

    ``LazyGRGameSolver.addUncontrollableSuccesors/addControllableSuccesors``: a move
    that respects the ranks keeps the lazyness (reset to the maximum on a guarantee);
    with lazyness left, a winning controllable move that does not respect them is
    also kept, one lazyness step down. Lazyness 0 is MTSA's plain GR(1) strategy."""
    goal = bool(game.guarantees[j][s])
    kept = kept_successors(game, ranks, s, j)
    keep_laz = max_laz if goal else laz
    out: dict[int, tuple[int, bool]] = {}
    for _label, t in game.out[s]:
        if t in kept:
            choice = (keep_laz, False)
        elif laz > 0 and ranks.r[0][t] != INF:          # controllable, rank-worse, winning
            choice = (laz - 1, False)
        elif permissive and ranks.r[0][t] != INF:
            choice = (0, True)
        else:
            continue
        if out.setdefault(t, choice) != choice:
            # Two strategy states for one target: MTSA's getRankedState picks one from a
            # hash set, so which controller it builds is not determined.
            raise SynthesisError(f"lazyness: game state {t} is both a rank-respecting and a "
                             "lazy successor; MTSA's choice between them is not determined")
    return out


def build_controller(game: Game, ranks: Ranks, name: str, permissive: bool = False,
                     lazyness: int = 0) -> tuple[LTS, list[tuple[int, int, int]]]:
    """The controller LTS and, per controller state, its (game state, guarantee,
    lazyness) triple, from (init, 1, lazyness) (GameStrategyToMTSBuilder.buildMTSFrom).
    With ``permissive`` the winning but rank-worse controllable moves are added too,
    relabelled ``#w#_a``; with ``lazyness`` > 0, LazyGRGameSolver's strategy."""
    n_g = len(game.guarantees)
    start = (game.init, 0, lazyness)
    index = {start: 0}
    memory = [start]
    trans: list[dict[str, list[int]]] = [{}]
    queue = deque([start])
    while queue:
        s, j, laz = queue.popleft()
        src = index[(s, j, laz)]
        nxt = (j + 1) % n_g if game.guarantees[j][s] else j
        targets = _lazy_targets(game, ranks, s, j, laz, lazyness, permissive)
        for label, t in game.out[s]:  # sorted by label: stable numbering
            if t not in targets:
                continue
            t_laz, worse = targets[t]
            if worse:
                label = PERMISSIVE_PREFIX + label
            key = (t, nxt, t_laz)
            dst = index.get(key)
            if dst is None:
                dst = index[key] = len(memory)
                memory.append(key)
                trans.append({})
                queue.append(key)
            trans[src][label] = [dst]
    alphabet = game.alphabet | {a for row in trans for a in row if a.startswith(PERMISSIVE_PREFIX)}
    return LTS(name=name, alphabet=frozenset(alphabet), trans=trans, initial=0), memory


def build_controller_arrays(game: ArrayGame, ranks: Ranks, name: str) -> ArrayLTS:
    """``build_controller`` (no lazyness, not permissive) breadth-first on arrays.

    A whole BFS level of strategy states (s, j) is expanded at once: an edge is kept
    by the rules of ``kept_successors``, every edge whose target some kept edge of
    the same state reaches is copied, and new strategy states are numbered in order
    of first discovery, which is the numbering of ``build_controller``. The result keeps
    the transitions as arrays (``ArrayLTS``): its dicts are built only if read."""
    n, n_g, m = game.n, len(game.guarantees), ranks.m
    r = np.asarray(ranks.r)
    g_mat, a_mat = game.guarantees, game.assumptions
    fails = game.failures if game.failures is not None else np.zeros(n, dtype=bool)
    ids = Numbering(n * n_g)
    ids.number(np.array([game.init * n_g], dtype=np.int64))
    level_s, level_j = np.array([game.init], dtype=np.int64), np.array([0], dtype=np.int64)
    src_parts, lab_parts, dst_parts = [], [], []
    lo = 0
    while level_s.size:
        which, edge = gather(game.out_ptr, level_s)
        s, j = level_s[which], level_j[which]
        lab, t = game.out_label[edge], game.out_dst[edge].astype(np.int64)
        in_goal = g_mat[j, s]
        nxt = np.where(in_goal, (j + 1) % n_g, j)
        r_s, r_t = r[j, s], r[j, t]
        respects = (r_t < r_s) | ((r_t == r_s) & ~a_mat[r_s % m, s])
        may_increase = in_goal | fails[s]
        kept = ~game.label_ctrl[lab] | np.where(may_increase, r[nxt, t] != INF, respects)
        pair = which * n + t
        copied = np.isin(pair, pair[kept])
        dst, first = ids.number(t[copied] * n_g + nxt[copied])
        src_parts.append(lo + which[copied])
        lab_parts.append(lab[copied])
        dst_parts.append(dst)
        lo += level_s.size
        level_s, level_j = t[copied][first], nxt[copied][first]
    cat = np.concatenate
    return ArrayLTS(name, frozenset(game.alphabet), count=ids.count, labels=game.labels,
                    src=cat(src_parts), lab=cat(lab_parts), dst=cat(dst_parts))
