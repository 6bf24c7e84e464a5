"""From what the user points at to a plan and a controller, compiling and
synthesising (builtin engine) only where needed.

``iterplan sim`` and ``iterplan fly`` accept a task file, or a directory that
already holds ``NAME.plan.json`` and ``NAME.controller.json`` (the outputs of
``compile`` and ``synth``). Stages only pass data forward: this module calls
the compiler, then synthesis, and hands their files to the runtime.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from iterplan_compiler.errors import TaskError
from runtime.errors import InputError, IterplanError


class PrepareError(InputError):
    """The target cannot be turned into a plan and a controller (exit code 2)."""


def prepare(target: Path, workdir: Path) -> tuple[Path, Path, list[str]]:
    """Return (plan.json, controller.json, messages) for a task file or a compiled directory."""
    notes: list[str] = []
    if target.is_dir():
        plans = sorted(target.glob("*.plan.json"))
        if len(plans) != 1:
            raise PrepareError(f"{target}: expected exactly one NAME.plan.json, found {len(plans)}")
        plan_path = plans[0]
        name = plan_path.name[: -len(".plan.json")]
        ctrl_path = target / f"{name}.controller.json"
        if not ctrl_path.exists():
            spec_path = target / f"{name}.lts"
            if not spec_path.exists():
                raise PrepareError(f"{target}: no {name}.controller.json and no {name}.lts to synthesise it from")
            from runtime.plan import Plan

            plan = Plan.load(plan_path)
            ctrl_path = workdir / f"{name}.controller.json"
            _synthesise(spec_path.read_text(), str(spec_path), plan.controller_composite, ctrl_path)
            notes.append(f"synthesised {ctrl_path} (builtin)")
        return plan_path, ctrl_path, notes
    if not target.exists():
        raise PrepareError(f"{target}: no such task file or directory")
    from iterplan_compiler.compile import compile_task_file

    compiled = compile_task_file(target)
    notes.extend(compiled.warnings)
    spec_path, plan_path = compiled.write(workdir)
    ctrl_path = workdir / f"{compiled.name}.controller.json"
    _synthesise(compiled.spec_text, str(spec_path), compiled.controller_name, ctrl_path)
    notes.append(f"compiled and synthesised {compiled.name} (builtin) into {workdir}")
    return plan_path, ctrl_path, notes


def load_mission(target: Path, workdir: Path):
    """(Plan, runtime Controller, notes) for a task file or a compiled directory.

    Every input problem (a bad task, a bad spec, a bad plan, an unreadable
    controller: any ``IterplanError``) is a PrepareError whose message is the
    located one. Sensor and camera hooks ("module:function") may live beside
    the task, so its directory joins the import path (once: loading many
    missions from one place does not grow ``sys.path``).
    """
    from runtime.controller import Controller
    from runtime.plan import Plan

    try:
        plan_path, ctrl_path, notes = prepare(target, workdir)
        plan = Plan.load(plan_path)
        controller = Controller.load(ctrl_path)
    except (IterplanError, OSError) as err:
        raise PrepareError(str(err)) from None
    add_hook_path(target if target.is_dir() else target.parent)
    return plan, controller, notes


def add_hook_path(folder: Path) -> None:
    """Let hooks beside a task import: put its folder first on ``sys.path``, unless it is there already."""
    entry = str(Path(folder).resolve())
    if entry not in sys.path:
        sys.path.insert(0, entry)


def _synthesise(spec_text: str, filename: str, composite: str, out: Path) -> None:
    import hashlib

    from iterplan_compiler.fsp import load_spec
    from iterplan_compiler.synthesis.api import solve
    from iterplan_compiler.synthesis.output import result_document

    spec = load_spec(spec_text, filename)
    result = solve(spec.synthesis_problem(composite))
    if result.verdict != "realizable":
        raise PrepareError(f"{filename}: the spec is unrealizable ({getattr(result, 'failing_goal', '')}): "
                           "run `iterplan synth` on it for the environment's winning play")
    doc = result_document(result, hashlib.sha256(spec_text.encode("utf-8")).hexdigest(), "builtin")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


__all__ = ["prepare", "load_mission", "PrepareError", "TaskError"]
