"""No-fly regions: never offered, never flown into (issue 11).

The compiler drops the cells of no-fly regions (a warning naming region and count), refuses a visited
region that is entirely no-fly and a polygon that crosses itself; the runtime flies round the regions
(``runtime.avoid``), skips and reports what no path reaches, and the tracks are checked geometrically:
no track point inside any no-fly polygon, every cell covered that is not dropped or reported unreachable.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from runtime.avoid import AvoidingPlanner
from runtime.motion import plan_path
from runtime.nofly import NoFlyMap
from runtime.plan import Plan
from runtime.workspace import Locations

from nofly_tasks import COVER, FIELD, FIELD_GEOJSON, HOME, PATROL, positions_inside, without_no_fly


def _write(tmp_path, text, name="task"):
    (tmp_path / "field.geojson").write_text(json.dumps(FIELD_GEOJSON))
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _sim(run_cli, tmp_path, text, *extra, name="task"):
    task = _write(tmp_path, text, name)
    rundir = tmp_path / f"run_{name}"
    code, out, err = run_cli("sim", task, "-o", rundir, *extra)
    return code, out + err, rundir


def _track_xy(rundir, plan):
    grid = plan.workspace.grid
    track = json.loads((rundir / "track.geojson").read_text())
    line = next(f for f in track["features"] if f["geometry"]["type"] == "LineString")
    c = np.asarray(line["geometry"]["coordinates"], dtype=float)
    x, y = grid.to_local(c[:, 1], c[:, 0])
    return np.asarray(x), np.asarray(y)


def _plan(rundir) -> Plan:
    return Plan.load(next(rundir.glob("*.plan.json")))


def _assert_track_outside(rundir):
    plan = _plan(rundir)
    nofly = NoFlyMap.from_plan(plan)
    x, y = _track_xy(rundir, plan)
    assert len(x) > 50
    inside = shapely.contains_xy(nofly.area, x, y)
    assert not inside.any(), f"{int(inside.sum())} track points inside a no-fly region"
    return plan


def _photo_cells(rundir):
    return {(e["loc"]["row"], e["loc"]["col"]) for e in map(json.loads, (rundir / "events.jsonl").read_text()
                                                             .splitlines()) if e.get("label") == "take_photo"}


# ---- compile ---------------------------------------------------------------------------------------


def test_cells_in_a_no_fly_region_are_dropped_with_a_warning(run_cli, tmp_path):
    code, out, err = run_cli("validate", _write(tmp_path, COVER))
    assert code == 0, out + err
    assert "warning: 6 of the 96 cells of region 'field' lie in the no-fly region(s) 'pond'" in err


def test_a_region_entirely_no_fly_is_a_located_error(run_cli, tmp_path):
    text = COVER.replace("pond: {rect: {rows: [5, 6], cols: [6, 8]}}", "pond: {rect: {rows: [0, 11], cols: [0, 15]}}")
    code, out, err = run_cli("validate", _write(tmp_path, text))
    assert code == 2
    assert "task.yaml:7:" in err and "region 'field' lies entirely in the no-fly region(s) 'pond'" in err


def test_a_self_intersecting_polygon_is_a_located_error(run_cli, tmp_path):
    bow = ("  pond:\n    polygon: [[-35.369, 149.156], [-35.368, 149.157], [-35.369, 149.157], [-35.368, 149.156], "
           "[-35.369, 149.156]]")
    text = COVER.replace("  pond: {rect: {rows: [5, 6], cols: [6, 8]}}", bow)
    code, out, err = run_cli("validate", _write(tmp_path, text))
    assert code == 2
    assert "task.yaml:9:" in err and "invalid polygon (Self-intersection" in err and "regions.pond.polygon" in err


def test_a_patrol_location_in_a_no_fly_region_is_a_located_error(run_cli, tmp_path):
    text = """
pattern: ordered_patrol
name: op
workspace:
  grid: {origin: {lat: -35.3700, lon: 149.1550}, cell_size: 50, rows: 10, cols: 10, heading: 90}
regions:
  tower: {rect: {rows: [7, 7], cols: [4, 4]}}
no_fly: [tower]
parameters:
  locations: [[2, 2], [7, 4]]
actions:
  take_photo: {camera: mavlink}
vehicle: {speed: 17, min_turn_radius: 50, altitude: 100, home: {lat: -35.3699, lon: 149.1551, heading: 90}}
iterator: {sorter: distance, arrival: free}
"""
    code, out, err = run_cli("validate", _write(tmp_path, text))
    assert code == 2
    assert "cell [7, 4] lies in the no-fly region(s) 'tower'" in err and "parameters.locations[1]" in err


# ---- the planner --------------------------------------------------------------------------------------


def test_a_clear_way_is_the_plain_dubins_path():
    planner = AvoidingPlanner(NoFlyMap([box(400, 300, 600, 500)], rho=50), 50)
    path = planner.plan((0.0, 0.0, 0.0), (800.0, 0.0), None)
    assert path.length == pytest.approx(plan_path((0.0, 0.0, 0.0), (800.0, 0.0), 50, None).length)
    assert planner.detours == 0


@pytest.mark.parametrize("arrival", [None, 0.0, (math.pi / 2, 3 * math.pi / 2)])
def test_a_blocked_way_goes_round_and_keeps_out(arrival):
    nofly = NoFlyMap([box(400, -100, 600, 100)], rho=50)
    planner = AvoidingPlanner(nofly, 50)
    path = planner.plan((0.0, 0.0, 0.0), (1000.0, 0.0), arrival)
    assert path is not None and planner.detours == 1
    assert nofly.clear(path.waypoints)
    assert np.allclose(path.waypoints[-1], (1000.0, 0.0))
    assert path.length > 1000.0   # round the block, not through it
    steps = np.diff(path.waypoints, axis=0)
    headings = np.unwrap(np.arctan2(steps[:, 1], steps[:, 0]))
    turn = np.abs(np.diff(headings)) / np.maximum(np.hypot(*steps[1:].T), 1e-9)
    assert turn.max() < 1.5 / 50   # curvature within the turn radius (sampled chords)


def test_a_target_walled_in_is_unreachable():
    ring = box(-500, -500, 500, 500).difference(box(-300, -300, 300, 300))
    nofly = NoFlyMap([ring], rho=50)
    assert AvoidingPlanner(nofly, 50).plan((-800.0, 0.0, 0.0), (0.0, 0.0), None) is None


# The cover_pond pond in the plan's local metres, with the clearance SITL gets (runtime.mavlink.avoiding).
POND = box(300, 250, 450, 350)
SOUTH, NS = -math.pi / 2, (math.pi / 2, -math.pi / 2)


def _pond_planner():
    nofly = NoFlyMap([POND], rho=50, clearance=40.0)
    return nofly, AvoidingPlanner(nofly, 50)


def test_past_its_target_a_path_goes_on_into_its_clear_hold():
    # On SITL the aircraft arrived at (275, 425) heading south and flew on along the arrival heading,
    # at the pond, for the 2.6 s the layer took to choose the next cell: from there no path was left.
    nofly, planner = _pond_planner()
    path = planner.plan((125.0, 500.0, 0.0), (275.0, 425.0), SOUTH)
    assert path is not None and path.hold is not None
    straight_on = path.extended(250.0)
    assert not nofly.clear(straight_on[len(path.waypoints) - 1:])
    held = path.extended_into_hold(250.0)
    assert np.allclose(held[:len(path.waypoints)], path.waypoints)
    assert nofly.clear(held[len(path.waypoints) - 1:])
    assert np.hypot(*np.diff(held, axis=0).T).sum() >= path.length + 250.0 - 1.0


def test_with_no_path_from_where_it_is_the_plane_holds_then_leaves_the_circle():
    # SITL: the pose the layer planned from after that delay (a location away, arrival along the columns)
    nofly, planner = _pond_planner()
    pose, target = (274.0, 394.0, math.radians(90.0 - 181.7)), (375.0, 125.0)
    assert planner.plan(pose, target, NS) is None
    path = planner.plan_from_here(pose, target, NS)
    assert path is not None and path.word.startswith("hold+")
    assert np.allclose(path.waypoints[0], pose[:2]) and np.allclose(path.waypoints[-1], target)
    # no hold keeps out of keep_out there (each circle cuts 2 m in): the one farthest from the pond,
    # then out of keep_out on the way and in the hold at the target
    flown = path.extended_into_hold(250.0)
    assert nofly.area.distance(shapely.LineString(flown)) > 35.0
    assert nofly.clear(flown[len(path.waypoints) - 60:])
    # heading straight at the region a turn radius away, nothing keeps out: a fault, not a guess
    assert planner.plan_from_here((375.0, 400.0, SOUTH), (375.0, 475.0), None) is None


def test_a_miss_heading_at_a_region_is_flown_out_of_not_a_fault():
    # The MAVLink vehicle's re-plan after a miss (runtime.mavlink.avoiding), from where SITL was when no
    # path was left: it flies the hold and the path on, and past the target the hold (not the straight on).
    from runtime.mavlink.avoiding import AvoidingReturn
    from runtime.vehicle import Pose

    nofly, planner = _pond_planner()
    flown, faults = [], []

    class Steering:
        def _fly(self, path):
            flown.append((path, path.extended(250.0)))

    class Vehicle(AvoidingReturn, Steering):
        _fault = None

        def _set_fault(self, error):
            faults.append(error)
            self._fault = error

    v = Vehicle()
    v.avoid, v.target_xy, v._pose = planner, (375.0, 125.0), Pose(274.0, 394.0, math.radians(90.0 - 181.7))
    v._replan()
    assert faults == [] and len(flown) == 1
    path, carrot_path = flown[0]
    assert path.word.startswith("hold+") and np.allclose(carrot_path, path.extended_into_hold(250.0))
    assert nofly.area.distance(shapely.LineString(carrot_path)) > 35.0
    v._pose = Pose(375.0, 400.0, SOUTH)   # a turn radius from the pond, heading at it: no way out
    v.target_xy = (375.0, 475.0)
    v._replan()
    assert len(faults) == 1 and "no path" in str(faults[0])
    # until the plan raises it, the next positions' misses do not plan again
    class Refuses:
        def plan_from_here(self, *args):
            raise AssertionError("planned again")

    v.avoid = Refuses()
    v._replan()
    assert len(faults) == 1


def test_the_carrot_does_not_jump_onto_the_extension_the_path_crosses():
    # SITL: a path that loops round to arrive heading south crosses its own extension; the projection
    # jumped there (along 120 -> 448 m) and the carrot led the aircraft along it into the pond.
    from runtime.mavlink.guidance import Carrot

    path = plan_path((257.75, 465.77, 0.37), (375.0, 475.0), 50.0, SOUTH)
    c = Carrot(path.extended(250.0), 125.0, 50.0)
    for x, y in path.waypoints[:11]:
        c.project(float(x), float(y))
    # the positions SITL reported there, 2 m off the path and 0.7 m from the extension at the crossing
    for x, y in [(369.2, 439.2), (370.9, 438.7), (372.6, 438.1), (374.3, 437.5), (376.0, 437.0), (377.7, 436.4),
                 (379.4, 435.9), (381.1, 435.3), (382.8, 434.8)]:
        assert c.project(x, y) < path.length - 100.0


def test_locations_next_to_and_cut_off_by_no_fly_are_not_offered(tmp_path):
    from iterplan_compiler.compile import compile_task
    from iterplan_compiler.task import load_task_file

    plan = compile_task(load_task_file(_write(tmp_path, COVER))).plan
    loc = Locations.from_plan(plan)
    assert loc.no_fly_cells == 6 and loc.n == 12 * 16 - 6
    r, c = np.divmod(loc.cell, 16)
    assert not ((r >= 5) & (r <= 6) & (c >= 6) & (c <= 8)).any()


# ---- missions on the kinematic simulator ------------------------------------------------------------


def test_cover_round_a_pond_covers_every_reachable_cell(run_cli, tmp_path):
    code, out, rundir = _sim(run_cli, tmp_path, COVER)
    assert code == 0, out
    _assert_track_outside(rundir)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done" and summary["no_fly_cells_dropped"] == 6
    skipped = {tuple(c) for c in summary.get("unreachable_skipped", [])}
    pond = {(r, c) for r in (5, 6) for c in (6, 7, 8)}
    field = {(r, c) for r in range(2, 10) for c in range(2, 14)}
    assert _photo_cells(rundir) == field - pond - skipped
    # only cells right next to the pond, which the arrival along the rows cannot reach, are skipped
    assert skipped <= {(r, c) for r in (4, 7) for c in (6, 7, 8)}
    assert summary["unreachable"] == len(skipped)
    assert any("unreachable_location" in json.loads(line) for line in (rundir / "events.jsonl").read_text()
               .splitlines()) == bool(skipped)


def test_patrol_round_a_wall_between_its_cells(run_cli, tmp_path):
    code, out, rundir = _sim(run_cli, tmp_path, PATROL, "--until", "900")
    assert code == 0, out
    _assert_track_outside(rundir)
    arrivals = [(e["loc"]["row"], e["loc"]["col"]) for e in map(json.loads, (rundir / "events.jsonl").read_text()
                .splitlines()) if e.get("label") == "arrived"]
    assert arrivals.count((3, 2)) >= 4 and arrivals.count((3, 11)) >= 4
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["detours"] > 0 and summary["unreachable"] == 0


def test_the_way_home_goes_round_a_block(run_cli, tmp_path):
    code, out, rundir = _sim(run_cli, tmp_path, HOME)
    assert code == 0, out
    plan = _assert_track_outside(rundir)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done"
    assert _photo_cells(rundir) == {(r, c) for r in (8, 9, 10) for c in (9, 10, 11)}
    # it landed at home: the last track point is over home
    x, y = _track_xy(rundir, plan)
    hx, hy = plan.workspace.grid.to_local(plan.vehicle.home.lat, plan.vehicle.home.lon)
    assert math.hypot(x[-1] - hx, y[-1] - hy) < 2.5 * plan.vehicle.min_turn_radius


def test_irregular_field_with_a_no_fly_hole(run_cli, tmp_path):
    code, out, rundir = _sim(run_cli, tmp_path, FIELD)
    assert code == 0, out
    plan = _assert_track_outside(rundir)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done"
    loc = Locations.from_plan(plan)
    offered = {tuple(map(int, divmod(int(c), plan.workspace.grid.cols))) for c in loc.cell}
    skipped = {tuple(c) for c in summary.get("unreachable_skipped", [])}
    assert _photo_cells(rundir) == offered - skipped
    assert summary["no_fly_cells_dropped"] > 0 and summary["photos"] == loc.n - len(skipped)


def test_without_the_region_the_same_task_flies_straight(run_cli, tmp_path):
    # the twin the overhead is measured against: the same cells, the old behaviour
    code, out, rundir = _sim(run_cli, tmp_path, without_no_fly(HOME), name="free")
    assert code == 0, out
    summary = json.loads((rundir / "summary.json").read_text())
    assert "detours" not in summary and summary["outcome"] == "done"


# ---- the sorter: best-first by flown length -------------------------------------------------------------


def _iterator(n=400, seed=3):
    from runtime.iterator import Iterator
    from runtime.sorters import make_sorter

    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 2000, n).astype(np.float32)
    y = rng.uniform(0, 2000, n).astype(np.float32)
    sorter = make_sorter("distance", x=x, y=y, rho=50.0, arrival_heading=None)
    return Iterator(n, sorter, (1000.0, 1000.0, 0.0)), sorter


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_best_first_offers_the_least_flown_length_exactly(seed):
    it, sorter = _iterator(seed=seed)
    pose = it.pose
    bound = lambda i: float(sorter.lengths(np.array([i]), pose)[0])
    rng = np.random.default_rng(seed)
    penalty = np.where(rng.random(it.n_locations) < 0.3, rng.uniform(0, 800, it.n_locations), 0.0)
    penalty[rng.random(it.n_locations) < 0.05] = np.inf   # unreachable
    cost = lambda i: bound(i) + penalty[i]
    remaining = np.flatnonzero(~it.done)
    brute = {int(i): cost(int(i)) for i in remaining}
    unreachable = it.best_first(cost, bound, limit=10**6)
    finite = {i: c for i, c in brute.items() if np.isfinite(c) and i not in unreachable}
    assert it.next is not None and brute[it.next] == min(finite.values())
    assert all(np.isinf(brute[i]) for i in unreachable) and all(it.done[i] for i in unreachable)
    # the held candidates are back: every other location still remains
    assert it.remaining_count == it.n_locations - 1 - len(unreachable)


def test_best_first_without_penalties_keeps_the_order():
    it, sorter = _iterator()
    first = it.next
    bound = lambda i: float(sorter.lengths(np.array([i]), it.pose)[0])
    assert it.best_first(bound, bound) == [] and it.next == first


# ---- missions on the built-in MAVLink simulator (fly --sim) ------------------------------------------


def _fly(run_cli, tmp_path, text, name="task"):
    task = _write(tmp_path, text, name)
    rundir = tmp_path / f"fly_{name}"
    code, out, err = run_cli("fly", task, "--sim", "-o", rundir, "--quiet")
    return code, out + err, rundir


def _assert_flight_outside(rundir):
    """Every position the autopilot reported (flight.tlog: after the plan too, the landing included)."""
    reported, inside = positions_inside(rundir, _plan(rundir))
    assert reported > 100
    assert inside == 0, f"{inside} reported positions inside a no-fly region"


def test_fly_sim_covers_round_a_pond(run_cli, tmp_path):
    code, out, rundir = _fly(run_cli, tmp_path, COVER)
    assert code == 0, out
    _assert_track_outside(rundir)
    _assert_flight_outside(rundir)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done"
    skipped = {tuple(c) for c in summary.get("unreachable_skipped", [])}
    pond = {(r, c) for r in (5, 6) for c in (6, 7, 8)}
    field = {(r, c) for r in range(2, 10) for c in range(2, 14)}
    assert _photo_cells(rundir) == field - pond - skipped
    # the MAVLink vehicle's larger clearance costs the cells round the pond, not the field
    assert len(skipped) <= 24


def test_fly_sim_goes_home_round_a_block(run_cli, tmp_path):
    code, out, rundir = _fly(run_cli, tmp_path, HOME)
    assert code == 0, out
    _assert_track_outside(rundir)
    _assert_flight_outside(rundir)
    summary = json.loads((rundir / "summary.json").read_text())
    assert summary["outcome"] == "done" and "aircraft: landed" in out
    assert _photo_cells(rundir) == {(r, c) for r in (8, 9, 10) for c in (9, 10, 11)}


def test_fly_sim_patrols_round_a_wall_and_comes_home_round_it(run_cli, tmp_path):
    # one round of the patrol, then home: ArduPlane's own way home (straight) crosses the wall
    code, out, rundir = _fly(run_cli, tmp_path, PATROL)
    assert code == 0, out
    assert "aircraft: landed" in out
    _assert_flight_outside(rundir)
    arrivals = {(e["loc"]["row"], e["loc"]["col"]) for e in map(json.loads, (rundir / "events.jsonl").read_text()
                .splitlines()) if e.get("label") == "arrived"}
    assert arrivals == {(3, 2), (3, 11)}
