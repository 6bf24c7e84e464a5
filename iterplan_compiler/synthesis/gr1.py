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
attractors, frontier by frontier on numpy CSR arrays) and put those states at
infinity.  Given that region the least fixpoint of each r_j is computed level by
level (synthesis/levels.py: attractor layers, with a greatest fixpoint per level
for the states outside the watched assumption).  The older route stays available
(``rounds``): starting below the least fixpoint and lifting with a monotone
operator cannot overshoot it, so a few vectorised Jacobi rounds over all states
and then frontier rounds (the states whose successors rose) reach the same least
fixpoint; it also finishes the job should a level computation ever stall.
Tests compare both with MTSA's plain iteration on random games.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .game import ArrayGame, Game
from .levels import level_ranks
from .product import gather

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


def heights(game: Game | ArrayGame) -> list[int]:
    """H_j = max_i |A_i minus G_j| + 1 (``getMaxAssumptionSize``, no failures)."""
    a_mat = np.array(game.assumptions, dtype=bool).reshape(len(game.assumptions), game.n)
    g_mat = np.array(game.guarantees, dtype=bool).reshape(len(game.guarantees), game.n)
    return [max(int(np.count_nonzero(a_set & ~g_set)) for a_set in a_mat) + 1 for g_set in g_mat]


def solve_ranks(game: Game | ArrayGame, prepass: bool = True, rounds: int | None = None) -> Ranks:
    """Lift the ranks to their least fixpoint.

    With ``prepass`` the losing region is computed first; then the ranks of each
    guarantee are computed level by level (synthesis/levels.py), or, with an
    integer ``rounds``, by up to ``rounds`` vectorised Jacobi rounds over all states
    and frontier rounds (the states whose successors rose) after them, all on arrays.
    ``prepass=False`` runs MTSA's plain iteration (a worklist with predecessor lists,
    slow on big losing regions).  All give the same least fixpoint.  The ranks are
    lists for a ``Game`` and an (guarantee x state) int64 array for an ``ArrayGame``.
    """
    if prepass:
        return _solve_ranks_arrays(game, rounds)
    if isinstance(game, ArrayGame):
        game = game.to_game()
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

    for s in range(n_states):
        if not succ[s]:
            make_losing(s)
    a_first = a_sets[0]
    for s in range(n_states):
        if succ[s] and a_first[s]:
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


def _solve_ranks_arrays(game: Game | ArrayGame, rounds: int | None) -> Ranks:
    """The pre-pass path of ``solve_ranks``: losing region, then levels or Jacobi and
    frontier rounds."""
    hs = heights(game)
    m = len(game.assumptions)
    tops = [h * m for h in hs]
    graph = _Graph(game)
    win = np.array(winning_region(game, graph), dtype=bool)
    a_mat = np.array(game.assumptions, dtype=bool).reshape(m, game.n)
    g_mat = np.array(game.guarantees, dtype=bool).reshape(len(game.guarantees), game.n)
    rows = None
    if rounds is None:
        rows = [level_ranks(graph, win, g_mat[j], a_mat, tops[j]) for j in range(len(tops))]
    if rows is not None and all(row is not None for row in rows):
        r = np.array(rows, dtype=np.int64).reshape(len(tops), game.n)
    else:
        r, pending = _jacobi(game, graph, win, tops, 64 if rounds is None else rounds)
        _frontier_rounds(graph, r, [np.flatnonzero(row) for row in pending], tops, a_mat, g_mat)
    if isinstance(game, ArrayGame):
        return Ranks(r=r, heights=hs, m=m)
    return Ranks(r=[row.tolist() for row in r], heights=hs, m=m)


def _best_at(g: _Graph, r: np.ndarray, states: np.ndarray, j: int, top: int, a_mat: np.ndarray,
             g_mat: np.ndarray) -> np.ndarray:
    """``best(s, j)`` of §5.2 for the given live states (one reduction over their successors)."""
    n_g, m = r.shape[0], a_mat.shape[0]
    which, edge = gather(g.ptr, states)
    dst = g.dst[edge]
    goal = g_mat[j, states]
    vals = r[np.where(goal, (j + 1) % n_g, j)[which], dst]
    env = g.env[states]
    np.negative(vals, out=vals, where=~env[which])  # controller states take the minimum
    starts = g.ptr[states + 1] - g.ptr[states]
    starts = np.cumsum(starts) - starts
    agg = np.maximum.reduceat(vals, starts)
    agg = np.where(env, agg, -agg)
    finite = agg < INF
    inc = finite & a_mat[np.where(finite, agg % m, 0), states]
    b = np.where(inc, agg + 1, agg)
    b = np.where(inc & (b >= top), INF, b)
    return np.where(goal, np.where(finite, 0, INF), b)


def _frontier_rounds(g: _Graph, r: np.ndarray, pending: list[np.ndarray], tops: list[int],
                     a_mat: np.ndarray, g_mat: np.ndarray) -> None:
    """Finish the lifting in place: each round recomputes ``best`` at the pending states
    only (those with a successor whose rank rose), as the worklist would, on arrays.

    A rank rising to infinity makes the state losing for every j (``make_losing``)."""
    n_g = r.shape[0]
    while any(p.size for p in pending):
        rises = []
        for j in range(n_g):
            s = pending[j]
            s = s[r[j, s] < INF]
            if s.size == 0:
                rises.append((s, s))
                continue
            b = _best_at(g, r, s, j, tops[j], a_mat, g_mat)
            up = b > r[j, s]
            rises.append((s[up], b[up]))
        losing = []
        for j, (s, b) in enumerate(rises):
            finite = b < INF
            r[j, s[finite]] = b[finite]
            pending[j] = g.preds(s[finite])
            losing.append(s[~finite])
        lost = g.unique(np.concatenate(losing)) if losing else np.zeros(0, dtype=np.int64)
        if lost.size:
            r[:, lost] = INF
            p = g.preds(lost)
            pending = [g.unique(np.concatenate((row, p))) for row in pending]
        else:
            pending = [g.unique(row) for row in pending]


def realizable(game: Game, ranks: Ranks) -> bool:
    """MTSA's verdict: r_1(init) is finite."""
    return ranks.winning(game.init)


# --------------------------------------------------------------------------- winning region


class _Graph:
    """The game as numpy edge arrays (successor and predecessor CSR) for the pre-pass.

    The attractor and removal loops below work frontier by frontier on these
    arrays, so each edge is touched a constant number of times per call, in C.
    """

    def __init__(self, game: Game | ArrayGame):
        self.n = game.n
        if isinstance(game, ArrayGame):
            self.ptr = game.succ_ptr
            deg = np.diff(self.ptr)
            self.dst = game.succ_dst
        else:
            deg = np.fromiter((len(x) for x in game.succ), dtype=np.int64, count=game.n)
            self.ptr = np.concatenate(([0], np.cumsum(deg)))
            self.dst = np.fromiter((t for x in game.succ for t in x), dtype=np.int64, count=int(deg.sum()))
        self.deg = deg
        self.live = np.flatnonzero(deg > 0)  # states with successors, in CSR order
        self.starts = self.ptr[:-1][self.live]
        self.src = np.repeat(np.arange(game.n), deg)
        self.env = np.array(game.is_env, dtype=bool)
        order = np.argsort(self.dst, kind="stable")
        self.pred_src = self.src[order]
        self.pred_ptr = np.concatenate(([0], np.cumsum(np.bincount(self.dst, minlength=self.n))))
        self.edge_env = self.env[self.src]
        self._stamp = np.zeros(self.n, dtype=np.int64)

    def inside(self, x: np.ndarray) -> np.ndarray:
        """Per state, the number of successors in X."""
        return np.bincount(self.src, weights=x[self.dst], minlength=self.n).astype(np.int64)

    def cpre(self, x: np.ndarray) -> np.ndarray:
        """CPre(X): env states with every successor in X, controller states with one."""
        k = self.inside(x)
        return (self.deg > 0) & np.where(self.env, k == self.deg, k > 0)

    def unique(self, states: np.ndarray) -> np.ndarray:
        """``states`` without repetitions, in O(len) (a scratch array, no sorting)."""
        if states.size < 2:
            return states
        idx = np.arange(states.size)
        self._stamp[states] = idx
        return states[self._stamp[states] == idx]

    def preds(self, states: np.ndarray) -> np.ndarray:
        """Sources of all game edges into ``states`` (one entry per edge)."""
        lo = self.pred_ptr[states]
        lengths = self.pred_ptr[states + 1] - lo
        total = int(lengths.sum())
        if total == 0:
            return np.zeros(0, dtype=np.int64)
        offsets = np.repeat(lo - (np.cumsum(lengths) - lengths), lengths)
        return self.pred_src[offsets + np.arange(total)]


class _Attractor:
    """Controller attractor (mu W. X | CPre(W)) of a growing set X, maintained incrementally."""

    def __init__(self, g: _Graph):
        self.g = g
        self.member = np.zeros(g.n, dtype=bool)
        self.inside = np.zeros(g.n, dtype=np.int64)  # successors known to be in the attractor

    def add(self, x: np.ndarray) -> np.ndarray:
        """Add the states of X; return the attractor (a fresh boolean array)."""
        g, member, inside = self.g, self.member, self.inside
        frontier = np.flatnonzero(x & ~member)
        member[frontier] = True
        while frontier.size:
            p = g.preds(frontier)
            p = p[~member[p]]
            env = g.env[p]
            ctrl_new = p[~env]
            p_env = p[env]
            np.add.at(inside, p_env, 1)
            cand = g.unique(p_env)
            new = g.unique(np.concatenate((ctrl_new, cand[inside[cand] == g.deg[cand]])))
            member[new] = True
            frontier = new
        return member.copy()


def _stay_or_reach(g: _Graph, b: np.ndarray, safe: np.ndarray) -> np.ndarray:
    """nu X. B | (S & CPre(X)): reach B, or stay in S forever (removal)."""
    x = b | safe
    if not safe.any():
        return x
    inside = g.inside(x)
    bad = x & ~b & ~((g.deg > 0) & np.where(g.env, inside == g.deg, inside > 0))
    frontier = np.flatnonzero(bad)
    x[frontier] = False
    while frontier.size:
        p = g.preds(frontier)
        p = p[x[p] & ~b[p]]
        np.subtract.at(inside, p, 1)
        p = g.unique(p)
        gone = p[g.env[p] | (inside[p] == 0)]
        x[gone] = False
        frontier = gone
    return x


def winning_region(game: Game, graph: _Graph | None = None) -> list[bool]:
    """GR(1) winning region (PPS fixpoint) with attractor-accelerated inner loops.

    nu Z. AND_j mu Y. OR_i nu X. (G_j & CPre(Z)) | CPre(Y) | (!A_i & CPre(X)); each
    Y round first adds the controller attractor of Y | T, which stays below the
    least fixpoint and reaches it in few rounds.  Z enters mu Y only through the
    target T_j = G_j & CPre(Z), so a Y_j whose target did not change is reused (the
    last Z round, which confirms the fixpoint, usually recomputes nothing).
    """
    g = graph or _Graph(game)
    not_a = [~np.array(a, dtype=bool) for a in game.assumptions]
    goals = [np.array(gj, dtype=bool) for gj in game.guarantees]
    z = np.ones(g.n, dtype=bool)
    known: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(goals)  # (T_j, Y_j)
    while True:
        cz = g.cpre(z)
        z_new = z.copy()
        for j, g_j in enumerate(goals):
            target = g_j & cz
            if known[j] is not None and np.array_equal(known[j][0], target):
                z_new &= known[j][1]
                continue
            y = np.zeros(g.n, dtype=bool)
            attractor = _Attractor(g)  # Y only grows, so its attractor can grow in place
            while True:
                base = attractor.add(y | target)
                y_new = base.copy()
                for safe in not_a:
                    y_new |= _stay_or_reach(g, base, safe & ~base)
                if np.array_equal(y_new, y):
                    break
                y = y_new
            known[j] = (target, y)
            z_new &= y
        if np.array_equal(z_new, z):
            return z.tolist()
        z = z_new


def _best_all(game: Game, g: _Graph, r: np.ndarray, tops: list[int], a_mat: np.ndarray,
              g_mat: np.ndarray) -> np.ndarray:
    """``best(s, j)`` of §5.2 for every live state and every j at once (INF elsewhere)."""
    n_g = r.shape[0]
    m = a_mat.shape[0]
    live = g.live
    env = g.env[live]
    agg = np.empty((n_g, live.size), dtype=np.int64)
    for j in range(n_g):
        if live.size == 0:
            break
        # one max-reduction serves both players: controller edges carry negated ranks
        vals = r[j][g.dst]
        np.negative(vals, out=vals, where=~g.edge_env)
        top = np.maximum.reduceat(vals, g.starts)
        agg[j] = np.where(env, top, -top)
    out = np.full(r.shape, INF, dtype=np.int64)
    for j in range(n_g):
        b = agg[j]
        finite = b < INF
        inc = finite & a_mat[np.where(finite, b % m, 0), live]
        b = np.where(inc, b + 1, b)
        b = np.where(inc & (b >= tops[j]), INF, b)
        from_next = np.where(agg[(j + 1) % n_g] >= INF, INF, 0)
        out[j, live] = np.where(g_mat[j, live], from_next, b)
    return out


def _jacobi(game: Game, g: _Graph, win: np.ndarray, tops: list[int], rounds: int):
    """Vectorised lifting rounds from below the least fixpoint.

    Returns the ranks and the (j, s) pairs that still need lifting.  Every round
    stays below the least fixpoint (monotone operator), so the worklist can finish
    from here and reach exactly the same result.
    """
    n_g = len(game.guarantees)
    a_mat = np.array(game.assumptions, dtype=bool).reshape(len(game.assumptions), game.n)
    g_mat = np.array(game.guarantees, dtype=bool).reshape(n_g, game.n)
    r = np.zeros((n_g, game.n), dtype=np.int64)
    r[:, ~win] = INF
    for _ in range(rounds):
        best = _best_all(game, g, r, tops, a_mat, g_mat)
        new = np.maximum(r, best)
        new[:, (new >= INF).any(axis=0)] = INF  # losing is a property of the state
        changed = int(np.count_nonzero(new != r))
        if changed == 0:
            return r, np.zeros_like(r, dtype=bool)
        r = new
        if changed * 100 < r.size:
            break  # a thin frontier is cheaper for the worklist than for whole-array rounds
    best = _best_all(game, g, r, tops, a_mat, g_mat)
    return r, (best > r) & (r < INF)
