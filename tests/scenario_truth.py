"""Where a scenario sensor's thing is at time t, over every candidate at once (for the sensor tests).

The same chain as ``ScenarioSensor._state`` (see the comment above it in
``runtime.sensors``), evaluated with numpy over all candidate cells: the same
additions and multiplications of exactly representable values, so both agree
bit for bit. The runtime only ever asks one location at a time; the tests use
this to check the statistics over 10^5 cells and the agreement itself.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sensors import _C1, _C2, _GOLD, _M64, _POISSON_CDF, _U53, ScenarioSensor

_POISSON_NP = np.array(_POISSON_CDF)
_CHUNK = 1 << 18


def _mix_np(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_C1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_C2)
    return z ^ (z >> np.uint64(31))


def _uniform_np(key: np.ndarray, slot: int) -> np.ndarray:
    return (_mix_np(key + np.uint64((slot * _GOLD) & _M64)) >> np.uint64(11)).astype(np.float64) * _U53


def present_at(sensor: ScenarioSensor, t: float) -> np.ndarray:
    """Sorted int64 location indices where the sensed thing is at time ``t``."""
    if not sensor.dynamic:
        return np.flatnonzero(sensor.mask)
    loc = sensor.locations
    out = []
    for a in range(0, loc.n, _CHUNK):
        idx = a + np.flatnonzero(sensor.candidates[a:a + _CHUNK])
        if idx.size:
            out.append(idx[_states(sensor, loc.cell[idx], float(t))])
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def _states(sensor: ScenarioSensor, cells: np.ndarray, t: float) -> np.ndarray:
    """Vectorised ``ScenarioSensor._state`` (same arithmetic, so the same answers)."""
    state = np.full(cells.size, sensor.initially_present)
    if t < 0:
        return state
    B = sensor._bucket
    b = math.floor(t / B)
    limit = t
    cells = cells.astype(np.uint64)
    todo = np.arange(cells.size)
    base = np.uint64(sensor._base)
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
        state[todo[hit]] = draw[hit] < sensor._p_present
        todo = todo[~hit]
        b -= 1
        limit = math.inf
    return state
