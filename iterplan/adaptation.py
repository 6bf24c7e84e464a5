"""``iterplan adapt``'s work: compile and synthesise the new task, check the transition
with MTSA's dynamic controller update, and hand the runtime a request.

The transition check (docs/adapt.md) is an ``updatingController`` problem solved by
``iterplan_compiler.synthesis.update`` (Nahabedian et al., IEEE TSE 2018, as MTSA
implements it):

- E||C: the running controller (its closed-loop LTS: every move of the old mission);
  a terminal state (a mission that landed) idles on an uncontrollable ``idle``;
- mapping: the old controller without its landing (a request after ``land`` is never
  served), with ``reconfigure`` at every switch point the task's ``when`` allows, into
  the new controller's airborne state; the new controller's labels are prefixed
  ``new_`` so the two plans' labels stay apart;
- goals: MTSA's phase goals (<>stopOldSpec, <>startNewSpec, <>reconfigure once
  beginUpdate) with ``!StopOldSpec -> !Reconfigured`` (the old layer runs until the old
  spec is dropped) and ``StartNewSpec -> Reconfigured`` (the new spec starts on the new
  layer). ``after_round`` also counts the old iterator's yes_next answers up to the
  workspace size: the iterator's R is finite, which the update game does not know
  otherwise (MTSA's update reads no environment assumption).

Realizable: from every state the old mission can be in when the request comes,
whatever the world answers, the switch point is reached and the new controller
started, never during take-off or landing.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from iterplan_compiler.lts import LTS, Fluent, Goal
from runtime.adapt import (
    WHEN,
    adapt_dir,
    check_compatible,
    entry_state,
    next_request_number,
    pending_requests,
    running_runtime,
    switched_records,
)
from runtime.atomic import write_text_atomic
from runtime.errors import InputError, UnrealizableError
from runtime.plan import About, BindingKind, Plan

_FREE_CAPS = ("go_next", "land", "loiter")


@dataclass
class Staged:
    """The new mission, compiled and synthesised into RUNDIR/adapt/N/."""

    n: int
    folder: Path
    plan: Plan
    controller: object
    when: str
    carry_over: list[str]
    timings: dict
    hook_path: str | None = None   # the task's folder, where its hooks import from


def hook_path_of(rundir: Path, folder: Path) -> str | None:
    """The folder the hooks of the adapted mission in ``folder`` import from (None: no hooks)."""
    for p in sorted(adapt_dir(rundir).glob("*-*.json")):
        try:
            doc = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if adapt_dir(rundir) / str(doc.get("dir")) == folder and doc.get("hook_path"):
            return doc["hook_path"]
    return None


# ------------------------------------------------------------------------- the run
def current_mission(rundir: Path):
    """(plan, controller) of the mission running (or resumable) in RUNDIR."""
    from runtime.controller import Controller

    switched = switched_records(rundir)
    if switched:
        last = switched[-1]
        folder = adapt_dir(rundir) / last["dir"]
        return (Plan.load(folder / f"{last['plan']}.plan.json"),
                Controller.load(folder / f"{last['plan']}.controller.json"))
    marker = running_runtime(rundir)
    sha = marker.get("spec_sha256") if marker else _journal_sha(rundir)
    for plan_path in sorted(rundir.glob("*.plan.json")):
        plan = Plan.load(plan_path)
        if not sha or plan.spec_sha256 == sha:
            name = plan_path.name[: -len(".plan.json")]
            for ctrl in (rundir / f"{name}.controller.json", rundir / f"{plan.controller_composite}.controller.json"):
                if ctrl.is_file():
                    return plan, Controller.load(ctrl)
    raise InputError(f"{rundir}: cannot find the running mission's plan and controller "
                     "(NAME.plan.json, NAME.controller.json) in the run folder")


def _journal_sha(rundir: Path) -> str | None:
    try:
        doc = json.loads((rundir / "journal.json").read_text())
    except (OSError, ValueError):
        return None
    return doc.get("spec_sha256") if doc.get("final") is None else None


def check_running(rundir: Path) -> str:
    """'running' or 'resumable'; InputError when no mission runs in RUNDIR."""
    if not rundir.is_dir():
        raise InputError(f"{rundir}: no such run folder")
    if running_runtime(rundir) is not None:
        return "running"
    if _journal_sha(rundir):
        return "resumable"
    raise InputError(f"{rundir}: no mission is running there (no live runtime, no journal of an "
                     "unfinished flight): start one with `iterplan sim` or `iterplan fly`")


# ------------------------------------------------------------------------ new task
def stage(task: Path, rundir: Path, allow_hooks: bool = False) -> Staged:
    """Compile and synthesise ``task`` into RUNDIR/adapt/N/ (exit 2 bad task, 1 unrealizable).

    A task whose sensors or actions call hook code needs ``allow_hooks``: its hooks are then
    imported here first (a hook that does not import is exit 2 before anything is asked of the
    running mission), and the runtime imports them at the switch from the task's folder."""
    import yaml

    from iterplan.loader import PrepareError, admit_hooks
    from iterplan_compiler.compile import compile_task_file
    from iterplan_compiler.fsp import load_spec
    from iterplan_compiler.synthesis.api import solve
    from iterplan_compiler.synthesis.output import result_document
    from runtime.controller import Controller

    t0 = time.perf_counter()
    compiled = compile_task_file(task)
    settings = (yaml.safe_load(task.read_text()) or {}).get("adapt") or {}
    t1 = time.perf_counter()
    spec = load_spec(compiled.spec_text, f"{compiled.name}.lts")
    result = solve(spec.synthesis_problem(compiled.controller_name))
    t2 = time.perf_counter()
    try:
        hook_notes = admit_hooks(compiled.plan, task.resolve().parent, allow_hooks)
    except PrepareError as err:
        raise InputError(f"{task}: {err}") from None
    if not result.realizable:
        raise UnrealizableError(f"{task}: the new task is unrealizable (cannot guarantee "
                                f"{result.failing_goal}); the running mission goes on untouched")
    n = next_request_number(rundir)
    folder = adapt_dir(rundir) / str(n)
    tmp = adapt_dir(rundir) / f"{n}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    compiled.write(tmp)
    sha = hashlib.sha256(compiled.spec_text.encode("utf-8")).hexdigest()
    write_text_atomic(tmp / f"{compiled.name}.controller.json",
                      json.dumps(result_document(result, sha, "builtin"), indent=1) + "\n")
    tmp.rename(folder)
    plan = Plan.load(folder / f"{compiled.name}.plan.json")
    controller = Controller.load(folder / f"{compiled.name}.controller.json")
    return Staged(n, folder, plan, controller, settings.get("when", "after_location"),
                  list(settings.get("carry_over") or []),
                  {"compile": t1 - t0, "synthesis": t2 - t1},
                  str(task.resolve().parent) if hook_notes else None)


# ---------------------------------------------------------------------- transition
def _flags(plan: Plan, controller):
    """Per controller state, the (airborne, on_leg, landing) situations it is reached in."""
    ops = {a: plan.labels[a].op if plan.labels.get(a) is not None else None for a in controller.alphabet}
    start = (controller.initial, False, False, False)
    seen = {start}
    stack = [start]
    while stack:
        s, air, leg, land = stack.pop()
        for a, t in controller.out[s].items():
            op = ops.get(a)
            nxt = (t, air or op == "takeoff_done", (leg or op == "go_next") and op != "arrived",
                   land or op == "land")
            if 0 <= t < len(controller.out) and nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return seen


def switch_states(plan: Plan, controller, when: str) -> set[int]:
    """Old controller states where the runtime may switch (runtime.adapt.quiet, statically)."""
    good = set()
    situations = _flags(plan, controller)
    for s, air, leg, land in situations:
        if not air or leg or land:
            continue
        offered = [a for a in controller.out[s] if a in controller.controllable]
        if not offered:
            continue
        ok, head = True, False
        for a in offered:
            b = plan.labels.get(a)
            if b is None:
                ok = False
            elif b.kind is BindingKind.ITERATOR:
                head = head or b.op == "has_next"
            elif not (b.kind is BindingKind.CAPABILITY and b.op in _FREE_CAPS
                      or b.kind is BindingKind.SENSOR and b.about is About.NEXT):
                ok = False
        if ok and (head or when == "asap"):
            good.add(s)
    # a state also reached on a leg or landing is not quiet there; the runtime checks each time
    bad = {s for s, air, leg, land in situations if leg or land}
    return good - bad


def _lts(controller, name: str, prefix: str = "", drop=frozenset(), idle: bool = False) -> LTS:
    trans = []
    for row in controller.out:
        out = {prefix + a: [t] for a, t in row.items() if a not in drop and 0 <= t < len(controller.out)}
        if idle and not out:
            out["idle"] = [len(trans)]
        trans.append(out)
    alphabet = frozenset(a for row in trans for a in row) | {prefix + a for a in controller.alphabet
                                                             if a not in drop}
    return LTS(name, alphabet, trans, controller.initial)


def _mapping(old_plan, old, new_plan, new, when: str) -> tuple[LTS, LTS]:
    """(E||C, mapping): the old controller, and the old controller without its landing
    plus reconfigure at the switch points into the new controller."""
    landing = frozenset(a for a in old.alphabet
                        if old_plan.labels.get(a) is not None and old_plan.labels[a].op == "land")
    switch = switch_states(old_plan, old, when)
    running = _lts(old, "running", idle=True)
    old_lts = _lts(old, "old", drop=landing)
    new_lts = _lts(new, "new", prefix="new_", idle=True)
    entry = entry_state(new_plan, new)
    if when == "after_round":
        running, keys = _counted(old_plan, running)
        old_lts, keys = _counted(old_plan, old_lts)
        switch = {i for i, (s, last_no, _) in enumerate(keys) if last_no and s in switch}
    k = old_lts.n_states
    trans = [dict(r) for r in old_lts.trans] + [{a: [k + t for t in ts] for a, ts in r.items()}
                                                for r in new_lts.trans]
    for s in switch:
        trans[s]["reconfigure"] = [k + entry]
    mapping = LTS("mapping", old_lts.alphabet | new_lts.alphabet | {"reconfigure"}, trans,
                  old_lts.initial)
    return running, mapping


def _counted(old_plan, lts: LTS) -> tuple[LTS, list]:
    """after_round: states (s, the last iterator answer was no_next); the same product for
    E||C and the mapping keeps the beginUpdate link one to one."""
    ops = {a: old_plan.labels[a].op if old_plan.labels.get(a) is not None else None
           for a in lts.alphabet}
    index, keys, trans, queue = {}, [], [], []

    def sid(key):
        if key not in index:
            index[key] = len(keys)
            keys.append(key)
            trans.append({})
            queue.append(key)
        return index[key]

    sid((lts.initial, False, 0))
    while queue:
        key = queue.pop()
        s, last_no, _ = key
        row = trans[index[key]]
        for a, ts in lts.trans[s].items():
            op = ops.get(a)
            row[a] = [sid((ts[0], op == "no_next" or (last_no and op != "yes_next"), 0))]
    return LTS(lts.name, lts.alphabet, trans, 0), keys


def _round_ends(old_plan, old) -> tuple[Goal, Fluent]:
    """The assumption []<>(the last iterator answer was no_next): every round of the old
    iterator ends, as R is finite (an extension of MTSA's update, which assumes only
    <>beginUpdate)."""
    ops = {a: old_plan.labels[a].op if old_plan.labels.get(a) is not None else None
           for a in old.alphabet}
    fluent = Fluent("RoundEnded", frozenset(a for a, o in ops.items() if o == "no_next"),
                    frozenset(a for a, o in ops.items() if o == "yes_next"))
    return Goal("ROUND_ENDS", ("fluent", fluent.name)), fluent


def check_transition(old_plan: Plan, old, new_plan: Plan, new, when: str, round_ends: bool = True):
    """Solve the update problem of the module docstring; the SynthesisResult. ``round_ends``
    False leaves out after_round's assumption (MTSA's update as it is)."""
    from iterplan_compiler.synthesis.api import solve
    from iterplan_compiler.synthesis.update import UpdateParts, update_problem

    if when not in WHEN:
        raise InputError(f"adapt.when: expected one of {', '.join(WHEN)}, got {when!r}")
    running, mapping = _mapping(old_plan, old, new_plan, new, when)
    controllable = frozenset(old.controllable) | {"new_" + a for a in new.controllable} | \
        {"stopOldSpec", "startNewSpec", "reconfigure"}
    fluents = {"StopOldSpec": Fluent("StopOldSpec", frozenset({"stopOldSpec"}), frozenset({"beginUpdate"})),
               "StartNewSpec": Fluent("StartNewSpec", frozenset({"startNewSpec"}), frozenset({"beginUpdate"})),
               "Reconfigured": Fluent("Reconfigured", frozenset({"reconfigure"}), frozenset({"beginUpdate"}))}
    parts = UpdateParts(f"Adapt_{old_plan.name}_to_{new_plan.name}", running, mapping,
                        [("OLD_LAYER", ("not", ("fluent", "Reconfigured")))],
                        [("NEW_LAYER", ("fluent", "Reconfigured"))], None, controllable, [], fluents, [])
    problem, sizes = update_problem(parts)
    if when == "after_round" and round_ends:
        goal, fluent = _round_ends(old_plan, old)
        problem.assumptions.append(goal)
        problem.fluents[fluent.name] = fluent
    result = solve(problem)
    result.stats.update(sizes)
    return result


def request(rundir: Path, task: Path, allow_hooks: bool = False) -> dict:
    """The whole of ``iterplan adapt``: returns what it wrote and measured."""
    t0 = time.perf_counter()
    state = check_running(rundir)
    waiting = pending_requests(rundir)
    if waiting:
        raise InputError(f"{waiting[0]}: a switch is already requested and not yet made; "
                         "adapt again once it has switched")
    old_plan, old = current_mission(rundir)
    staged = None
    try:
        staged = stage(task, rundir, allow_hooks)
        if staged.when not in WHEN:
            raise InputError(f"{task}: adapt.when: expected one of {', '.join(WHEN)}")
        check_compatible(old_plan, staged.plan)
        t1 = time.perf_counter()
        result = check_transition(old_plan, old, staged.plan, staged.controller, staged.when)
        t2 = time.perf_counter()
        if not result.realizable:
            play = result.counterplay.format() if result.counterplay is not None else "?"
            raise UnrealizableError(f"the transition from {old_plan.name} to {staged.plan.name} "
                                    f"(when: {staged.when}) cannot be assured: cannot guarantee "
                                    f"{result.failing_goal}; the world can keep the old mission "
                                    f"from every switch point: {play} ([controller moves]); the "
                                    "running mission goes on untouched")
    except BaseException:
        if staged is not None:
            shutil.rmtree(staged.folder, ignore_errors=True)
        raise
    doc = {"format": "iterplan-adapt/1", "n": staged.n, "dir": str(staged.n), "plan": staged.plan.name,
           "spec_sha256": staged.plan.spec_sha256, "task": str(task), "when": staged.when,
           "carry_over": staged.carry_over, "from_plan": old_plan.name, "requested": time.time(),
           "hook_path": staged.hook_path,
           "transition": {"verdict": result.verdict, "controller_states": result.controller.n_states,
                          **{k: v for k, v in result.stats.items() if k != "seconds"}},
           "timings": {**{k: round(v, 4) for k, v in staged.timings.items()},
                       "transition": round(t2 - t1, 4), "adapt_total": round(time.perf_counter() - t0, 4)}}
    path = adapt_dir(rundir) / f"request-{staged.n}.json"
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")   # the commit: the runtime acts on it
    doc["state"] = state
    doc["path"] = str(path)
    return doc
