"""The synthesised controller as the runtime sees it: a deterministic LTS and its monitor.

Loaded from ``NAME.controller.json`` (format ``iterplan-controller/1``) by
``read_controller_file``, the one reader of that format (``iterplan check``
uses it too): every state, label and transition is checked, so a bad file is
an exit-2 ``ControllerFileError`` naming the file, never an IndexError. The
monitor tracks the controller state along the events the mission produces; an
event the controller does not allow in its state is a *monitor violation*: the
plan and the world disagree, and the mission must stop safely.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

CONTROLLER_FORMAT = "iterplan-controller/1"

__all__ = ["CONTROLLER_FORMAT", "Controller", "ControllerFileError", "ControllerTable", "Monitor",
           "MonitorViolation", "read_controller_file"]


class ControllerFileError(InputError):
    """A controller JSON file that does not follow ``iterplan-controller/1`` (exit code 2)."""


class MonitorViolation(Exception):
    """An event the controller does not allow in its current state."""

    def __init__(self, state: int, label: str, allowed: list[str]):
        super().__init__(f"monitor violation: '{label}' is not allowed in controller state {state} "
                         f"(allowed: {', '.join(allowed) or 'nothing'})")
        self.state, self.label, self.allowed = state, label, allowed


@dataclass(frozen=True)
class ControllerTable:
    """The ``controller`` object of a controller file, checked: states 0..states-1, the initial
    one, the alphabet, its controllable part and the transitions (src, label, dst)."""

    states: int
    initial: int
    alphabet: tuple[str, ...]
    controllable: frozenset[str]
    transitions: tuple[tuple[int, str, int], ...]


def read_controller_file(path: str | Path, *, deterministic: bool = True,
                         error_state: int | None = None) -> tuple[dict, ControllerTable]:
    """Read and check a controller JSON file: (whole document, its controller).

    The one reader of the format, for the runtime and ``iterplan check`` alike.
    Checked: the format tag, a controller object, the state count, the initial
    state and every transition's states in range (``error_state``, if given,
    is also a valid target: the checker's ERROR), every label in the alphabet,
    the controllable labels in the alphabet and, if ``deterministic``, at most
    one transition per state and label. Any problem is a ControllerFileError
    naming the file (exit code 2).
    """
    from .safe_files import MIB, read_text

    file = str(path)
    text = read_text(path, 256 * MIB, "controller", "", ControllerFileError)  # regular, bounded: never a hang
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as err:
        raise ControllerFileError(f"cannot read the controller: {err}", file=file) from None
    if not isinstance(doc, dict) or doc.get("format") != CONTROLLER_FORMAT:
        raise ControllerFileError(f"not an {CONTROLLER_FORMAT} file", file=file)
    c = doc.get("controller")
    if not isinstance(c, dict):
        raise ControllerFileError(f"no controller (verdict {doc.get('verdict')!r})", file=file)
    for key in ("states", "alphabet", "controllable", "transitions"):
        if key not in c:
            raise ControllerFileError(f"malformed controller: missing key '{key}'", file=file, path=f"controller.{key}")
    n, initial = c["states"], c.get("initial", 0)
    if not _is_int(n) or n < 1:
        raise ControllerFileError(f"malformed controller: expected at least one state, got {n!r}", file=file,
                                  path="controller.states")
    if not _is_int(initial) or not 0 <= initial < n:
        raise ControllerFileError(f"bad initial state {initial!r} (states 0..{n - 1})", file=file,
                                  path="controller.initial")
    alphabet, controllable = c["alphabet"], c["controllable"]
    for key, labels in (("alphabet", alphabet), ("controllable", controllable)):
        if not isinstance(labels, list) or not all(isinstance(a, str) for a in labels):
            raise ControllerFileError("malformed controller: expected a list of labels", file=file,
                                      path=f"controller.{key}")
    known = frozenset(alphabet)
    stray = sorted(set(controllable) - known)
    if stray:
        raise ControllerFileError(f"controllable label '{stray[0]}' is not in the alphabet", file=file,
                                  path="controller.controllable")
    trans = c["transitions"]
    if not isinstance(trans, list):
        raise ControllerFileError("malformed controller: expected a list of transitions", file=file,
                                  path="controller.transitions")
    seen: set[tuple[int, str]] = set()
    out = []
    for i, t in enumerate(trans):
        ok = isinstance(t, list) and len(t) == 3 and _is_int(t[0]) and isinstance(t[1], str) and _is_int(t[2])
        if not ok or not (0 <= t[0] < n and (0 <= t[2] < n or t[2] == error_state)) or t[1] not in known:
            raise ControllerFileError(f"bad transition {t!r}: expected [source, label, target] with states "
                                      f"0..{n - 1} and a label of the alphabet", file=file,
                                      path=f"controller.transitions[{i}]")
        if deterministic:
            if (t[0], t[1]) in seen:
                raise ControllerFileError(f"nondeterministic controller: state {t[0]}, label {t[1]}", file=file,
                                          path=f"controller.transitions[{i}]")
            seen.add((t[0], t[1]))
        out.append((t[0], t[1], t[2]))
    return doc, ControllerTable(n, initial, tuple(alphabet), frozenset(controllable), tuple(out))


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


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
        """Read a controller JSON file (``read_controller_file``); it must hold a realizable verdict."""
        doc, table = read_controller_file(path)
        if doc.get("verdict") != "realizable":
            raise ControllerFileError(f"no controller to run (verdict: {doc.get('verdict')})", file=str(path))
        out: list[dict[str, int]] = [{} for _ in range(table.states)]
        for src, label, dst in table.transitions:
            out[src][label] = dst
        spec = doc.get("spec_sha256", "")
        return cls(out, table.controllable, table.alphabet, table.initial, spec if isinstance(spec, str) else "")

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
