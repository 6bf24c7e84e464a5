"""Compile a validated task into an MTSA spec (``NAME.lts``) and a plan (``NAME.plan.json``).

The spec is rendered from the pattern's top template and the shared blocks in
``templates/``; the plan is everything the runtime needs besides the
controller: which hybrid-layer operation each label stands for, the workspace,
regions, sensors, vehicle and iterator settings, and the spec's hash, so that a
controller can be matched to the spec it was synthesised from.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from runtime import plan as p
from runtime.atomic import OutputError, ensure_dir, write_text_atomic
from runtime.plan import PLAN_FORMAT, Plan

from . import __version__
from .errors import TaskError
from .labels import sensor_label_names
from .patterns import template_text
from .task import Task, load_task_file

__all__ = ["PLAN_FORMAT", "CONTROLLER_COMPOSITE", "CompiledTask", "compile_task", "compile_task_file",
           "build_plan", "vocabulary", "render_spec"]

CONTROLLER_COMPOSITE = "C"
ITERATOR_LABELS = {
    "has_next": ("c", "has_next"), "yes_next": ("u", "yes_next"), "no_next": ("u", "no_next"),
    "remove_next": ("c", "remove_next"), "reset_iterator": ("c", "reset"),
}


@dataclass
class SensorLabels:
    """How one sensor is spelled in the spec."""

    role: str
    about: str
    stem: str
    doc: str
    process: str
    indexed: bool = False
    range: str = ""
    count: int = 0

    @property
    def query(self) -> str:
        """The query label (controllable)."""
        return sensor_label_names(self.about, self.stem)[0]

    @property
    def yes(self) -> str:
        """The positive answer (uncontrollable)."""
        return sensor_label_names(self.about, self.stem)[1]

    @property
    def no(self) -> str:
        """The negative answer (uncontrollable)."""
        return sensor_label_names(self.about, self.stem)[2]

    def query_fsp(self, i: str) -> str:
        """The indexed query label, as FSP text."""
        return f"{self.query}[{i}]"

    def yes_fsp(self, i: str) -> str:
        """The indexed positive answer, as FSP text."""
        return f"{self.yes}[{i}]"

    def no_fsp(self, i: str) -> str:
        """The indexed negative answer, as FSP text."""
        return f"{self.no}[{i}]"

    @property
    def query_set(self) -> str:
        """Every query label of this sensor, as an FSP action (set) expression."""
        return f"{self.query}[i:{self.range}]" if self.indexed else self.query

    def fsp_labels(self) -> tuple[str, list[str]]:
        """(controllable, uncontrollable) labels as FSP set members."""
        if self.indexed:
            r = self.range
            return f"{self.query}[{r}]", [f"{self.yes}[{r}]", f"{self.no}[{r}]"]
        return self.query, [self.yes, self.no]

    def bindings(self) -> dict[str, p.Binding]:
        """Expanded label -> hybrid-layer binding."""
        out = {}
        names = [(f".{i}", f"{self.role}.{i}") for i in range(1, self.count + 1)] if self.indexed \
            else [("", self.role)]
        for suffix, sensor in names:
            for answer, label in ((p.Answer.QUERY, self.query), (p.Answer.YES, self.yes), (p.Answer.NO, self.no)):
                out[label + suffix] = p.Binding(p.BindingKind.SENSOR, sensor=sensor, about=p.About(self.about),
                                                answer=answer)
        return out

    def plan_labels(self, suffix: str = "") -> p.SensorLabels:
        """The labels of this sensor (of its ``suffix``-th instance when indexed), as the plan holds them."""
        return p.SensorLabels(self.query + suffix, self.yes + suffix, self.no + suffix)


@dataclass
class Vocabulary:
    """Every label of a task's spec, with its controllability and binding."""

    sensors: dict[str, SensorLabels]
    actions: list[str]
    photo: str | None
    end: str
    controllable: list[str] = field(default_factory=list)
    uncontrollable: list[str] = field(default_factory=list)
    constants: list[dict] = field(default_factory=list)
    ranges: list[dict] = field(default_factory=list)
    bindings: dict[str, p.Binding] = field(default_factory=dict)


@dataclass
class CompiledTask:
    """The compiler's output: spec text and plan, plus what the CLI reports."""

    name: str
    spec_text: str
    plan: Plan
    controller_name: str = CONTROLLER_COMPOSITE
    warnings: list[str] = field(default_factory=list)

    @property
    def spec_sha256(self) -> str:
        """SHA-256 of the spec text (UTF-8)."""
        return hashlib.sha256(self.spec_text.encode("utf-8")).hexdigest()

    def write(self, outdir: str | Path) -> tuple[Path, Path]:
        """Write NAME.lts and NAME.plan.json into ``outdir``; return their paths."""
        """Each file is written to a temporary file and renamed; a failure is a TaskError naming the path."""
        out = Path(outdir)
        spec_path, plan_path = out / f"{self.name}.lts", out / f"{self.name}.plan.json"
        try:
            ensure_dir(out)
            write_text_atomic(spec_path, self.spec_text)
            self.plan.dump(plan_path)
        except OutputError as err:
            raise TaskError(err.message) from None
        return spec_path, plan_path


def compile_task_file(path: str | Path) -> CompiledTask:
    """Load, validate and compile a task file."""
    return compile_task(load_task_file(path))


def compile_task(task: Task) -> CompiledTask:
    """Render the spec and build the plan of a validated task."""
    vocab = vocabulary(task)
    spec = render_spec(task, vocab)
    sha = hashlib.sha256(spec.encode("utf-8")).hexdigest()
    return CompiledTask(task.name, spec, build_plan(task, vocab, sha), warnings=list(task.warnings))


def end_of(task: Task) -> str:
    """How the mission ends: none, land or loiter."""
    if task.pattern.end != "parameter":
        return task.pattern.end
    return (task.doc.get("parameters") or {}).get(
        "end", task.pattern.parameters["properties"]["end"].get("default", "land"))


def vocabulary(task: Task) -> Vocabulary:
    """Work out every label of the spec from the pattern and the task's sensors."""
    pattern, doc = task.pattern, task.doc
    params = doc.get("parameters") or {}
    sensors: dict[str, SensorLabels] = {}
    ranges, constants = [], []
    for role, need in pattern.sensors.items():
        given = (doc.get("sensors") or {}).get(role, {})
        stem = given.get("label", need.label)
        s = SensorLabels(role, need.about, stem, need.doc, f"{role.upper()}_SENSOR")
        if need.indexed_by:
            n = len(params[need.indexed_by])
            constants.append({"name": "N", "value": n})
            ranges.append({"name": "L", "low": 1, "high": "N"})
            s.indexed, s.range, s.count = True, "L", n
        sensors[role] = s
    end = end_of(task)
    v = Vocabulary(sensors, list(pattern.actions), pattern.photo_action, end,
                   constants=constants, ranges=ranges)
    ctrl = ["takeoff", "has_next", "remove_next", "reset_iterator", "go_next"]
    unc = ["airborne", "yes_next", "no_next", "arrived"]
    b = v.bindings
    cap, it = p.BindingKind.CAPABILITY, p.BindingKind.ITERATOR
    for label, (_kind, op) in ITERATOR_LABELS.items():
        b[label] = p.Binding(it, op=op)
    b["takeoff"] = p.Binding(cap, op="takeoff", mode=doc["vehicle"].get("takeoff", "automatic"))
    b["airborne"] = p.Binding(cap, op="takeoff_done")
    b["go_next"] = p.Binding(cap, op="go_next")
    b["arrived"] = p.Binding(cap, op="arrived")
    for label, extra in pattern.extra_labels.items():
        (ctrl if extra.get("controllable", True) else unc).append(label)
        b[label] = p.parse(p.Binding, extra.get("binding") or {"kind": "capability", "op": label},
                           f"pattern {pattern.name}", f"extra_labels.{label}.binding")
    for s in sensors.values():
        c, u = s.fsp_labels()
        ctrl.append(c)
        unc.extend(u)
        b.update(s.bindings())
    for a in pattern.actions:
        ctrl.append(a)
        act = _action(doc, a)
        b[a] = p.Binding(p.BindingKind.ACTION, action=a, camera=act.camera, hook=act.hook)
    if end == "land":
        ctrl += ["land", "end_mission"]
        unc.append("landed")
        b["land"] = p.Binding(cap, op="land", mode=doc["vehicle"].get("landing", "automatic"))
        b["landed"] = p.Binding(cap, op="land_done")
    elif end == "loiter":
        ctrl += ["loiter", "end_mission"]
        b["loiter"] = p.Binding(cap, op="loiter")
    if end != "none":
        b["end_mission"] = p.Binding(p.BindingKind.END)
    v.controllable, v.uncontrollable = ctrl, unc
    return v


def _environment() -> jinja2.Environment:
    # Templates are package data (importlib.resources), so the same code works
    # from a wheel, an editable install or a zip.
    def load(name: str):
        try:
            return template_text(name)
        except (FileNotFoundError, IsADirectoryError):
            return None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, autoescape=False, bytecode_cache=_bytecode_cache())


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    # Compiling the templates is most of a compile's own time; jinja keys each
    # cached module by the template's source checksum, so an edited template
    # is compiled afresh. No writable cache folder: compile every time.
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "iterplan", f"jinja-{jinja2.__version__}")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    if not os.access(folder, os.W_OK):
        return None
    return jinja2.FileSystemBytecodeCache(folder)


def render_spec(task: Task, vocab: Vocabulary) -> str:
    """Render the pattern's top template into FSP text (deterministic: same task, same bytes)."""
    env = _environment()
    try:
        template = env.get_template(task.pattern.template)
        text = template.render(task=task.doc, pattern=task.pattern, v=vocab,
                               goals=_goals(task, vocab), params=_params(task),
                               version=__version__)
    except jinja2.TemplateError as err:
        raise TaskError(f"pattern {task.pattern.name}: template {task.pattern.template} failed: {err}") from None
    return _tidy(text)


def _params(task: Task) -> dict:
    props = task.pattern.parameters.get("properties") or {}
    defaults = {k: v["default"] for k, v in props.items() if "default" in v}
    return {**defaults, **(task.doc.get("parameters") or {})}


def _goals(task: Task, vocab: Vocabulary) -> dict:
    """The controllerSpec lists: indexed goals ("VISIT[i]") expand to one per location, in order,
    and a goal given as ``{name, when}`` is kept only where its Jinja condition holds."""
    n = next((s.count for s in vocab.sensors.values() if s.indexed), 0)
    env = jinja2.Environment(undefined=jinja2.StrictUndefined)
    context = {"n": n, "parameters": _params(task)}
    goals = {}
    for key, names in task.pattern.goals.items():
        kept = []
        for g in names:
            if isinstance(g, dict):
                if not env.compile_expression(g["when"])(**context):
                    continue
                g = g["name"]
            kept += [g.replace("[i]", f"_{i}") for i in range(1, n + 1)] if "[i]" in g else [g]
        goals[key] = kept
    return goals


def _tidy(text: str) -> str:
    # Collapse the blank runs that Jinja leaves where blocks render empty, so the
    # spec reads as if written by hand, and end with exactly one newline.
    lines = [line.rstrip() for line in text.splitlines()]
    out: list[str] = []
    for line in lines:
        if line == "" and (not out or out[-1] == ""):
            continue
        out.append(line)
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n"


def build_plan(task: Task, vocab: Vocabulary, spec_sha256: str) -> Plan:
    """Everything the runtime needs besides the controller: the typed plan contract."""
    doc = task.doc
    plan = Plan(
        name=task.name, pattern=task.pattern.name, description=doc.get("description", ""),
        spec=f"{task.name}.lts", spec_sha256=spec_sha256, controller_composite=CONTROLLER_COMPOSITE,
        end=p.End(vocab.end), labels=dict(sorted(vocab.bindings.items())),
        workspace=task.workspace, regions=dict(task.regions), no_fly=tuple(doc.get("no_fly") or ()),
        sensors=_plan_sensors(task, vocab),
        actions={a: _action(doc, a) for a in task.pattern.actions},
        vehicle=_vehicle(doc["vehicle"], task.workspace.grid.cell_size / 2),
        iterator=_iterator(doc.get("iterator") or {}),
        parameters=_params(task), done=_done(task),
        ideal=None if task.pattern.sim.get("ideal") is None else p.Ideal(task.pattern.sim["ideal"]),
    )
    plan.check_references(f"{task.name}.plan.json")  # what Plan.load will check: a pattern's slip shows here
    return plan


def _action(doc: dict, name: str) -> p.Action:
    given = (doc.get("actions") or {}).get(name) or {}
    camera = given.get("camera")
    return p.Action(None if camera is None else p.Camera(camera), given.get("hook"))


def _vehicle(v: dict, half_cell: float) -> p.Vehicle:
    home = v.get("home")
    return p.Vehicle(v["speed"], v["min_turn_radius"], v["altitude"], p.Mode(v.get("takeoff", "automatic")),
                     p.Mode(v.get("landing", "automatic")), v.get("acceptance_radius", half_cell),
                     None if home is None else p.Home(home["lat"], home["lon"], home.get("heading")))


def _iterator(it: dict) -> p.IteratorSettings:
    arrival = it.get("arrival", "free")
    arrival = p.Arrival(p.ArrivalKind.HEADING, arrival["heading"]) if isinstance(arrival, dict) \
        else p.Arrival(p.ArrivalKind(arrival))
    order = it.get("order")
    return p.IteratorSettings(p.Sorter(it.get("sorter", "distance")), arrival, p.Words(it.get("words", "csc")),
                              it.get("seed"), None if order is None else _cells(order))


def _cells(cells) -> tuple:
    return tuple((int(r), int(c)) for r, c in cells)


def _done(task: Task) -> p.Done:
    """When `iterplan sim --until done` stops: the n-th occurrence of a label."""
    spec = dict(task.pattern.sim.get("done") or {"label": "end_mission", "count": 1})
    count = spec.get("count", 1)
    if isinstance(count, str):
        env = jinja2.Environment(undefined=jinja2.StrictUndefined)
        count = env.compile_expression(count)(parameters=_params(task), task=task.doc)
    return p.Done(spec["label"], int(count), spec.get("doc", ""))


def _plan_sensors(task: Task, vocab: Vocabulary) -> dict[str, p.SensorSpec]:
    out = {}
    given = task.doc.get("sensors") or {}
    params = _params(task)
    for role, s in vocab.sensors.items():
        about = p.About(s.about)
        if s.indexed:
            cells = params[task.pattern.sensors[role].indexed_by]
            for i, cell in enumerate(cells, start=1):
                out[f"{role}.{i}"] = p.SensorSpec(about, p.SensorSource.CELLS, s.plan_labels(f".{i}"),
                                                  cells=_cells([cell]))
            continue
        spec = given[role]
        source = p.SensorSource(next(k for k in ("region", "adjacent_to", "scenario", "hook") if k in spec))
        sc = spec.get("scenario")
        scenario = None if sc is None else p.Scenario(
            None if "cells" not in sc else _cells(sc["cells"]), sc.get("region"), sc.get("appear_rate"),
            sc.get("disappear_rate"), sc.get("initially_present"), sc.get("seed"))
        out[role] = p.SensorSpec(about, source, s.plan_labels(), region=spec.get("region"),
                                 adjacent_to=spec.get("adjacent_to"), scenario=scenario, hook=spec.get("hook"),
                                 period=spec.get("period"))
    return out
