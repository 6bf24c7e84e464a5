"""Task patterns: the files in ``patterns/`` that say what a kind of task needs.

A pattern names its sensors (by role, each asking about the iterator's next
location or about where the UAV is), its actions, its parameters (a JSON Schema
fragment), checks on those parameters (Jinja expressions), the top template that
renders its spec, and its goals. Adding a pattern means adding a YAML file and a
template; no Python changes, as long as it is built from the existing blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import yaml

from .errors import TaskError

PATTERN_PACKAGE = "iterplan_compiler.pattern_data"
TEMPLATE_PACKAGE = "iterplan_compiler.template_data"


@dataclass(frozen=True)
class SensorRole:
    """A sensor a pattern needs, by role."""

    role: str
    about: str  # "next" or "current"
    label: str  # default label stem in the spec
    doc: str = ""
    indexed_by: str | None = None  # one sensor per item of this list parameter


@dataclass(frozen=True)
class Pattern:
    """A parsed pattern file."""

    name: str
    summary: str
    reference: str
    description: str
    template: str
    end: str
    sensors: dict[str, SensorRole]
    actions: dict[str, str]
    parameters: dict
    goals: dict[str, list[str]]
    checks: list[dict] = field(default_factory=list)
    photo_action: str | None = None
    extra_labels: dict[str, dict] = field(default_factory=dict)
    sim: dict = field(default_factory=dict)
    source: str = ""


def pattern_names() -> list[str]:
    """Names of the shipped patterns, sorted."""
    root = resources.files(PATTERN_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_pattern(name: str) -> Pattern:
    """Load a shipped pattern by name; KeyError if there is none."""
    path = resources.files(PATTERN_PACKAGE) / f"{name}.yaml"
    if not path.is_file():
        raise KeyError(name)
    text = path.read_text(encoding="utf-8")
    return parse_pattern(yaml.safe_load(text), text)


def parse_pattern(doc: dict, text: str = "") -> Pattern:
    """Turn a pattern document into a Pattern (pattern files are ours: errors are bugs)."""
    sensors = {
        role: SensorRole(role, s["about"], s.get("label", role), s.get("doc", ""), s.get("indexed_by"))
        for role, s in (doc.get("sensors") or {}).items()
    }
    actions = {a: (d or {}).get("doc", "") for a, d in (doc.get("actions") or {}).items()}
    if doc.get("end", "none") not in ("none", "land", "loiter", "parameter"):
        raise TaskError(f"pattern {doc['name']}: end must be none, land, loiter or parameter")
    return Pattern(
        name=doc["name"],
        summary=doc["summary"],
        reference=doc.get("reference", ""),
        description=doc.get("description", ""),
        template=doc["template"],
        end=doc.get("end", "none"),
        sensors=sensors,
        actions=actions,
        parameters=doc.get("parameters") or {"type": "object", "additionalProperties": False},
        goals={k: list(v) for k, v in (doc.get("goals") or {}).items()},  # names, or {name, when}
        checks=list(doc.get("checks") or []),
        photo_action=doc.get("photo_action"),
        extra_labels=dict(doc.get("extra_labels") or {}),
        sim=dict(doc.get("sim") or {}),
        source=text,
    )


def template_text(name: str) -> str:
    """The text of a shipped template."""
    return (resources.files(TEMPLATE_PACKAGE) / name).read_text(encoding="utf-8")


def describe(p: Pattern) -> str:
    """A human-readable page about one pattern, for ``iterplan patterns NAME``."""
    lines = [f"{p.name}: {p.summary}", f"  reference: {p.reference}", ""]
    lines += ["  " + line for line in p.description.strip().splitlines()]
    lines += ["", "  sensors:"]
    for s in p.sensors.values():
        extra = f", one per item of parameters.{s.indexed_by}" if s.indexed_by else ""
        lines.append(f"    {s.role:<10} about {s.about:<7} label {s.label:<8} {s.doc}{extra}")
    lines.append("  actions:")
    for a, doc in p.actions.items():
        lines.append(f"    {a:<10} {doc}")
    lines.append("  parameters:")
    props = p.parameters.get("properties") or {}
    required = set(p.parameters.get("required") or [])
    if not props:
        lines.append("    (none)")
    for key, sch in props.items():
        kind = sch.get("type", "enum" if "enum" in sch else "")
        req = "required" if key in required else f"default {sch.get('default')!r}"
        lines.append(f"    {key:<10} {kind:<8} {req:<18} {sch.get('description', '')}")
    lines.append(f"  ends with: {p.end}")
    goals = ", ".join(f"{k}: {' '.join(g if isinstance(g, str) else g['name'] for g in v)}"
                      for k, v in p.goals.items() if v)
    lines.append(f"  goals: {goals}")
    return "\n".join(lines)
