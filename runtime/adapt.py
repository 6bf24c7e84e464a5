"""Changing the mission in flight: the runtime's side of ``iterplan adapt``.

``iterplan adapt RUNDIR NEW_TASK.yaml`` compiles and checks the new task, writes
its plan and controller into ``RUNDIR/adapt/N/`` and then, as the commit of the
request, ``RUNDIR/adapt/request-N.json``. The running ``sim`` or ``fly`` looks
for requests between two interpreter steps (``Adapter.poll``) and switches when
the request's switch point comes (docs/adapt.md):

- a point is *quiet* when no event is pending (layer or vehicle), the UAV is
  airborne (take-off done), not on a leg (every ``go_next`` has its arrival) and
  the controller offers only moves with no obligation on the current location
  (iterator moves, ``go_next``, ``land``, sensors about the next location): never
  in the middle of take-off or landing, never between an arrival and the work the
  old plan owes that location;
- ``asap``: the first quiet point; ``after_location``: the first quiet point where
  the old controller is back at its loop head (``has_next``); ``after_round``: the
  same, when the old iterator's last answer was ``no_next`` (its round has ended).

The switch (MTSA's update phases, docs/mtsa-controller-update.md: ``beginUpdate``
is the request, ``stopOldSpec``/``reconfigure``/``startNewSpec`` happen together at
the switch point): a new hybrid layer for the new plan (sensors, actions, iterator),
the Done set and target maps carried over when the task says so and the workspace is
the same, and the new controller started in its airborne state (its initial state
followed along ``takeoff``/``airborne``). The old controller runs unchanged up to the
switch, so its safety holds up to there; from the switch on, the new controller runs
in one of its own (winning) states.

The journal is the commit point of a switch in ``fly``: it is saved for the new plan
before the request is marked switched (``switched-N.json``); a runtime killed in
between resumes in the new mission (``resumed_mission_dir``) and marks it then.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .atomic import write_text_atomic
from .controller import Controller, Monitor
from .errors import InputError, IterplanError
from .plan import About, BindingKind, Plan

ADAPT_DIR = "adapt"
REQUEST_FORMAT = "iterplan-adapt/1"
WHEN = ("asap", "after_location", "after_round")
CARRY = ("done", "target_map", "photos")
_FREE_CAPABILITIES = ("go_next", "land", "loiter")
_ENTRY_OPS = ("takeoff", "takeoff_done")


class AdaptError(InputError):
    """A request that cannot be applied (exit 2 for the command that finds it)."""


@dataclass
class Request:
    """One ``request-N.json``: the new mission's folder and how to switch to it."""

    n: int
    path: Path
    doc: dict
    plan: Plan | None = None
    controller: Controller | None = None
    seen_at: float | None = None        # mission time the runtime first saw it
    seen_wall: float | None = None
    seen_distance: float = 0.0
    seen_xy: tuple[float, float] | None = None
    command_t: float | None = None      # mission time when the command committed the request

    @property
    def when(self) -> str:
        return self.doc.get("when", "after_location")

    @property
    def carry(self) -> set[str]:
        return set(self.doc.get("carry_over") or ())


def adapt_dir(rundir) -> Path:
    """Where requests, their missions and the running marker live."""
    return Path(rundir) / ADAPT_DIR


def pending_requests(rundir) -> list[Path]:
    """The requests not yet switched, oldest first."""
    folder = adapt_dir(rundir)
    if not folder.is_dir():
        return []
    found = []
    for p in folder.glob("request-*.json"):
        try:
            found.append((int(p.stem.split("-")[1]), p))
        except ValueError:
            continue
    return [p for _, p in sorted(found)]


def next_request_number(rundir) -> int:
    """One more than every request or mission folder so far."""
    folder = adapt_dir(rundir)
    used = [0]
    if folder.is_dir():
        for p in folder.iterdir():
            stem = p.name.split(".")[0]
            tail = stem.split("-")[-1]
            if tail.isdigit():
                used.append(int(tail))
    return max(used) + 1


def running_runtime(rundir) -> dict | None:
    """The running marker of RUNDIR if its process is alive, else None."""
    path = adapt_dir(rundir) / "running.json"
    try:
        doc = json.loads(path.read_text())
        os.kill(int(doc["pid"]), 0)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return doc


def switched_records(rundir) -> list[dict]:
    """Every ``switched-N.json`` of RUNDIR, in order."""
    folder = adapt_dir(rundir)
    out = []
    for p in sorted(folder.glob("switched-*.json"), key=lambda p: int(p.stem.split("-")[1])) \
            if folder.is_dir() else ():
        out.append(json.loads(p.read_text()))
    return out


def resumed_mission_dir(rundir, journal_sha: str) -> Path | None:
    """The adapted mission folder whose plan the journal was saved for (``fly --resume``),
    or None when the journal is the original mission's."""
    folder = adapt_dir(rundir)
    if not folder.is_dir() or not journal_sha:
        return None
    for p in sorted(folder.glob("*-*.json")):
        if not p.name.startswith(("request-", "switched-")):
            continue
        doc = json.loads(p.read_text())
        if doc.get("spec_sha256") == journal_sha:
            return folder / doc["dir"]
    return None


def entry_state(plan: Plan, controller: Controller) -> int:
    """The new controller's state once airborne: its initial state followed along the
    take-off labels (``takeoff``, ``airborne``); the UAV is already in the air."""
    state = controller.initial
    for _ in range(4):
        moves = [a for a in controller.out[state]
                 if plan.labels.get(a) is not None and plan.labels[a].op in _ENTRY_OPS]
        if not moves:
            break
        state = controller.out[state][moves[0]]
    if any(plan.labels.get(a) is not None and plan.labels[a].op in _ENTRY_OPS
           for a in controller.out[state]):
        raise AdaptError(f"plan {plan.name}: no airborne state after take-off in its controller")
    return state


def check_compatible(old: Plan, new: Plan) -> None:
    """The new plan must fly in the running plan's local frame (same grid origin)."""
    a, b = old.workspace.grid, new.workspace.grid
    if (a.lat0, a.lon0) != (b.lat0, b.lon0):
        raise AdaptError(f"the new task's grid origin ({b.lat0}, {b.lon0}) is not the running "
                         f"mission's ({a.lat0}, {a.lon0}): a mission can only be switched to one "
                         "in the same local frame")


def _offered_ok(interp) -> tuple[bool, bool]:
    """(no obligation on the current location, at the loop head) for the current state."""
    labels = interp.layer.labels
    offered = [a for a in interp.controller.out[interp.monitor.state]
               if a in interp.controller.controllable]
    if not offered:
        return False, False
    head = False
    for a in offered:
        b = labels.get(a)
        if b is None:
            return False, False
        if b.kind is BindingKind.ITERATOR:
            head = head or b.op == "has_next"
        elif b.kind is BindingKind.CAPABILITY and b.op in _FREE_CAPABILITIES:
            pass
        elif b.kind is BindingKind.SENSOR and b.about is About.NEXT:
            pass
        else:
            return False, False
    return True, head


def quiet(interp) -> bool:
    """Nothing pending, airborne, not on a leg, not done (see the module docstring)."""
    layer, v = interp.layer, interp.vehicle
    return (not layer.events and not v.events and layer.takeoff_time is not None and not layer.done
            and layer.stats.go_next == len(layer.stats.arrivals))


def _mission_time_at(wall, before: tuple[float, float], after: tuple[float, float]) -> float | None:
    """Mission time at wall time ``wall`` (the command's), interpolated between the runtime's
    clock readings around it: the runtime only looks between two steps (after a leg)."""
    if not isinstance(wall, (int, float)) or not before[0]:
        return None
    (w0, m0), (w1, m1) = before, after
    if wall <= w0 or w1 <= w0:
        return m0 if wall <= w0 else m1
    return m0 + (min(wall, w1) - w0) / (w1 - w0) * (m1 - m0)


def _flown_since(track, t0: float | None, pose) -> float | None:
    """Metres flown from mission time ``t0`` to now, along the vehicle's sampled track."""
    if t0 is None:
        return None
    pts = [(pose.x, pose.y)]
    for t, x, y, *_ in reversed(track):
        pts.append((x, y))
        if t <= t0:
            break
    return round(sum(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5 for a, b in zip(pts, pts[1:])), 1)


def _regions(layer) -> tuple:
    """(plan name, locations, region masks) of a layer, for adapt.png."""
    return (layer.plan.name, layer.locations, {n: layer.regions_mask(n) for n in layer.plan.regions})


def _answer_labels(labels) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The labels bound to the no_next and to the yes_next answer."""
    return (tuple(a for a, b in labels.items() if b.op == "no_next"),
            tuple(a for a, b in labels.items() if b.op == "yes_next"))


def _answers(interp, answer_labels=None) -> tuple[int, int]:
    """(no_next, yes_next) answers taken so far, whatever the plan's labels are called.

    ``answer_labels``: ``_answer_labels`` of the layer's labels, if already known (polled at
    every step, the bindings are not looked up again)."""
    no_labels, yes_labels = answer_labels or _answer_labels(interp.layer.labels)
    counts = interp.counts
    no = yes = 0
    for a in no_labels:
        no += counts.get(a, 0)
    for a in yes_labels:
        yes += counts.get(a, 0)
    return no, yes


@dataclass
class Adapter:
    """Watches RUNDIR for adapt requests and switches the running mission at their point."""

    rundir: Path
    seed: int | None = None
    skip_fast: bool = True
    poll_every: float = 0.05
    on_switch: list = field(default_factory=list)   # callbacks (interp, plan, record)
    switches: list = field(default_factory=list)
    _last_poll: float = 0.0
    _request: Request | None = None
    plans: list = field(default_factory=list)        # (name, Locations, region masks) as they ran
    _answers: tuple[int, int] = (0, 0)
    _clock: tuple[float, float] = (0.0, 0.0)    # (wall, mission) at the previous step
    _round_ended: bool = False     # the last iterator answer was no_next
    _labels_seen: tuple = (None, None)   # (a layer's labels, their _answer_labels)

    def start(self, plan: Plan) -> None:
        """Write the running marker (the command checks a runtime is there to switch)."""
        folder = adapt_dir(self.rundir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            write_text_atomic(folder / "running.json", json.dumps(
                {"pid": os.getpid(), "plan": plan.name, "spec_sha256": plan.spec_sha256,
                 "started": time.time()}) + "\n")
        except OSError:
            return   # the mission flies on, not adaptable (`iterplan adapt` says none runs)
        for p in pending_requests(self.rundir):   # switched before a kill: committed by the journal
            doc = json.loads(p.read_text())
            if doc.get("spec_sha256") == plan.spec_sha256:
                self._mark_switched(p, doc, {"resumed": True})

    def stop(self) -> None:
        """Remove the running marker."""
        folder = adapt_dir(self.rundir)
        try:
            (folder / "running.json").unlink()
            folder.rmdir()       # only when empty: a run never adapted leaves no adapt/
        except OSError:
            pass

    def poll(self, interp) -> None:
        """Between two steps: pick up a request, and switch when its point has come."""
        labels = interp.layer.labels
        if self._labels_seen[0] is not labels:   # a switch brings a new layer and labels
            self._labels_seen = (labels, _answer_labels(labels))
        answers = _answers(interp, self._labels_seen[1])
        if answers != self._answers:
            no_more, yes_more = (a - b for a, b in zip(answers, self._answers))
            self._round_ended = no_more > 0 and yes_more == 0 or (self._round_ended and not yes_more)
            self._answers = answers
        clock = self._clock
        self._clock = (time.time(), interp.vehicle.now())
        now = time.monotonic()
        if self._request is None:
            if now - self._last_poll < self.poll_every:
                return
            self._last_poll = now
            paths = pending_requests(self.rundir)
            if not paths:
                return
            try:
                self._request = self._load(paths[0], interp)
                self._request.command_t = _mission_time_at(self._request.doc.get("requested"),
                                                           clock, self._clock)
            except (IterplanError, OSError, ValueError, KeyError, TypeError) as err:
                self._reject(paths[0], interp, str(err))
                return
        req = self._request
        if not quiet(interp):
            return
        free, head = _offered_ok(interp)
        if not free:
            return
        if req.when in ("after_location", "after_round") and not head:
            return
        if req.when == "after_round" and not self._round_ended:
            return
        try:
            staged = self._stage(interp, req)
        except (IterplanError, OSError, ValueError, KeyError) as err:
            # never without a controller: the old mission goes on untouched
            self._request = None
            self._reject(req.path, interp, str(err))
            return
        self._commit(interp, req, *staged)

    def _reject(self, path: Path, interp, why: str) -> None:
        interp.log.note(interp.vehicle.now(), adapt_rejected=path.name, reason=why)
        target = path.with_name(path.name.replace("request-", "rejected-"))
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            doc = {}
        write_text_atomic(target, json.dumps({**doc, "rejected": why}, indent=1) + "\n")
        try:
            path.unlink()
        except OSError:
            pass

    def _load(self, path: Path, interp) -> Request:
        doc = json.loads(path.read_text())
        n = int(path.stem.split("-")[1])
        folder = adapt_dir(self.rundir) / doc["dir"]
        plan = Plan.load(folder / f"{doc['plan']}.plan.json")
        controller = Controller.load(folder / f"{doc['plan']}.controller.json")
        v = interp.vehicle
        p = v.pose()
        return Request(n, path, doc, plan, controller, v.now(), time.monotonic(),
                       float(getattr(v, "distance", 0.0)), (p.x, p.y))

    def _stage(self, interp, req: Request):
        """The new layer (carry-over applied) and entry state; the running mission untouched."""
        from .layer import HybridLayer
        from .workspace import Locations

        old = interp.layer
        plan, controller = req.plan, req.controller
        check_compatible(old.plan, plan)
        hook_path = req.doc.get("hook_path")
        if hook_path and hook_path not in sys.path:
            sys.path.insert(0, hook_path)   # `iterplan adapt --allow-hooks` imported them from there
        same = plan.workspace == old.plan.workspace
        locations = Locations.from_plan(plan)   # the new plan's regions
        layer = HybridLayer(plan, old.vehicle, seed=self.seed, locations=locations,
                            geofence=old.geofence, on_photo=old.on_photo)
        layer.takeoff_time, layer.stats, layer.target = old.takeoff_time, old.stats, old.target
        carried = []
        if same and "done" in req.carry:
            p = old.vehicle.pose()
            it = layer.iterator
            it.restore(old.iterator.done.copy(), None, (p.x, p.y, p.heading))
            # restore() keeps the next it is given; a carried-over Done set starts the new
            # iterator at the first of R, as reset() does (the Iterator's own order).
            it._next = it._order.pop()
            carried.append("done")
        if same and "target_map" in req.carry:
            for name, s in old.sensors.items():
                t = layer.sensors.get(name)
                if hasattr(s, "target_map") and hasattr(t, "target_map"):
                    for i in s.target_map.seen.nonzero()[0]:
                        t.target_map.add(int(i))
                    carried.append(f"target_map:{name}")
        return layer, entry_state(plan, controller), carried

    def _commit(self, interp, req: Request, layer, entry: int, carried: list[str]) -> None:
        """Swap the layer and controller of the running interpreter for the staged ones."""
        from .mission import done_condition

        old, plan, controller = interp.layer, req.plan, req.controller
        if not self.plans:
            self.plans.append(_regions(old))
        self.plans.append(_regions(layer))
        before = interp.monitor.state
        interp.layer, interp.controller = layer, controller
        interp.monitor = Monitor(controller, entry)
        interp._mask_cache = {}
        if self.skip_fast:
            from .interpreter import choose
            from .skip import find_skip_loops
            interp.loops = find_skip_loops(controller, layer.labels, choose)
        else:
            interp.loops = {}
        # the new mission counts its own labels (its end condition, the journal's counts)
        old_counts, interp.counts = interp.counts, {}
        self._answers = (0, 0)
        interp.done = done_condition(plan)
        v = interp.vehicle
        p = v.pose()
        record = {
            "n": req.n, "plan": plan.name, "spec_sha256": plan.spec_sha256, "dir": req.doc["dir"],
            "when": req.when, "carry_over": carried, "t": round(v.now(), 3),
            "requested_t": round(req.seen_at, 3), "requested_xy": list(req.seen_xy), "x": p.x, "y": p.y,
            "location": old.location_info(old.target), "old_state": before, "new_state": entry,
            "from_plan": old.plan.name, "old_counts": old_counts,
            "distance_since_request": round(float(getattr(v, "distance", 0.0)) - req.seen_distance, 1),
            "command_t": None if req.command_t is None else round(req.command_t, 3),
            "distance_since_command": _flown_since(getattr(v, "track", ()), req.command_t, p),
            "wall_since_request": round(time.monotonic() - req.seen_wall, 4),
            "requested_wall": req.doc.get("requested"), "switched_wall": time.time(),
        }
        interp.log.note(v.now(), switched=plan.name, from_plan=old.plan.name, when=req.when,
                        state=entry, old_state=before, location=record["location"],
                        carry_over=carried)
        for callback in self.on_switch:   # the journal saves the new mission: the commit point
            callback(interp, plan, record)
        self._mark_switched(req.path, req.doc, record)
        self.switches.append(record)
        self._request = None

    def _mark_switched(self, path: Path, doc: dict, record: dict) -> None:
        target = path.with_name(path.name.replace("request-", "switched-"))
        write_text_atomic(target, json.dumps({**doc, "switched": record}, indent=1) + "\n")
        try:
            path.unlink()
        except OSError:
            pass
