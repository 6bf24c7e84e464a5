"""The hybrid control layer (paper section IV, Fig. 1): what each plan label does.

The interpreter hands every controllable label to this layer; the layer calls
the iterator, the sorter, the sensors, the motion planner or the vehicle, and
queues the uncontrollable answers (``yes_next``, ``no_next_in_p``, ``yes_fire``,
...). Vehicle events (``airborne``, ``arrived``, ``landed``) come from the vehicle
when they happen. Which label means what comes from the plan's label binding,
so the layer knows no pattern.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, MissionError
from .iterator import Iterator
from .motion import DEFAULT_HEADING_TOLERANCE, arrival_headings, plan_path
from .plan import About, Binding, BindingKind, IteratorSettings, Plan, Sorter, Words
from .records import Records, arrival_records, photo_records
from .sensors import build_sensors
from .sorters import make_sorter
from .vehicle import Pose, wrap_pi
from .workspace import Locations, home_pose


class LayerError(MissionError):
    """The hybrid layer cannot carry out a label (a bad binding, a refused target): the mission stops."""


@dataclass
class LayerStats:
    """What the summary reports about the runtime's own work."""

    go_next: int = 0
    sorts: int = 0
    longest_sort: float = 0.0
    sort_seconds: float = 0.0
    # one record a visit: columns, not a dict each (runtime.records; they read like lists of dicts)
    photos: Records = field(default_factory=photo_records)
    arrivals: Records = field(default_factory=arrival_records)
    skipped: int = 0
    skip_runs: int = 0


class HybridLayer:
    """Iterator, sorter, sensors, motion planner and actuators behind the plan's labels."""

    def __init__(self, plan: Plan, vehicle, *, seed: int | None = None, locations: Locations | None = None,
                 geofence=None, on_photo=None):
        self.plan = plan
        self.vehicle = vehicle
        self.labels = plan.labels
        self.locations = locations or Locations.from_plan(plan)
        self.sensors = build_sensors(plan, self.locations, seed=seed)
        self.geofence = geofence
        self.on_photo = on_photo
        v = plan.vehicle
        self.rho = float(v.min_turn_radius)
        self.acceptance = float(v.acceptance_radius)
        it = plan.iterator
        self.words = it.words.value
        self.arrival = arrival_headings(it.arrival.to_json(), self.locations.grid.heading)
        self.sorter = self._make_sorter(it, seed)
        self._path = None        # the last go_next path
        self._departure = None   # that path, once arrived: the next one starts on it (_start_pose)
        self.iterator = Iterator(self.locations.n, self.sorter, self._pose_tuple(), lazy=True)
        self.events: deque[str] = deque()
        self.stats = LayerStats()
        self.target: int | None = None   # location the UAV was sent to (the iterator's next)
        self.done = False
        self.home = home_pose(plan)
        self.takeoff_time: float | None = None
        self._cells, self._cols = self.locations.cell, self.locations.grid.cols
        self._last_sense: dict[str, tuple[int, float]] = {}
        self._circling: int | None = None  # the location circled during a stay, if any
        self.planner = avoiding_planner(self.locations, self.rho, self.words, self.home, v, vehicle)
        self.unreachable: list[list[int]] = []   # [row, col] of locations skipped as unreachable
        self.detours_flown = 0        # go_next paths that went round a no-fly region
        self._costs_pose, self._costs = None, {}   # flown lengths from the sort's pose, by location
        self.on_note = None           # called with the fields of a log note (the mission sets it)
        if self.planner is not None and hasattr(vehicle, "avoid"):
            vehicle.avoid = self.planner  # its own re-plans go round the regions too

    # ---- construction ------------------------------------------------------

    def _make_sorter(self, it: IteratorSettings, seed: int | None):
        name = it.sorter
        loc = self.locations
        if name is Sorter.DISTANCE:
            heading, both_ways = self.arrival, False
            if isinstance(heading, tuple):  # a grid axis: either way along it
                heading, both_ways = heading[0], True
            return make_sorter("distance", x=loc.x, y=loc.y, rho=self.rho, arrival_heading=heading,
                               bidirectional=both_ways, words="all" if it.words is Words.DUBINS else "csc")
        if name is Sorter.EUCLIDEAN:
            return make_sorter("euclidean", x=loc.x, y=loc.y)
        if name is Sorter.RANDOM:
            return make_sorter("random", seed=(0 if it.seed is None else it.seed) if seed is None else seed)
        if name is Sorter.GIVEN:
            order = np.asarray([loc.index_of_cell(r, c) for r, c in it.order or ()], dtype=np.int64)
            return make_sorter("given", order=order, n_locations=loc.n)
        if name is Sorter.LAST:
            yes = np.zeros(loc.n, dtype=bool)
            for s in self.sensors.values():
                if s.about == "next" and getattr(s, "static", True) and getattr(s, "mask", None) is not None:
                    yes |= s.mask
            # Within each group by id: the paper's deliberately inefficient order.
            return make_sorter("last", yes_mask=yes)
        raise LayerError(f"unknown sorter '{name}'")

    def _pose_tuple(self):
        p = self._start_pose()
        return (p.x, p.y, p.heading)

    def _start_pose(self, target=None) -> Pose:
        """The pose the next path starts from and the iterator sorts from.

        Just after an arrival: the pose on the path just flown (its extension past the location
        included) nearest the UAV, while the UAV is within the acceptance radius of that path and on
        about its heading; else where the UAV is. The measured pose at an arrival is a few metres
        aside and a few degrees off the path, differently on every aircraft flying the same plan
        (SITL, the built-in simulator): on a grid whose rows are 2 rho apart a turn-back to the next
        row is a half circle from the path, but from 4 m inside it there is none and the shortest
        path is a 400 m loop (the sorter, which ranked from the path's end pose, did not
        count that). Taken on the planned path, only the progress along it comes from the aircraft.
        A path back to the location reached starts where the UAV is.
        """
        p = self.vehicle.pose()
        path = self._departure
        if path is None:
            return p
        end = path.end_pose
        if target is not None and math.hypot(target[0] - end.x, target[1] - end.y) < 1e-6:
            return p
        on, off = path.nearest_pose(p.x, p.y, back=self.acceptance + self.rho, ahead=3.0 * self.rho)
        if off <= self.acceptance and abs(wrap_pi(p.heading - on.heading)) <= DEFAULT_HEADING_TOLERANCE:
            return on
        self._departure = None   # the UAV has left the path (a stay, a detour): from where it is
        return p

    # ---- the labels ----------------------------------------------------------

    def execute(self, label: str) -> None:
        """Carry out controllable ``label``; its answers, if any, are queued in ``events``."""
        b = self.labels.get(label)
        if b is None:
            raise LayerError(f"label '{label}' has no binding in the plan")
        kind = b.kind
        if kind is BindingKind.ITERATOR:
            self._iterator(b.op, label)
        elif kind is BindingKind.SENSOR:
            self._sense(b)
        elif kind is BindingKind.ACTION:
            self._act(label, b)
        elif kind is BindingKind.CAPABILITY:
            self._capability(b.op)
        elif kind is BindingKind.END:
            self.done = True
        else:
            raise LayerError(f"label '{label}': unknown binding kind '{kind}'")

    def _iterator(self, op: str, label: str) -> None:
        it = self.iterator
        if op == "has_next":
            if self.planner is not None:
                self._drop_unreachable()
            self.events.append("yes_next" if it.has_next() else "no_next")
        elif op == "remove_next":
            it.remove_next()
        elif op == "reset":
            it.reset(self._pose_tuple())
        else:
            raise LayerError(f"unknown iterator operation '{op}'")

    def _sense(self, b: Binding) -> None:
        sensor = self.sensors[b.sensor]
        if b.about is About.NEXT:
            where = self.iterator.next
        else:
            where = self.target
        if where is None:
            raise LayerError(f"sensor '{b.sensor}' asked with no location")
        if b.about is About.CURRENT:
            self._pace(b.sensor, where)
        yes = bool(sensor.answer(where, self.vehicle.now()))
        self.events.append(self._answer_label(b.sensor, "yes" if yes else "no"))

    def _pace(self, name: str, where: int) -> None:
        # Asking again at the same location (Find Nemo's "stay until it is gone"):
        # circle the location and let the sensor's period pass, as a real
        # camera-based sensor would, instead of asking a thousand times a second.
        last = self._last_sense.get(name)
        if last is not None and last[0] == where:
            if last[0] != self._circling:
                self.vehicle.circle((float(self.locations.x[where]), float(self.locations.y[where])))
                self._circling = where
                self._departure = None   # staying: the next path starts wherever the circling leaves the UAV
            period = self.plan.sensors[name].query_period
            self.vehicle.wait(max(0.0, period - (self.vehicle.now() - last[1])))
        self._last_sense[name] = (where, self.vehicle.now())

    def _answer_label(self, sensor: str, answer: str) -> str:
        return self.plan.sensors[sensor].labels.of(answer)

    def _act(self, label: str, b: Binding) -> None:
        self.vehicle.photo()
        p = self.vehicle.pose()
        lat, lon = self.locations.latlon(p.x, p.y)
        where = self.target
        row, col = self._row_col(where)
        record = {"t": self.vehicle.now(), "action": label, "index": where, "row": row, "col": col,
                  "lat": lat, "lon": lon, "x": p.x, "y": p.y, "heading": p.heading}
        self.stats.photos.append(record)
        if self.on_photo:
            self.on_photo(record)

    def _capability(self, op: str) -> None:
        v = self.vehicle
        if op != "go_next":
            self._departure = None
        if op == "takeoff":
            v.takeoff()
        elif op == "go_next":
            self._go_next()
        elif op == "land":
            self._land()
        elif op == "loiter":
            v.loiter()
        else:
            raise LayerError(f"unknown capability '{op}'")

    def _go_next(self) -> None:
        target = self.iterator.next
        if target is None:
            raise LayerError("go_next with no next location")
        xy = (float(self.locations.x[target]), float(self.locations.y[target]))
        if self.geofence is not None and not self.geofence.contains_xy(*xy):
            raise LayerError(f"refusing go_next: location {self.locations.row_col(target)} is outside the geofence")
        start, here = self._start_pose(xy), self.vehicle.pose()
        path = self._plan(start, xy, self.arrival)
        if path is None and start is not here:   # the planner's margins refuse the pose on the path
            path = self._plan(here, xy, self.arrival)
        if path is None:
            raise LayerError(f"no path round the no-fly regions reaches location {self.locations.row_col(target)}")
        self.target = target
        # Leaving: the stay (circling, the sensors' pacing) is over; a later stay anywhere, the
        # same location included, starts afresh.
        self._circling = None
        self._last_sense.clear()
        self.stats.go_next += 1
        self.vehicle.go(path, xy, self.acceptance)
        self._path, self._departure = path, None
        # Sort while the UAV flies, on the pose it will have on arrival (paper IV).
        t0 = time.perf_counter()
        end = path.end_pose
        self.iterator.resort((end.x, end.y, end.heading))
        dt = time.perf_counter() - t0
        self.stats.sorts += 1
        self.stats.sort_seconds += dt
        self.stats.longest_sort = max(self.stats.longest_sort, dt)

    def _plan(self, pose, xy, arrival):
        """The motion planner's path (round the no-fly regions when there are some), or None."""
        if self.planner is None:
            return plan_path(pose, xy, self.rho, arrival, words=self.words)
        # from where the UAV is: when no path starts there, one from a hold circle (plan_from_here)
        path = self.planner.plan_from_here(pose, xy, arrival)
        self.detours_flown += int(self.planner.last_detour)
        return path

    def _drop_unreachable(self) -> None:
        """Make next the location the flown path reaches first, skipping (removing, reporting) those
        no path round the no-fly regions reaches.

        With the distance sorter, the upcoming locations are searched best-first by the length of
        the path the planner flies (``Iterator.best_first``, bounded below by the sorter's Dubins
        length, which it equals where the way is clear); with the other sorters the order stays and
        only unreachable locations are skipped. Only locations a static next-location sensor would
        send the UAV to are planned for: the others are never flown to.
        """
        it = self.iterator
        masks = list(self.next_sensor_masks().values())
        flown = lambda i: not masks or any(m[i] for m in masks)
        pose = it.pose if it.pose is not None else self._pose_tuple()

        if self._costs_pose != pose:  # flown lengths hold for one pose: the sort's
            self._costs_pose, self._costs = pose, {}
        costs = self._costs

        def cost(i: int) -> float:
            if not flown(i):
                return bound(i)
            if i not in costs:
                path = self.planner.plan(pose, (float(self.locations.x[i]), float(self.locations.y[i])),
                                         self.arrival)
                costs[i] = math.inf if path is None else path.length
            return costs[i]

        def bound(i: int) -> float:
            return float(self.sorter.lengths(np.array([i]), pose)[0])

        if self.plan.iterator.sorter is Sorter.DISTANCE:
            for i in it.best_first(cost, bound):
                self._report_unreachable(i)
            return
        while it.next is not None and flown(it.next) and math.isinf(cost(it.next)):
            self._report_unreachable(it.next)
            it.remove_next()

    def _report_unreachable(self, i: int) -> None:
        row, col = self.locations.row_col(i)
        self.unreachable.append([row, col])
        if self.on_note is not None:
            self.on_note(unreachable_location=[row, col], reason="no path round the no-fly regions "
                         "reaches it (with the arrival heading, leaving room to turn): skipped, never flown")

    def _land(self) -> None:
        """Return and land; with no-fly regions, home along a path round them."""
        if self.planner is None:
            self.vehicle.land()
            return
        end = self.vehicle.return_point() if hasattr(self.vehicle, "return_point") else self.home[:2]
        approach = [end, *self.vehicle.landing_points()] if hasattr(self.vehicle, "landing_points") else [end]
        if not self.planner.nofly.clear(approach):
            raise LayerError("the landing approach crosses a no-fly region: expected another home heading")
        path = self.planner.plan_from_here(self.vehicle.pose(), end, None)
        if path is None:
            raise LayerError("no path round the no-fly regions leads home")
        self.detours_flown += int(self.planner.last_detour)
        self.vehicle.land(path)

    def record_event(self, label: str) -> None:
        """Note the vehicle events the summary needs."""
        b = self.labels.get(label)
        op = b.op if b is not None else None
        if op == "takeoff_done":
            self.takeoff_time = self.vehicle.now()
        elif op == "arrived":
            self._departure = self._path
            self.record_arrival()

    def regions_mask(self, name: str) -> np.ndarray:
        """Mask of a named region of the plan (for the track picture)."""
        return self.locations.region_mask(self.plan.regions[name], self.plan.regions)

    def record_arrival(self) -> None:
        """Note where and when the UAV arrived (for the track and summary)."""
        p = self.vehicle.pose()
        lat, lon = self.locations.latlon(p.x, p.y)
        row, col = self._row_col(self.target)
        self.stats.arrivals.append({"t": self.vehicle.now(), "index": self.target, "row": row, "col": col,
                                    "lat": lat, "lon": lon})

    # ---- skipping ------------------------------------------------------------

    def next_sensor_masks(self) -> dict[str, np.ndarray]:
        """Boolean masks of every next-location sensor, by sensor name (for skipping)."""
        return {name: s.mask for name, s in self.sensors.items()
                if s.about == "next" and getattr(s, "mask", None) is not None}

    def skip(self, mask: np.ndarray) -> tuple[int, int, int]:
        """Remove the run of upcoming locations in ``mask`` (Iterator.skip_run)."""
        count, first, last = self.iterator.skip_run(mask)
        self.stats.skipped += count
        self.stats.skip_runs += 1 if count else 0
        return count, first, last

    def _row_col(self, index: int | None) -> tuple[int | None, int | None]:
        # Locations.row_col in plain integers: it runs for every photo and arrival
        return divmod(int(self._cells[index]), self._cols) if index is not None else (None, None)

    def location_info(self, index: int | None) -> dict | None:
        """Index, row and column of a location, for the log (its lat/lon is in the pose)."""
        if index is None or index < 0:
            return None
        # This runs for every logged event: plain integer arithmetic, no numpy call.
        r, c = divmod(int(self._cells[index]), self._cols)
        return {"index": int(index), "row": r, "col": c}


def avoiding_planner(locations: Locations, rho: float, words: str, home, vehicle_spec, vehicle=None):
    """The planner round the plan's no-fly regions (None without any); a take-off or a landing
    circle that would cross one is bad input (exit 2), found before anything flies.

    A vehicle that says how far off a path it may fly (``tracking_error``, metres) gets that
    clearance when it is larger than the plan's (``runtime.nofly.clearance_for``): the locations
    it then cannot reach are skipped and reported as they come."""
    nofly = getattr(locations, "nofly", None)
    if nofly is None or nofly.empty:
        return None
    from .avoid import AvoidingPlanner  # shapely only for plans with no-fly regions
    from .nofly import NoFlyMap, disc_clear, segment_clear

    error = getattr(vehicle, "tracking_error", None)
    if error is not None and float(error) > nofly.clearance:
        nofly = NoFlyMap([nofly.area], rho, float(error), nofly.names)

    x, y, heading = home
    climb = float(vehicle_spec.altitude) / 5.0 * float(vehicle_spec.speed) + 2.0 * rho
    if not segment_clear(nofly, x, y, heading, climb):
        raise InputError(f"the take-off from home along its heading ({climb:.0f} m of climb-out) crosses a "
                         f"no-fly region ({', '.join(nofly.names)}): expected another home heading")
    if not disc_clear(nofly, x, y, 1.5 * rho + nofly.clearance):
        raise InputError(f"the landing circle over home ({1.5 * rho:.0f} m radius) crosses a no-fly region "
                         f"({', '.join(nofly.names)}): expected home farther from it")
    return AvoidingPlanner(nofly, rho, words)


def heading_bearing(heading: float) -> float:
    """ENU heading (rad, CCW from east) to a compass bearing in degrees."""
    return (90.0 - math.degrees(heading)) % 360.0
