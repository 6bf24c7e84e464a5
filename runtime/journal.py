"""The flight journal: enough of the runtime's state, written as it goes, to resume after a kill.

A real flight must survive the onboard computer's runtime being killed (a
crash, an out-of-memory kill, a reboot): the aircraft keeps flying on the
autopilot's failsafe, and ``iterplan fly --resume RUNDIR`` picks the mission up
where the journal left it, losing nothing and repeating nothing.

Files in the run directory (each replaced atomically: write a temporary file,
then ``os.replace``, so a reader or a restart never sees half a file)::

    journal.json        controller state, plan-event counts, the iterator's next
                        location and pose, the layer's target and pending answers,
                        the vehicle's pending events and phase, photos, arrivals,
                        the events.jsonl size at that moment, and the name of ...
    journal-N.npz       ... the arrays (np.savez_compressed): the iterator's Done
                        mask and every search-and-map target map's ``seen`` mask.
                        A new N is written before the JSON that names it, and the
                        previous one removed after, so the pair is always consistent.

Consistency: the journal is written between two interpreter steps (the
interpreter's ``progress`` callback): after every step that touched the world
(a go-to, an arrival, a photo, a vehicle event), and at least every 0.25 s
otherwise. A kill after events.jsonl got lines the journal has not seen would
leave those lines without their state; on resume events.jsonl is cut back to
the size the journal recorded, and those steps are taken again, so every
event appears exactly once in the log and in the controller's trace.

A resumed run is an ordinary ``run_mission`` with journal hooks: the
interpreter starts in the saved controller state (``state=S``) and the iterator
is put back with ``Iterator.restore(done, next, pose)``.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controller import Controller
from .errors import InputError
from .interpreter import Interpreter
from .mission import Hooks, RunResult, run_mission
from .plan import Plan
from .sensors import AdjacencySensor
from .vehicle import ResumableVehicle
from .workspace import Locations

JOURNAL_FORMAT = "iterplan-journal/1"


class JournalError(InputError):
    """The journal is missing, unreadable, or from another plan (exit 2)."""


@dataclass
class Snapshot:
    """A loaded journal: the JSON document and its arrays."""

    doc: dict
    done: np.ndarray
    seen: dict[str, np.ndarray]

    @property
    def state(self) -> int:
        return int(self.doc["state"])


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


class Journal:
    """Writes the journal of one run directory (see the module docstring)."""

    def __init__(self, rundir: str | Path, plan: Plan):
        self.rundir = Path(rundir)
        self.plan = plan
        self.path = self.rundir / "journal.json"
        self.gen = 0
        self._arrays_key = None
        self._arrays_file: str | None = None
        self.writes = 0
        self._mark = None
        self._saved_at = 0.0
        existing = sorted(self.rundir.glob("journal-*.npz"))
        if existing:  # keep numbering upwards across a resume
            self.gen = max(int(p.stem.split("-")[1]) for p in existing)

    def maybe_save(self, interp: Interpreter, log_path: Path, every: float = 0.25) -> bool:
        """``save`` after a step that touched the world (a go-to, an arrival, a photo, a vehicle event,
        take-off or landing), or ``every`` wall seconds otherwise.

        A journal that lags by a few pure-plan steps (iterator, sensors) is still
        consistent: a resume takes those steps again, and events.jsonl is cut
        back to match. Rate-limiting keeps a 10^7-location Done mask from being
        compressed after every ``remove_next``.
        """
        layer, vehicle = interp.layer, interp.vehicle
        mark = (layer.stats.go_next, len(layer.stats.arrivals), len(layer.stats.photos), len(vehicle.events),
                vehicle.phase, layer.target)
        now = time.monotonic()
        if mark == self._mark and now - self._saved_at < every:
            return False
        self.save(interp, log_path)
        self._mark, self._saved_at = mark, now
        return True

    def save(self, interp: Interpreter, log_path: Path, *, final: str | None = None) -> None:
        """Write the journal for the interpreter's current state."""
        layer, vehicle, it = interp.layer, interp.vehicle, interp.layer.iterator
        seen = {name: s.target_map.seen for name, s in layer.sensors.items() if isinstance(s, AdjacencySensor)}
        key = (it.done_count, tuple(int(np.count_nonzero(m)) for m in seen.values()))
        if key != self._arrays_key or self._arrays_file is None:
            self.gen += 1
            name = f"journal-{self.gen}.npz"
            tmp = self.rundir / (name + ".tmp")
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, done=it.done, **{f"seen__{k}": v for k, v in seen.items()})
            os.replace(tmp, self.rundir / name)
            old, self._arrays_file, self._arrays_key = self._arrays_file, name, key
        else:
            old = None
        stats = layer.stats
        flush = getattr(interp.log, "flush", None)
        if flush is not None:  # the log's size below must count every line written so far
            flush()
        doc = {
            "format": JOURNAL_FORMAT,
            "plan": self.plan.name,
            "spec_sha256": self.plan.spec_sha256,
            "written": time.time(),
            "final": final,
            "state": interp.monitor.state,
            "events": interp.events,
            "counts": interp.counts,
            "cpu_seconds": interp.cpu_seconds,
            "next": it.next,
            "iterator_pose": list(it.pose) if it.pose is not None else None,
            "done_count": it.done_count,
            "target": layer.target,
            "layer_events": list(layer.events),
            "vehicle_events": list(vehicle.events),
            "takeoff_time": layer.takeoff_time,
            "stats": {"go_next": stats.go_next, "sorts": stats.sorts, "longest_sort": stats.longest_sort,
                      "sort_seconds": stats.sort_seconds, "skipped": stats.skipped, "skip_runs": stats.skip_runs},
            "photos": list(stats.photos),
            "arrivals": list(stats.arrivals),
            "vehicle": vehicle.snapshot(),
            "arrays": self._arrays_file,
            "log_bytes": log_path.stat().st_size if log_path.exists() else 0,
        }
        _atomic_write_bytes(self.path, (json.dumps(doc, default=_json_default) + "\n").encode("utf-8"))
        self.writes += 1
        if old is not None and old != self._arrays_file:
            try:
                (self.rundir / old).unlink()
            except OSError:
                pass


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


_JOURNAL_KEYS = ("format", "plan", "spec_sha256", "written", "final", "state", "events", "counts", "cpu_seconds",
                 "next", "iterator_pose", "done_count", "target", "layer_events", "vehicle_events", "takeoff_time",
                 "stats", "photos", "arrivals", "vehicle", "arrays", "log_bytes")
_STATS_KEYS = ("go_next", "sorts", "longest_sort", "sort_seconds", "skipped", "skip_runs")


def load(rundir: str | Path, plan: Plan | None = None) -> Snapshot:
    """Read RUNDIR's journal (and check it belongs to ``plan``): a typed, checked reader.

    Every key ``Journal.save`` writes must be there with its type and bound
    (a state, a count, a location of the plan's workspace); any problem is a
    JournalError naming the file and the key. The file must be a regular file
    of bounded size, and the arrays file must lie in RUNDIR.
    """
    from .checked_json import Node
    from .errors import InputError
    from .safe_files import MIB, read_text

    rundir = Path(rundir)
    path = rundir / "journal.json"
    if not path.exists():
        raise JournalError(f"{rundir}: no journal.json to resume from")
    try:
        doc = json.loads(read_text(path, 256 * MIB, "journal"))
        node = Node(str(path), doc, (), InputError)
        _check_journal(node, plan)
    except (ValueError, RecursionError) as err:
        raise JournalError(f"{path}: cannot read the journal: {err}") from None
    except InputError as err:
        raise JournalError(str(err)) from None
    if plan is not None and doc["spec_sha256"] and plan.spec_sha256 and doc["spec_sha256"] != plan.spec_sha256:
        raise JournalError(f"{path}: the journal is from another plan (spec {doc['spec_sha256'][:12]}, "
                           f"plan spec {plan.spec_sha256[:12]})")
    try:
        with np.load(rundir / doc["arrays"], allow_pickle=False) as z:
            done = np.asarray(z["done"], dtype=bool)
            seen = {k[len("seen__"):]: np.asarray(z[k], dtype=bool) for k in z.files if k.startswith("seen__")}
    except (OSError, KeyError, ValueError, TypeError, EOFError) as err:
        raise JournalError(f"{rundir}: cannot read the journal's arrays {doc.get('arrays')}: {err}") from None
    n = plan.workspace.locations if plan is not None else None
    if n is not None and (done.shape != (n,) or any(m.shape != (n,) for m in seen.values())):
        raise JournalError(f"{rundir / doc['arrays']}: the journal's masks have {done.size} locations, "
                           f"the plan {n}")
    return Snapshot(doc, done, seen)


def _check_journal(node, plan) -> None:
    """Every key of a journal document, typed and bounded (InputError at the first bad key)."""
    if not isinstance(node.value, dict) or node.value.get("format") != JOURNAL_FORMAT:
        raise node.fail(f"not an {JOURNAL_FORMAT} file")
    o = node.obj(_JOURNAL_KEYS)
    n = plan.workspace.locations if plan is not None else None
    for key in ("state", "events", "done_count", "log_bytes"):
        _count(o.at(key))
    for key in ("next", "target"):
        if o.value[key] is not None:
            _count(o.at(key), n)
    for key in ("written", "cpu_seconds"):
        _number(o.at(key))
    if o.value["takeoff_time"] is not None:
        _number(o.at("takeoff_time"))
    for key in ("plan", "spec_sha256"):
        o.at(key).expect(str)
    if o.value["final"] is not None:
        o.at("final").expect(str)
    if o.value["iterator_pose"] is not None:
        pose = o.at("iterator_pose").items()
        if len(pose) != 3:
            raise o.at("iterator_pose").fail(f"expected a pose [x, y, heading], got {len(pose)} items")
        for p in pose:
            p.expect(float)
    for _label, count in o.at("counts").entries():
        _count(count)
    for key in ("layer_events", "vehicle_events", "photos", "arrivals"):
        o.at(key).expect(list)
    o.at("vehicle").expect(dict)
    stats = o.at("stats").obj(_STATS_KEYS)
    for key in _STATS_KEYS:
        _number(stats.at(key))
    arrays = o.at("arrays").expect(str)
    if Path(arrays).name != arrays or not arrays.endswith(".npz"):
        raise o.at("arrays").fail(f"expected the name of a .npz file in the run folder, got {arrays!r}")


def _count(node, below: int | None = None) -> int:
    v = node.expect(int)
    if v < 0 or (below is not None and v >= below):
        bound = f"0..{below - 1}" if below is not None else ">= 0"
        raise node.fail(f"expected an integer {bound}, got {v}")
    return v


def _number(node) -> float:
    v = node.expect(float)
    if v < 0:
        raise node.fail(f"expected a number >= 0, got {v}")
    return v


def restore_iterator(it, done: np.ndarray, nxt, pose) -> None:
    """Put the iterator back: Done, next, and R = the rest, sorted for ``pose``."""
    if done.shape != it.done.shape:
        raise JournalError(f"the journal's Done mask has {done.size} locations, the plan {it.done.size}")
    it.restore(done, nxt, tuple(pose) if pose is not None else it.pose)


def restore(snapshot: Snapshot, interp: Interpreter) -> None:
    """Restore the layer, the iterator and the interpreter's counters from a journal."""
    d = snapshot.doc
    layer = interp.layer
    restore_iterator(layer.iterator, snapshot.done, d["next"], d.get("iterator_pose"))
    layer.target = d["target"]
    layer.events.clear()
    layer.events.extend(d["layer_events"])
    layer.takeoff_time = d.get("takeoff_time")
    st = layer.stats
    for k, v in d["stats"].items():
        setattr(st, k, v)
    st.photos[:] = d["photos"]
    st.arrivals[:] = d["arrivals"]
    for name, seen in snapshot.seen.items():
        s = layer.sensors.get(name)
        if isinstance(s, AdjacencySensor):
            for i in np.flatnonzero(seen):
                s.target_map.add(int(i))
    interp.events = int(d["events"])
    interp.counts = dict(d["counts"])
    interp.cpu_seconds = float(d.get("cpu_seconds", 0.0))
    v = interp.vehicle
    v.events.clear()
    v.events.extend(d["vehicle_events"])
    v.restore(d.get("vehicle") or {})


class _JournalHooks(Hooks):
    """Keeps the journal beside a run, and restores a run from one."""

    def __init__(self, rundir: Path, plan: Plan, vehicle, resume: Snapshot | None, on_done):
        self.journal = Journal(rundir, plan)
        self.log_path = rundir / "events.jsonl"
        self.plan, self.vehicle, self.resume, self.on_done = plan, vehicle, resume, on_done

    def start(self, interp, log) -> bool:
        if self.resume is None:
            self.vehicle.start_clock()  # mission time 0: the plan starts now, not when the link came up
        if self.resume is not None:
            restore(self.resume, interp)
            log.note(self.vehicle.now(), resumed=self.plan.name, state=interp.monitor.state,
                     events=interp.events, locations_done=interp.layer.iterator.done_count)
        self.journal.save(interp, self.log_path)
        return self.resume is not None

    def step(self, interp) -> None:
        self.journal.maybe_save(interp, self.log_path)

    def switched(self, interp, plan: Plan, record: dict) -> None:
        """An adapt switch (runtime.adapt): from now on the journal is the new plan's; this
        save is the switch's commit point (a resume then loads the new mission)."""
        self.plan = self.journal.plan = plan
        self.journal.save(interp, self.log_path)

    def done(self, outcome) -> None:
        if self.on_done is not None:
            self.on_done(outcome)

    def end(self, interp, outcome, summary: dict) -> None:
        self.journal.save(interp, self.log_path, final=outcome.reason)
        summary["journal_writes"] = self.journal.writes


def run_flight(plan: Plan, controller: Controller, vehicle: ResumableVehicle, rundir: str | Path, *,
               seed: int | None = None,
               progress=None, skip_fast: bool = True, locations: Locations | None = None, geofence=None,
               resume: Snapshot | None = None, on_done=None) -> RunResult:
    """``runtime.mission.run_mission`` with a journal, and resumable from one.

    Same outputs (events.jsonl as it goes, then track.geojson, track.png,
    summary.json), plus journal.json/journal-N.npz after every step.
    ``on_done(outcome)`` runs as soon as the plan ends, before the outputs are
    written (the fly command starts the landing there, not after a plot).
    """
    rundir = Path(rundir)
    log_path = rundir / "events.jsonl"
    if resume is not None and log_path.exists():
        # cut back to what the journal had seen: the step after it is taken again
        with open(log_path, "r+b") as fh:
            fh.truncate(min(int(resume.doc.get("log_bytes", 0)), log_path.stat().st_size))
    hooks = _JournalHooks(rundir, plan, vehicle, resume, on_done)
    from .adapt import Adapter

    adapter = Adapter(rundir, seed=seed, skip_fast=skip_fast)   # `iterplan adapt` requests
    adapter.on_switch.append(hooks.switched)
    return run_mission(plan, controller, vehicle, rundir, seed=seed, progress=progress, skip_fast=skip_fast,
                       locations=locations, geofence=geofence, on_photo=vehicle.photo_taken,
                       state=resume.state if resume is not None else None, hooks=hooks, adapter=adapter)
