"""Scale is part of correctness: 7x10^5 locations end to end, 10^7 sorted and iterated,
with numpy arrays and no Python object per location."""

from __future__ import annotations

import json

import numpy as np

from runtime.layer import HybridLayer
from runtime.mission import run_mission

from conftest import TASKS
from runtime_helpers import prepared, sim_vehicle, write_task


def test_ordered_patrol_over_700_000_locations_end_to_end(tmp_path):
    # The `last` sorter offers the patrol locations after all 699 997 others: the worst case.
    text = (TASKS / "ordered_patrol.yaml").read_text().replace("rows: 25", "rows: 700").replace("cols: 40", "cols: 1000")
    text = text.replace("sorter: distance", "sorter: last")
    plan, controller = prepared(write_task(tmp_path / "op.yaml", text), tmp_path / "p")
    assert plan.workspace.locations == 700_000
    # cpu_scale=0: the overhead below is the flight's, not this machine's sorting speed
    result = run_mission(plan, controller, sim_vehicle(plan), tmp_path / "run", cpu_scale=0.0)
    s = result.summary
    assert result.outcome.reason == "done"
    order = [tuple(c) for c in plan.patrol_cells()]
    events = [json.loads(x) for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    arrived = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "arrived"]
    assert arrived == order + order[:1]
    assert s["locations_skipped_in_bulk"] > 3 * 690_000, "uninteresting locations go round in bulk"
    assert s["overhead_percent"] < 10
    assert len(events) < 1_000, "the log records bulk skips compactly"


def test_ten_million_locations_sort_and_iterate(tmp_path):
    text = (TASKS / "cover.yaml").read_text().replace("rows: 23", "rows: 4000").replace("cols: 31", "cols: 2500")
    plan, _ = prepared(write_task(tmp_path / "cover.yaml", text), tmp_path / "p")
    layer = HybridLayer(plan, sim_vehicle(plan))
    it = layer.iterator
    n = layer.locations.n
    assert n == 10_000_000
    held = it.nbytes + layer.locations.x.nbytes + layer.locations.y.nbytes
    assert held / n <= 100, "at most about 100 bytes per location"
    far = (3000.0, 3000.0, 0.5)
    it.reset(far)
    field = layer.sensors["cover"].mask
    assert int(field.sum()) == 61
    count, first, last = layer.skip(~field)   # iterate past everything outside the field
    assert it.next is not None and field[it.next]
    assert count == it.done_count and count >= 1
    # the next location offered is the nearest field cell in the Dubins order, not a far one
    d = np.hypot(layer.locations.x[field] - far[0], layer.locations.y[field] - far[1])
    assert np.hypot(layer.locations.x[it.next] - far[0], layer.locations.y[it.next] - far[1]) <= d.min() + 300
