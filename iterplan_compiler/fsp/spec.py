"""A loaded FSP spec: declarations, composites, and the synthesis problems they ask.

The work is split by concern: ``declarations`` (tables and parse-time checks),
``elaborate`` (processes and composites -> LTS), ``problem`` (controllerSpec ->
SynthesisProblem); ``Spec`` puts them together."""

from __future__ import annotations

from pathlib import Path

from ..lts import LTS, Fluent
from .declarations import CONTROLLER_KINDS, PREFIX_ORDER, Composite, ControllerSpec, Declarations  # noqa: F401
from .elaborate import Elaboration
from .parser import find_maybe_label, parse
from .problem import Problems
from .syntax import Tree
from .values import Scope


class Spec(Declarations, Elaboration, Problems):
    """Everything declared in one FSP text. Build it with ``load_spec``."""

    def __init__(self, text: str, filename: str = "<spec>"):
        self.filename = filename
        self.scope = Scope(filename)
        self.processes: dict[str, tuple[Tree, frozenset[str]]] = {}
        self.composites: dict[str, Composite] = {}
        self.fluents: dict[str, Fluent] = {}
        self.asserts: dict[str, Tree] = {}
        self.ltl_properties: dict[str, Tree] = {}
        self.constraints: dict[str, Tree] = {}
        self.controller_specs: dict[str, ControllerSpec] = {}
        self.warnings: list[str] = []
        self._process_cache: dict[tuple, LTS] = {}
        self._monitor_cache: dict[tuple, LTS] = {}
        self._composite_cache: dict[str, LTS] = {}
        self._end_states: dict[tuple, int | None] = {}
        self.maybe_label = find_maybe_label(text)   # an MTS maybe label, if any
        self._declare(parse(text, filename))
        self._check_goal_references()


def load_spec(text: str, filename: str = "<spec>") -> Spec:
    """Parse and check an FSP spec text."""
    return Spec(text, filename)


def load_spec_file(path) -> Spec:
    """Load a spec from a file (its name is used in error messages)."""
    p = Path(path)
    return Spec(p.read_text(encoding="utf-8", errors="replace"), str(p))
