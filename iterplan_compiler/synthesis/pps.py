"""Piterman–Pnueli–Sa'ar GR(1) fixpoint over an explicit game, as plain set iteration.

Reference: Piterman, Pnueli, Sa'ar, "Synthesis of Reactive(1) Designs", VMCAI 2006;
docs/mtsa-semantics.md §5.2.  Winning region

    nu Z. AND_j mu Y. OR_i nu X. (G_j & CPre(Z)) | CPre(Y) | (!A_i & CPre(X))

with CPre(X) = {env s: every game successor in X} | {controller s: some successor
in X}; dead ends are in no CPre.  This module is deliberately independent of the
rank solver (it only reads the game graph) and is used to cross-check it in tests.
"""

from __future__ import annotations

from .game import Game


def _cpre(game: Game, x: set[int]) -> set[int]:
    result = set()
    for s in range(game.n):
        succ = game.succ[s]
        if not succ:
            continue
        if game.is_env[s]:
            if all(t in x for t in succ):
                result.add(s)
        elif any(t in x for t in succ):
            result.add(s)
    return result


def winning_region(game: Game) -> set[int]:
    """States from which the controller wins the GR(1) game (PPS fixpoint)."""
    every = set(range(game.n))
    g_sets = [{s for s in every if g[s]} for g in game.guarantees]
    not_a = [{s for s in every if not a[s]} for a in game.assumptions]
    z = set(every)
    while True:
        z_new = set(every)
        for g_j in g_sets:
            goal = g_j & _cpre(game, z)
            y: set[int] = set()
            while True:
                cy = _cpre(game, y)
                y_new: set[int] = set()
                for na_i in not_a:
                    x = set(every)
                    while True:
                        x_new = goal | cy | (na_i & _cpre(game, x))
                        if x_new == x:
                            break
                        x = x_new
                    y_new |= x
                if y_new == y:
                    break
                y = y_new
            z_new &= y
        if z_new == z:
            return z
        z = z_new
