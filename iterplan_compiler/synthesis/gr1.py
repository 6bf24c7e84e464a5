"""MTSA's rank-based GR(1) solver over an explicit game graph.

References (docs/mtsa-semantics.md §5.2): MTSA ``gr/GRRank``, ``GRRankContext``,
``GRRankSystem``, ``GRGameSolver.best``, ``PerfectInfoGRGameSolver``; D'Ippolito
et al., FSE'10; Juvekar & Piterman's rank-based GR(1) algorithm.

One rank function r_j per guarantee.  A rank (value, assume) is stored as the
integer k = value*m + (assume-1), m = number of assumptions, so ``k % m`` is the
watched assumption and ``k + 1`` is MTSA's ``increase``.  Infinity is a single
sentinel above every finite code; a finite code reaching H_j*m becomes infinity.
The iteration computes the least fixpoint of ``best`` (monotone, inflationary), so
the order of the worklist does not change the result.

Speed: on a losing cycle MTSA's ranks climb one code at a time up to H_j*m, which is
quadratic in the game size.  We first compute the losing region exactly (the
complement of the Piterman–Pnueli–Sa'ar winning region, with linear-time
attractors) and start the lifting with those states at infinity.  Starting below
the least fixpoint and lifting with a monotone operator cannot overshoot it, and
the start values are themselves lfp values, so the result is the same least
fixpoint (tests compare both ways).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .game import Game

INF = 1 << 62


@dataclass
class Ranks:
    """Ranks r[j][s] (INF = losing), heights H_j and the number of assumptions m."""

    r: list[list[int]]
    heights: list[int]
    m: int

    def winning(self, s: int) -> bool:
        return self.r[0][s] != INF

    def watched(self, k: int) -> int:
        """0-based index of the assumption watched by finite rank code ``k``."""
        return k % self.m


def heights(game: Game) -> list[int]:
    """H_j = max_i |A_i minus G_j| + 1 (``getMaxAssumptionSize``, no failures)."""
    hs = []
    for g_set in game.guarantees:
        hs.append(max(sum(1 for a, g in zip(a_set, g_set) if a and not g) for a_set in game.assumptions) + 1)
    return hs


def solve_ranks(game: Game, prepass: bool = True) -> Ranks:
    """Lift the ranks to their least fixpoint (worklist with predecessor lists).

    ``prepass=False`` runs MTSA's plain iteration (slow on big losing regions).
    """
    n_states = game.n
    n_g = len(game.guarantees)
    m = len(game.assumptions)
    hs = heights(game)
    tops = [h * m for h in hs]
    r = [[0] * n_states for _ in range(n_g)]
    succ, pred, is_env = game.succ, game.pred, game.is_env
    g_sets, a_sets = game.guarantees, game.assumptions
    queued = [bytearray(n_states) for _ in range(n_g)]
    work: deque[tuple[int, int]] = deque()

    def push(s: int, j: int) -> None:
        if not queued[j][s]:
            queued[j][s] = 1
            work.append((s, j))

    def make_losing(s: int) -> None:
        for j in range(n_g):
            r[j][s] = INF
        for p in pred[s]:
            for j in range(n_g):
                push(p, j)

    if prepass:
        win = winning_region(game)
        for s in range(n_states):
            if not win[s]:
                make_losing(s)
    else:
        for s in range(n_states):
            if not succ[s]:
                make_losing(s)
    a_first = a_sets[0]
    for s in range(n_states):
        if succ[s] and a_first[s] and r[0][s] != INF:
            for j in range(n_g):
                if not g_sets[j][s]:
                    push(s, j)

    while work:
        s, j = work.popleft()
        queued[j][s] = 0
        current = r[j][s]
        if current == INF:
            continue
        # best(s, j)
        if g_sets[j][s]:
            rj = r[(j + 1) % n_g]
            b = max(rj[t] for t in succ[s]) if is_env[s] else min(rj[t] for t in succ[s])
            b = INF if b == INF else 0
        else:
            rj = r[j]
            b = max(rj[t] for t in succ[s]) if is_env[s] else min(rj[t] for t in succ[s])
            if b != INF and a_sets[b % m][s]:
                b += 1
                if b >= tops[j]:
                    b = INF
        if b > current:
            if b == INF:
                make_losing(s)
            else:
                r[j][s] = b
                for p in pred[s]:
                    push(p, j)
    return Ranks(r=r, heights=hs, m=m)


def realizable(game: Game, ranks: Ranks) -> bool:
    """MTSA's verdict: r_1(init) is finite."""
    return ranks.winning(game.init)


# --------------------------------------------------------------------------- winning region


class _Graph:
    """The game as numpy edge arrays, for the whole-graph passes of the pre-pass."""

    def __init__(self, game: Game):
        self.n = game.n
        deg = np.fromiter((len(x) for x in game.succ), dtype=np.int64, count=game.n)
        self.deg = deg
        self.src = np.repeat(np.arange(game.n), deg)
        self.dst = np.fromiter((t for x in game.succ for t in x), dtype=np.int64, count=int(deg.sum()))
        self.env = np.array(game.is_env, dtype=bool)
        self.pred = game.pred
        self.env_list = game.is_env

    def inside(self, x: np.ndarray) -> np.ndarray:
        """Per state, the number of successors in X."""
        return np.bincount(self.src, weights=x[self.dst], minlength=self.n).astype(np.int64)

    def cpre(self, x: np.ndarray) -> np.ndarray:
        """CPre(X): env states with every successor in X, controller states with one."""
        k = self.inside(x)
        return (self.deg > 0) & np.where(self.env, k == self.deg, k > 0)


def _attract(g: _Graph, x: np.ndarray) -> np.ndarray:
    """Controller attractor of X (mu W. X | CPre(W))."""
    inside = [0] * g.n  # successors already known to be in the attractor
    deg = g.deg.tolist()
    xs = x.tolist()
    stack = [int(s) for s in np.flatnonzero(x)]
    pred, env = g.pred, g.env_list
    while stack:
        t = stack.pop()
        for p in pred[t]:
            if xs[p]:
                continue
            inside[p] += 1
            if not env[p] or inside[p] == deg[p]:
                xs[p] = True
                stack.append(p)
    return np.array(xs, dtype=bool)


def _stay_or_reach(g: _Graph, b: np.ndarray, safe: np.ndarray) -> np.ndarray:
    """nu X. B | (S & CPre(X)): reach B, or stay in S forever (removal)."""
    x = b | safe
    if not safe.any():
        return x
    inside_np = g.inside(x)
    cand = x & ~b
    bad = cand & ~((g.deg > 0) & np.where(g.env, inside_np == g.deg, inside_np > 0))
    x[bad] = False
    xs = x.tolist()
    bs = b.tolist()
    inside = inside_np.tolist()
    stack = [int(s) for s in np.flatnonzero(bad)]
    pred, env = g.pred, g.env_list
    while stack:
        t = stack.pop()
        for p in pred[t]:
            if not xs[p] or bs[p]:
                continue
            inside[p] -= 1
            if env[p] or inside[p] == 0:
                xs[p] = False
                stack.append(p)
    return np.array(xs, dtype=bool)


def winning_region(game: Game) -> list[bool]:
    """GR(1) winning region (PPS fixpoint) with attractor-accelerated inner loops.

    nu Z. AND_j mu Y. OR_i nu X. (G_j & CPre(Z)) | CPre(Y) | (!A_i & CPre(X)); each
    Y round first adds the controller attractor of Y | T, which stays below the
    least fixpoint and reaches it in few rounds.
    """
    g = _Graph(game)
    not_a = [~np.array(a, dtype=bool) for a in game.assumptions]
    goals = [np.array(gj, dtype=bool) for gj in game.guarantees]
    z = np.ones(g.n, dtype=bool)
    while True:
        cz = g.cpre(z)
        z_new = z.copy()
        for g_j in goals:
            target = g_j & cz
            y = np.zeros(g.n, dtype=bool)
            while True:
                base = _attract(g, y | target)
                y_new = base.copy()
                for safe in not_a:
                    y_new |= _stay_or_reach(g, base, safe & ~base)
                if np.array_equal(y_new, y):
                    break
                y = y_new
            z_new &= y
        if np.array_equal(z_new, z):
            return z.tolist()
        z = z_new
