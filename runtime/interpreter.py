"""The plan interpreter: runs a synthesised controller against the hybrid layer.

In each controller state (paper section IV):

1. if the layer or the vehicle has an uncontrollable event pending, take the
   oldest one (the controller must allow it, or that is a monitor violation);
2. otherwise, if the state is the start of an iteration-only loop and the
   upcoming locations would all go round it, skip them in bulk (``skip``);
3. otherwise issue an enabled controllable label, choosing the first in
   alphabetical order when there are several (deterministic and documented),
   and hand it to the layer;
4. otherwise only the world can move: wait for the vehicle's next event.

Events are never skipped or reordered: the queue is first in, first out, and a
bulk skip is taken only when nothing is pending. Every computation the runtime
does is timed and charged to the vehicle (``vehicle.spend``), so a slow plan
shows up as flight time, as on the paper's onboard computer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .controller import Controller, Monitor, MonitorViolation
from .plan import About, BindingKind
from .skip import find_skip_loops


def choose(options: list[str]) -> str:
    """The interpreter's choice among enabled controllable labels: alphabetical first."""
    return min(options)


@dataclass
class Outcome:
    """How a run ended."""

    reason: str             # "done", "time", "violation", "error", "stopped"
    message: str = ""
    state: int = 0


class Interpreter:
    """Executes a controller over a hybrid layer, writing every step to a log."""

    def __init__(self, controller: Controller, layer, log, *, cpu_scale: float = 1.0, skip_fast: bool = True,
                 done=None, state: int | None = None):
        self.controller = controller
        self.layer = layer
        self.vehicle = layer.vehicle
        self.log = log
        self.cpu_scale = float(cpu_scale)
        self.monitor = Monitor(controller, state)
        self.done = done or (lambda label, counts: False)
        self.counts: dict[str, int] = {}
        self.cpu_seconds = 0.0
        self.events = 0
        self.loops = find_skip_loops(controller, layer.labels, choose) \
            if skip_fast else {}
        self._mask_cache: dict[tuple, object] = {}
        self.until: float | None = None
        # per state, the controllable label chosen; per label, whether it is about next: looked up
        # at every step, they depend only on the controller and the labels (an adaptation swaps both)
        self._choices: tuple = (None, {})
        self._about_next: tuple = (None, {})

    # ---- one step --------------------------------------------------------------

    def step(self) -> str | None:
        """Do one thing; return the label taken (None when a bulk skip or a wait happened)."""
        t0 = time.perf_counter()
        state = self.monitor.state
        layer = self.layer
        if layer.events:
            label = layer.events.popleft()
            self._take(label)
            self._charge(t0)
            return label
        if self.vehicle.events:
            label = self.vehicle.events.popleft()
            self._take(label)
            layer.record_event(label)
            self._charge(t0)  # taking a vehicle event costs runtime time too (logging, the monitor)
            return label
        loop = self.loops.get(state)
        if loop is not None and self._skip(loop, t0):
            return None
        label = self._choice(state)
        if label is not None:
            self._take(label)
            layer.execute(label)
            self._charge(t0)
            return label
        self._charge(t0)
        self.vehicle.wait_event(self.until)
        return None

    def _choice(self, state: int) -> str | None:
        """The controllable label to issue in ``state`` (``choose`` among the enabled ones), or None."""
        controller = self.controller
        of, choices = self._choices
        if of is not controller:
            self._choices = (controller, choices := {})
        label = choices.get(state, False)
        if label is False:
            options = [a for a in controller.out[state] if a in controller.controllable]
            label = choices[state] = choose(options) if options else None
        return label

    def _take(self, label: str) -> None:
        before = self.monitor.state
        self.monitor.step(label)  # raises MonitorViolation
        self.events += 1
        self.counts[label] = self.counts.get(label, 0) + 1
        self.log.event(self.vehicle.now(), label, before, self.monitor.state, self._where(label))

    def _where(self, label: str):
        layer = self.layer
        of, about_next = self._about_next
        if of is not layer.labels:
            self._about_next = (layer.labels, about_next := {})
        nxt = about_next.get(label)
        if nxt is None:
            b = layer.labels.get(label)
            nxt = about_next[label] = b is not None and (b.kind is BindingKind.SENSOR and b.about is About.NEXT
                                                          or b.kind is BindingKind.ITERATOR or b.op == "go_next")
        return layer.location_info(layer.iterator.next if nxt else layer.target)

    def _skip(self, loop, t0) -> bool:
        masks = self.layer.next_sensor_masks()
        n = self.layer.locations.n
        # Static masks never change; the adjacency map of search and map grows,
        # so the cached skip mask is keyed by the sensors' versions.
        key = (loop.state, tuple(getattr(getattr(s, "target_map", None), "version", 0)
                                 for s in self.layer.sensors.values()))
        mask = self._mask_cache.get(key)
        if mask is None:
            mask = loop.mask(masks, n)
            if mask is None:
                return False
            self._mask_cache = {k: v for k, v in self._mask_cache.items() if k[1] == key[1]}
            self._mask_cache[key] = mask
        it = self.layer.iterator
        if it.next is None or not mask[it.next]:
            return False
        count, first, last = self.layer.skip(mask)
        # The monitor checks the loop once, along the round the first skipped
        # location takes: it must bring the controller back to this state.
        answers = {name: bool(m[first]) for name, m in masks.items()}
        labels = loop.labels_for(answers) or ()
        self.monitor.walk(labels)
        if self.monitor.state != loop.state:
            raise MonitorViolation(self.monitor.state, "skip loop", [str(loop.state)])
        self.events += count * len(labels)
        for label in labels:
            self.counts[label] = self.counts.get(label, 0) + count
        self.log.skip(self.vehicle.now(), loop.state, count, self.layer.location_info(first),
                      self.layer.location_info(last), labels)
        self._charge(t0)
        return True

    def _charge(self, t0: float) -> None:
        spent = time.perf_counter() - t0
        self.cpu_seconds += spent
        self.vehicle.spend(spent * self.cpu_scale)

    # ---- a whole run -------------------------------------------------------------

    def run(self, until: float | None = None, progress=None) -> Outcome:
        """Step until the plan ends, the mission clock passes ``until``, or something fails."""
        self.until = until
        while True:
            if self.layer.done:
                return Outcome("done", "the plan ended the mission", self.monitor.state)
            if until is not None and self.vehicle.now() >= until:
                return Outcome("time", f"mission time reached {until:.0f} s", self.monitor.state)
            try:
                label = self.step()
            except MonitorViolation as err:
                self.vehicle.safe_state(str(err))
                self.log.error(self.vehicle.now(), str(err), self.monitor.state)
                return Outcome("violation", str(err), self.monitor.state)
            if label is not None and self.done(label, self.counts):
                return Outcome("done", f"{label} x{self.counts[label]}", self.monitor.state)
            if progress is not None:
                progress(self)
