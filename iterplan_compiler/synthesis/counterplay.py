"""Explain an unrealizable GR(1) problem: which goal fails, and an environment play.

The environment wins in one of two ways (docs/mtsa-semantics.md §5.1):
  * it forces a dead end: the ERROR state (a safety property is violated) or a
    deadlock.  We compute the environment attractor of the dead ends and follow its
    layers from the initial state; the play is finite;
  * it meets every assumption infinitely often while avoiding some guarantee G_j
    from some point on.  We name the first guarantee (spec order) that is already
    lost on its own, or say that the guarantees are only lost jointly, and give a
    lasso inside the environment's winning region that avoids G_j and visits every
    A_i.

Inside the environment's winning region every controller move stays in that region,
so the controller moves shown in a play are one choice among equally losing ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..graphs import bfs_path, is_nontrivial, sccs
from .game import Game
from .gr1 import INF, Ranks, solve_ranks


@dataclass
class Step:
    label: str
    player: str  # "env" or "ctrl"


@dataclass
class CounterPlay:
    """A play from the initial state that the environment can force."""

    kind: str  # "safety", "deadlock" or "liveness"
    failing: str  # human-readable name of what cannot be guaranteed
    prefix: list[Step] = field(default_factory=list)
    cycle: list[Step] = field(default_factory=list)  # non-empty for liveness lassos
    note: str = ""

    def labels(self) -> list[str]:
        return [s.label for s in self.prefix]

    def format(self) -> str:
        """One-line rendering, e.g. ``tick (tick)^ω`` or ``a -> u -> ERROR``."""

        def show(steps):
            return " ".join(s.label if s.player == "env" else f"[{s.label}]" for s in steps)

        head = show(self.prefix) or "(initial state)"
        if self.kind == "liveness":
            if not self.cycle:
                return f"{head} ..."
            return f"{head} ( {show(self.cycle)} )^ω".replace("(initial state) ", "")
        end = "ERROR" if self.kind == "safety" else "DEADLOCK"
        return f"{head} -> {end}".replace("(initial state) -> ", "")


def _edge_label(game: Game, s: int, t: int) -> Step:
    for label, u in game.out[s]:
        if u == t and ((label not in game.controllable) == game.is_env[s]):
            return Step(label, "env" if game.is_env[s] else "ctrl")
    raise AssertionError("no game edge")


def _attractor(game: Game, targets: set[int]) -> dict[int, int]:
    """Environment attractor of ``targets``: state -> layer (0 for targets)."""
    layer = {t: 0 for t in targets}
    remaining = [len(succ) for succ in game.succ]
    frontier = list(targets)
    depth = 0
    while frontier:
        depth += 1
        nxt = []
        for t in frontier:
            for p in game.pred[t]:
                if p in layer:
                    continue
                if game.is_env[p]:
                    layer[p] = depth
                    nxt.append(p)
                else:
                    remaining[p] -= 1
                    if remaining[p] == 0:
                        layer[p] = depth
                        nxt.append(p)
        frontier = nxt
    return layer


def _follow_attractor(game: Game, layer: dict[int, int]) -> tuple[list[Step], int]:
    s = game.init
    steps = []
    while layer[s] > 0:
        t = min(game.succ[s], key=lambda u: layer.get(u, INF))
        steps.append(_edge_label(game, s, t))
        s = t
    return steps, s


def _safety_name(safety_names: list[str]) -> str:
    if len(safety_names) == 1:
        return f"safety property {safety_names[0]}"
    if safety_names:
        return "safety (" + " or ".join(safety_names) + ")"
    return "safety (the plant reaches ERROR)"


def _game_edges(game: Game, s: int):
    for t in game.succ[s]:
        yield _edge_label(game, s, t), t


def _lasso(game: Game, losing: set[int], j: int) -> tuple[list[Step], list[Step]] | None:
    """Prefix and cycle inside ``losing`` avoiding G_j and visiting every A_i."""
    succ = game.succ

    def edges(s):
        return _game_edges(game, s)

    reach = {game.init}
    stack = [game.init]
    while stack:
        s = stack.pop()
        for t in succ[s]:
            if t in losing and t not in reach:
                reach.add(t)
                stack.append(t)
    g_j = game.guarantees[j]
    region = [s for s in sorted(reach) if not g_j[s]]
    region_set = set(region)
    for comp in sccs(region, lambda s: succ[s]):
        if not is_nontrivial(comp, lambda s: [t for t in succ[s] if t in region_set]):
            continue
        comp_set = set(comp)
        if not all(any(a[s] for s in comp) for a in game.assumptions):
            continue
        prefix = bfs_path(game.init, lambda s: s in comp_set, edges, lambda s: s in reach)
        entry = prefix[-1][1] if prefix else game.init
        cycle = []
        here = entry
        for a in game.assumptions:
            seg = bfs_path(here, lambda s: a[s], edges, lambda s: s in comp_set)
            cycle += seg
            here = seg[-1][1] if seg else here
        back = bfs_path(here, lambda s: s == entry, edges, lambda s: s in comp_set, min_length=1 if not cycle else 0)
        cycle += back
        return [step for step, _ in prefix], [step for step, _ in cycle]
    return None


def explain(game: Game, ranks: Ranks, safety_names: list[str]) -> CounterPlay:
    """Name what the controller cannot guarantee from the initial state, with a play."""
    dead = {s for s in range(game.n) if not game.succ[s]}
    if game.error is not None:
        layer = _attractor(game, {game.error})
        if game.init in layer:
            steps, _ = _follow_attractor(game, layer)
            return CounterPlay("safety", _safety_name(safety_names), steps)
    layer = _attractor(game, dead)
    if game.init in layer:
        steps, end = _follow_attractor(game, layer)
        if end == game.error:
            return CounterPlay("safety", _safety_name(safety_names), steps)
        return CounterPlay(
            "deadlock",
            f"deadlock-freedom (plant state {game.plant_state[end]} has no transition)",
            steps,
        )
    if len(game.guarantees) > 1:
        for j, name in enumerate(game.guarantee_names):
            single = replace(game, guarantees=[game.guarantees[j]], guarantee_names=[name])
            r = solve_ranks(single)
            if r.r[0][single.init] == INF:
                losing = {s for s in range(game.n) if r.r[0][s] == INF}
                lasso = _lasso(single, losing, 0)
                play = CounterPlay("liveness", f"guarantee {name} ([]<>{name})")
                if lasso:
                    play.prefix, play.cycle = lasso
                return play
    losing = {s for s in range(game.n) if ranks.r[0][s] == INF}
    for j in range(len(game.guarantees)):
        lasso = _lasso(game, losing, j)
        if lasso:
            if len(game.guarantees) > 1:
                failing = "guarantees " + " and ".join(game.guarantee_names) + " jointly"
                note = f"this play avoids {game.guarantee_names[j]}"
            else:
                failing = f"guarantee {game.guarantee_names[0]} ([]<>{game.guarantee_names[0]})"
                note = ""
            return CounterPlay("liveness", failing, lasso[0], lasso[1], note)
    names = " and ".join(game.guarantee_names)
    return CounterPlay("liveness", f"guarantees {names}")


__all__ = ["CounterPlay", "Step", "explain"]
