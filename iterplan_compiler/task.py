"""Loading and validating task files.

Validation runs in three passes, each reporting the first problem at the node
a user has to fix: the JSON Schema of the task format, then the pattern's own
schema for ``parameters`` (both worded by ``schema_messages``), then the checks
no schema can express (region cells inside the workspace, in ``regions``;
sensors bound to the pattern's roles, references between names, the pattern's
own checks, here). The result is a ``Task``: plain data, with the workspace
and regions as the plan holds them (``runtime.plan``), so that a workspace of
10^7 cells is never listed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from runtime.plan import Region, Workspace

from .labels import reserved_labels, sensor_label_names
from .mtsa_words import KEYWORDS
from .patterns import Pattern, load_pattern, pattern_names
from .regions import check_cells_inside, check_no_fly, regions_of, workspace_of
from .schema_messages import check_schema, task_schema
from .yamlsource import Located, load_yaml_file, load_yaml_text

__all__ = ["Task", "load_task_file", "load_task_text", "task_schema", "validate"]


@dataclass
class Task:
    """A validated task: what the compiler needs, as plain data."""

    file: str
    doc: dict
    pattern: Pattern
    workspace: Workspace
    regions: dict[str, Region]
    warnings: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The task's name."""
        return self.doc["name"]


def load_task_file(path: str | Path) -> Task:
    """Read, parse and validate a task file; every problem is a TaskError."""
    return validate(load_yaml_file(str(path)), Path(path).parent)


def load_task_text(text: str, file: str = "<task>", base: Path | None = None) -> Task:
    """Parse and validate a task given as text (files it names are relative to ``base``)."""
    return validate(load_yaml_text(text, file), base or Path.cwd())


def validate(src: Located, base: Path) -> Task:
    """Validate a loaded task document and resolve its workspace and regions."""
    doc = src.data
    if not isinstance(doc, dict):
        raise src.error("expected a mapping of task keys (pattern, name, workspace, ...)", ())
    check_schema(src, task_schema(), doc, ())
    pattern = _pattern_of(src, doc)
    check_schema(src, pattern.parameters, doc.get("parameters", {}), ("parameters",))
    workspace = workspace_of(src, doc["workspace"], base)
    regions = regions_of(src, doc.get("regions") or {}, workspace, base)
    task = Task(src.file, doc, pattern, workspace, regions)
    _check_references(src, task)
    _check_labels(src, task)
    _check_pattern_rules(src, task)
    task.warnings += _check_no_fly(src, task)
    return task


# ---- pattern --------------------------------------------------------------

def _pattern_of(src: Located, doc: dict) -> Pattern:
    name = doc["pattern"]
    try:
        return load_pattern(name)
    except KeyError:
        known = ", ".join(pattern_names())
        raise src.error(f"unknown pattern '{name}' (expected one of: {known})", ("pattern",)) from None


# ---- cross references -------------------------------------------------------

def _check_references(src: Located, task: Task) -> None:
    doc, pattern = task.doc, task.pattern
    regions = task.regions
    for i, name in enumerate(doc.get("no_fly") or []):
        if name not in regions:
            raise src.error(f"unknown region '{name}' (regions: {', '.join(regions) or 'none'})", ("no_fly", i))
    sensors = doc.get("sensors") or {}
    wanted = {r: s for r, s in pattern.sensors.items() if not s.indexed_by}
    for role in sensors:
        if role not in wanted:
            hint = ", ".join(wanted) or "none"
            raise src.error(f"unknown sensor '{role}': pattern {pattern.name} has sensors: {hint}",
                            ("sensors", role), key=True)
    for role, need in wanted.items():
        if role not in sensors:
            raise src.error(f"missing sensor '{role}' (about {need.about}: {need.doc})",
                            ("sensors",) if "sensors" in doc else ())
        _check_sensor(src, task, role, sensors[role], need)
    actions = doc.get("actions") or {}
    for name in actions:
        if name not in pattern.actions:
            hint = ", ".join(pattern.actions) or "none"
            raise src.error(f"unknown action '{name}': pattern {pattern.name} has actions: {hint}",
                            ("actions", name), key=True)
    it = doc.get("iterator") or {}
    if it.get("sorter") == "given" and not it.get("order"):
        raise src.error("the given sorter needs an 'order': a list of [row, col] cells", ("iterator",))
    if it.get("order"):
        check_cells_inside(src, it["order"], task.workspace, ("iterator", "order"))


def _check_no_fly(src: Located, task: Task) -> list[str]:
    """The regions and cells the UAV is sent to, against the no-fly regions (``regions.check_no_fly``)."""
    doc = task.doc
    visited = {("sensors", role, "region"): s["region"] for role, s in (doc.get("sensors") or {}).items()
               if s.get("about") == "next" and "region" in s}
    params = doc.get("parameters") or {}
    cells = {("parameters", key): params[key] for key, sch in
             (task.pattern.parameters.get("properties") or {}).items() if sch.get("x-cells") and key in params}
    if (doc.get("iterator") or {}).get("order"):
        cells[("iterator", "order")] = doc["iterator"]["order"]
    return check_no_fly(src, doc, task.workspace, task.regions, visited, cells)


def _check_labels(src: Located, task: Task) -> None:
    """No sensor label may be a label the plan reserves, nor one another sensor makes."""
    reserved = reserved_labels(task.pattern)
    given = task.doc.get("sensors") or {}
    made: dict[str, tuple[str, str]] = {}  # label -> (role, stem) of the sensor making it
    roles = sorted(task.pattern.sensors, key=lambda r: "label" in (given.get(r) or {}))
    for role in roles:  # sensors keeping the pattern's labels first: a clash is the user's label
        need = task.pattern.sensors[role]
        stem = (given.get(role) or {}).get("label", need.label)
        path = ("sensors", role, "label") if "label" in (given.get(role) or {}) else ("sensors", role)
        for label in sensor_label_names(need.about, stem):
            if label in reserved:
                raise src.error(f"sensor '{role}' with label '{stem}' makes the label '{label}', which the "
                                f"plan reserves ({reserved[label]}): expected another label stem", path)
            if label in made:
                other, other_stem = made[label]
                raise src.error(f"sensor '{role}' with label '{stem}' makes the label '{label}', which sensor "
                                f"'{other}' (label '{other_stem}') also makes: expected another label stem", path)
            made[label] = (role, stem)


def _check_sensor(src: Located, task: Task, role: str, spec: dict, need) -> None:
    path = ("sensors", role)
    if spec["about"] != need.about:
        raise src.error(f"sensor '{role}' must be about: {need.about} in pattern {task.pattern.name} "
                        f"({need.doc}), got about: {spec['about']}", path + ("about",))
    sources = [k for k in ("region", "adjacent_to", "scenario", "hook") if k in spec]
    allowed = ("region", "adjacent_to", "hook") if need.about == "next" else ("region", "scenario", "hook")
    if len(sources) != 1 or sources[0] not in allowed:
        raise src.error(f"expected exactly one source for a sensor about {need.about}: "
                        f"{', '.join(allowed)}", path)
    kind = sources[0]
    if spec.get("label") in KEYWORDS:
        raise src.error(f"label '{spec['label']}' is a word MTSA reserves; expected another label stem",
                        path + ("label",))
    if kind == "region" and spec["region"] not in task.regions:
        raise src.error(f"unknown region '{spec['region']}' (regions: {', '.join(task.regions) or 'none'})",
                        path + ("region",))
    if kind == "adjacent_to":
        other = (task.doc.get("sensors") or {}).get(spec["adjacent_to"])
        if not other or other.get("about") != "current":
            raise src.error(f"adjacent_to must name a sensor about current, got '{spec['adjacent_to']}'",
                            path + ("adjacent_to",))
    if kind == "scenario":
        sc = spec["scenario"]
        if "cells" in sc:
            check_cells_inside(src, sc["cells"], task.workspace, path + ("scenario", "cells"))
        if "region" in sc and sc["region"] not in task.regions:
            raise src.error(f"unknown region '{sc['region']}'", path + ("scenario", "region"))
        if "cells" not in sc and "region" not in sc and not sc.get("appear_rate"):
            raise src.error("expected the scenario's 'cells' or 'region' (where it is), or an 'appear_rate'",
                            path + ("scenario",))


def _check_pattern_rules(src: Located, task: Task) -> None:
    """Run the pattern's own checks: Jinja expressions over the task document."""
    env = jinja2.Environment(undefined=jinja2.StrictUndefined)
    params = task.doc.get("parameters") or {}
    defaults = {k: v.get("default") for k, v in (task.pattern.parameters.get("properties") or {}).items()
                if "default" in v}
    context = {"task": task.doc, "parameters": {**defaults, **params},
               "rows": task.workspace.grid.rows, "cols": task.workspace.grid.cols}
    for check in task.pattern.checks:
        if not env.compile_expression(check["when"])(**context):
            continue
        path = tuple(p for p in check.get("path", "").split(".") if p)
        message = env.from_string(check.get("error") or check.get("warning")).render(**context)
        if "error" in check:
            raise src.error(message, path)
        line, col = src.where(path)
        task.warnings.append(f"{src.file}:{line}:{col}: warning: {message}")
    for key, sch in (task.pattern.parameters.get("properties") or {}).items():
        if sch.get("x-cells") and key in params:
            check_cells_inside(src, params[key], task.workspace, ("parameters", key))
