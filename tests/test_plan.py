"""runtime.plan: the plan contract is checked where it is read, and round-trips.

Also the other readers of what the compiler hands the runtime: the controller
file (one reader, bounds checked) and the loader (``iterplan sim DIR``).
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from iterplan.loader import PrepareError, load_mission
from iterplan_compiler.compile import compile_task_file
from iterplan_compiler.synthesis.output import read_controller
from runtime.controller import Controller, ControllerFileError
from runtime.errors import InputError
from runtime.geometry import Grid, cells_in_ring, count_cells_in_ring
from runtime.plan import Arrival, ArrivalKind, Plan, PlanError, Sorter

from conftest import TASKS, shipped_tasks
from plan_helpers import plan_doc
from polygon_reference import points_in_polygon


@pytest.fixture(scope="module")
def compiled_dir(tmp_path_factory) -> Path:
    """fire_patrol compiled and synthesised into a directory, as `iterplan compile` and `synth` leave it."""
    d = tmp_path_factory.mktemp("fire_patrol")
    compiled = compile_task_file(TASKS / "fire_patrol.yaml")
    compiled.write(d)
    load_mission(d, d)  # synthesises NAME.controller.json into d
    assert (d / "fire_patrol.controller.json").exists()
    return d


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        if f.is_file():
            (dst / f.name).write_bytes(f.read_bytes())
    return dst


def _edit_json(path: Path, change) -> None:
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc, indent=1))


# ---------------------------------------------------------------- round trip


@pytest.mark.parametrize("task", shipped_tasks(), ids=lambda p: p.stem)
def test_plan_round_trips_through_json(task, tmp_path):
    plan = compile_task_file(task).plan
    path = plan.dump(tmp_path / "p.plan.json")
    again = Plan.load(path)
    assert again == plan
    assert again.to_json() == json.loads(path.read_text())
    assert again.dumps() == path.read_text()


def test_optional_keys_stay_absent_and_present_ones_stay():
    doc = plan_doc(vehicle={"home": {"lat": -35.3, "lon": 149.1}},
                   iterator={"sorter": "given", "arrival": {"heading": 45}, "words": "dubins", "order": [[1, 2]]},
                   sensors={"s": {"about": "current", "source": "scenario", "scenario": {"appear_rate": 0.1},
                                  "period": 3, "labels": {"query": "s", "yes": "yes_s", "no": "no_s"}}})
    doc["labels"].update({label: {"kind": "sensor", "sensor": "s", "about": "current", "answer": answer}
                          for label, answer in (("s", "query"), ("yes_s", "yes"), ("no_s", "no"))})
    plan = Plan.from_json(doc)
    assert plan.vehicle.home.heading is None and "heading" not in plan.to_json()["vehicle"]["home"]
    assert plan.iterator.sorter is Sorter.GIVEN and plan.iterator.order == ((1, 2),)
    assert plan.iterator.arrival == Arrival(ArrivalKind.HEADING, 45)
    assert plan.sensors["s"].query_period == 3 and plan.sensors["s"].scenario.cells is None
    assert plan.to_json() == doc


# ---------------------------------------------------------------- located errors


@pytest.mark.parametrize("change, where, what", [
    (lambda d: d.pop("vehicle"), None, "missing key 'vehicle'"),
    (lambda d: d["vehicle"].update(speed="fast"), "vehicle.speed", "expected a number, got 'fast'"),
    (lambda d: d["vehicle"].update(speed=True), "vehicle.speed", "expected a number, got True"),
    (lambda d: d["vehicle"].update(speed=-1), "vehicle.speed", "expected a number > 0"),
    (lambda d: d["vehicle"].update(wings=2), "vehicle.wings", "unknown key 'wings'"),
    (lambda d: d.update(format="iterplan-plan/0"), "format", "not an iterplan-plan/1 file"),
    (lambda d: d["workspace"].update(rows=2.5), "workspace.rows", "expected an integer, got 2.5"),
    (lambda d: d["regions"].update(r={"kind": "hexagon", "count": 1}), "regions.r.kind", "expected one of rect"),
    (lambda d: d["regions"].update(r={"kind": "cells", "count": 1, "cells": [[1]]}), "regions.r.cells[0]",
     "expected a pair"),
    (lambda d: d.update(no_fly=["lake"]), "no_fly[0]", "unknown region 'lake'"),
    (lambda d: d["labels"].update(x={"kind": "sensor", "sensor": "ghost", "about": "next", "answer": "yes"}),
     "labels.x.sensor", "unknown sensor 'ghost'"),
    (lambda d: d["labels"].update(x={"kind": "iterator"}), "labels.x", "missing key 'op'"),
    (lambda d: d["iterator"].update(sorter="best"), "iterator.sorter", "expected one of distance"),
    (lambda d: d["iterator"].update(arrival={"bearing": 3}), "iterator.arrival", "missing key 'heading'"),
])
def test_bad_plans_name_the_key(change, where, what):
    doc = plan_doc()
    change(doc)
    with pytest.raises(PlanError) as info:
        Plan.from_json(doc, "run/t.plan.json")
    err = info.value
    assert isinstance(err, InputError) and err.exit_code == 2
    assert err.file == "run/t.plan.json" and err.path == where
    assert what in err.message
    assert str(err).startswith("run/t.plan.json: ")


def test_unreadable_plans_are_located(tmp_path):
    path = tmp_path / "x.plan.json"
    path.write_text('{"format": "iterplan-plan/1",\n  "name": }')
    with pytest.raises(PlanError, match=r"x.plan.json:2:\d+: malformed JSON"):
        Plan.load(path)
    with pytest.raises(PlanError, match="cannot read the plan"):
        Plan.load(tmp_path / "missing.plan.json")


def test_sim_dir_without_vehicle_is_exit_2_naming_file_and_key(compiled_dir, tmp_path, run_cli):
    d = _copy(compiled_dir, tmp_path / "d")
    _edit_json(d / "fire_patrol.plan.json", lambda doc: doc.pop("vehicle"))
    code, out, err = run_cli("sim", d, "-o", tmp_path / "run", "--quiet")
    assert code == 2, err
    assert "Traceback" not in err and "KeyError" not in err
    assert "fire_patrol.plan.json" in err and "missing key 'vehicle'" in err


def test_sim_dir_with_a_mistyped_plan_is_exit_2(compiled_dir, tmp_path, run_cli):
    d = _copy(compiled_dir, tmp_path / "d")
    _edit_json(d / "fire_patrol.plan.json", lambda doc: doc["vehicle"].update(min_turn_radius="wide"))
    code, _, err = run_cli("sim", d, "-o", tmp_path / "run", "--quiet")
    assert code == 2 and "Traceback" not in err
    assert "fire_patrol.plan.json" in err and "(at vehicle.min_turn_radius)" in err


# ---------------------------------------------------------------- the controller file


def test_sim_dir_with_a_transition_out_of_range_is_exit_2(compiled_dir, tmp_path, run_cli):
    d = _copy(compiled_dir, tmp_path / "d")
    _edit_json(d / "fire_patrol.controller.json",
               lambda doc: doc["controller"]["transitions"].append([10 ** 6, "has_next", 0]))
    code, _, err = run_cli("sim", d, "-o", tmp_path / "run", "--quiet")
    assert code == 2, err
    assert "Traceback" not in err and "IndexError" not in err
    assert "fire_patrol.controller.json" in err and "bad transition [1000000, 'has_next', 0]" in err


@pytest.mark.parametrize("change, what", [
    (lambda c: c["transitions"].append([0, "no_such_label", 0]), "bad transition"),
    (lambda c: c["transitions"].append([0, c["transitions"][0][1], 10 ** 6]), "bad transition"),
    (lambda c: c.update(initial=99), "bad initial state 99"),
    (lambda c: c.update(states="many"), "expected at least one state"),
    (lambda c: c["controllable"].append("zzz"), "controllable label 'zzz' is not in the alphabet"),
    (lambda c: c.pop("alphabet"), "missing key 'alphabet'"),
])
def test_one_controller_reader_for_runtime_and_checker(compiled_dir, tmp_path, change, what):
    path = tmp_path / "c.controller.json"
    path.write_bytes((compiled_dir / "fire_patrol.controller.json").read_bytes())
    _edit_json(path, lambda doc: change(doc["controller"]))
    for read in (Controller.load, read_controller):
        with pytest.raises(ControllerFileError, match=what) as info:
            read(path)
        assert info.value.exit_code == 2 and info.value.file == str(path)


def test_runtime_refuses_nondeterminism_the_checker_reads_it(compiled_dir, tmp_path):
    path = tmp_path / "c.controller.json"
    path.write_bytes((compiled_dir / "fire_patrol.controller.json").read_bytes())
    first = []
    _edit_json(path, lambda doc: (first.extend(doc["controller"]["transitions"][0]),
                                  doc["controller"]["transitions"].append([first[0], first[1], 0])))
    with pytest.raises(ControllerFileError, match="nondeterministic controller"):
        Controller.load(path)
    lts, _, _ = read_controller(path)
    assert len(lts.trans[first[0]][first[1]]) == 2


# ---------------------------------------------------------------- the loader


def test_load_mission_adds_the_task_folder_to_sys_path_once_and_only_for_hooks(compiled_dir, monkeypatch):
    from iterplan.loader import add_hook_path

    monkeypatch.setattr(sys, "path", list(sys.path))
    before = list(sys.path)
    for _ in range(3):
        plan, controller, _ = load_mission(compiled_dir, compiled_dir)
        assert isinstance(plan, Plan) and isinstance(controller, Controller)
    assert sys.path == before, "a plan without hooks (or hooks not allowed) leaves the import path alone"
    for _ in range(3):
        add_hook_path(compiled_dir)
    assert sys.path.count(str(compiled_dir.resolve())) == 1


def test_load_mission_turns_a_bad_spec_into_a_located_prepare_error(tmp_path):
    compile_task_file(TASKS / "fire_patrol.yaml").write(tmp_path)
    (tmp_path / "fire_patrol.lts").write_text("ITERATOR = (has_next -> \n")
    with pytest.raises(PrepareError, match=r"fire_patrol\.lts:.*unexpected end of file"):
        load_mission(tmp_path, tmp_path / "w")


# ---------------------------------------------------------------- the one cells-in-polygon rule


def test_cells_in_ring_is_the_even_odd_rule_of_points_in_polygon():
    grid = Grid(-35.37, 149.15, 30.0, 20, 25, 70.0)
    u_col, u_row = grid.axes()
    pts = [(1.2, 0.5), (18.5, 3.0), (15.0, 24.5), (6.0, 12.0), (2.0, 20.5), (1.2, 0.5)]
    ring = []
    for r, c in pts:
        e, n = (c * u_col + r * u_row) * grid.cell_size
        lat, lon = grid.to_latlon(e, n)
        ring.append((float(lat), float(lon)))
    rows, cols = np.divmod(np.arange(grid.n_cells), grid.cols)
    e, n = grid.to_local([p[0] for p in ring], [p[1] for p in ring])
    rr, rc = grid.to_grid(e, n)
    want = points_in_polygon(cols + 0.5, rows + 0.5, rc, rr)
    assert 0 < want.sum() < grid.n_cells
    assert np.array_equal(cells_in_ring(grid, ring, rows, cols), want)
    pick = np.arange(0, grid.n_cells, 7)
    assert np.array_equal(cells_in_ring(grid, ring, rows[pick], cols[pick]), want[pick])
    assert count_cells_in_ring(grid, ring) == int(want.sum())
    assert count_cells_in_ring(grid, ring, block=25) == int(want.sum())  # one row per block
    window = want.reshape(grid.rows, grid.cols)[3:9, 4:20]
    assert count_cells_in_ring(grid, ring, rows=(3, 8), cols=(4, 19)) == int(window.sum())
    assert count_cells_in_ring(grid, ring, within=ring) == int(want.sum())
    assert not cells_in_ring(grid, ring, [-1, 0, 99], [0, -5, 3]).any()


def test_the_compiled_workspace_uses_the_rule(tmp_path):
    plan = compile_task_file(TASKS / "fire_patrol.yaml").plan
    ws = replace(plan.workspace, ring=((-35.3650, 149.1630), (-35.3650, 149.1660), (-35.3620, 149.1630),
                                       (-35.3650, 149.1630)))
    rows, cols = np.divmod(np.arange(ws.grid.n_cells), ws.grid.cols)
    assert np.array_equal(ws.contains_cells(rows, cols), cells_in_ring(ws.grid, ws.ring, rows, cols))
    assert not ws.contains_cells([7, 0], [0, 7]).any()  # off the grid
