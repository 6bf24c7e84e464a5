"""Dynamic controller update (MTSA's ``updatingController``) on the builtin GR(1) engine.

The construction follows Nahabedian, Braberman, D'Ippolito, Honiden, Kramer, Tei,
Uchitel, "Dynamic Update of Discrete Event Controllers" (IEEE TSE 2018) as the current
MTSA source implements it (docs/mtsa-controller-update.md §3-5):

1. E_u: the running system E||C, with a ``beginUpdate`` edge from every state that a
   common trace of E||C and the mapping LTS reaches to (a copy of) the mapping state,
   then the whole mapping LTS with ``stopOldSpec``/``startNewSpec`` self-loops.
2. Before ``beginUpdate`` the old controller's controllable moves are renamed ``x.old``
   (environment moves: the update controller cannot prune what already runs).
3. Fluents are embedded (user fluents, event atoms as "the last action was e"), then
   every state violating ``!StopOldSpec -> old`` / ``StartNewSpec -> new`` / ``T``
   loses its successors (a dead end loses), and a second ``stopOldSpec`` or
   ``startNewSpec`` is a dead end.
4. GR(1): assume <>beginUpdate, guarantee <>stopOldSpec, <>startNewSpec, <>reconfigure,
   excused by the failure sets of both goals.

Differences from MTSA, on purpose (§8 step 7): the output alphabet keeps every domain
action (MTSA throws ``Action: x is not in the alphabet`` when an old controllable
action never occurs after the update) and nothing is global.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from ..lts import LTS, Fluent, Goal, SynthesisProblem

BEGIN, STOP_OLD, START_NEW, RECONFIGURE = "beginUpdate", "stopOldSpec", "startNewSpec", "reconfigure"
PHASE_FLUENTS = ("StopOldSpec", "StartNewSpec")
OLD_SUFFIX = ".old"


@dataclass
class UpdateParts:
    """What an updatingController block refers to, resolved."""

    name: str
    running: LTS                 # E||C
    mapping: LTS
    old_safety: list[tuple[str, tuple]]      # (property name, state formula)
    new_safety: list[tuple[str, tuple]]
    transition: tuple[str, tuple] | None
    controllable: frozenset[str]
    failures: list[Goal]
    fluents: dict[str, Fluent]
    warnings: list[str]


def update_parts(spec, name: str, resolve) -> UpdateParts:
    """Resolve block ``name`` of ``spec``: compose oldController and mapping (``resolve``
    answers the controller composites they use) and read both goals' safety lists."""
    refs = spec.update_references(name)
    running = spec.compose(refs["oldController"], resolve)
    mapping = spec.compose(refs["mapping"], resolve)
    warnings: list[str] = []
    old_spec = spec.controller_specs[refs["oldGoal"]]
    new_spec = spec.controller_specs[refs["newGoal"]]
    alphabet = running.alphabet | mapping.alphabet
    controllable = frozenset()
    failures: list[Goal] = []
    for cspec in (old_spec, new_spec):
        if "controllable" in cspec.entries:
            controllable |= spec._controllable(cspec, LTS("", alphabet, []), warnings)
        failures += spec._failures(spec.composites[name], cspec)
    old = [(n, spec.property_state_formula(n, name)) for n, _ in spec._names(old_spec, "safety")]
    new = [(n, spec.property_state_formula(n, name)) for n, _ in spec._names(new_spec, "safety")]
    trans = None
    if "transition" in refs:
        trans = (refs["transition"], spec.property_state_formula(refs["transition"], name))
    controllable |= {STOP_OLD, START_NEW, RECONFIGURE}
    return UpdateParts(name, running, mapping, old, new, trans, frozenset(controllable),
                       failures, dict(spec.fluents), warnings)


# ----------------------------------------------------------------------------- E_u
def environment(parts: UpdateParts) -> tuple[LTS, int]:
    """E_u (§3.2) and the number of its pre-request states (zone a = states 0..n-1)."""
    run, mp = parts.running, parts.mapping
    n_old = run.n_states
    trans: list[dict[str, list[int]]] = [dict() for _ in range(n_old + mp.n_states)]
    for s, row in enumerate(run.trans):
        for label, targets in row.items():
            shown = label + OLD_SUFFIX if label in parts.controllable else label
            trans[s][shown] = list(targets)
    for m, row in enumerate(mp.trans):
        out = trans[n_old + m]
        for label, targets in row.items():
            out[label] = [n_old + t for t in targets]
        out[STOP_OLD] = [n_old + m]
        out[START_NEW] = [n_old + m]
    # beginUpdate along the common traces of E||C and the mapping (linkWithBeginUpdate).
    seen = {(run.initial, mp.initial)}
    queue = deque(seen)
    while queue:
        s, m = queue.popleft()
        trans[s].setdefault(BEGIN, [])
        if n_old + m not in trans[s][BEGIN]:
            trans[s][BEGIN].append(n_old + m)
        for label, targets in run.trans[s].items():
            for t in targets:
                for mt in mp.trans[m].get(label, ()):
                    if (t, mt) not in seen:
                        seen.add((t, mt))
                        queue.append((t, mt))
    alphabet = frozenset(a for row in trans for a in row) | run.alphabet | mp.alphabet
    alphabet |= {BEGIN, STOP_OLD, START_NEW}
    return LTS(parts.name, alphabet, trans, run.initial), n_old


# ----------------------------------------------------------------------- fluents/safety
def _base(label: str) -> str:
    return label[: -len(OLD_SUFFIX)] if label.endswith(OLD_SUFFIX) else label


def safety_formulas(parts: UpdateParts) -> list[tuple[str, tuple]]:
    """The update's safety list (§4.1): P_UPD_OLD, Q_UPD_NEW and T."""
    stop, start = (_phase_atom(parts, n) for n in PHASE_FLUENTS)
    out = [(f"{n}_UPD_OLD", ("implies", ("not", stop), f)) for n, f in parts.old_safety]
    out += [(f"{n}_UPD_NEW", ("implies", start, f)) for n, f in parts.new_safety]
    if parts.transition is not None:
        out.append(parts.transition)
    return out


def _phase_atom(parts: UpdateParts, name: str) -> tuple:
    # An undeclared phase fluent is read as an event of that name, as MTSA does
    # (docs/mtsa-controller-update.md §6.5); pruned() makes that event a free move.
    return ("fluent", name) if name in parts.fluents else ("action", frozenset({name}))


def _atoms(formula, out: set) -> set:
    if formula[0] in ("fluent", "action"):
        out.add(formula)
    else:
        for sub in formula[1:]:
            if isinstance(sub, tuple):
                _atoms(sub, out)
    return out


def _holds(formula, valuation: dict, last: str | None) -> bool:
    op = formula[0]
    if op == "true":
        return True
    if op == "false":
        return False
    if op == "fluent":
        return valuation[formula[1]]
    if op == "action":
        return last in formula[1]
    if op == "not":
        return not _holds(formula[1], valuation, last)
    a, b = (_holds(f, valuation, last) for f in formula[1:3])
    return {"and": a and b, "or": a or b, "implies": (not a) or b, "iff": a == b}[op]


def pruned(parts: UpdateParts, eu: LTS, formulas) -> LTS:
    """E_u with its fluents embedded, violating states made dead ends and a second
    stopOldSpec/startNewSpec sent to ERROR (§4.1 steps 1-4): the game's plant."""
    atoms = set()
    for _, f in formulas:
        _atoms(f, atoms)
    tracked = sorted(a[1] for a in atoms if a[0] == "fluent")
    events = frozenset().union(*[a[1] for a in atoms if a[0] == "action"])
    free = sorted(e for e in events if e not in eu.alphabet)   # undeclared phase names
    fl = [parts.fluents[n] for n in tracked]
    start = (eu.initial, tuple(f.initially for f in fl), None, 0, 0)
    index = {start: 0}
    states = [start]
    trans: list[dict[str, list[int]]] = []
    error = None
    i = 0
    while i < len(states):
        key0 = states[i]
        i += 1
        row: dict[str, list[int]] = {}
        trans.append(row)
        if key0 is None:     # ERROR: a second stopOldSpec/startNewSpec
            continue
        s, val, last, stops, starts = key0
        if not all(_holds(f, dict(zip(tracked, val)), last) for _, f in formulas):
            continue
        moves = list(eu.trans[s].items()) + [(e, [s]) for e in free]
        for label, targets in moves:
            base = _base(label)
            n_stops = stops + (base == STOP_OLD)
            n_starts = starts + (base == START_NEW)
            if n_stops > 1 or n_starts > 1:
                if error is None:
                    error = len(states)
                    states.append(None)
                    index[None] = error
                row[label] = [error]
                continue
            new_val = tuple(
                True if base in f.initiating else False if base in f.terminating else v
                for f, v in zip(fl, val))
            key_last = base if base in events else None
            for t in targets:
                key = (t, new_val, key_last, n_stops, n_starts)
                if key not in index:
                    index[key] = len(states)
                    states.append(key)
                row.setdefault(label, []).append(index[key])
    alphabet = eu.alphabet | frozenset(free)
    return LTS(parts.name, alphabet, trans, 0)


def update_problem(parts: UpdateParts) -> tuple[SynthesisProblem, dict]:
    """The GR(1) problem of the update (§4.2) and the sizes MTSA logs."""
    eu, n_old = environment(parts)
    formulas = safety_formulas(parts)
    plant = pruned(parts, eu, formulas)
    fluents = {n: Fluent(n, frozenset({n}), frozenset()) for n in (BEGIN, STOP_OLD, START_NEW,
                                                                   RECONFIGURE)}
    for goal in parts.failures:
        for atom in _atoms(goal.formula, set()):
            if atom[0] == "fluent":
                f = parts.fluents[atom[1]]
                fluents[f.name] = Fluent(f.name, f.initiating | {a + OLD_SUFFIX for a in f.initiating},
                                         f.terminating | {a + OLD_SUFFIX for a in f.terminating},
                                         f.initially)
    problem = SynthesisProblem(
        parts.name, plant, parts.controllable,
        [Goal(BEGIN, ("fluent", BEGIN))],
        [Goal(g, ("fluent", g)) for g in (STOP_OLD, START_NEW, RECONFIGURE)],
        fluents, [n for n, _ in formulas], list(parts.warnings), list(parts.failures))
    sizes = {"environment_states": eu.n_states, "pre_request_states": n_old,
             "states_after_safety": plant.n_states}
    return problem, sizes


def restore_old_labels(controller: LTS) -> LTS:
    """Rename the pre-request ``x.old`` moves back to ``x`` (removeOldTransitions), keeping
    every domain action in the alphabet."""
    trans = [{_base(a): list(t) for a, t in row.items()} for row in controller.trans]
    alphabet = frozenset(_base(a) for a in controller.alphabet)
    return LTS(controller.name, alphabet, trans, controller.initial)


def solve_update(spec, name: str, resolve):
    """Answer updatingController ``name``: a SynthesisResult whose controller starts in
    E||C's initial state and offers beginUpdate wherever the update may be requested."""
    from .api import solve

    parts = update_parts(spec, name, resolve)
    if RECONFIGURE not in parts.mapping.alphabet:
        mapping = spec.update_references(name)["mapping"]
        parts.warnings.append(f"updatingController {name}: the mapping {mapping} has no "
                              "reconfigure event; the reconfigure guarantee is then met by a free "
                              "move, as for any goal action outside the plant (MTSA not run on "
                              "this case, docs/mtsa-controller-update.md §6.3)")
    problem, sizes = update_problem(parts)
    result = solve(problem)
    result.stats.update(sizes)
    if result.controller is not None:
        result.controller = restore_old_labels(result.controller)
    elif result.failing_goal is None:
        result.failing_goal = ("the update goals (beginUpdate -> stopOldSpec, startNewSpec, "
                               "reconfigure)")
    return result
