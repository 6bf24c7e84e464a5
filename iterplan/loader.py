"""From what the user points at to a plan and a controller, compiling and
synthesising (builtin engine) only where needed.

``iterplan sim`` and ``iterplan fly`` accept a task file, or a directory that
already holds ``NAME.plan.json`` and ``NAME.controller.json`` (the outputs of
``compile`` and ``synth``). Stages only pass data forward: this module calls
the compiler, then synthesis, and hands their files to the runtime.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from iterplan_compiler.errors import TaskError
from runtime.atomic import write_text_atomic
from runtime.errors import InputError, IterplanError
from runtime.safe_files import MIB, read_text

MAX_SPEC_BYTES = 64 * MIB
MAX_CONTROLLER_BYTES = 256 * MIB


class PrepareError(InputError):
    """The target cannot be turned into a plan and a controller (exit code 2)."""


@dataclass
class Prepared:
    """What a mission runs: the plan and controller files, the spec they come from, and notes."""

    plan_path: Path
    ctrl_path: Path
    spec_text: str
    spec_file: str
    notes: list[str] = field(default_factory=list)
    spec: object = None  # the parsed spec, once parsed

    def __iter__(self):
        """Unpacks as (plan_path, ctrl_path, notes), as callers of ``prepare`` always did."""
        return iter((self.plan_path, self.ctrl_path, self.notes))


def prepare(target: Path, workdir: Path, controller_file: Path | None = None) -> Prepared:
    """The plan, controller and spec for a task file or a compiled directory.

    A directory must hold ``NAME.plan.json`` and the spec it was compiled with,
    ``NAME.lts``. Its controller is ``controller_file`` when given, else
    ``NAME.controller.json`` (what ``synth TASK.yaml`` writes) or
    ``COMPOSITE.controller.json`` (what ``synth NAME.lts`` writes), whichever was
    synthesised from this spec; one synthesised from another spec (a task edited
    and recompiled into the same folder) is stale: it is left alone, said so,
    and the controller is synthesised again into ``workdir``.
    """
    from runtime.plan import Plan

    if target.is_dir():
        plans = sorted(target.glob("*.plan.json"))
        if len(plans) != 1:
            raise PrepareError(f"{target}: expected exactly one NAME.plan.json, found {len(plans)}")
        plan_path = plans[0]
        name = plan_path.name[: -len(".plan.json")]
        plan = Plan.load(plan_path)
        spec_path = target / f"{name}.lts"
        if not spec_path.exists():  # (a FIFO or a folder there: the reader below says so)
            raise PrepareError(f"{target}: no {name}.lts, the spec to check the controller against: "
                               "compile the task into this folder again")
        spec_text = read_text(spec_path, MAX_SPEC_BYTES, "spec", error=PrepareError)
        spec = _parse(spec_text, str(spec_path))  # a hand-edited spec: its located error first
        if plan.spec_sha256 and _sha(spec_text) != plan.spec_sha256:
            raise PrepareError(f"{target}: {spec_path.name} and {plan_path.name} come from different "
                               "compilations: compile the task into this folder again")
        prepared = Prepared(plan_path, Path(), spec_text, str(spec_path), spec=spec)
        if controller_file is not None:
            prepared.ctrl_path = controller_file
        else:
            prepared.ctrl_path = _controller_in(target, name, plan.controller_composite, spec_text, prepared.notes)
        if prepared.ctrl_path is None:
            prepared.ctrl_path = workdir / f"{name}.controller.json"
            _synthesise(spec_text, str(spec_path), plan.controller_composite, prepared.ctrl_path)
            prepared.notes.append(f"synthesised {prepared.ctrl_path} (builtin)")
        return prepared
    if not target.exists():
        raise PrepareError(f"{target}: no such task file or directory")
    from iterplan_compiler.compile import compile_task_file

    compiled = compile_task_file(target)
    spec_path, plan_path = compiled.write(workdir)
    prepared = Prepared(plan_path, Path(), compiled.spec_text, str(spec_path), list(compiled.warnings))
    if controller_file is not None:
        prepared.ctrl_path = controller_file
        prepared.notes.append(f"compiled {compiled.name} into {workdir}")
    else:
        prepared.ctrl_path = workdir / f"{compiled.name}.controller.json"
        _synthesise(compiled.spec_text, str(spec_path), compiled.controller_name, prepared.ctrl_path)
        prepared.notes.append(f"compiled and synthesised {compiled.name} (builtin) into {workdir}")
    return prepared


def _controller_in(folder: Path, name: str, composite: str, spec_text: str, notes: list[str]) -> Path | None:
    """The controller file of ``folder`` synthesised from ``spec_text``, or None (stale ones noted)."""
    sha = _sha(spec_text)
    for candidate in (folder / f"{name}.controller.json", folder / f"{composite}.controller.json"):
        if not candidate.is_file():
            continue
        try:
            made_from = json.loads(read_text(candidate, MAX_CONTROLLER_BYTES, "controller")).get("spec_sha256")
        except (InputError, ValueError, AttributeError, RecursionError):
            made_from = None  # unreadable: the controller reader says why, if it is the one used
        if made_from in (sha, None):
            return candidate
        notes.append(f"ignoring {candidate}: it was synthesised from another spec than {name}.lts (stale)")
    return None


def verify_controller(prepared: Prepared, composite: str) -> None:
    """Check the controller against its spec with the independent checker
    (``iterplan_compiler.synthesis.check``): it must never reach ERROR, never
    deadlock, never block what the environment may do, and meet the goals.
    A controller that fails is refused (PrepareError, exit 2, with the reason)."""
    from iterplan_compiler.synthesis.check import check_controller
    from iterplan_compiler.synthesis.output import read_controller

    spec = prepared.spec or _parse(prepared.spec_text, prepared.spec_file)
    problem = spec.synthesis_problem(composite)
    lts, controllable, doc = read_controller(prepared.ctrl_path)
    wanted = frozenset(problem.controllable) & lts.alphabet
    if frozenset(controllable) != wanted:
        # The runtime issues exactly the labels the file calls controllable: they must be the spec's.
        differ = sorted(frozenset(controllable) ^ wanted)
        raise PrepareError(f"{prepared.ctrl_path}: the controller's controllable labels are not the spec's "
                           f"(they differ on {', '.join(differ)}): synthesise it again")
    made_from = doc.get("spec_sha256")
    if made_from and made_from != _sha(prepared.spec_text):
        raise PrepareError(f"{prepared.ctrl_path}: the controller was synthesised from another spec than "
                           f"{prepared.spec_file}: synthesise it again (`iterplan synth {prepared.spec_file}`)")
    report = check_controller(problem, lts)
    if not report.ok:
        first = report.failures[0]
        raise PrepareError(f"{prepared.ctrl_path}: the controller fails its check against {prepared.spec_file} "
                           f"(`iterplan check` says why): {first.prop}: {first.message}; trace: "
                           f"{' '.join(first.trace[:12]) or '(initial state)'}"
                           + (" ..." if len(first.trace) > 12 else ""))


def plan_hooks(plan) -> list[tuple[str, str]]:
    """(where, module:function) of every hook a plan names: sensors, actions, label bindings."""
    found = [(f"sensors.{name}.hook", s.hook) for name, s in plan.sensors.items() if s.hook]
    found += [(f"actions.{name}.hook", a.hook) for name, a in plan.actions.items() if a.hook]
    found += [(f"labels.{label}.hook", b.hook) for label, b in plan.labels.items()
              if b.hook and (f"actions.{b.action}.hook", b.hook) not in found]
    return found


def admit_hooks(plan, folder: Path, allow: bool) -> list[str]:
    """Hooks run arbitrary code: import them only when the user allows it (``--allow-hooks``).

    Without permission a plan that names a hook is refused (PrepareError,
    exit 2, naming each hook). With it, ``folder`` (the task's) joins the
    import path and every hook is imported now, before anything flies, each
    with a note of the module and the file it came from.
    """
    from runtime.sensors import SensorError, load_hook

    hooks = plan_hooks(plan)
    if not hooks:
        return []
    named = ", ".join(f"'{h}' ({where})" for where, h in hooks)
    if not allow:
        raise PrepareError(f"{plan.name}: the plan calls hook code ({named}); a hook runs arbitrary Python: "
                           "give --allow-hooks to import it")
    add_hook_path(folder)
    notes = []
    for where, hook in hooks:
        try:
            function = load_hook(hook)
        except SensorError as err:
            raise PrepareError(f"{err} (at {where})") from None
        module = sys.modules.get(getattr(function, "__module__", "") or "")
        origin = getattr(module, "__file__", None) or "a built-in module"
        notes.append(f"hook '{hook}' ({where}): imported module {hook.partition(':')[0]} from {origin}")
    return notes


def load_mission(target: Path, workdir: Path, controller_file: Path | None = None, allow_hooks: bool = False):
    """(Plan, runtime Controller, notes) for a task file or a compiled directory.

    Hooks are imported only with ``allow_hooks`` (``admit_hooks``). The
    controller (the folder's, the one synthesised, or ``controller_file``)
    is checked against the spec before anything runs (``verify_controller``),
    and the notes say which file runs. Every input problem (a bad task, a bad
    spec, a bad plan, an unreadable or failing controller: any
    ``IterplanError``) is a PrepareError whose message is the located one.
    """
    from runtime.controller import Controller
    from runtime.plan import Plan

    try:
        prepared = prepare(target, workdir, controller_file)
        plan = Plan.load(prepared.plan_path)
        verify_controller(prepared, plan.controller_composite)
        controller = Controller.load(prepared.ctrl_path)
        hook_notes = admit_hooks(plan, target if target.is_dir() else target.parent, allow_hooks)
    except (IterplanError, OSError) as err:
        raise PrepareError(str(err)) from None
    notes = prepared.notes + hook_notes + [f"running controller {prepared.ctrl_path} (checked against {prepared.spec_file})"]
    return plan, controller, notes


def _parse(text: str, filename: str):
    from iterplan_compiler.fsp import load_spec

    return load_spec(text, filename)


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def add_hook_path(folder: Path) -> None:
    """Let hooks beside a task import: put its folder first on ``sys.path``, unless it is there already."""
    entry = str(Path(folder).resolve())
    if entry not in sys.path:
        sys.path.insert(0, entry)


def _synthesise(spec_text: str, filename: str, composite: str, out: Path) -> None:
    from iterplan_compiler.fsp import load_spec
    from iterplan_compiler.synthesis.api import solve
    from iterplan_compiler.synthesis.output import result_document

    spec = load_spec(spec_text, filename)
    result = solve(spec.synthesis_problem(composite))
    if result.verdict != "realizable":
        raise PrepareError(f"{filename}: the spec is unrealizable ({getattr(result, 'failing_goal', '')}): "
                           "run `iterplan synth` on it for the environment's winning play")
    doc = result_document(result, hashlib.sha256(spec_text.encode("utf-8")).hexdigest(), "builtin")
    write_text_atomic(out, json.dumps(doc, indent=1) + "\n")


__all__ = ["prepare", "load_mission", "verify_controller", "Prepared", "PrepareError", "TaskError"]
