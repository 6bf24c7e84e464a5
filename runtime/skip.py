"""Skipping fast: find the controller loops that only iterate, and run them in bulk.

Section IV of the paper runs the plan one location at a time, so a plan that
sweeps 700 000 uninteresting locations pays 700 000 rounds of
``has_next, yes_next, is_next_in_p, no_next_in_p, remove_next`` (Fig. 4b's
linear overhead). Those rounds do not act in the world: they only ask the
iterator and static next-location sensors, whose answers for every location
are known as numpy masks. So, for each controller state ``s``, we follow the
deterministic policy of the interpreter from ``s`` through one round,
branching on the sensors' answers, and keep the answer combinations that lead
back to ``s`` with nothing but such labels::

        s --has_next--> . --yes_next--> . --is_next_in_p--> . --no_next_in_p--> . --remove_next--> s
                                                                \\--yes_next_in_p--> (go_next: acts, not a skip)

The union over those combinations of (sensor masks agree) is the *skip mask*
of ``s``: every upcoming location in it would take the round back to ``s``.
``Iterator.skip_run(mask)`` removes the maximal run of such locations in offer
order, which leaves exactly the controller state, Done set and next location
that processing them one by one would.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .controller import Controller
from .plan import About, Answer, Binding, BindingKind

MAX_ROUND = 64  # labels in one round; a longer round is not an iteration loop


@dataclass(frozen=True)
class SkipLoop:
    """A round from ``state`` back to itself: which answers take it, and its labels."""

    state: int
    # each way round: ({sensor: answer}, labels walked)
    ways: tuple[tuple[tuple[tuple[str, bool], ...], tuple[str, ...]], ...]

    def mask(self, masks: dict[str, np.ndarray], n: int) -> np.ndarray | None:
        """Locations for which the round comes back here; None if a sensor has no mask."""
        total = np.zeros(n, dtype=bool)
        for answers, _ in self.ways:
            part = np.ones(n, dtype=bool)
            for sensor, value in answers:
                m = masks.get(sensor)
                if m is None:
                    return None
                part &= m if value else ~m
            total |= part
        return total

    def labels_for(self, answers: dict[str, bool]) -> tuple[str, ...] | None:
        """The labels of the round for a location with these sensor answers."""
        for way, labels in self.ways:
            if all(answers.get(s) == v for s, v in way):
                return labels
        return None


def find_skip_loops(controller: Controller, labels: Mapping[str, Binding], choose) -> dict[int, SkipLoop]:
    """Every controller state with an iteration-only round back to itself.

    ``labels`` is the plan's label binding; ``choose(options)`` the
    interpreter's own choice among enabled controllable labels, so the round
    found is the one the interpreter would take.
    """
    static = {label for label, b in labels.items()
              if b.kind is BindingKind.SENSOR and b.about is About.NEXT}
    loops = {}
    for s in range(len(controller.out)):
        if "has_next" not in controller.out[s] or choose(_controllable(controller, s)) != "has_next":
            continue
        ways = _rounds(controller, labels, static, choose, s)
        if ways:
            loops[s] = SkipLoop(s, tuple(ways))
    return loops


def _controllable(controller: Controller, state: int) -> list[str]:
    return [a for a in controller.out[state] if a in controller.controllable]


def _rounds(controller, labels, static, choose, start):
    """Depth-first over sensor answers; a way is kept when it returns to ``start``."""
    found = []
    # stack of (state, answers so far, labels so far, sensor pending answer or None)
    stack = [(start, (), (), None)]
    while stack:
        state, answers, walked, pending = stack.pop()
        if len(walked) > MAX_ROUND:
            continue
        out = controller.out[state]
        if walked and walked[-1] == "remove_next":
            if state == start:
                found.append((answers, walked))
            continue
        if pending is not None:
            sensor, yes, no = pending
            for label, value in ((yes, True), (no, False)):
                if label in out:
                    stack.append((out[label], answers + ((sensor, value),), walked + (label,), None))
            continue
        if walked and walked[-1] == "has_next":
            if "yes_next" in out:
                stack.append((out["yes_next"], answers, walked + ("yes_next",), None))
            continue
        options = _controllable(controller, state)
        if not options or any(a not in controller.controllable for a in out):
            continue  # waiting on the world, or a race with an uncontrollable event
        action = choose(options)
        binding = labels.get(action)
        if action == "has_next" and walked:
            continue
        if action in static and binding.answer is Answer.QUERY:
            sensor = binding.sensor
            if any(sensor == s for s, _ in answers):
                continue  # asked twice in a round: not the simple loop we skip
            yes = _answer_label(labels, sensor, "yes")
            no = _answer_label(labels, sensor, "no")
            stack.append((out[action], answers, walked + (action,), (sensor, yes, no)))
        elif action in ("has_next", "remove_next"):
            stack.append((out[action], answers, walked + (action,), None))
    return found


def _answer_label(labels: Mapping[str, Binding], sensor: str, answer: str) -> str:
    for label, b in labels.items():
        if b.kind is BindingKind.SENSOR and b.sensor == sensor and b.answer == answer:
            return label
    raise KeyError((sensor, answer))
