"""The synthesised controller as the runtime sees it: a deterministic LTS and its monitor.

Loaded from ``NAME.controller.json`` (format ``iterplan-controller/1``). The
monitor tracks the controller state along the events the mission produces; an
event the controller does not allow in its state is a *monitor violation*: the
plan and the world disagree, and the mission must stop safely.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

CONTROLLER_FORMAT = "iterplan-controller/1"


class PlanError(Exception):
    """A plan or controller file that cannot be run (exit code 2 at the CLI)."""


class MonitorViolation(Exception):
    """An event the controller does not allow in its current state."""

    def __init__(self, state: int, label: str, allowed: list[str]):
        super().__init__(f"monitor violation: '{label}' is not allowed in controller state {state} "
                         f"(allowed: {', '.join(allowed) or 'nothing'})")
        self.state, self.label, self.allowed = state, label, allowed


@dataclass
class Controller:
    """A deterministic controller: ``out[state][label] = next state``."""

    out: list[dict[str, int]]
    controllable: frozenset[str]
    alphabet: tuple[str, ...]
    initial: int = 0
    spec_sha256: str = ""

    @classmethod
    def load(cls, path: str | Path) -> Controller:
        """Read a controller JSON file; a bad file is a PlanError."""
        try:
            doc = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as err:
            raise PlanError(f"{path}: cannot read the controller: {err}") from None
        if not isinstance(doc, dict) or doc.get("format") != CONTROLLER_FORMAT:
            raise PlanError(f"{path}: not an {CONTROLLER_FORMAT} file")
        c = doc.get("controller")
        if doc.get("verdict") != "realizable" or not isinstance(c, dict):
            raise PlanError(f"{path}: no controller to run (verdict: {doc.get('verdict')})")
        out: list[dict[str, int]] = [{} for _ in range(int(c["states"]))]
        for src, label, dst in c["transitions"]:
            if label in out[src]:
                raise PlanError(f"{path}: nondeterministic controller: state {src}, label {label}")
            out[src][label] = dst
        return cls(out, frozenset(c["controllable"]), tuple(c["alphabet"]), int(c.get("initial", 0)),
                   doc.get("spec_sha256", ""))

    def enabled(self, state: int) -> dict[str, int]:
        """Labels allowed in ``state`` and where they lead."""
        return self.out[state]


class Monitor:
    """Follows the controller along the mission's events; refuses what it does not allow."""

    def __init__(self, controller: Controller, state: int | None = None):
        self.controller = controller
        self.state = controller.initial if state is None else state
        self.steps = 0

    def allows(self, label: str) -> bool:
        """True when ``label`` is enabled in the current state."""
        return label in self.controller.out[self.state]

    def step(self, label: str) -> int:
        """Take ``label``; raise MonitorViolation if the controller does not allow it."""
        out = self.controller.out[self.state]
        if label not in out:
            raise MonitorViolation(self.state, label, sorted(out))
        self.state = out[label]
        self.steps += 1
        return self.state

    def walk(self, labels) -> int:
        """Take a sequence of labels (a loop found by the skip analysis, for instance)."""
        for label in labels:
            self.step(label)
        return self.state
