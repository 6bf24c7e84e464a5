"""runtime.sensors: static, adjacency, scenario and hook sensors, build_sensors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from iterplan_compiler.compile import compile_task_file
from runtime.plan import About, Plan, Scenario, SensorLabels, SensorSource, SensorSpec
from runtime.sensors import (
    AdjacencySensor,
    HookSensor,
    RegionSensor,
    ScenarioSensor,
    SensorError,
    TargetMap,
    build_sensors,
)
from runtime.workspace import Locations

from conftest import TASKS, shipped_tasks
from plan_helpers import make_plan
from scenario_truth import present_at

LAT0, LON0 = -35.37, 149.15


def grid_locations(rows, cols):
    plan = make_plan(workspace={"kind": "grid", "origin": {"lat": LAT0, "lon": LON0}, "cell_size": 50.0,
                                "rows": rows, "cols": cols, "heading": 90.0})
    return Locations.from_plan(plan)


def with_sensor(plan: Plan, name: str, spec: SensorSpec) -> Plan:
    """The plan with sensor ``name`` replaced."""
    return replace(plan, sensors={**plan.sensors, name: spec})


HOOK_LABELS = SensorLabels("q", "y", "n")


def plan_of(stem: str) -> Plan:
    return compile_task_file(TASKS / f"{stem}.yaml").plan


# ---------------------------------------------------------------- static


def test_region_sensor_answers_its_mask():
    loc = grid_locations(3, 4)
    mask = np.zeros(loc.n, dtype=bool)
    mask[[1, 7]] = True
    s = RegionSensor(mask, "patrol")
    assert s.mask is not None and s.mask.dtype == bool
    assert [s.answer(i) for i in range(loc.n)] == mask.tolist()
    assert s.about == "next"


# ---------------------------------------------------------------- target map


def test_target_map_adjacency_including_grid_edges():
    loc = grid_locations(5, 6)
    tm = TargetMap(loc)
    sensor = AdjacencySensor(tm, "adjacent")
    live = sensor.mask
    assert not live.any()
    tm.add(loc.index_of_cell(0, 0))  # corner: 4 cells
    assert tm.n_adjacent == 4 and tm.adjacent.sum() == 4
    tm.add(loc.index_of_cell(4, 2))  # edge: 6 more
    assert tm.n_adjacent == 10
    tm.add(loc.index_of_cell(2, 3))  # interior: 9, two of them shared with the edge cell's block
    assert tm.n_adjacent == 17
    v = tm.version
    tm.add(loc.index_of_cell(2, 3))  # again: no change
    assert tm.version == v and tm.n_adjacent == 17
    assert np.array_equal(tm.adjacent, loc.neighbours_mask(np.flatnonzero(tm.seen)))
    assert tm.n_seen == 3 and tm.seen.sum() == 3
    assert sensor.mask is live and live.sum() == 17  # the sensor's mask is the live array
    assert sensor.answer(loc.index_of_cell(1, 1)) and not sensor.answer(loc.index_of_cell(0, 5))


def test_target_map_on_a_polygon_workspace_stays_on_locations():
    # A triangle of a 6 x 6 grid: cells near the cut have fewer neighbours.
    from runtime.geometry import bounding_grid
    ring = [[LAT0, LON0], [LAT0, LON0 + 0.003], [LAT0 + 0.0027, LON0], [LAT0, LON0]]
    g = bounding_grid([p[0] for p in ring], [p[1] for p in ring], 50.0)
    plan = make_plan(workspace={"kind": "polygon", "origin": {"lat": g.lat0, "lon": g.lon0}, "cell_size": 50.0,
                                "rows": g.rows, "cols": g.cols, "heading": 90.0, "ring": ring})
    loc = Locations.from_plan(plan)
    assert loc.n < g.n_cells
    tm = TargetMap(loc)
    for i in (0, loc.n - 1, loc.n // 2):
        tm.add(i)
    assert np.array_equal(tm.adjacent, loc.neighbours_mask([0, loc.n - 1, loc.n // 2]))
    assert tm.n_adjacent == int(tm.adjacent.sum())


# ---------------------------------------------------------------- scenarios


def test_static_scenario_is_exactly_its_cells():
    loc = grid_locations(7, 7)
    s = ScenarioSensor.from_scenario(Scenario(cells=((5, 1), (0, 6))), loc, name="fire")
    yes = {loc.index_of_cell(5, 1), loc.index_of_cell(0, 6)}
    for t in (0.0, 10.0, 1e6):
        assert {i for i in range(loc.n) if s.answer(i, t)} == yes
        assert set(present_at(s, t).tolist()) == yes
    absent = ScenarioSensor.from_scenario(Scenario(cells=((5, 1),), initially_present=False), loc)
    assert not any(absent.answer(i, 5.0) for i in range(loc.n))
    assert present_at(absent, 3.0).size == 0


def test_scenario_from_a_region_or_everywhere():
    plan = make_plan(workspace={"kind": "grid", "origin": {"lat": LAT0, "lon": LON0}, "cell_size": 50.0,
                                "rows": 4, "cols": 5, "heading": 90.0},
                     regions={"west": {"kind": "rect", "rows": [0, 3], "cols": [0, 1]}})
    loc = Locations.from_plan(plan)
    s = ScenarioSensor.from_scenario(Scenario(region="west"), loc)
    assert np.array_equal(present_at(s, 0.0), np.flatnonzero(loc.region_mask("west")))
    anywhere = ScenarioSensor.from_scenario(Scenario(appear_rate=0.5, initially_present=False, seed=1), loc)
    assert present_at(anywhere, 0.0).size == 0
    assert present_at(anywhere, 100.0).size > 0


def dynamic(loc, seed=11, **kw):
    args = dict(appear_rate=0.02, disappear_rate=0.05, initially_present=True, seed=seed)
    args.update(kw)
    return ScenarioSensor(loc, np.ones(loc.n, dtype=bool), **args)


def test_scenario_is_reproducible_and_independent_of_query_order():
    loc = grid_locations(20, 20)
    queries = [(i, t) for i in range(0, loc.n, 7) for t in (0.0, 3.0, 17.5, 60.0, 400.0, 2500.0)]
    a = dynamic(loc)
    first = {q: a.answer(*q) for q in queries}
    # A fresh sensor asked in another order, with repeats and unrelated queries in between.
    b = dynamic(loc)
    rng = np.random.default_rng(0)
    for k in rng.permutation(len(queries)):
        b.answer(int(rng.integers(loc.n)), float(rng.uniform(0, 5000)))
        q = queries[k]
        assert b.answer(*q) == first[q]
        assert b.answer(*q) == first[q]
    assert a.answer(*queries[0]) == first[queries[0]]  # re-asking changes nothing either
    # The vectorised view says the same as the per-location answers.
    for t in (3.0, 60.0, 2500.0):
        present = set(present_at(a, t).tolist())
        assert present == {i for i in range(loc.n) if a.answer(i, t)}
    # Another seed is another realisation; negative times are the initial state.
    c = dynamic(loc, seed=12)
    assert any(c.answer(*q) != first[q] for q in queries)
    assert all(a.answer(i, -1.0) for i in range(loc.n))


def test_scenario_presence_statistics_match_the_rates():
    loc = grid_locations(300, 400)  # 120 000 independent cells
    lam_a, lam_d = 0.02, 0.05
    rate, pi = lam_a + lam_d, lam_a / (lam_a + lam_d)
    n = loc.n

    def check(frac, p, what):
        assert abs(frac - p) < 5 * math.sqrt(p * (1 - p) / n) + 1e-9, (what, frac, p)

    for present0 in (True, False):
        s = dynamic(loc, seed=2024, appear_rate=lam_a, disappear_rate=lam_d, initially_present=present0)
        start = 1.0 if present0 else 0.0
        for t in (5.0, 20.0, 60.0, 400.0):
            p = pi + (start - pi) * math.exp(-rate * t)  # the chain's transient solution
            check(present_at(s, t).size / n, p, (present0, t))
    # Two-time statistics: P(present at t + h | present at t) = pi + (1 - pi) e^{-rate h}.
    s = dynamic(loc, seed=99, appear_rate=lam_a, disappear_rate=lam_d)
    t, h = 300.0, 10.0
    now = np.zeros(n, dtype=bool)
    now[present_at(s, t)] = True
    later = np.zeros(n, dtype=bool)
    later[present_at(s, t + h)] = True
    stay = later[now].mean()
    assert abs(stay - (pi + (1 - pi) * math.exp(-rate * h))) < 0.02
    # Only disappearing: the survival curve e^{-d t}.
    gone = dynamic(loc, seed=5, appear_rate=0.0, disappear_rate=0.1)
    check(present_at(gone, 7.0).size / n, math.exp(-0.7), "disappear only")
    assert present_at(gone, 400.0).size == 0  # e^{-40} * n is nothing


# ---------------------------------------------------------------- build_sensors


def test_build_sensors_for_every_shipped_task():
    for task in shipped_tasks():
        plan = compile_task_file(task).plan
        loc = Locations.from_plan(plan)
        sensors = build_sensors(plan, loc)
        assert list(sensors) == list(plan.sensors)
        for name, s in sensors.items():
            assert s.name == name and s.about == plan.sensors[name].about
            assert s.labels == plan.sensors[name].labels


def test_build_sensors_static_sources():
    plan = plan_of("fire_patrol")
    loc = Locations.from_plan(plan)
    s = build_sensors(plan, loc)
    assert isinstance(s["patrol"], RegionSensor)
    assert np.array_equal(s["patrol"].mask, loc.region_mask("patrol_area"))
    fire = [i for i in range(loc.n) if s["fire"].answer(i, 12.0)]
    assert fire == [loc.index_of_cell(5, 1)]
    ordered = plan_of("ordered_patrol")
    loc = Locations.from_plan(ordered)
    s = build_sensors(ordered, loc)
    for k, (r, c) in enumerate(ordered.patrol_cells(), start=1):
        assert np.flatnonzero(s[f"at.{k}"].mask).tolist() == [loc.index_of_cell(r, c)]


def test_adjacency_is_fed_by_the_current_sensor():
    plan = plan_of("search_and_map")
    loc = Locations.from_plan(plan)
    s = build_sensors(plan, loc)
    target, adjacent = s["target"], s["adjacent"]
    assert isinstance(adjacent, AdjacencySensor) and adjacent.about == "next"
    assert not adjacent.mask.any()
    far = loc.index_of_cell(10, 10)
    assert not target.answer(far, 1.0) and not adjacent.mask.any()  # a "no" adds nothing
    (r, c), (r2, c2) = plan.sensors["target"].scenario.cells  # two cells side by side
    assert (r2, c2) == (r, c + 1)
    seen = loc.index_of_cell(r, c)
    assert target.answer(seen, 2.0)
    assert np.array_equal(adjacent.mask, loc.neighbours_mask([seen]))
    assert adjacent.answer(loc.index_of_cell(r - 1, c - 1)) and not adjacent.answer(loc.index_of_cell(r - 1, c + 3))
    assert target.answer(loc.index_of_cell(r2, c2), 3.0)
    assert adjacent.target_map.n_adjacent == 12
    assert adjacent.answer(loc.index_of_cell(r - 1, c + 2))


def test_adjacency_needs_a_current_sensor():
    plan = plan_of("search_and_map")
    plan = with_sensor(plan, "adjacent", replace(plan.sensors["adjacent"], adjacent_to="nothing"))
    with pytest.raises(SensorError, match="adjacent_to"):
        build_sensors(plan, Locations.from_plan(plan))


def test_seed_argument_overrides_scenario_seeds():
    plan = plan_of("find_nemo")
    nemo = plan.sensors["nemo"]
    cells = tuple((r, c) for r in range(100, 119) for c in range(150, 163))
    plan = with_sensor(plan, "nemo", replace(nemo, scenario=replace(nemo.scenario, cells=cells)))
    loc = Locations.from_plan(plan)
    times = np.arange(0.0, 3000.0, 37.0)

    def history(seed):
        nemo = build_sensors(plan, loc, seed=seed)["nemo"]
        return [present_at(nemo, t).tolist() for t in times]

    assert history(None) == history(None)
    assert history(3) == history(3)
    assert history(3) != history(4)
    assert history(None) == history(plan.sensors["nemo"].scenario.seed)


# ---------------------------------------------------------------- hooks


def test_hook_sensor_gets_the_location(tmp_path, monkeypatch):
    (tmp_path / "my_sensor.py").write_text(
        "seen = []\n"
        "def detect(location):\n"
        "    seen.append(location)\n"
        "    return location['row'] == 2\n"
        "def broken(location):\n"
        "    raise RuntimeError('camera offline')\n"
        "def vague(location):\n"
        "    return None\n"
        "not_callable = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    loc = grid_locations(4, 4)
    s = HookSensor("my_sensor:detect", loc, "fire", "current")
    assert s.answer(loc.index_of_cell(2, 3), 4.5) is True
    assert s.answer(loc.index_of_cell(1, 3), 5.0) is False
    import my_sensor
    got = my_sensor.seen[0]
    assert set(got) == {"index", "row", "col", "lat", "lon", "x", "y", "t"}
    assert (got["index"], got["row"], got["col"], got["t"]) == (11, 2, 3, 4.5)
    assert (got["x"], got["y"]) == pytest.approx((175.0, 125.0))
    with pytest.raises(SensorError, match=r"my_sensor:broken.*RuntimeError: camera offline"):
        HookSensor("my_sensor:broken", loc).answer(0, 0.0)
    with pytest.raises(SensorError, match=r"my_sensor:vague.*expected True or False"):
        HookSensor("my_sensor:vague", loc).answer(0, 0.0)
    with pytest.raises(SensorError, match="my_sensor:missing.*no attribute 'missing'"):
        HookSensor("my_sensor:missing", loc)
    with pytest.raises(SensorError, match="my_sensor:not_callable.*not callable"):
        HookSensor("my_sensor:not_callable", loc)


def test_hook_import_errors_name_the_hook(tmp_path, monkeypatch):
    with pytest.raises(SensorError, match="no_such_module_xyz:f.*cannot import module 'no_such_module_xyz'"):
        HookSensor("no_such_module_xyz:f")
    (tmp_path / "bad_syntax_mod.py").write_text("def f(:\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(SensorError, match="bad_syntax_mod:f.*SyntaxError"):
        HookSensor("bad_syntax_mod:f")
    with pytest.raises(SensorError, match="expected the form module:function"):
        HookSensor("just_a_module")
    plan = plan_of("fire_patrol")
    plan = with_sensor(plan, "fire", SensorSpec(About.CURRENT, SensorSource.HOOK, HOOK_LABELS,
                                                hook="no_such_module_xyz:fire"))
    with pytest.raises(SensorError, match="no_such_module_xyz:fire"):
        build_sensors(plan, Locations.from_plan(plan))


def test_hook_yes_feeds_a_target_map(tmp_path, monkeypatch):
    (tmp_path / "red_target.py").write_text("def seen(location):\n    return location['col'] == 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    plan = plan_of("search_and_map")
    plan = with_sensor(plan, "target", SensorSpec(About.CURRENT, SensorSource.HOOK, HOOK_LABELS,
                                                  hook="red_target:seen"))
    loc = Locations.from_plan(plan)
    s = build_sensors(plan, loc)
    assert s["target"].answer(loc.index_of_cell(5, 0), 0.0)
    assert s["adjacent"].mask.sum() == 6
