"""The least fixpoint of MTSA's ``best`` (gr1.py) computed level by level, on arrays.

References: docs/mtsa-semantics.md §5.2 (``GRGameSolver.best``); the level sets are
those of the rank-based algorithm of Juvekar & Piterman and of the attractor
layering of reachability games (Zielonka 1998, "Infinite games on finitely
coloured graphs", §2).

Given the exact winning region W (every state outside is at infinity), the ranks of
guarantee j are independent of the other guarantees: 0 on G_j & W, and on the
other states of W the least solution of r(s) = a(s) + [s in A_(a(s) mod m)], a(s)
the max (environment) or min (controller) of the successors' codes.  With
Y_c = {s : r(s) <= c} and S_c = W & !G_j & !A_(c mod m), the least fixpoint gives

    Y_c = nu X. (Y_(c-1) | CPre(Y_(c-1)) | S_c & CPre(X))   (Y_-1 = {}, G_j & W in Y_0)

because r(s) <= c iff the successors' aggregate is at most c - 1, or it is c and
s does not increment.  CPre(Y_(c-1)) grows with c, so it is maintained as an
attractor with per-state counters (each edge touched once); the greatest
fixpoint removes, among the candidates S_c, those that cannot stay.  Without
assumptions (A_1 = every state) S_c is empty and the levels are the attractor
layers: O(edges) per guarantee.
"""

from __future__ import annotations

import numpy as np

from .product import gather

INF = 1 << 62


def level_ranks(g, win: np.ndarray, goal: np.ndarray, a_mat: np.ndarray, top: int):
    """Ranks of one guarantee (``goal`` = G_j) on the winning region ``win``, or None.

    ``g`` is gr1's ``_Graph``.  None means some winning state got no finite rank
    below ``top``, i.e. ``win`` was not the exact winning region of these ranks; the
    caller then lifts all guarantees together instead."""
    m = a_mat.shape[0]
    r = np.full(g.n, INF, dtype=np.int64)
    settled = win & goal
    r[settled] = 0
    unsettled = win & ~goal
    left = int(np.count_nonzero(unsettled))
    in_cpre = np.zeros(g.n, dtype=bool)  # CPre of the settled states, among the unsettled
    inside = np.zeros(g.n, dtype=np.int64)  # successors settled, for environment states
    newest = np.zeros(0, dtype=np.int64)  # the goal states (code 0) count from level 1 on
    idle = 0
    c = 0
    while left and c < top:
        base = _cpre_update(g, newest, unsettled, in_cpre, inside)
        cand = unsettled & ~in_cpre & ~a_mat[c % m]
        new = base
        if cand.any():
            new = np.concatenate((base, _stay(g, cand, settled, in_cpre)))
        r[new] = c
        settled[new] = True
        unsettled[new] = False
        left -= new.size
        newest = new if c else np.concatenate((np.flatnonzero(win & goal), new))
        idle = 0 if newest.size else idle + 1
        if idle > m:  # nothing can be added any more
            break
        c += 1
    return None if left else r


def _cpre_update(g, newest: np.ndarray, unsettled: np.ndarray, in_cpre: np.ndarray,
                 inside: np.ndarray) -> np.ndarray:
    """Add the unsettled predecessors of ``newest`` that are now in CPre(settled); return them.

    A controller state needs one settled successor, an environment state all of them."""
    p = g.preds(newest)
    p = p[unsettled[p] & ~in_cpre[p]]
    env = g.env[p]
    p_env = p[env]
    np.add.at(inside, p_env, 1)
    cand = g.unique(p_env)
    new = g.unique(np.concatenate((p[~env], cand[inside[cand] == g.deg[cand]])))
    in_cpre[new] = True
    return new


def _stay(g, cand: np.ndarray, settled: np.ndarray, in_cpre: np.ndarray) -> np.ndarray:
    """The candidates of nu X. (B | cand & CPre(settled | X)), B = CPre(settled), minus B.

    Removal: a candidate leaves when it is a controller state without a successor in
    settled | B | X, or an environment state with one outside."""
    x = cand.copy()
    members = np.flatnonzero(cand)
    ok = settled | in_cpre | x
    which, edge = gather(g.ptr, members)
    good = np.bincount(which, weights=ok[g.dst[edge]], minlength=members.size).astype(np.int64)
    count = np.zeros(g.n, dtype=np.int64)
    count[members] = good
    deg = g.deg[members]
    bad = members[np.where(g.env[members], good < deg, good == 0)]
    x[bad] = False
    frontier = bad
    while frontier.size:
        p = g.preds(frontier)
        p = p[x[p]]
        np.subtract.at(count, p, 1)
        p = g.unique(p)
        gone = p[g.env[p] | (count[p] == 0)]
        x[gone] = False
        frontier = gone
    return np.flatnonzero(x)
