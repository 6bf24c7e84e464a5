"""Sensors: what answers the plan's ``is_next_*`` and current-location queries.

Two kinds (paper III-B2): a *next-location* sensor answers about the iterator's
next location (``is_next_in_p`` -> ``yes_next_in_p``/``no_next_in_p``), a
*current-location* sensor about where the UAV is (``fire`` -> ``yes_fire``/
``no_fire``). Every sensor has ``name``, ``about`` ("next"/"current") and
``answer(index, t=0.0) -> bool``; static ones also expose ``mask`` (bool per
location) so the runtime can skip runs of locations at once. ``mask`` is None
for sensors with no static answer.

Sources (``plan["sensors"][name]["source"]``): ``region`` and ``cells``
(static), ``adjacent_to`` (search and map's shared ``TargetMap``), ``scenario``
(simulated ground truth, possibly coming and going) and ``hook`` (a real sensor,
``module:function``). Memory: one bool per location per mask, nothing per
location otherwise.
"""

from __future__ import annotations

import bisect
import importlib
import json
import math
import zlib
from typing import IO

import numpy as np

from runtime.workspace import Locations


class SensorError(Exception):
    """A sensor cannot be built or cannot answer (a hook that fails to import or raises)."""


class Sensor:
    """Base of all sensors: ``answer`` reports every yes to the subscribed target maps."""

    mask: np.ndarray | None = None

    def __init__(self, name: str = "", about: str = "next"):
        self.name = name
        self.about = about
        self.labels: dict = {}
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
# (seed, cell, t), never on which queries came before, and ``present_at``
# computes the same thing vectorised over all candidates. Only additions and
# multiplications of exactly representable values touch event times, so the
# scalar and numpy paths agree bit for bit.

_M64 = (1 << 64) - 1
_GOLD = 0x9E3779B97F4A7C15
_C1, _C2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
_U53 = 2.0 ** -53
# Poisson(1) CDF: P(K <= k); K = number of entries <= u (capped at its length).
_POISSON_CDF = [sum(math.exp(-1.0) / math.factorial(i) for i in range(k + 1)) for k in range(24)]
_POISSON_NP = np.array(_POISSON_CDF)
_CHUNK = 1 << 18


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * _C1) & _M64
    z = ((z ^ (z >> 27)) * _C2) & _M64
    return z ^ (z >> 31)


def _mix_np(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_C1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_C2)
    return z ^ (z >> np.uint64(31))


def _cell_key(base: int, cell: int, bucket: int) -> int:
    return _mix((_mix((base + cell * _GOLD) & _M64) + bucket * _GOLD) & _M64)


def _uniform(key: int, slot: int) -> float:
    return (_mix((key + slot * _GOLD) & _M64) >> 11) * _U53


def _uniform_np(key: np.ndarray, slot: int) -> np.ndarray:
    return (_mix_np(key + np.uint64((slot * _GOLD) & _M64)) >> np.uint64(11)).astype(np.float64) * _U53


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
    def from_scenario(cls, scenario: dict, locations: Locations, *, seed: int | None = None,
                      name: str = "", about: str = "current") -> ScenarioSensor:
        """Build from a plan's ``scenario`` entry (``cells`` | ``region``, rates, seed).

        Without ``cells`` or ``region`` every location is a candidate. ``seed``
        overrides the scenario's own; the sensor name picks an independent
        stream, so two scenarios with the same seed are not correlated.
        """
        if "cells" in scenario:
            candidates = locations.region_mask({"kind": "cells", "cells": scenario["cells"]})
        elif "region" in scenario:
            candidates = locations.region_mask(scenario["region"])
        else:
            candidates = np.ones(locations.n, dtype=bool)
        return cls(locations, candidates,
                   appear_rate=scenario.get("appear_rate", 0.0),
                   disappear_rate=scenario.get("disappear_rate", 0.0),
                   initially_present=scenario.get("initially_present", True),
                   seed=scenario.get("seed", 0) if seed is None else seed,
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

    def present_at(self, t: float) -> np.ndarray:
        """Sorted int64 location indices where the sensed thing is at time ``t`` (for plotting)."""
        if not self.dynamic:
            return np.flatnonzero(self.mask)
        out = []
        for a in range(0, self.locations.n, _CHUNK):
            idx = a + np.flatnonzero(self.candidates[a:a + _CHUNK])
            if idx.size:
                out.append(idx[self._states(self.locations.cell[idx], float(t))])
        return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)

    def _states(self, cells: np.ndarray, t: float) -> np.ndarray:
        """Vectorised ``_state`` (same arithmetic, so the same answers)."""
        state = np.full(cells.size, self.initially_present)
        if t < 0:
            return state
        B = self._bucket
        b = math.floor(t / B)
        limit = t
        cells = cells.astype(np.uint64)
        todo = np.arange(cells.size)
        base = np.uint64(self._base)
        while b >= 0 and todo.size:
            key = _mix_np(_mix_np(base + cells[todo] * np.uint64(_GOLD)) + np.uint64((b * _GOLD) & _M64))
            k = np.searchsorted(_POISSON_NP, _uniform_np(key, 0), side="right")
            best = np.full(todo.size, -1.0)
            draw = np.zeros(todo.size)
            for j in range(1, int(k.max(initial=0)) + 1):
                s = (b + _uniform_np(key, 2 * j - 1)) * B
                better = (j <= k) & (s <= limit) & (s > best)
                best[better] = s[better]
                draw[better] = _uniform_np(key[better], 2 * j)
            hit = best >= 0
            state[todo[hit]] = draw[hit] < self._p_present
            todo = todo[~hit]
            b -= 1
            limit = math.inf
        return state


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


def build_sensors(plan: dict, locations: Locations, seed: int | None = None) -> dict[str, Sensor]:
    """Every sensor of ``plan["sensors"]``, by name, wired together.

    ``seed`` overrides every scenario's seed (the simulator's ``--seed``). An
    ``adjacent_to`` sensor gets a TargetMap that the named current sensor feeds
    with every location it says yes at (one map per current sensor, shared).
    """
    specs = plan.get("sensors") or {}
    sensors: dict[str, Sensor] = {}
    masks: dict[str, np.ndarray] = {}  # one mask per region, however many sensors use it

    def region(name: str) -> np.ndarray:
        if name not in masks:
            masks[name] = locations.region_mask(name)
        return masks[name]

    for name, spec in specs.items():
        about, source = spec.get("about", "next"), spec.get("source")
        if source == "region":
            s = RegionSensor(region(spec["region"]), name, about)
        elif source == "cells":
            s = RegionSensor(locations.region_mask({"kind": "cells", "cells": spec["cells"]}), name, about)
        elif source == "scenario":
            sc = dict(spec["scenario"])
            if "region" in sc:  # share the region's mask
                s = ScenarioSensor(locations, region(sc["region"]),
                                   appear_rate=sc.get("appear_rate", 0.0),
                                   disappear_rate=sc.get("disappear_rate", 0.0),
                                   initially_present=sc.get("initially_present", True),
                                   seed=sc.get("seed", 0) if seed is None else seed,
                                   stream=zlib.crc32(name.encode("utf-8")), name=name, about=about)
            else:
                s = ScenarioSensor.from_scenario(sc, locations, seed=seed, name=name, about=about)
        elif source == "hook":
            s = HookSensor(spec["hook"], locations, name, about)
        elif source == "adjacent_to":
            continue  # below, once the sensor it listens to exists
        else:
            raise SensorError(f"sensor '{name}': unknown source {source!r}")
        s.labels = dict(spec.get("labels") or {})
        sensors[name] = s
    maps: dict[str, TargetMap] = {}
    for name, spec in specs.items():
        if spec.get("source") != "adjacent_to":
            continue
        feeder = sensors.get(spec["adjacent_to"])
        if feeder is None or feeder.about != "current":
            raise SensorError(f"sensor '{name}': adjacent_to must name a current-location sensor, "
                              f"got '{spec['adjacent_to']}'")
        if spec["adjacent_to"] not in maps:
            maps[spec["adjacent_to"]] = TargetMap(locations)
            feeder.subscribe(maps[spec["adjacent_to"]])
        s = AdjacencySensor(maps[spec["adjacent_to"]], name, spec.get("about", "next"))
        s.labels = dict(spec.get("labels") or {})
        sensors[name] = s
    return {name: sensors[name] for name in specs}


# ---------------------------------------------------------------- photos


class PhotoLog:
    """The photos taken: (t, index, row, col, lat, lon, x, y, heading) each.

    Kept in growing numpy columns (40 bytes a photo, no dict per photo) and,
    given a path or a text file, written as JSON lines as they are taken,
    flushed each time so that a crashed mission keeps its log. ``heading`` is
    radians CCW from east (ENU); the line also gives ``bearing`` in degrees.
    """

    _COLUMNS = (("t", np.float64), ("index", np.int64), ("x", np.float64), ("y", np.float64),
                ("heading", np.float64))

    def __init__(self, locations: Locations, file: str | IO[str] | None = None):
        self.locations = locations
        self._n = 0
        self._cols = {k: np.zeros(16, dtype=d) for k, d in self._COLUMNS}
        self._own = isinstance(file, (str, bytes)) or hasattr(file, "__fspath__")
        self._file = open(file, "a", encoding="utf-8") if self._own else file

    def record(self, t: float, index: int, heading: float = float("nan"), x: float | None = None,
               y: float | None = None, **extra) -> dict:
        """Log a take_photo at location ``index``; ``x``, ``y`` default to the cell centre."""
        x = float(self.locations.x[index]) if x is None else float(x)
        y = float(self.locations.y[index]) if y is None else float(y)
        if self._n == len(self._cols["t"]):
            for k in self._cols:
                self._cols[k] = np.resize(self._cols[k], 2 * self._n)
        for k, v in (("t", t), ("index", index), ("x", x), ("y", y), ("heading", heading)):
            self._cols[k][self._n] = v
        self._n += 1
        entry = self._entry(self._n - 1)
        entry.update(extra)
        if self._file is not None:
            self._file.write(json.dumps(entry) + "\n")
            self._file.flush()
        return entry

    def _entry(self, i: int) -> dict:
        c = self._cols
        index = int(c["index"][i])
        row, col = self.locations.row_col(index)
        x, y, heading = float(c["x"][i]), float(c["y"][i]), float(c["heading"][i])
        lat, lon = self.locations.latlon(x, y)
        bearing = None if math.isnan(heading) else round(90.0 - math.degrees(heading), 9) % 360.0
        return {"t": float(c["t"][i]), "index": index, "row": row, "col": col, "lat": lat, "lon": lon,
                "x": x, "y": y, "heading": None if math.isnan(heading) else heading, "bearing": bearing}

    def __len__(self) -> int:
        return self._n

    def __iter__(self):
        return (self._entry(i) for i in range(self._n))

    def indices(self) -> np.ndarray:
        """Location indices photographed, in order (a copy)."""
        return self._cols["index"][:self._n].copy()

    def close(self) -> None:
        """Close the file if this log opened it."""
        if self._own and self._file is not None:
            self._file.close()
        self._file = None
