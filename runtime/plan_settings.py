"""The plan contract's settings: the vehicle (with its home), the iterator (sorter, arrival, words)
and when a simulation is done, as ``runtime.plan`` reads and writes them (it re-exports every class).

They sit apart from the workspace, regions, sensors and bindings because nothing here refers to a
region or a label: each class reads its own JSON node and checks it, and ``Plan.load`` puts them in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .checked_json import Cell, Node, cells_json, drop_none, read_cells
from .plan_enums import ArrivalKind, Mode, Sorter, Words

__all__ = ["Home", "Vehicle", "Arrival", "IteratorSettings", "Done"]


# ---------------------------------------------------------------- vehicle and iterator


@dataclass(frozen=True)
class Home:
    """Where the UAV starts: lat/lon degrees and, maybe, its heading (a bearing in degrees)."""

    lat: float
    lon: float
    heading: float | None = None

    @classmethod
    def from_json(cls, node: Node) -> Home:
        """Read ``vehicle.home``."""
        o = node.obj(("lat", "lon"), ("heading",))
        return cls(o.get("lat", float), o.get("lon", float), o.get("heading", float))

    def to_json(self) -> dict:
        """As plan.json holds it."""
        return drop_none({"lat": self.lat, "lon": self.lon, "heading": self.heading})


@dataclass(frozen=True)
class Vehicle:
    """The UAV: cruise ``speed`` (m/s), ``min_turn_radius`` (m), ``altitude`` (m above home),
    take-off and landing modes, ``acceptance_radius`` (m) and ``home``."""

    speed: float
    min_turn_radius: float
    altitude: float
    takeoff: Mode = Mode.AUTOMATIC
    landing: Mode = Mode.AUTOMATIC
    acceptance_radius: float = 0.0
    home: Home | None = None

    @classmethod
    def from_json(cls, node: Node) -> Vehicle:
        """Read ``vehicle``."""
        o = node.obj(("speed", "min_turn_radius", "altitude", "takeoff", "landing", "acceptance_radius"),
                     ("home",))
        for key in ("speed", "min_turn_radius", "altitude", "acceptance_radius"):
            if o.get(key, float) <= 0:
                raise o.fail(f"expected a number > 0, got {o.value[key]!r}", o.path + (key,))
        return cls(o.get("speed", float), o.get("min_turn_radius", float), o.get("altitude", float),
                   o.at("takeoff").enum(Mode), o.at("landing").enum(Mode), o.get("acceptance_radius", float),
                   o.opt("home", Home.from_json))

    def to_json(self) -> dict:
        """As plan.json holds it."""
        out = {"speed": self.speed, "min_turn_radius": self.min_turn_radius, "altitude": self.altitude,
               "takeoff": self.takeoff.value, "landing": self.landing.value,
               "acceptance_radius": self.acceptance_radius}
        if self.home is not None:
            out["home"] = self.home.to_json()
        return out


@dataclass(frozen=True)
class Arrival:
    """How the UAV arrives at a location: free, along the rows or columns (either way), or at a heading."""

    kind: ArrivalKind = ArrivalKind.FREE
    heading: float | None = None  # bearing, degrees (kind heading only)

    @classmethod
    def from_json(cls, node: Node) -> Arrival:
        """Read ``iterator.arrival``: "free", "rows", "cols" or {"heading": deg}."""
        if isinstance(node.value, dict):
            return cls(ArrivalKind.HEADING, node.obj(("heading",)).get("heading", float))
        kind = node.enum(ArrivalKind)
        if kind is ArrivalKind.HEADING:
            raise node.fail("expected free, rows, cols or {heading: deg}, got 'heading'")
        return cls(kind)

    def to_json(self):
        """As plan.json holds it."""
        return {"heading": self.heading} if self.kind is ArrivalKind.HEADING else self.kind.value


@dataclass(frozen=True)
class IteratorSettings:
    """The iterator's ``sorter`` (with its ``seed`` or ``order``), the ``arrival`` and the path ``words``."""

    sorter: Sorter = Sorter.DISTANCE
    arrival: Arrival = field(default_factory=Arrival)
    words: Words = Words.CSC
    seed: int | None = None
    order: tuple[Cell, ...] | None = None

    @classmethod
    def from_json(cls, node: Node) -> IteratorSettings:
        """Read ``iterator``."""
        o = node.obj(("sorter", "arrival", "words"), ("seed", "order"))
        return cls(o.at("sorter").enum(Sorter), Arrival.from_json(o.at("arrival")), o.at("words").enum(Words),
                   o.get("seed", int), o.opt("order", read_cells))

    def to_json(self) -> dict:
        """As plan.json holds it."""
        out = {"sorter": self.sorter.value, "arrival": self.arrival.to_json(), "words": self.words.value}
        if self.seed is not None:
            out["seed"] = self.seed
        if self.order is not None:
            out["order"] = cells_json(self.order)
        return out


@dataclass(frozen=True)
class Done:
    """When ``iterplan sim --until done`` stops: the ``count``-th occurrence of ``label``."""

    label: str = "end_mission"
    count: int = 1
    doc: str = ""

    @classmethod
    def from_json(cls, node: Node) -> Done:
        """Read ``done``."""
        o = node.obj(("label", "count", "doc"))
        return cls(o.get("label", str), o.get("count", int), o.get("doc", str))

    def to_json(self) -> dict:
        """As plan.json holds it."""
        return {"label": self.label, "count": self.count, "doc": self.doc}
