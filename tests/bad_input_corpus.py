"""The bad-input corpus: each case is files to write, a command, its exit code and a message fragment.

``test_bad_input_corpus.py`` runs every case through the real command line (in
process) and checks the exit code, the fragment and that no traceback escaped.
Cases are grouped by what they harden: numbers and ranges, sizes and shapes of
files, labels, plans, controllers and journals, outputs, hooks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

TASKS = Path(__file__).resolve().parents[1] / "tasks"
FIRE = (TASKS / "fire_patrol.yaml").read_text()
COVER = (TASKS / "cover.yaml").read_text()
SEARCH = (TASKS / "search_and_map.yaml").read_text()


@dataclass
class Case:
    """One bad input and what the command line must answer."""

    name: str
    files: dict            # relative path -> text (str) or bytes; "FIFO" makes a named pipe
    args: tuple            # the command line after `iterplan`
    code: int              # the expected exit code
    fragment: str          # a piece of the expected message
    env: dict = field(default_factory=dict)


def fire(old: str, new: str, text: str = FIRE) -> str:
    """``text`` (default the fire patrol task) with the one line starting with ``old`` replaced by ``new``."""
    lines = text.splitlines()
    hits = [i for i, line in enumerate(lines) if line.strip().startswith(old)]
    assert len(hits) == 1, old
    lines[hits[0]] = new
    return "\n".join(lines) + "\n"


def task(text: str, fragment: str, code: int = 2, command: str = "validate", env=None, extra=None) -> tuple:
    """A case on one task file ``t.yaml`` (plus ``extra`` files)."""
    return ({"t.yaml": text, **(extra or {})}, (command, "t.yaml"), code, fragment, env or {})


ALIAS_BOMB = "".join(
    f"{a}: &{a} [{', '.join([f'*{p}'] * 9 if p else ['lol'] * 9)}]\n"
    for p, a in zip([None, "a", "b", "c", "d", "e", "f", "g", "h"], "abcdefghi"))

SQUARE = ("[[149.1630, -35.3650], [149.1670, -35.3650], [149.1670, -35.3585], [149.1630, -35.3585], "
          "[149.1630, -35.3650]]")
GEO_TASK = fire("cells: [[2, 2]", "    geojson: area.geojson")

_NUMBERS = {
    "nan_altitude": task(fire("altitude:", "  altitude: .nan"), "expected a finite number, got .nan (at vehicle.altitude)"),
    "inf_speed": task(fire("speed:", "  speed: .inf"), "expected a finite number, got .inf (at vehicle.speed)"),
    "minus_inf_lat": task(fire("home:", "  home: {lat: -.inf, lon: 149.1630, heading: 90}"),
                          "expected a finite number, got -.inf (at vehicle.home.lat)"),
    "nan_origin": task(fire("origin:", "    origin: {lat: .NaN, lon: 149.1630}"),
                       "expected a finite number, got .NaN (at workspace.grid.origin.lat)"),
    "nan_cell_size": task(fire("cell_size:", "    cell_size: .nan"), "finite number"),
    "nan_heading": task(fire("heading: 90 ", "    heading: .nan"), "finite number"),
    "nan_rate": task(fire("scenario:", "    scenario: {cells: [[5, 1]], appear_rate: .nan}"), "finite number"),
    "nan_period": task(fire("about: current", "    about: current\n    period: .nan"), "finite number"),
    "nan_polygon_point": task(fire("cells: [[2, 2]", "    polygon: [[.nan, 149.1632], [-35.364, 149.1632], "
                                   "[-35.364, 149.164], [.nan, 149.1632]]"), "finite number"),
    "rows_1e23": task(fire("rows: 7 ", "    rows: 1e23"), "expected a number <= 100000000, got 1e+23 (at workspace.grid.rows)"),
    "rows_huge_int": task(fire("rows: 7 ", "    rows: 100000000000000000000000"),
                          "expected a number <= 100000000"),
    "cells_over_cap": task(fire("rows: 7 ", "    rows: 100000").replace("cols: 7 ", "cols: 100000 "),
                           "more than the cap of 1e+08"),
    "cells_over_lowered_cap": task(FIRE, "7 x 7 = 49 cells, more than the cap of 40", env={"ITERPLAN_MAX_CELLS": "40"}),
    "cap_env_not_a_number": task(FIRE, "ITERPLAN_MAX_CELLS='many': expected a positive integer",
                                 env={"ITERPLAN_MAX_CELLS": "many"}),
    "speed_too_fast": task(fire("speed:", "  speed: 1.0e300"), "expected a number <= 200, got 1e+300 (at vehicle.speed)"),
    "altitude_too_high": task(fire("altitude:", "  altitude: 50000"), "expected a number <= 10000"),
    "turn_radius_huge": task(fire("min_turn_radius:", "  min_turn_radius: 1e9"), "expected a number <= 100000"),
    "cell_size_huge": task(fire("cell_size:", "    cell_size: 1e9"), "expected a number <= 100000"),
    "acceptance_zero": task(fire("altitude:", "  altitude: 100\n  acceptance_radius: 0"), "expected a number > 0"),
    "lat_out_of_range": task(fire("home:", "  home: {lat: 95, lon: 149.1630, heading: 90}"), "expected a number <= 90"),
    "heading_out_of_range": task(fire("heading: 90 ", "    heading: 720"), "expected a number <= 360"),
    "polygon_lat_out_of_range": task(fire("cells: [[2, 2]", "    polygon: [[-135.3648, 149.1632], [-35.3640, 149.1632], "
                                          "[-35.3640, 149.1640], [-135.3648, 149.1632]]"), "expected a number >= -90"),
    "cell_index_huge": task(fire("scenario:", "    scenario: {cells: [[5, 100000000000000000000000]]}"),
                            "expected a number <= 100000000"),
    "negative_seed": task(fire("sorter:", "  sorter: random\n  seed: -1"), "expected a number >= 0, got -1 (at iterator.seed)"),
    "rate_too_high": task(fire("scenario:", "    scenario: {cells: [[5, 1]], disappear_rate: 1e6}"),
                          "expected a number <= 1000"),
    "period_too_long": task(fire("about: current", "    about: current\n    period: 1e7"), "expected a number <= 86400"),
    "rows_float_fraction": task(fire("rows: 7 ", "    rows: 7.5"), "expected an integer, got 7.5"),
    "polygon_vertices_over_cap": task(fire("cells: [[2, 2]", "    polygon: [[-35.3648, 149.1632], [-35.3640, 149.1632], "
                                           "[-35.3640, 149.1640], [-35.3648, 149.1632]]"),
                                      "the polygon has 4 points, more than the cap of 3", env={"ITERPLAN_MAX_VERTICES": "3"}),
    "geojson_vertices_over_cap": task(GEO_TASK, "more than the cap of 4", env={"ITERPLAN_MAX_VERTICES": "4"},
                                      extra={"area.geojson": '{"type": "Polygon", "coordinates": [' + SQUARE + "]}"}),
    "geojson_nan": task(GEO_TASK, "malformed GeoJSON", extra={
        "area.geojson": '{"type": "Polygon", "coordinates": [[[NaN, -35.3650], [149.1670, -35.3650], '
                        '[149.1670, -35.3585], [NaN, -35.3650]]]}'}),
    "geojson_infinity": task(GEO_TASK, "malformed GeoJSON", extra={
        "area.geojson": '{"type": "Polygon", "coordinates": [[[Infinity, -35.3650], [149.1670, -35.3650], '
                        '[149.1670, -35.3585], [Infinity, -35.3650]]]}'}),
    "geojson_string_coordinate": task(GEO_TASK, "malformed GeoJSON Polygon", extra={
        "area.geojson": '{"type": "Polygon", "coordinates": [[["149.1630", -35.3650], [149.1670, -35.3650], '
                        '[149.1670, -35.3585], ["149.1630", -35.3650]]]}'}),
    "geojson_lon_out_of_range": task(GEO_TASK, "longitudes in -180..180", extra={
        "area.geojson": '{"type": "Polygon", "coordinates": [[[349.1630, -35.3650], [149.1670, -35.3650], '
                        '[149.1670, -35.3585], [349.1630, -35.3650]]]}'}),
    "geojson_workspace_tiny_cells": task(
        FIRE.replace("""  grid:
    origin: {lat: -35.3650, lon: 149.1630}   # south-west corner, near ArduPilot SITL's home
    cell_size: 50                             # metres
    rows: 7                                   # row 0 = "7" ... row 6 = "1" (north is up)
    cols: 7                                   # col 0 = "A" ... col 6 = "G"
    heading: 90                               # columns run east, rows run north
""", "  geojson: area.geojson\n  cell_size: 0.01\n"),
        "the polygon's bounding grid has", extra={"area.geojson": '{"type": "Polygon", "coordinates": [' + SQUARE + "]}"}),
}

_SIZES = {
    "alias_bomb": task(ALIAS_BOMB, "alias bomb"),
    "recursive_alias": task("a: &a [*a]\n", "an alias contains itself"),
    "deep_nesting": task("a: " + "[" * 200 + "]" * 200 + "\n", "levels deep"),
    "fifo_task": ({"t.yaml": "FIFO"}, ("validate", "t.yaml"), 2, "it is a FIFO (named pipe), expected a regular file", {}),
    "device_task": ({}, ("validate", "/dev/zero"), 2, "/dev/zero: cannot read the file: it is a device", {}),
    "directory_task": ({"d/x": ""}, ("compile", "d/.", "-o", "out"), 2, "is a directory", {}),
    "task_over_size_limit": task(FIRE, "larger than the limit of 100 bytes (set ITERPLAN_MAX_TASK_BYTES to raise it)",
                                 env={"ITERPLAN_MAX_TASK_BYTES": "100"}),
    "task_not_utf8": ({"t.yaml": b"pattern: fire_patrol\nname: \xff\xfe\n"}, ("validate", "t.yaml"), 2,
                      "not UTF-8 text", {}),
    "geojson_fifo": task(GEO_TASK, "cannot read GeoJSON file 'area.geojson': it is a FIFO", extra={"area.geojson": "FIFO"}),
    "geojson_device": task(fire("cells: [[2, 2]", "    geojson: /dev/zero"),
                           "cannot read GeoJSON file '/dev/zero': it is a device"),
    "geojson_over_size_limit": task(GEO_TASK, "larger than the limit of 10 bytes", env={"ITERPLAN_MAX_GEOJSON_BYTES": "10"},
                                    extra={"area.geojson": '{"type": "Polygon", "coordinates": [' + SQUARE + "]}"}),
    "geojson_deep": task(GEO_TASK, "malformed GeoJSON", extra={"area.geojson": "[" * 100000 + "]" * 100000}),
    "yaml_python_tag": task("pattern: !!python/object:os.system {}\n", "malformed YAML"),
    "yaml_bad_timestamp_tag": task(fire("name:", "name: !!timestamp notatime"), "malformed YAML"),
    "yaml_two_documents": task(FIRE + "---\n" + FIRE, "malformed YAML"),
    "yaml_not_a_mapping": task("- a\n- b\n", "expected a mapping of task keys"),
    "empty_task": task("", "the file is empty"),
}

CASES: dict[str, tuple] = {**_NUMBERS, **_SIZES}

NEMO = (TASKS / "find_nemo.yaml").read_text()
_LABELS = {
    f"label_{stem}": task(fire("fire:", f"  fire:\n    label: {stem}"), f"makes the label '{label}', which the plan reserves")
    for stem, label in (("arrived", "arrived"), ("takeoff", "takeoff"), ("land", "land"), ("landed", "landed"),
                        ("go_next", "go_next"), ("has_next", "has_next"), ("next", "yes_next"),
                        ("end_mission", "end_mission"), ("airborne", "airborne"), ("loiter", "loiter"),
                        ("remove_next", "remove_next"), ("take_photo", "take_photo"))
}
_LABELS.update({
    "label_iterator_answer_via_next_sensor": task(
        fire("patrol: {about: next", "  patrol: {about: next, region: patrol_area, label: p}").replace(
            "  fire:\n", "  fire:\n    label: next_p\n"),
        "makes the label 'yes_next_p', which sensor 'patrol' (label 'p') also makes"),
    "label_current_sensor_spelling_a_next_one": task(
        SEARCH.replace("  target:\n", "  target:\n    label: next_adj\n").replace(
            "adjacent: {about: next, adjacent_to: target}", "adjacent: {about: next, adjacent_to: target, label: adj}"),
        "which sensor"),
    "label_map_mode_extra": task(SEARCH.replace("  target:\n", "  target:\n    label: map_mode\n"),
                                 "makes the label 'map_mode', which the plan reserves (pattern search_and_map's label)"),
    "label_nemo_arrived": task(NEMO.replace("  nemo:\n", "  nemo:\n    label: arrived\n"), "which the plan reserves"),
    "label_nemo_same_as_interest": task(
        NEMO.replace("  nemo:\n", "  nemo:\n    label: next_x\n").replace(
            "interest: {about: next, region: islands}", "interest: {about: next, region: islands, label: x}"),
        "also makes"),
})
CASES.update(_LABELS)

_FOUND_BY_FUZZING = {
    # atheris, fuzz/fuzz_task_loader.py: an integer key in a flow mapping crashed the schema message
    "integer_key": task("pattern: fire_patrol\nworkspace:\n  grid:\n    origin: {lat: -35.3650,1630, heading: 90}\n",
                        "expected a name as the key, got 1630"),
    "float_key": task("pattern: fire_patrol\n1.5: x\n", "expected a name as the key, got 1.5"),
    "null_key": task("pattern: fire_patrol\n~: x\n", "expected a name as the key, got None"),
}
CASES.update(_FOUND_BY_FUZZING)


def _compiled_fire():
    """The fire patrol task's plan (as JSON data) and spec text, compiled in process."""
    import json

    from iterplan_compiler.compile import compile_task
    from iterplan_compiler.task import load_task_text

    compiled = compile_task(load_task_text(FIRE, "fire_patrol.yaml", TASKS))
    return json.loads(compiled.plan.dumps()), compiled.spec_text


PLAN, SPEC = _compiled_fire()


def plan_case(change, fragment: str, raw: str | None = None) -> tuple:
    """`sim d`, the folder holding the fire patrol spec and a plan changed by ``change`` (or ``raw`` text)."""
    import copy
    import json

    doc = copy.deepcopy(PLAN)
    if change is not None:
        change(doc)
    text = raw if raw is not None else json.dumps(doc)
    return ({"d/fire_patrol.plan.json": text, "d/fire_patrol.lts": SPEC},
            ("sim", "d", "--until", "10", "-o", "out"), 2, fragment, {})


def ctrl_doc(**controller) -> str:
    import json

    c = {"initial": 0, "states": 2, "alphabet": ["has_next", "yes_next"], "controllable": ["has_next"],
         "transitions": [[0, "has_next", 1], [1, "yes_next", 0]]}
    c.update(controller)
    return json.dumps({"format": "iterplan-controller/1", "verdict": "realizable", "spec_sha256": "",
                       "controller": {k: v for k, v in c.items() if v is not None}})


def ctrl_case(text: str, fragment: str) -> tuple:
    """`check s.lts --with c.json` on the fire patrol spec and a hand-made controller file."""
    return ({"s.lts": SPEC, "c.json": text}, ("check", "s.lts", "--with", "c.json"), 2, fragment, {})


HOOKED = FIRE.replace("    scenario: {cells: [[5, 1]]}   # fire at B2", "    hook: 'evil_hook:fire'")

_FILES = {
    "plan_missing_key": plan_case(lambda d: d["vehicle"].pop("speed"), "missing key 'speed' (at vehicle)"),
    "plan_speed_string": plan_case(lambda d: d["vehicle"].update(speed="fast"),
                                   "expected a number, got 'fast' (at vehicle.speed)"),
    "plan_nan": plan_case(None, "malformed JSON", raw='{"format": NaN}'),
    "plan_not_json": plan_case(None, "malformed JSON", raw="plan: yes\n"),
    "plan_deep": plan_case(None, "malformed JSON", raw="[" * 100000 + "]" * 100000),
    "plan_wrong_format": plan_case(lambda d: d.update(format="iterplan-plan/99"), "format"),
    "plan_unknown_no_fly": plan_case(lambda d: d.update(no_fly=["nowhere"]), "unknown region 'nowhere'"),
    "plan_sensor_label_unbound": plan_case(lambda d: d["sensors"]["fire"]["labels"].update(no="zzz"),
                                           "is not bound to that sensor"),
    "plan_fifo": ({"d/fire_patrol.plan.json": "FIFO", "d/fire_patrol.lts": SPEC},
                  ("sim", "d", "-o", "out"), 2, "it is a FIFO", {}),
    "spec_fifo": ({"d/fire_patrol.plan.json": __import__("json").dumps(PLAN), "d/fire_patrol.lts": "FIFO"},
                  ("sim", "d", "-o", "out"), 2, "it is a FIFO", {}),
    "spec_missing": ({"d/fire_patrol.plan.json": __import__("json").dumps(PLAN)}, ("sim", "d", "-o", "out"), 2,
                     "no fire_patrol.lts, the spec to check the controller against", {}),
    "spec_edited": ({"d/fire_patrol.plan.json": __import__("json").dumps(PLAN),
                     "d/fire_patrol.lts": SPEC + "\n// edited\n"}, ("sim", "d", "-o", "out"), 2,
                    "come from different compilations", {}),
    "two_plans": ({"d/a.plan.json": "{}", "d/b.plan.json": "{}"}, ("sim", "d", "-o", "out"), 2,
                  "expected exactly one NAME.plan.json, found 2", {}),
    "ctrl_bad_state": ctrl_case(ctrl_doc(transitions=[[1000000, "has_next", 0]]), "bad transition [1000000"),
    "ctrl_missing_key": ctrl_case(ctrl_doc(transitions=None), "missing key 'transitions'"),
    "ctrl_not_json": ctrl_case("{", "cannot read the controller"),
    "ctrl_deep": ctrl_case("[" * 100000, "cannot read the controller"),
    "ctrl_fifo": ctrl_case("FIFO", "it is a FIFO"),
    "ctrl_initial_out_of_range": ctrl_case(ctrl_doc(initial=7), "bad initial state 7"),
    "ctrl_label_not_in_alphabet": ctrl_case(ctrl_doc(transitions=[[0, "fly_away", 1]]), "bad transition"),
    "ctrl_states_zero": ctrl_case(ctrl_doc(states=0), "expected at least one state"),
    "ctrl_given_to_sim_fails_check": ({"t.yaml": FIRE, "c.json": ctrl_doc()},
                                      ("sim", "t.yaml", "--controller", "c.json", "-o", "out"), 2, "", {}),
    "fly_speedup_zero": ({"t.yaml": FIRE}, ("fly", "t.yaml", "--sim", "--speedup", "0", "-o", "out"), 2,
                         "expected a finite number > 0", {}),
    "fly_speedup_nan": ({"t.yaml": FIRE}, ("fly", "t.yaml", "--sim", "--speedup", "nan", "-o", "out"), 2,
                        "expected a finite number > 0", {}),
    "sim_cpu_scale_inf": ({"t.yaml": FIRE}, ("sim", "t.yaml", "--cpu-scale", "inf", "-o", "out"), 2,
                          "expected a finite number >= 0", {}),
    "sim_until_negative": ({"t.yaml": FIRE}, ("sim", "t.yaml", "--until", "-5", "-o", "out"), 2,
                           "expected 'done' or a mission time", {}),
    "sim_until_nan": ({"t.yaml": FIRE}, ("sim", "t.yaml", "--until", "nan", "-o", "out"), 2,
                      "expected 'done' or a mission time", {}),
    "sim_hook_not_allowed": ({"t.yaml": HOOKED, "evil_hook.py": "raise SystemExit('imported!')\n"},
                             ("sim", "t.yaml", "-o", "out"), 2, "give --allow-hooks to import it", {}),
    "fly_resume_without_journal": ({"t.yaml": FIRE, "r/x": ""},
                                   ("fly", "t.yaml", "--connect", "udp:127.0.0.1:9", "--resume", "r"), 2,
                                   "no journal.json to resume from", {}),
    "compile_file_in_the_way": ({"t.yaml": FIRE, "f": "a file"}, ("compile", "t.yaml", "-o", "f/sub"), 2,
                                "a file is where a folder should be", {}),
}
CASES.update(_FILES)

_SPECS = {
    "synth_spec_fifo": ({"s.lts": "FIFO"}, ("synth", "s.lts", "-o", "out"), 2, "s.lts: cannot read the spec: it is a FIFO", {}),
    "check_spec_fifo": ({"s.lts": "FIFO", "c.json": "{}"}, ("check", "s.lts", "--with", "c.json"), 2, "it is a FIFO", {}),
    "synth_spec_device": ({}, ("synth", "/dev/zero", "-o", "out"), 2, "/dev/zero: cannot read the spec: it is a device", {}),
    "synth_spec_not_utf8": ({"s.lts": b"\xff\xfe"}, ("synth", "s.lts", "-o", "out"), 2, "the spec is not UTF-8 text", {}),
    "synth_task_fifo": ({"t.yaml": "FIFO"}, ("synth", "t.yaml", "-o", "out"), 2, "it is a FIFO", {}),
}
CASES.update(_SPECS)

# hypothesis, tests/test_fuzz_inputs.py: a controller file that calls has_next uncontrollable passed the
# check (which composes transitions, not labels' kinds) and crashed the runtime's skip analysis.
_CTRL_KINDS = {
    "ctrl_controllable_label_dropped": (
        {"t.yaml": FIRE, "c.json": ctrl_doc(controllable=[])},
        ("sim", "t.yaml", "--controller", "c.json", "-o", "out"), 2, "controllable labels are not the spec's", {}),
}
CASES.update(_CTRL_KINDS)
