"""Sensors: what answers the plan's ``is_next_*`` and current-location queries.

Two kinds (paper III-B2): a *next-location* sensor answers about the iterator's
next location (``is_next_in_p`` -> ``yes_next_in_p``/``no_next_in_p``), a
*current-location* sensor about where the UAV is (``fire`` -> ``yes_fire``/
``no_fire``). Every sensor has ``name``, ``about`` ("next"/"current") and
``answer(index, t=0.0) -> bool``; static ones also expose ``mask`` (bool per
location) so the runtime can skip runs of locations at once. ``mask`` is None
for sensors with no static answer.

Sources (``SensorSpec.source`` of the plan's sensors): ``region`` and ``cells``
(static), ``adjacent_to`` (search and map's shared ``TargetMap``), ``scenario``
(simulated ground truth, possibly coming and going) and ``hook`` (a real sensor,
``module:function``). Memory: one bool per location per mask, nothing per
location otherwise.
"""

from __future__ import annotations

import bisect
import importlib
import math
import zlib

import numpy as np

from runtime.errors import InputError
from runtime.plan import About, Plan, Region, Scenario, SensorSource
from runtime.workspace import Locations


class SensorError(InputError):
    """A sensor cannot be built or cannot answer (a hook that fails to import or raises): exit code 2."""


class Sensor:
    """Base of all sensors: ``answer`` reports every yes to the subscribed target maps."""

    mask: np.ndarray | None = None

    def __init__(self, name: str = "", about: str = "next"):
        self.name = name
        self.about = about
        self.labels = None  # the plan's SensorLabels, once built from a plan
        self._maps: list[TargetMap] = []

    def subscribe(self, target_map: TargetMap) -> None:
        """Add every location this sensor says yes at to ``target_map``."""
        if target_map not in self._maps:
            self._maps.append(target_map)

    def answer(self, index: int, t: float = 0.0) -> bool:
        """The sensor's answer at location ``index`` and time ``t`` (seconds)."""
        yes = self._answer(int(index), float(t))
        if yes:
            for m in self._maps:
                m.add(index)
        return yes

    def _answer(self, index: int, t: float) -> bool:
        raise NotImplementedError


# ---------------------------------------------------------------- static sensors


class RegionSensor(Sensor):
    """Static sensor: yes exactly on a bool mask over location indices."""

    def __init__(self, mask: np.ndarray, name: str = "", about: str = "next"):
        super().__init__(name, about)
        self.mask = np.asarray(mask, dtype=bool)

    def _answer(self, index: int, t: float) -> bool:
        return bool(self.mask[index])


class TargetMap:
    """Search and map's shared structure: where the target was seen from, and what is next to it.

    ``seen``: locations added; ``adjacent``: locations in the 8-neighbourhood
    (self included) of any seen location. Both are bool masks updated in place
    in O(1) per ``add``; ``version`` counts the changes so that a cache of
    ``adjacent`` knows when it is stale.
    """

    def __init__(self, locations: Locations):
        self.locations = locations
        self.seen = np.zeros(locations.n, dtype=bool)
        self.adjacent = np.zeros(locations.n, dtype=bool)
        self.n_seen = 0
        self.n_adjacent = 0
        self.version = 0

    def add(self, index: int) -> None:
        """Record that the target was seen from location ``index``."""
        index = int(index)
        if self.seen[index]:
            return
        self.seen[index] = True
        self.n_seen += 1
        for i in self.locations.neighbour_indices(index):
            if not self.adjacent[i]:
                self.adjacent[i] = True
                self.n_adjacent += 1
        self.version += 1


class AdjacencySensor(Sensor):
    """Next-location sensor: yes iff the location is adjacent to one the target was seen from.

    ``mask`` is the target map's ``adjacent`` array itself (it grows as the
    target is seen, so read it when needed rather than copying it).
    """

    def __init__(self, target_map: TargetMap, name: str = "", about: str = "next"):
        super().__init__(name, about)
        self.target_map = target_map

    @property
    def mask(self) -> np.ndarray:
        return self.target_map.adjacent

    def _answer(self, index: int, t: float) -> bool:
        return bool(self.target_map.adjacent[index])


# ---------------------------------------------------------------- scenarios
#
# A dynamic scenario cell is a two-state continuous-time Markov chain (absent ->
# present at rate a, present -> absent at rate d). By uniformisation with rate
# L = a + d the chain is: a Poisson process of rate L, and at each of its events
# the state is redrawn, present with probability a / L, *whatever it was*
# (the uniformised transition matrix has two equal rows). So the state at t is
# the draw of the last event at or before t, or the initial state if none.
#
# The Poisson process is cut into buckets of length 1/L (one event per bucket
# on average); bucket b of cell c is generated from a counter-based hash of
# (seed, stream, c, b): its event count (Poisson(1), by inverse CDF) and, per
# event j, a position and a draw. Finding the last event before t looks back
# 1.6 buckets on average. No state is kept, so an answer depends only on
# (seed, cell, t), never on which queries came before (the tests evaluate the
# same chain vectorised over every cell, with the same arithmetic).

_M64 = (1 << 64) - 1
_GOLD = 0x9E3779B97F4A7C15
_C1, _C2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
_U53 = 2.0 ** -53
# Poisson(1) CDF: P(K <= k); K = number of entries <= u (capped at its length).
_POISSON_CDF = [sum(math.exp(-1.0) / math.factorial(i) for i in range(k + 1)) for k in range(24)]


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * _C1) & _M64
    z = ((z ^ (z >> 27)) * _C2) & _M64
    return z ^ (z >> 31)


def _cell_key(base: int, cell: int, bucket: int) -> int:
    return _mix((_mix((base + cell * _GOLD) & _M64) + bucket * _GOLD) & _M64)


def _uniform(key: int, slot: int) -> float:
    return (_mix((key + slot * _GOLD) & _M64) >> 11) * _U53




class ScenarioSensor(Sensor):
    """Simulated current-location sensor: where the sensed thing (fire, Nemo, a target) is.

    ``candidates``: bool mask of the locations where it can be. With both
    rates zero it is static: present at the candidates iff
    ``initially_present``. Otherwise each candidate cell is an independent
    two-state Markov chain in continuous time, starting (t <= 0) present iff
    ``initially_present``; ``seed`` and ``stream`` select the realisation.
    """

    def __init__(self, locations: Locations, candidates: np.ndarray, *, appear_rate: float = 0.0,
                 disappear_rate: float = 0.0, initially_present: bool = True, seed: int = 0,
                 stream: int = 0, name: str = "", about: str = "current"):
        super().__init__(name, about)
        self.locations = locations
        self.candidates = np.asarray(candidates, dtype=bool)
        self.appear_rate = float(appear_rate or 0.0)
        self.disappear_rate = float(disappear_rate or 0.0)
        self.initially_present = bool(initially_present)
        self.seed = int(seed)
        self.rate = self.appear_rate + self.disappear_rate
        self.dynamic = self.rate > 0
        # The probability that a redraw comes out present; bucket length 1/L.
        self._p_present = self.appear_rate / self.rate if self.dynamic else 0.0
        self._bucket = 1.0 / self.rate if self.dynamic else math.inf
        self._base = _mix((_mix(self.seed & _M64) ^ _mix((int(stream) + _GOLD) & _M64)) & _M64)
        # Static presence is a mask the runtime may read like a region sensor's.
        self.mask = None if self.dynamic else (self.candidates if self.initially_present
                                               else np.zeros(locations.n, dtype=bool))

    @classmethod
    def from_scenario(cls, scenario: Scenario, locations: Locations, *, seed: int | None = None,
                      name: str = "", about: str = "current", candidates: np.ndarray | None = None) -> ScenarioSensor:
        """Build from a plan's ``Scenario`` (``cells`` | ``region``, rates, seed).

        Without ``cells`` or ``region`` every location is a candidate
        (``candidates``, if given, is the mask already computed). ``seed``
        overrides the scenario's own; the sensor name picks an independent
        stream, so two scenarios with the same seed are not correlated.
        """
        if candidates is None:
            candidates = _candidates(scenario, locations)
        return cls(locations, candidates,
                   appear_rate=scenario.appear_rate or 0.0,
                   disappear_rate=scenario.disappear_rate or 0.0,
                   initially_present=True if scenario.initially_present is None else scenario.initially_present,
                   seed=(0 if scenario.seed is None else scenario.seed) if seed is None else seed,
                   stream=zlib.crc32(name.encode("utf-8")), name=name, about=about)

    def _answer(self, index: int, t: float) -> bool:
        if not self.candidates[index]:
            return False
        if not self.dynamic:
            return self.initially_present
        return self._state(int(self.locations.cell[index]), t)

    def _state(self, cell: int, t: float) -> bool:
        if t < 0:
            return self.initially_present
        B = self._bucket
        b = math.floor(t / B)
        limit = t
        while b >= 0:
            key = _cell_key(self._base, cell, b)
            k = bisect.bisect_right(_POISSON_CDF, _uniform(key, 0))
            best, draw = -1.0, 0.0
            for j in range(1, k + 1):
                s = (b + _uniform(key, 2 * j - 1)) * B
                if s <= limit and s > best:
                    best, draw = s, _uniform(key, 2 * j)
            if best >= 0:
                return draw < self._p_present
            b -= 1
            limit = math.inf  # earlier buckets lie wholly before t
        return self.initially_present


def _candidates(scenario: Scenario, locations: Locations) -> np.ndarray:
    """Where a scenario's thing can be: its cells, else its region, else everywhere."""
    if scenario.cells is not None:
        return locations.region_mask(Region.of_cells(scenario.cells))
    if scenario.region is not None:
        return locations.region_mask(scenario.region)
    return np.ones(locations.n, dtype=bool)


# ---------------------------------------------------------------- hooks


class HookSensor(Sensor):
    """A real sensor: ``module:function`` called as ``function(location) -> bool``.

    ``location`` is a dict with index, row, col, lat, lon, x, y and t. Import
    happens at construction so that a wrong name fails before take-off.
    """

    def __init__(self, hook: str, locations: Locations | None = None, name: str = "",
                 about: str = "current"):
        super().__init__(name, about)
        self.hook = hook
        self.locations = locations
        self.function = load_hook(hook)

    def _answer(self, index: int, t: float) -> bool:
        loc = location_dict(self.locations, index, t) if self.locations is not None \
            else {"index": index, "t": t}
        try:
            result = self.function(loc)
        except Exception as err:
            raise SensorError(f"sensor hook '{self.hook}' raised {type(err).__name__}: {err} "
                              f"(at location {index}, t={t:g})") from err
        if not isinstance(result, (bool, np.bool_, int, np.integer)) or result not in (0, 1):
            raise SensorError(f"sensor hook '{self.hook}' returned {result!r}: expected True or False")
        return bool(result)


def load_hook(hook: str):
    """Import ``module:function``; a SensorError naming the hook if that fails."""
    module_name, sep, attr = hook.partition(":")
    if not sep or not module_name or not attr:
        raise SensorError(f"sensor hook '{hook}': expected the form module:function")
    try:
        module = importlib.import_module(module_name)
    except Exception as err:
        raise SensorError(f"sensor hook '{hook}': cannot import module '{module_name}': "
                          f"{type(err).__name__}: {err}") from err
    function = getattr(module, attr, None)
    if function is None:
        raise SensorError(f"sensor hook '{hook}': module '{module_name}' has no attribute '{attr}'")
    if not callable(function):
        raise SensorError(f"sensor hook '{hook}': '{attr}' is not callable")
    return function


def location_dict(locations: Locations, index: int, t: float | None = None, **extra) -> dict:
    """index, row, col, lat, lon, x, y (cell centre) and t of a location, as plain Python values."""
    row, col = locations.row_col(index)
    x, y = float(locations.x[index]), float(locations.y[index])
    lat, lon = locations.latlon(x, y)
    out = {"index": int(index), "row": row, "col": col, "lat": lat, "lon": lon, "x": x, "y": y}
    if t is not None:
        out["t"] = float(t)
    out.update(extra)
    return out


# ---------------------------------------------------------------- building


def build_sensors(plan: Plan, locations: Locations, seed: int | None = None) -> dict[str, Sensor]:
    """Every sensor of the plan, by name, wired together.

    ``seed`` overrides every scenario's seed (the simulator's ``--seed``). An
    ``adjacent_to`` sensor gets a TargetMap that the named current sensor feeds
    with every location it says yes at (one map per current sensor, shared).
    """
    specs = plan.sensors
    sensors: dict[str, Sensor] = {}
    masks: dict[str, np.ndarray] = {}  # one mask per region, however many sensors use it

    def region(name: str) -> np.ndarray:
        if name not in masks:
            masks[name] = locations.region_mask(name)
        return masks[name]

    for name, spec in specs.items():
        about, source = spec.about.value, spec.source
        if source is SensorSource.REGION:
            s = RegionSensor(region(spec.region), name, about)
        elif source is SensorSource.CELLS:
            s = RegionSensor(locations.region_mask(Region.of_cells(spec.cells)), name, about)
        elif source is SensorSource.SCENARIO:
            sc = spec.scenario
            shared = region(sc.region) if sc.region is not None else None  # a region shares its mask
            s = ScenarioSensor.from_scenario(sc, locations, seed=seed, name=name, about=about, candidates=shared)
        elif source is SensorSource.HOOK:
            s = HookSensor(spec.hook, locations, name, about)
        else:
            continue  # adjacent_to: below, once the sensor it listens to exists
        s.labels = spec.labels
        sensors[name] = s
    maps: dict[str, TargetMap] = {}
    for name, spec in specs.items():
        if spec.source is not SensorSource.ADJACENT_TO:
            continue
        feeder = sensors.get(spec.adjacent_to)
        if feeder is None or feeder.about != About.CURRENT:
            raise SensorError(f"sensor '{name}': adjacent_to must name a current-location sensor, "
                              f"got '{spec.adjacent_to}'")
        if spec.adjacent_to not in maps:
            maps[spec.adjacent_to] = TargetMap(locations)
            feeder.subscribe(maps[spec.adjacent_to])
        s = AdjacencySensor(maps[spec.adjacent_to], name, spec.about.value)
        s.labels = spec.labels
        sensors[name] = s
    return {name: sensors[name] for name in specs}
