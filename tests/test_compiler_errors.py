"""Bad input: one clear message with file:line:column, the document path and what
was expected; exit code 2; no traceback; nothing written."""

from __future__ import annotations

import re

import pytest

from conftest import TASKS

BASE = (TASKS / "fire_patrol.yaml").read_text()


def mutate(old: str, new: str) -> str:
    """The fire patrol task with one line changed (the old line must exist)."""
    lines = BASE.splitlines()
    hits = [i for i, line in enumerate(lines) if line.strip().startswith(old)]
    assert len(hits) == 1, old
    lines[hits[0]] = new
    return "\n".join(lines) + "\n"


CASES = {
    # name: (task text, expected line, message pattern)
    "malformed_yaml": ("pattern: fire_patrol\nname: [x\n", 3, r"malformed YAML: .*expected ',' or ']'"),
    "unknown_pattern": (mutate("pattern:", "pattern: fire_patrl"), 3,
                        r"unknown pattern 'fire_patrl' \(expected one of: cover, .*fire_patrol.*\) \(at pattern\)"),
    "missing_key": (mutate("speed:", ""), 25, r"missing key 'speed' \(at vehicle\)"),
    "extra_key": (mutate("speed:", "  speed: 17\n  sped: 3"), 25,
                  r"unknown key 'sped' \(expected one of: .*speed.*\) \(at vehicle.sped\)"),
    "mistyped_key": (mutate("rows: 7", "    rows: seven"), 10,
                     r"expected an integer, got 'seven' \(at workspace.grid.rows\)"),
    "negative_speed": (mutate("speed:", "  speed: -5"), 24, r"expected a number > 0, got -5 \(at vehicle.speed\)"),
    "empty_region": (mutate("cells: [[2, 2]", "    cells: []"), 15,
                     r"empty region: expected at least one cell \(at regions.patrol_area.cells\)"),
    "open_polygon": (mutate("cells: [[2, 2]", "    polygon: [[-35.3648, 149.1632], [-35.3640, 149.1632], "
                            "[-35.3640, 149.1640], [-35.3648, 149.1640]]"), 15,
                     r"open polygon: expected the last point to repeat the first .*\(at regions.patrol_area.polygon\)"),
    "region_cell_outside": (mutate("cells: [[2, 2]", "    cells: [[2, 2], [9, 1]]"), 15,
                            r"cell \[9, 1\] is outside the workspace \(the workspace has rows 0..6 and cols 0..6\) "
                            r"\(at regions.patrol_area.cells\[1\]\)"),
    "scenario_cell_outside": (mutate("scenario:", "    scenario: {cells: [[5, 7]]}"), 20,
                              r"cell \[5, 7\] is outside the workspace .*\(at sensors.fire.scenario.cells\[0\]\)"),
    "unreadable_geojson": (mutate("cells: [[2, 2]", "    geojson: nofile.geojson"), 15,
                           r"cannot read GeoJSON file 'nofile.geojson': .*\(at regions.patrol_area.geojson\)"),
    "wrong_sensor_kind": (mutate("patrol: {about: next", "  patrol: {about: current, region: patrol_area}"), 17,
                          r"sensor 'patrol' must be about: next .* got about: current \(at sensors.patrol.about\)"),
    "unknown_region": (mutate("patrol: {about: next", "  patrol: {about: next, region: patrl}"), 17,
                       r"unknown region 'patrl' \(regions: patrol_area\) \(at sensors.patrol.region\)"),
    "bad_enum": (mutate("sorter:", "  sorter: nearest"), 31,
                 r"expected one of distance, euclidean, random, last, given, got 'nearest' \(at iterator.sorter\)"),
    "duplicate_key": (mutate("name:", "name: fire_patrol\nname: again"), 5, r"duplicate key 'name' \(at name\)"),
    "reserved_label": (mutate("patrol: {about: next", "  patrol: {about: next, region: patrol_area, label: target}"),
                       17, r"label 'target' is a word MTSA reserves"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_located_message(case, tmp_path, run_cli):
    text, line, pattern = CASES[case]
    (tmp_path / "task.yaml").write_text(text)
    code, out, err = run_cli("compile", "task.yaml", "-o", "out", cwd=tmp_path)
    assert code == 2
    assert "Traceback" not in err and out == ""
    assert len(err.strip().splitlines()) == 1, err
    m = re.match(r"error: task\.yaml:(\d+):(\d+): (.*)$", err.strip())
    assert m, err
    assert int(m.group(1)) == line, err
    assert re.search(pattern, m.group(3)), err
    assert not (tmp_path / "out").exists(), "nothing is written on bad input"


def test_malformed_geojson_points_into_the_geojson_file(tmp_path, run_cli):
    (tmp_path / "area.geojson").write_text('{"type": "Polygon",\n "coordinates": [[[149.1, -35.3],\n')
    (tmp_path / "task.yaml").write_text(mutate("cells: [[2, 2]", "    geojson: area.geojson"))
    code, _, err = run_cli("validate", "task.yaml", cwd=tmp_path)
    assert code == 2
    assert re.match(r"error: .*area\.geojson:3:1: malformed GeoJSON", err), err


def test_geojson_that_is_not_one_polygon(tmp_path, run_cli):
    (tmp_path / "area.geojson").write_text('{"type": "Point", "coordinates": [149.1, -35.3]}')
    (tmp_path / "task.yaml").write_text(mutate("cells: [[2, 2]", "    geojson: area.geojson"))
    code, _, err = run_cli("validate", "task.yaml", cwd=tmp_path)
    assert code == 2 and "expected GeoJSON holding exactly one Polygon" in err


def test_open_geojson_ring(tmp_path, run_cli):
    (tmp_path / "area.geojson").write_text(
        '{"type": "Polygon", "coordinates": [[[149.163, -35.365], [149.165, -35.365], [149.165, -35.364],'
        ' [149.163, -35.364]]]}')
    (tmp_path / "task.yaml").write_text(mutate("cells: [[2, 2]", "    geojson: area.geojson"))
    code, _, err = run_cli("validate", "task.yaml", cwd=tmp_path)
    assert code == 2 and "open polygon" in err


def test_geojson_region_and_workspace(tmp_path, run_cli):
    ring = "[[149.1630, -35.3650], [149.1670, -35.3650], [149.1670, -35.3585], [149.1630, -35.3585], [149.1630, -35.3650]]"
    (tmp_path / "area.geojson").write_text('{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [' + ring + ']}}')
    text = BASE.replace("""  grid:
    origin: {lat: -35.3650, lon: 149.1630}   # south-west corner, near ArduPilot SITL's home
    cell_size: 50                             # metres
    rows: 7                                   # row 0 = "7" ... row 6 = "1" (north is up)
    cols: 7                                   # col 0 = "A" ... col 6 = "G"
    heading: 90                               # columns run east, rows run north
""", "  geojson: area.geojson\n  cell_size: 50\n")
    assert "geojson: area.geojson" in text
    (tmp_path / "task.yaml").write_text(text)
    code, out, err = run_cli("compile", "task.yaml", "-o", "out", cwd=tmp_path)
    assert code == 0, err
    import json
    plan = json.loads((tmp_path / "out" / "fire_patrol.plan.json").read_text())
    ws = plan["workspace"]
    assert ws["kind"] == "polygon"
    # about 363 m x 723 m at 50 m cells: a bounding grid of 8 x 15 cells, most centres inside
    assert ws["cols"] == 8 and ws["rows"] == 15, ws
    assert 90 <= ws["locations"] <= 120, ws


def test_ordered_patrol_location_count_is_validated(tmp_path, run_cli):
    base = (TASKS / "ordered_patrol.yaml").read_text()
    many = ", ".join(f"[{i}, {i}]" for i in range(9))
    for locations, expected in ((f"[{many}]", "expected at most 8 items, got 9"),
                                ("[]", "expected at least 1 item, got 0"),
                                ("[[4, 6], [30, 1]]", "cell [30, 1] is outside the workspace")):
        text = base.replace("locations: [[4, 6], [20, 12], [10, 33]]", f"locations: {locations}")
        (tmp_path / "op.yaml").write_text(text)
        code, _, err = run_cli("validate", "op.yaml", cwd=tmp_path)
        assert code == 2, err
        assert expected in err and "parameters.locations" in err, err


def test_missing_sensor_and_unknown_action(tmp_path, run_cli):
    text = mutate("patrol: {about: next", "")
    (tmp_path / "t.yaml").write_text(text)
    code, _, err = run_cli("validate", "t.yaml", cwd=tmp_path)
    assert code == 2 and "missing sensor 'patrol'" in err
    text = mutate("take_photo:", "  take_photo: {camera: mavlink}\n  drop_water: {}")
    (tmp_path / "t.yaml").write_text(text)
    code, _, err = run_cli("validate", "t.yaml", cwd=tmp_path)
    assert code == 2 and "unknown action 'drop_water'" in err and "(at actions.drop_water)" in err


def test_unreadable_task_file(tmp_path, run_cli):
    code, _, err = run_cli("validate", "nothere.yaml", cwd=tmp_path)
    assert code == 2 and "nothere.yaml: cannot read the file" in err
