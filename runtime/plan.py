"""The plan contract: ``NAME.plan.json``, the one thing the compiler hands the runtime.

A ``Plan`` is everything the runtime needs besides the controller: which
hybrid-layer operation each label stands for (``labels``), the workspace, the
named regions, the sensors, actions, vehicle and iterator settings, when a
simulation is done, and the hash of the spec the controller must come from.
The compiler builds one (``iterplan_compiler.compile``) and writes it with
``Plan.dump``; the runtime reads it with ``Plan.load`` and takes it everywhere
(no module of the runtime reads the JSON itself).

``Plan.load`` checks the format tag, every key (missing, unknown) and every
type, and the cross references (regions named by ``no_fly``, unions, sensors
and bindings); a bad file is an ``InputError`` (exit code 2) naming the file
and the key path, e.g. ``run/x.plan.json: missing key 'vehicle'``. Every class
here is a frozen dataclass; mappings are plain dicts that nobody mutates (use
``dataclasses.replace`` to derive a changed plan, as the experiments do).

Optional keys stay optional: a key the compiler did not write (``vehicle.home``,
``iterator.seed``, a scenario's rates) is ``None`` here and absent again from
``to_json``, so a plan loads and dumps to the same JSON document.

This module sits at the bottom of the runtime with ``geometry`` and ``errors``;
the compiler imports it, it imports neither the compiler nor the application.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checked_json import (
    Cell,
    LatLon,
    Node,
    cells_json,
    drop_none,
    read_cells,
    read_json_file,
    read_pair,
    read_ring,
    read_strings,
    show,
)
from .errors import InputError
from .geometry import Grid, cells_in_ring
from .plan_enums import (
    About,
    Answer,
    ArrivalKind,
    BindingKind,
    Camera,
    End,
    Ideal,
    Mode,
    RegionKind,
    SensorSource,
    Sorter,
    Words,
    WorkspaceKind,
)
from .plan_settings import Arrival, Done, Home, IteratorSettings, Vehicle

__all__ = ["PLAN_FORMAT", "LOCATION_ID", "DEFAULT_SENSOR_PERIOD", "PlanError", "Plan", "Workspace", "Region",
           "SensorLabels", "Scenario", "SensorSpec", "Action", "Binding", "Home", "Vehicle", "Arrival",
           "IteratorSettings", "Done", "parse", "About", "Answer", "ArrivalKind", "BindingKind", "Camera", "End",
           "Ideal", "Mode", "RegionKind", "SensorSource", "Sorter", "Words", "WorkspaceKind"]

PLAN_FORMAT = "iterplan-plan/1"
LOCATION_ID = "row * cols + col"
#: Seconds between two queries of a current-location sensor at one location, by default.
DEFAULT_SENSOR_PERIOD = 2.0


class PlanError(InputError):
    """A plan or controller file that cannot be run (exit code 2)."""


# ---------------------------------------------------------------- workspace and regions


@dataclass(frozen=True)
class Workspace:
    """The discretised area: a grid, optionally masked by a (lat, lon) ring; ``locations`` counts them."""

    grid: Grid
    locations: int
    ring: tuple[LatLon, ...] | None = None

    @property
    def kind(self) -> WorkspaceKind:
        """grid or polygon."""
        return WorkspaceKind.POLYGON if self.ring else WorkspaceKind.GRID

    def contains_cells(self, rows, cols):
        """Which (row, col) cells are locations of this workspace (the one cells-in-polygon rule)."""
        r, c = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        g = self.grid
        ok = (r >= 0) & (r < g.rows) & (c >= 0) & (c < g.cols)
        if self.ring and ok.any():
            ok[np.flatnonzero(ok)] = cells_in_ring(g, self.ring, r[ok], c[ok])
        return ok

    @classmethod
    def from_json(cls, node: Node) -> Workspace:
        """Read the ``workspace`` object."""
        o = node.obj(("kind", "origin", "cell_size", "rows", "cols", "heading", "locations", "location_id"),
                     ("ring",))
        kind = o.at("kind").enum(WorkspaceKind)
        origin = o.at("origin").obj(("lat", "lon"))
        if o.get("location_id", str) != LOCATION_ID:
            raise o.fail(f"expected '{LOCATION_ID}'", o.path + ("location_id",))
        grid = Grid(origin.get("lat", float), origin.get("lon", float), o.get("cell_size", float),
                    o.get("rows", int), o.get("cols", int), o.get("heading", float))
        if grid.cell_size <= 0 or grid.rows < 1 or grid.cols < 1:
            raise o.fail("expected a positive cell_size and at least one row and one column")
        ring = o.opt("ring", read_ring)
        if (kind is WorkspaceKind.POLYGON) != bool(ring):
            raise o.fail("a polygon workspace has a 'ring', a grid workspace none")
        return cls(grid, o.get("locations", int), ring)

    def to_json(self) -> dict:
        """The ``workspace`` object of plan.json."""
        g = self.grid
        out = {"kind": self.kind.value, "origin": {"lat": g.lat0, "lon": g.lon0}, "cell_size": g.cell_size,
               "rows": g.rows, "cols": g.cols, "heading": g.heading, "locations": self.locations,
               "location_id": LOCATION_ID}
        if self.ring:
            out["ring"] = cells_json(self.ring)
        return out


@dataclass(frozen=True)
class Region:
    """A named cell set, kept as described: ``rows``/``cols`` (rect, inclusive), ``cells``, ``ring``
    (polygon, lat/lon), ``members`` (union of other regions' names) or all; ``count`` its locations."""

    kind: RegionKind
    rows: tuple[int, int] | None = None
    cols: tuple[int, int] | None = None
    cells: tuple[Cell, ...] | None = None
    ring: tuple[LatLon, ...] | None = None
    members: tuple[str, ...] | None = None
    count: int = 0

    _KEYS = {RegionKind.RECT: ("rows", "cols"), RegionKind.CELLS: ("cells",), RegionKind.POLYGON: ("ring",),
             RegionKind.ALL: (), RegionKind.UNION: ("members",)}

    @classmethod
    def of_cells(cls, cells) -> Region:
        """A cells region (a scenario's or an indexed sensor's cells)."""
        cells = tuple((int(r), int(c)) for r, c in cells)
        return cls(RegionKind.CELLS, cells=cells, count=len(set(cells)))

    @classmethod
    def from_json(cls, node: Node) -> Region:
        """Read one region of ``regions``."""
        kind = node.obj(("kind", "count"), ("rows", "cols", "cells", "ring", "members")).at("kind").enum(RegionKind)
        o = node.obj(("kind", "count") + cls._KEYS[kind])
        ints = lambda n: read_pair(n, int)
        return cls(kind, rows=o.opt("rows", ints), cols=o.opt("cols", ints), cells=o.opt("cells", read_cells),
                   ring=o.opt("ring", read_ring), members=o.opt("members", read_strings), count=o.get("count", int))

    def to_json(self) -> dict:
        """The region as plan.json holds it."""
        out: dict = {"kind": self.kind.value, "count": self.count}
        if self.kind is RegionKind.UNION:
            out["members"] = list(self.members)
        elif self.kind is RegionKind.RECT:
            out.update(rows=list(self.rows), cols=list(self.cols))
        elif self.kind is RegionKind.CELLS:
            out["cells"] = cells_json(self.cells)
        elif self.kind is RegionKind.POLYGON:
            out["ring"] = cells_json(self.ring)
        return out


# ---------------------------------------------------------------- sensors, actions, bindings


@dataclass(frozen=True)
class SensorLabels:
    """The labels of one sensor: its query and its two answers."""

    query: str
    yes: str
    no: str

    def of(self, answer: Answer | str) -> str:
        """The label of ``answer`` (query, yes or no)."""
        return getattr(self, Answer(answer).value)

    def to_json(self) -> dict:
        """As plan.json holds it."""
        return {"query": self.query, "yes": self.yes, "no": self.no}


@dataclass(frozen=True)
class Scenario:
    """A simulated sensor's ground truth: candidate ``cells`` or ``region`` (else everywhere),
    and for things that come and go, their rates (per second), initial presence and seed."""

    cells: tuple[Cell, ...] | None = None
    region: str | None = None
    appear_rate: float | None = None
    disappear_rate: float | None = None
    initially_present: bool | None = None
    seed: int | None = None

    @classmethod
    def from_json(cls, node: Node) -> Scenario:
        """Read a sensor's ``scenario``."""
        o = node.obj((), ("cells", "region", "appear_rate", "disappear_rate", "initially_present", "seed"))
        return cls(o.opt("cells", read_cells), o.get("region", str), o.get("appear_rate", float),
                   o.get("disappear_rate", float), o.get("initially_present", bool), o.get("seed", int))

    def to_json(self) -> dict:
        """As plan.json holds it (absent keys stay absent)."""
        return drop_none({"cells": None if self.cells is None else cells_json(self.cells), "region": self.region,
                           "appear_rate": self.appear_rate, "disappear_rate": self.disappear_rate,
                           "initially_present": self.initially_present, "seed": self.seed})


@dataclass(frozen=True)
class SensorSpec:
    """One sensor of the plan: what it asks about, where its answers come from, its labels.

    The source's own key holds its value: ``region`` (a region name),
    ``cells``, ``adjacent_to`` (a current-location sensor's name), ``scenario``
    or ``hook`` (``module:function``). ``period``: seconds between two queries
    at one location (current-location sensors; ``query_period`` has the default).
    """

    about: About
    source: SensorSource
    labels: SensorLabels
    region: str | None = None
    cells: tuple[Cell, ...] | None = None
    adjacent_to: str | None = None
    scenario: Scenario | None = None
    hook: str | None = None
    period: float | None = None

    @property
    def query_period(self) -> float:
        """``period``, or the default of 2 s."""
        return DEFAULT_SENSOR_PERIOD if self.period is None else float(self.period)

    @classmethod
    def from_json(cls, node: Node) -> SensorSpec:
        """Read one sensor of ``sensors``."""
        source = node.obj(("about", "source", "labels"), tuple(SensorSource) + ("period",)) \
            .at("source").enum(SensorSource)
        o = node.obj(("about", "source", "labels", source.value), ("period",))
        labels = o.at("labels").obj(("query", "yes", "no"))
        period = o.get("period", float)
        if period is not None and period <= 0:
            raise o.fail(f"expected a number > 0, got {period!r}", o.path + ("period",))
        return cls(o.at("about").enum(About), source,
                   SensorLabels(labels.get("query", str), labels.get("yes", str), labels.get("no", str)),
                   region=o.get("region", str), cells=o.opt("cells", read_cells), adjacent_to=o.get("adjacent_to", str),
                   scenario=o.opt("scenario", Scenario.from_json), hook=o.get("hook", str), period=period)

    def to_json(self) -> dict:
        """As plan.json holds it."""
        value = {SensorSource.REGION: self.region, SensorSource.ADJACENT_TO: self.adjacent_to,
                 SensorSource.HOOK: self.hook,
                 SensorSource.CELLS: None if self.cells is None else cells_json(self.cells),
                 SensorSource.SCENARIO: None if self.scenario is None else self.scenario.to_json()}[self.source]
        out = {"about": self.about.value, "source": self.source.value, self.source.value: value}
        if self.period is not None:
            out["period"] = self.period
        out["labels"] = self.labels.to_json()
        return out


@dataclass(frozen=True)
class Action:
    """An action of the pattern (a photo): how the camera is driven, and its hook if any."""

    camera: Camera | None = None
    hook: str | None = None

    @classmethod
    def from_json(cls, node: Node) -> Action:
        """Read one action of ``actions``."""
        o = node.obj((), ("camera", "hook"))
        return cls(o.opt("camera", lambda n: n.enum(Camera)), o.get("hook", str))

    def to_json(self) -> dict:
        """As plan.json holds it."""
        return drop_none({"camera": None if self.camera is None else self.camera.value, "hook": self.hook})


@dataclass(frozen=True)
class Binding:
    """What one label does in the hybrid layer.

    ``iterator``: ``op`` (has_next, yes_next, no_next, remove_next, reset) and
    maybe a ``mode``; ``sensor``: the ``sensor`` it asks, ``about`` and which
    ``answer`` the label is; ``action``: the ``action`` with its ``camera`` and
    ``hook``; ``capability``: a vehicle ``op`` (takeoff, takeoff_done, go_next,
    arrived, land, land_done, loiter) and maybe a ``mode``; ``end``: the mission ends.
    """

    kind: BindingKind
    op: str | None = None
    mode: str | None = None
    sensor: str | None = None
    about: About | None = None
    answer: Answer | None = None
    action: str | None = None
    camera: Camera | None = None
    hook: str | None = None

    _REQUIRED = {BindingKind.ITERATOR: ("op",), BindingKind.CAPABILITY: ("op",),
                 BindingKind.SENSOR: ("sensor", "about", "answer"), BindingKind.ACTION: ("action",),
                 BindingKind.END: ()}
    _OPTIONAL = {BindingKind.ITERATOR: ("mode",), BindingKind.CAPABILITY: ("mode",), BindingKind.SENSOR: (),
                 BindingKind.ACTION: ("camera", "hook"), BindingKind.END: ()}

    @classmethod
    def from_json(cls, node: Node) -> Binding:
        """Read one binding of ``labels``."""
        kind = node.obj(("kind",), ("op", "mode", "sensor", "about", "answer", "action", "camera", "hook")) \
            .at("kind").enum(BindingKind)
        o = node.obj(("kind",) + cls._REQUIRED[kind], cls._OPTIONAL[kind])
        return cls(kind, op=o.get("op", str), mode=o.get("mode", str), sensor=o.get("sensor", str),
                   about=o.opt("about", lambda n: n.enum(About)), answer=o.opt("answer", lambda n: n.enum(Answer)),
                   action=o.get("action", str), camera=o.opt("camera", lambda n: n.enum(Camera)),
                   hook=o.get("hook", str))

    def to_json(self) -> dict:
        """As plan.json holds it: kind first, then only the fields this kind has."""
        return drop_none({"kind": self.kind.value, "op": self.op, "mode": self.mode, "sensor": self.sensor,
                           "about": None if self.about is None else self.about.value,
                           "answer": None if self.answer is None else self.answer.value, "action": self.action,
                           "camera": None if self.camera is None else self.camera.value, "hook": self.hook})


# ---------------------------------------------------------------- the plan


_PLAN_KEYS = ("format", "name", "pattern", "description", "spec", "spec_sha256", "controller_composite", "end",
              "labels", "workspace", "regions", "no_fly", "sensors", "actions", "vehicle", "iterator",
              "parameters", "done", "ideal")


@dataclass(frozen=True)
class Plan:
    """``NAME.plan.json``: the contract between the compiler and the runtime (see the module docstring).

    ``parameters`` are the pattern's own (``iterplan patterns NAME``), checked
    by the pattern's schema at compile time; the runtime reads only an ordered
    patrol's ``locations``.
    """

    name: str
    pattern: str
    spec: str
    spec_sha256: str
    end: End
    labels: Mapping[str, Binding]
    workspace: Workspace
    vehicle: Vehicle
    description: str = ""
    controller_composite: str = "C"
    regions: Mapping[str, Region] = field(default_factory=dict)
    no_fly: tuple[str, ...] = ()
    sensors: Mapping[str, SensorSpec] = field(default_factory=dict)
    actions: Mapping[str, Action] = field(default_factory=dict)
    iterator: IteratorSettings = field(default_factory=IteratorSettings)
    parameters: Mapping[str, Any] = field(default_factory=dict)
    done: Done = field(default_factory=Done)
    ideal: Ideal | None = None

    format = PLAN_FORMAT

    @property
    def grid(self) -> Grid:
        """The workspace's grid (for a polygon workspace: the ring's bounding grid)."""
        return self.workspace.grid

    def patrol_cells(self) -> list[Cell]:
        """An ordered patrol's locations, in order (the ``locations`` parameter)."""
        return [(int(r), int(c)) for r, c in self.parameters.get("locations") or ()]

    # ---- reading ---------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read and check a plan file; every problem is a PlanError (exit 2) naming the file and key."""
        doc = read_json_file(path, "plan", PlanError)  # a regular file of bounded size, strict JSON
        return cls.from_json(doc, str(path))

    @classmethod
    def from_json(cls, doc, file: str = "<plan>") -> Plan:
        """Check a plan document (parsed JSON) and build the Plan; errors name ``file`` and the key path."""
        root = Node(file, doc, error=PlanError)
        if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
            got = show(doc.get("format")) if isinstance(doc, dict) else show(doc)
            raise root.fail(f"not an {PLAN_FORMAT} file (format: {got})", ("format",))
        o = root.obj(_PLAN_KEYS)
        ideal = None if o.value["ideal"] is None else o.at("ideal").enum(Ideal)
        plan = cls(
            name=o.get("name", str), pattern=o.get("pattern", str), spec=o.get("spec", str),
            spec_sha256=o.get("spec_sha256", str), end=o.at("end").enum(End),
            labels={k: Binding.from_json(n) for k, n in o.at("labels").entries()},
            workspace=Workspace.from_json(o.at("workspace")), vehicle=Vehicle.from_json(o.at("vehicle")),
            description=o.get("description", str), controller_composite=o.get("controller_composite", str),
            regions={k: Region.from_json(n) for k, n in o.at("regions").entries()},
            no_fly=read_strings(o.at("no_fly")),
            sensors={k: SensorSpec.from_json(n) for k, n in o.at("sensors").entries()},
            actions={k: Action.from_json(n) for k, n in o.at("actions").entries()},
            iterator=IteratorSettings.from_json(o.at("iterator")),
            parameters=dict(o.get("parameters", dict)), done=Done.from_json(o.at("done")), ideal=ideal)
        plan.check_references(file)
        return plan

    def check_references(self, file: str = "<plan>") -> None:
        """Every name the plan uses is defined: no_fly and union regions, sensors' regions and feeders,
        bindings' sensors."""
        at = Node(file, None, error=PlanError)
        for i, name in enumerate(self.no_fly):
            if name not in self.regions:
                raise at.fail(f"unknown region '{name}'", ("no_fly", i))
        for rname, region in self.regions.items():
            for i, m in enumerate(region.members or ()):
                if m not in self.regions or m == rname:
                    raise at.fail(f"unknown region '{m}'", ("regions", rname, "members", i))
        for sname, s in self.sensors.items():
            wanted = s.region or (s.scenario.region if s.scenario else None)
            if wanted is not None and wanted not in self.regions:
                key = "region" if s.region else "scenario.region"
                raise at.fail(f"unknown region '{wanted}'", ("sensors", sname, *key.split(".")))
            if s.adjacent_to is not None and s.adjacent_to not in self.sensors:
                raise at.fail(f"unknown sensor '{s.adjacent_to}'", ("sensors", sname, "adjacent_to"))
        for label, b in self.labels.items():
            if b.sensor is not None and b.sensor not in self.sensors:
                raise at.fail(f"unknown sensor '{b.sensor}'", ("labels", label, "sensor"))
        for sname, s in self.sensors.items():
            for answer in Answer:  # each of the sensor's labels is bound to it, as that answer
                label = s.labels.of(answer)
                b = self.labels.get(label)
                if b is None or b.kind is not BindingKind.SENSOR or b.sensor != sname or b.answer != answer:
                    raise at.fail(f"label '{label}' (the {answer.value} of sensor '{sname}') is not bound to "
                                  f"that sensor in labels", ("sensors", sname, "labels", answer.value))

    # ---- writing ---------------------------------------------------------------

    def to_json(self) -> dict:
        """The plan document, key for key as the compiler writes it."""
        return {
            "format": PLAN_FORMAT, "name": self.name, "pattern": self.pattern, "description": self.description,
            "spec": self.spec, "spec_sha256": self.spec_sha256, "controller_composite": self.controller_composite,
            "end": self.end.value,
            "labels": {k: b.to_json() for k, b in self.labels.items()},
            "workspace": self.workspace.to_json(),
            "regions": {k: r.to_json() for k, r in self.regions.items()},
            "no_fly": list(self.no_fly),
            "sensors": {k: s.to_json() for k, s in self.sensors.items()},
            "actions": {k: a.to_json() for k, a in self.actions.items()},
            "vehicle": self.vehicle.to_json(),
            "iterator": self.iterator.to_json(),
            "parameters": dict(self.parameters),
            "done": self.done.to_json(),
            "ideal": None if self.ideal is None else self.ideal.value,
        }

    def dumps(self) -> str:
        """The text of ``NAME.plan.json``."""
        return json.dumps(self.to_json(), indent=1, sort_keys=False) + "\n"

    def dump(self, path: str | Path) -> Path:
        """Write ``NAME.plan.json`` at ``path``; return the path."""
        from .atomic import write_text_atomic

        return write_text_atomic(Path(path), self.dumps())


def parse(cls, value, file: str = "<plan>", path: str = ""):
    """Read one part of a plan (a ``Binding``, a ``Region``, ...) from JSON data, checked as
    ``Plan.load`` checks it; errors name ``file`` and ``path`` (a dotted key path)."""
    return cls.from_json(Node(file, value, tuple(path.split(".")) if path else (), PlanError))
