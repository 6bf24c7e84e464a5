"""Each shipped task reaches its goal in simulation, and the run's outputs parse."""

from __future__ import annotations

import json

from runtime.mission import run_mission

from conftest import TASKS
from runtime_helpers import prepared, sim_vehicle


def run(task: str, tmp_path, **kw):
    plan, controller = prepared(TASKS / f"{task}.yaml", tmp_path / "plan")
    vehicle = sim_vehicle(plan)
    # cpu_scale=0: the runtime's own computing time is not charged to the mission clock,
    # so mission times (and Nemo's comings and goings) do not depend on the machine's speed
    kw.setdefault("cpu_scale", 0.0)
    result = run_mission(plan, controller, vehicle, tmp_path / "run", **kw)
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    return plan, result, events


def cells_of(records):
    return [(r["row"], r["col"]) for r in records]


def test_fire_patrol_photographs_exactly_the_fire_cells_it_visits(tmp_path):
    plan, result, events = run("fire_patrol", tmp_path)
    s = result.summary
    assert result.outcome.reason == "done"
    patrol = {tuple(c) for c in plan.regions["patrol_area"].cells}
    fire = {tuple(c) for c in plan.sensors["fire"].scenario.cells}
    arrived = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "arrived"]
    photos = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "take_photo"]
    assert set(arrived) == patrol and len(arrived) == len(patrol)
    assert sorted(photos) == sorted(fire & set(arrived))
    assert s["locations_processed"] == plan.workspace.locations


def test_cover_covers_every_cell_of_its_region_once(tmp_path):
    plan, result, events = run("cover", tmp_path)
    assert result.outcome.reason == "done"
    region = {tuple(c) for c in plan.regions["field"].cells}
    arrived = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "arrived"]
    assert sorted(arrived) == sorted(region)
    labels = [e.get("label") for e in events if "label" in e]
    assert labels[-3:] == ["land", "landed", "end_mission"]
    s = result.summary
    assert s["photos"] == 61 and s["ideal_distance"] > 0 and "overhead_percent" in s


def test_ordered_patrol_visits_in_order(tmp_path):
    plan, result, events = run("ordered_patrol", tmp_path)
    order = [tuple(c) for c in plan.patrol_cells()]
    arrived = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "arrived"]
    assert arrived == order + order[:1]
    assert result.summary["overhead_percent"] > -1.0  # the ideal is a lower bound


def test_search_and_map_maps_the_cells_next_to_the_target(tmp_path):
    plan, result, events = run("search_and_map", tmp_path)
    assert result.outcome.reason == "done"
    seen = [tuple(c) for c in plan.sensors["target"].scenario.cells]
    around = {(r + dr, c + dc) for r, c in seen for dr in (-1, 0, 1) for dc in (-1, 0, 1)}
    photos = [(e["loc"]["row"], e["loc"]["col"]) for e in events if e.get("label") == "take_photo"]
    assert sorted(photos) == sorted(around)
    assert [e["label"] for e in events if e.get("label") in ("map_mode", "land", "landed")] == \
        ["map_mode", "land", "landed"]


def test_find_nemo_photographs_nemo_while_it_is_there(tmp_path):
    from runtime.sensors import build_sensors
    from runtime.workspace import Locations

    plan, result, events = run("find_nemo", tmp_path)
    loc = Locations.from_plan(plan)
    nemo = build_sensors(plan, loc)["nemo"]
    photos = [e for e in events if e.get("label") == "take_photo"]
    assert photos, "the shipped scenario has Nemo in sight at some visit"
    answers = [e for e in events if e.get("label") in ("yes_nemo", "no_nemo")]
    for e in answers:  # every answer is the scenario's truth at that time and place
        assert nemo.answer(e["loc"]["index"], e["t"]) == (e["label"] == "yes_nemo")
    # one photo per sighting, and the UAV leaves only once Nemo is gone
    assert len(photos) == sum(1 for e in answers if e["label"] == "yes_nemo")
    labels = [e.get("label") for e in events if "label" in e]
    for i, label in enumerate(labels):
        if label == "remove_next" and "arrived" in labels[max(0, i - 8):i]:
            last_answer = next(x for x in reversed(labels[:i]) if x in ("yes_nemo", "no_nemo", "arrived"))
            assert last_answer == "no_nemo"


def test_outputs_exist_and_parse(tmp_path):
    plan, result, events = run("fire_patrol", tmp_path)
    rundir = tmp_path / "run"
    assert events[0]["start"] == "fire_patrol" and events[-1]["end"] == "done"
    assert all("pose" in e for e in events)
    gj = json.loads((rundir / "track.geojson").read_text())
    kinds = [f["properties"]["kind"] for f in gj["features"]]
    assert kinds.count("path") == 1 and kinds.count("start") == 1 and kinds.count("photo") == 1
    line = gj["features"][0]["geometry"]["coordinates"]
    assert len(line) > 10 and all(-36 < c[1] < -35 and 149 < c[0] < 150 for c in line)
    assert (rundir / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads((rundir / "summary.json").read_text())
    for key in ("mission_time", "distance", "locations_processed", "go_next", "plan_events",
                "runtime_cpu_seconds", "longest_sort_seconds"):
        assert key in s
    assert s["go_next"] == 6 and s["photos"] == 1


def test_sim_command(tmp_path, run_cli):
    code, out, err = run_cli("sim", TASKS / "cover.yaml", "-o", tmp_path / "r", "--quiet", "--cpu-scale", "0")
    assert code == 0, err
    assert "overhead" in out
    assert {p.name for p in (tmp_path / "r").iterdir()} >= {"events.jsonl", "track.geojson", "track.png",
                                                            "summary.json", "cover.controller.json"}
    code, _, err = run_cli("sim", tmp_path / "nothere.yaml")
    assert code == 2 and "no such task" in err
    code, _, err = run_cli("sim", TASKS / "cover.yaml", "--until", "soon")
    assert code == 2 and "expected 'done' or a mission time" in err


def test_until_a_mission_time(tmp_path, run_cli):
    code, out, err = run_cli("sim", TASKS / "fire_patrol.yaml", "-o", tmp_path / "r", "--until", "30", "--quiet",
                              "--cpu-scale", "0")
    assert code == 0, err
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["outcome"] == "time" and 30 <= s["mission_time"] < 32
