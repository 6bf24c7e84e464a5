"""``iterplan check``: verify a controller against a synthesis problem.

Written independently of the solver (nothing from ``game``, ``gr1`` or
``strategy``): it composes the controller with the plant and the goal fluents by
ordinary LTSA parallel composition (docs/mtsa-semantics.md §3.1, §4.2) and checks,
on the reachable product:

  1. ERROR is never reached (every safety property holds);
  2. no reachable state is a deadlock;
  3. the controller never blocks an uncontrollable action that the plant enables;
  4. every cycle that visits every assumption A_i infinitely often visits every
     guarantee G_j: for each j, the product with the G_j states removed has no
     nontrivial SCC that meets every A_i.

Goal-fluent actions that are not in the plant alphabet are free moves of the
fluent processes (MTSA's t8 behaviour), exactly as in the composition.
"""

from __future__ import annotations

import gc
from collections import deque
from dataclasses import dataclass, field

from ..graphs import bfs_path, is_nontrivial, sccs
from ..lts import ERROR, LTS, Formula, SynthesisProblem


@dataclass
class Failure:
    prop: str  # "safety", "deadlock", "uncontrollable", "liveness"
    message: str
    trace: list[str]
    cycle: list[str] = field(default_factory=list)

    def format(self) -> str:
        text = f"{self.prop}: {self.message}\n  trace: {' '.join(self.trace) or '(initial state)'}"
        if self.cycle:
            text += f"\n  cycle: ( {' '.join(self.cycle)} )^ω"
        return text


@dataclass
class CheckReport:
    ok: bool
    failures: list[Failure]
    product_states: int

    def format(self) -> str:
        if self.ok:
            return f"controller OK ({self.product_states} product states)"
        return "\n".join(f.format() for f in self.failures)


def _names(f: Formula, acc: set[str]) -> set[str]:
    if f[0] == "fluent":
        acc.add(f[1])
    for sub in f[1:]:
        if isinstance(sub, tuple):
            _names(sub, acc)
    return acc


def _holds(f: Formula, true: frozenset[str]) -> bool:
    op = f[0]
    if op == "true":
        return True
    if op == "false":
        return False
    if op == "fluent":
        return f[1] in true
    if op == "not":
        return not _holds(f[1], true)
    a, b = _holds(f[1], true), _holds(f[2], true)
    return {"and": a and b, "or": a or b, "implies": (not a) or b, "iff": a == b}[op]


def check_controller(problem: SynthesisProblem, controller: LTS, all_failures: bool = False) -> CheckReport:
    """Verify ``controller`` against ``problem``; report the first failure (or all)."""
    was_enabled = gc.isenabled()
    gc.disable()  # many small tuples, no cycles: the collector would only slow us down
    try:
        report = _check(problem, controller, all_failures)
        if problem.marking is not None and (report.ok or all_failures):
            # marking problems: nonblocking instead of the (empty) GR(1) guarantees
            from .nonblocking import is_nonblocking

            if not is_nonblocking(problem, controller):
                report = CheckReport(False, report.failures + [Failure(
                    "nonblocking", "a reachable state cannot reach a marked state", [])],
                    report.product_states)
        return report
    finally:
        if was_enabled:
            gc.enable()


def _check(problem: SynthesisProblem, controller: LTS, all_failures: bool) -> CheckReport:
    plant = problem.plant
    goals_used: set[str] = set()
    for goal in [*problem.assumptions, *problem.guarantees, *problem.failures]:
        _names(goal.formula, goals_used)
    fluents = [problem.fluents[name] for name in sorted(goals_used)]
    free = sorted(set().union(*(f.initiating | f.terminating for f in fluents)) - plant.alphabet)
    unc = lambda a: a not in problem.controllable  # noqa: E731

    def update(true: frozenset[str], a: str) -> frozenset[str]:
        now = set(true)
        for f in fluents:
            if a in f.initiating:
                now.add(f.name)
            elif a in f.terminating:
                now.discard(f.name)
        return frozenset(now)

    def plant_moves(p: int):
        for a, ts in plant.trans[p].items():
            for t in ts:
                yield a, t
        for a in free:
            yield a, p

    start = (plant.initial, controller.initial, frozenset(f.name for f in fluents if f.initially))
    parent: dict = {start: None}
    succ: dict = {}
    failures: list[Failure] = []
    queue = deque([start])

    def trace_to(node) -> list[str]:
        labels = []
        while parent[node] is not None:
            node, a = parent[node]
            labels.append(a)
        return labels[::-1]

    while queue and (all_failures or not failures):
        node = queue.popleft()
        p, c, val = node
        moves = []
        c_out = controller.trans[c] if c != ERROR else {}
        for a, t in plant_moves(p):
            if a in controller.alphabet:
                targets = c_out.get(a, [])
                if not targets and unc(a):
                    failures.append(Failure(
                        "uncontrollable",
                        f"controller blocks uncontrollable {a!r} that the plant allows",
                        trace_to(node)))
            else:
                targets = [c]
            for d in targets:
                moves.append((a, (t, d, update(val, a))))
        if not moves:
            failures.append(Failure("deadlock", "no action is possible", trace_to(node)))
        out = []
        for a, nxt in moves:
            if nxt[0] == ERROR:
                names = ", ".join(problem.safety_names) or "the plant's ERROR state"
                failures.append(Failure("safety", f"ERROR reached on {a!r} (safety: {names})",
                                        trace_to(node) + [a]))
                continue
            out.append((a, nxt))
            if nxt not in parent:
                parent[nxt] = (node, a)
                queue.append(nxt)
        succ[node] = out

    if not failures:
        failures += _liveness(problem, start, succ)
    return CheckReport(ok=not failures, failures=failures if all_failures else failures[:1],
                       product_states=len(succ))


def _liveness(problem: SynthesisProblem, start, succ: dict) -> list[Failure]:
    nodes = list(succ)
    targets = lambda v: [w for _, w in succ[v]]  # noqa: E731
    edges = lambda v: succ[v]  # noqa: E731
    assumptions = [g.formula for g in problem.assumptions] or [("true",)]
    excused = [f.formula for f in problem.failures]
    for goal in problem.guarantees:
        # controllerSpec ``failure``: []<>G_j is []<>(G_j or some failure formula).
        region = [v for v in nodes if not _holds(goal.formula, v[2])
                  and not any(_holds(f, v[2]) for f in excused)]
        region_set = set(region)
        for comp in sccs(region, targets):
            if not is_nontrivial(comp, lambda v: [w for w in targets(v) if w in region_set]):
                continue
            comp_set = set(comp)
            if not all(any(_holds(a, v[2]) for v in comp) for a in assumptions):
                continue
            prefix = bfs_path(start, lambda v: v in comp_set, edges)
            entry = prefix[-1][1] if prefix else start
            cycle, here = [], entry
            for a in assumptions:
                seg = bfs_path(here, lambda v, a=a: _holds(a, v[2]), edges, lambda v: v in comp_set)
                cycle += seg
                here = seg[-1][1] if seg else here
            cycle += bfs_path(here, lambda v: v == entry, edges, lambda v: v in comp_set,
                              min_length=0 if cycle else 1)
            return [Failure(
                "liveness",
                f"a cycle meets every assumption infinitely often but never {goal.name}",
                [a for a, _ in prefix], [a for a, _ in cycle])]
    return []
