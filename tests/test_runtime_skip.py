"""Skipping fast is exactly one-by-one processing, and the monitor stops bad traces."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from runtime.controller import Controller, Monitor, MonitorViolation
from runtime.interpreter import Interpreter
from runtime.layer import HybridLayer
from runtime.mission import run_mission

from conftest import TASKS
from runtime_helpers import prepared, sim_vehicle, write_task

GRID = """pattern: {pattern}
name: t
workspace:
  grid: {{origin: {{lat: -35.36, lon: 149.16}}, cell_size: 50, rows: {rows}, cols: {cols}}}
regions:
  area: {{cells: {cells}}}
sensors:
{sensors}
vehicle: {{speed: 17, min_turn_radius: 40, altitude: 100}}
iterator: {{sorter: {sorter}, seed: 3}}
"""


def random_task(tmp_path, rng, pattern):
    rows, cols = int(rng.integers(4, 12)), int(rng.integers(4, 12))
    k = int(rng.integers(1, 6))
    flat = rng.choice(rows * cols, size=k, replace=False)
    cells = [[int(i // cols), int(i % cols)] for i in flat]
    if pattern == "fire_patrol":
        fire = [cells[0]]
        sensors = f"  patrol: {{about: next, region: area}}\n  fire: {{about: current, scenario: {{cells: {fire}}}}}"
    else:
        sensors = "  cover: {about: next, region: area}"
    sorter = rng.choice(["distance", "euclidean", "random", "last"])
    text = GRID.format(pattern=pattern, rows=rows, cols=cols, cells=cells, sensors=sensors, sorter=sorter)
    return write_task(tmp_path / f"{pattern}.yaml", text)


class Recorder:
    """An EventLog stand-in that keeps what the equivalence test compares."""

    def __init__(self, interp_ref):
        self.rows = []
        self.ref = interp_ref

    def event(self, t, label, src, dst, where):
        layer = self.ref[0].layer
        if label in ("go_next", "arrived", "take_photo", "no_next", "land"):
            self.rows.append((label, dst, layer.iterator.done_count, layer.iterator.next,
                              layer.iterator.done.tobytes()))

    def skip(self, *a):
        pass

    def note(self, *a, **k):
        pass

    def error(self, *a):
        pass


def run_interp(plan, controller, skip_fast):
    vehicle = sim_vehicle(plan)
    layer = HybridLayer(plan, vehicle)
    ref = []
    rec = Recorder(ref)
    interp = Interpreter(controller, layer, rec, cpu_scale=0.0, skip_fast=skip_fast,
                         done=lambda label, counts: label == "no_next")
    ref.append(interp)
    outcome = interp.run(until=3600)
    return outcome, rec.rows, interp, layer


@pytest.mark.parametrize("seed", range(12))
def test_skipping_fast_equals_one_by_one(tmp_path, seed):
    rng = np.random.default_rng(seed)
    pattern = "fire_patrol" if seed % 2 == 0 else "cover"
    plan, controller = prepared(random_task(tmp_path, rng, pattern), tmp_path / "p")
    slow = run_interp(plan, controller, skip_fast=False)
    fast = run_interp(plan, controller, skip_fast=True)
    assert fast[0].reason == slow[0].reason
    assert fast[1] == slow[1], "same controller states, Done sets and next locations at every world event"
    assert fast[2].monitor.state == slow[2].monitor.state
    assert np.array_equal(fast[3].iterator.done, slow[3].iterator.done)
    assert fast[3].stats.skipped > 0 or plan.regions["area"].count >= plan.workspace.locations - 1
    assert slow[3].stats.skipped == 0


def test_skip_loops_found_for_fire_patrol(tmp_path):
    from runtime.interpreter import choose
    from runtime.skip import find_skip_loops

    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp_path)
    loops = find_skip_loops(controller, plan.labels, choose)
    assert loops, "the patrol loop skips locations outside the patrol area"
    for loop in loops.values():
        for answers, labels in loop.ways:
            assert labels == ("has_next", "yes_next", "is_next_in_p", "no_next_in_p", "remove_next")
            assert answers == (("patrol", False),)


def test_a_monitor_violation_stops_the_mission_safely(tmp_path):
    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp_path / "p")
    vehicle = sim_vehicle(plan)
    original_go = vehicle.go

    def go_and_lie(path, target, radius):
        # The vehicle reports "landed", which no state of the patrol controller expects.
        original_go(path, target, radius)
        vehicle.events.append("landed")

    vehicle.go = go_and_lie
    result = run_mission(plan, controller, vehicle, tmp_path / "run")
    assert result.outcome.reason == "violation"
    assert "'landed' is not allowed" in result.outcome.message
    assert vehicle.model.mode == "loiter", "the UAV is put in a safe state"
    lines = [json.loads(x) for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert any("error" in e for e in lines)
    assert lines[-1]["end"] == "violation"
    assert (tmp_path / "run" / "summary.json").exists()


def test_monitor_refuses_what_the_controller_does_not_allow():
    c = Controller([{"a": 1}, {"b": 0}], frozenset({"a"}), ("a", "b"))
    m = Monitor(c)
    m.step("a")
    with pytest.raises(MonitorViolation):
        m.step("a")
    assert m.state == 1


def test_controller_and_plan_must_match(tmp_path):
    from runtime.plan import PlanError

    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp_path / "p")
    plan = replace(plan, spec_sha256="0" * 64)
    with pytest.raises(PlanError, match="another spec"):
        run_mission(plan, controller, sim_vehicle(plan), tmp_path / "run")
