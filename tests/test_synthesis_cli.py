"""``iterplan synth`` / ``iterplan check``: exit codes, files, JSON format, messages."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from iterplan.commands.synth import check, synth
from iterplan_compiler.fsp import load_spec
from iterplan_compiler.synthesis import check_controller, trace_equivalent
from iterplan_compiler.synthesis.output import read_controller

VECTORS = Path(__file__).resolve().parent / "vectors" / "conformance"
TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture
def runner():
    return CliRunner()


def run(runner, command, *args):
    result = runner.invoke(command, [str(a) for a in args])
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit), \
        result.exception
    return result


def test_synth_realizable_writes_three_files(runner, tmp_path):
    res = run(runner, synth, VECTORS / "firepatrol.lts", "-o", tmp_path)
    assert res.exit_code == 0, res.output
    assert "realizable" in res.output and "601" in res.output and "controller states: 16" in res.output
    for ext in ("json", "lts", "dot"):
        assert (tmp_path / f"C.controller.{ext}").is_file()
    doc = json.loads((tmp_path / "C.controller.json").read_text())
    assert list(doc) == ["format", "verdict", "spec_sha256", "backend", "controller", "stats"]
    assert doc["format"] == "iterplan-controller/1" and doc["verdict"] == "realizable"
    assert doc["backend"] == "builtin" and len(doc["spec_sha256"]) == 64
    c = doc["controller"]
    assert list(c) == ["initial", "states", "alphabet", "controllable", "transitions"]
    assert c["initial"] == 0 and c["states"] == 16
    assert c["alphabet"] == sorted(c["alphabet"]) and set(c["controllable"]) <= set(c["alphabet"])
    assert "hasNext" in c["controllable"] and "yNext" not in c["controllable"]
    assert all(0 <= s < 16 and 0 <= t < 16 and a in c["alphabet"] for s, a, t in c["transitions"])
    assert set(doc["stats"]) == {"plant_states", "game_states", "seconds"}
    assert doc["stats"]["game_states"] == 601
    dot = (tmp_path / "C.controller.dot").read_text()
    assert "style=dashed" in dot and "style=solid" in dot


@pytest.mark.parametrize("vector", ["firepatrol", "t10"])
def test_controller_fsp_file_reloads_with_same_traces(runner, tmp_path, vector):
    assert run(runner, synth, VECTORS / f"{vector}.lts", "--controller", "C", "-o", tmp_path).exit_code == 0
    lts_text = (tmp_path / "C.controller.lts").read_text()
    assert lts_text.count("C = Q0") == 1
    if vector == "t10":
        assert "+{" in lts_text  # b and c are never used, but stay in the alphabet
    reloaded = load_spec(lts_text).lts("C")
    from_json, _, _ = read_controller(tmp_path / "C.controller.json")
    assert trace_equivalent(reloaded, from_json)[0]
    assert reloaded.alphabet == from_json.alphabet


def test_check_accepts_the_synthesised_controller(runner, tmp_path):
    spec = VECTORS / "firepatrol.lts"
    assert run(runner, synth, spec, "-o", tmp_path).exit_code == 0
    res = run(runner, check, spec, "--with", tmp_path / "C.controller.json")
    assert res.exit_code == 0, res.output
    assert "OK" in res.output


def test_check_rejects_a_broken_controller(runner, tmp_path):
    spec = VECTORS / "firepatrol.lts"
    assert run(runner, synth, spec, "-o", tmp_path).exit_code == 0
    path = tmp_path / "C.controller.json"
    doc = json.loads(path.read_text())
    doc["controller"]["transitions"] = [t for t in doc["controller"]["transitions"] if t[1] != "nNext"]
    path.write_text(json.dumps(doc))
    res = run(runner, check, spec, "--with", path)
    assert res.exit_code == 1
    assert "uncontrollable" in res.output and "nNext" in res.output and "trace: hasNext" in res.output


def test_minimise_gives_the_papers_loop(runner, tmp_path):
    res = run(runner, synth, VECTORS / "firepatrol.lts", "--minimise", "-o", tmp_path)
    assert res.exit_code == 0
    doc = json.loads((tmp_path / "C.controller.json").read_text())
    assert doc["controller"]["states"] == 11
    assert run(runner, check, VECTORS / "firepatrol.lts", "--with", tmp_path / "C.controller.json").exit_code == 0


def test_synth_unrealizable_exit_1_with_explanation(runner, tmp_path):
    res = run(runner, synth, VECTORS / "t1.lts", "-o", tmp_path)
    assert res.exit_code == 1
    assert "unrealizable" in res.output
    assert "cannot guarantee: guarantee G" in res.output
    assert "tick" in res.output
    doc = json.loads((tmp_path / "C.controller.json").read_text())
    assert doc["verdict"] == "unrealizable" and doc["controller"] is None
    assert not (tmp_path / "C.controller.lts").exists()


def test_synth_unrealizable_safety_names_the_property(runner, tmp_path):
    res = run(runner, synth, VECTORS / "t11.lts", "--controller", "C2", "-o", tmp_path)
    assert res.exit_code == 1
    assert "PNOU" in res.output and "u -> ERROR" in res.output


def test_several_controllers_need_a_choice(runner, tmp_path):
    res = run(runner, synth, VECTORS / "t9.lts", "-o", tmp_path)
    assert res.exit_code == 2
    assert "C, MC" in res.output and "--controller" in res.output
    res = run(runner, synth, VECTORS / "t9.lts", "--controller", "MM", "-o", tmp_path)
    assert res.exit_code == 0 and "process" in res.output
    res = run(runner, synth, VECTORS / "t9.lts", "--controller", "NOPE", "-o", tmp_path)
    assert res.exit_code == 2 and "NOPE" in res.output


def test_parse_error_is_located_without_traceback(runner, tmp_path):
    res = run(runner, synth, VECTORS / "t15.lts", "-o", tmp_path)
    assert res.exit_code == 2
    assert "t15.lts:4:29" in res.output and "Traceback" not in res.output


@pytest.mark.parametrize("vector", ["t6", "t14"])
def test_mtsa_errors_are_bad_input(runner, tmp_path, vector):
    res = run(runner, synth, VECTORS / f"{vector}.lts", "-o", tmp_path)
    assert res.exit_code == 2
    assert f"{vector}.lts:" in res.output


def test_missing_and_bad_files(runner, tmp_path):
    assert run(runner, synth, tmp_path / "nope.lts").exit_code == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    res = run(runner, check, VECTORS / "t9.lts", "--controller", "C", "--with", bad)
    assert res.exit_code == 2 and "bad.json" in res.output
    bad.write_text(json.dumps({"format": "something-else"}))
    assert run(runner, check, VECTORS / "t9.lts", "--controller", "C", "--with", bad).exit_code == 2
    res = run(runner, check, VECTORS / "t9.lts", "--controller", "C")
    assert res.exit_code == 2  # --with is required


def test_check_against_another_spec_fails(runner, tmp_path):
    assert run(runner, synth, VECTORS / "t9.lts", "--controller", "C", "-o", tmp_path).exit_code == 0
    res = run(runner, check, VECTORS / "t10.lts", "--controller", "C", "--with", tmp_path / "C.controller.json")
    assert res.exit_code == 1
    assert "different spec" in res.output


def test_mtsa_backend_without_a_jar_is_bad_input(runner, tmp_path, monkeypatch):
    monkeypatch.delenv("MTSA_JAR", raising=False)
    res = run(runner, synth, VECTORS / "t10.lts", "--controller", "C", "--backend", "mtsa",
              "--mtsa-jar", tmp_path / "missing.jar", "-o", tmp_path)
    assert res.exit_code == 2
    assert "jar" in res.output.lower()


@pytest.mark.parametrize("task", sorted(TASKS.glob("*.yaml")), ids=lambda p: p.stem)
def test_task_yaml_synth_and_check(runner, tmp_path, task):
    res = run(runner, synth, task, "-o", tmp_path)
    assert res.exit_code in (0, 1), res.output
    doc = json.loads((tmp_path / f"{task.stem}.controller.json").read_text())
    if res.exit_code == 0:
        assert run(runner, check, task, "--with", tmp_path / f"{task.stem}.controller.json").exit_code == 0
        assert doc["controller"]["states"] > 0


def test_installed_script_runs_synth(run_cli, tmp_path):
    if shutil.which("iterplan") is None and not (Path(__import__("sys").executable).parent / "iterplan").exists():
        pytest.skip("iterplan console script not installed")
    code, out, err = run_cli("synth", VECTORS / "t10.lts", "--controller", "C", "-o", tmp_path)
    assert code == 0, err
    code, out, err = run_cli("check", VECTORS / "t10.lts", "--controller", "C", "--with",
                             tmp_path / "C.controller.json")
    assert code == 0, err
    code, out, err = run_cli("synth", VECTORS / "t15.lts")
    assert code == 2 and "Traceback" not in err


def test_written_controllers_pass_the_checker(runner, tmp_path):
    for vector, name in [("t2", "C"), ("t12", "C"), ("t13", "C"), ("t9", "C")]:
        assert run(runner, synth, VECTORS / f"{vector}.lts", "--controller", name, "-o", tmp_path).exit_code == 0
        lts, _, _ = read_controller(tmp_path / f"{name}.controller.json")
        spec = load_spec((VECTORS / f"{vector}.lts").read_text())
        assert check_controller(spec.synthesis_problem(name), lts).ok


INDEXED = """
const N = 3
range L = 1..N
set Controllable = {go[L]}
UAV = (go[i:L] -> arrive[i] -> UAV).
property ORDER = O[1], O[i:L] = (arrive[i] -> O[i % N + 1]).
fluent AtLast = <arrive[N], go[L]>
assert DONE = AtLast
controllerSpec S = { safety = {ORDER} liveness = {DONE} controllable = {Controllable} }
controller ||Patrol = (UAV)~{S}.
"""


def test_indexed_labels_round_trip_through_fsp(runner, tmp_path):
    spec = tmp_path / "patrol.lts"
    spec.write_text(INDEXED)
    res = run(runner, synth, spec, "-o", tmp_path)
    assert res.exit_code == 0, res.output
    text = (tmp_path / "Patrol.controller.lts").read_text()
    assert "go[1]" in text and "go.1" not in text
    reloaded = load_spec(text).lts("Patrol")
    from_json, _, doc = read_controller(tmp_path / "Patrol.controller.json")
    assert "go.1" in doc["controller"]["alphabet"]
    assert trace_equivalent(reloaded, from_json)[0]
    from iterplan_compiler.synthesis import minimise

    assert minimise(from_json).n_states == 6  # go.1 arrive.1 go.2 arrive.2 go.3 arrive.3
    assert run(runner, check, spec, "--with", tmp_path / "Patrol.controller.json").exit_code == 0


def test_reader_rejects_malformed_transitions(tmp_path):
    from iterplan_compiler.synthesis.output import ControllerFileError

    path = tmp_path / "x.controller.json"
    base = {"format": "iterplan-controller/1", "verdict": "realizable", "spec_sha256": "", "backend": "builtin",
            "controller": {"initial": 0, "states": 1, "alphabet": ["a"], "controllable": ["a"],
                           "transitions": [[0, "a", 5]]}, "stats": {}}
    path.write_text(json.dumps(base))
    with pytest.raises(ControllerFileError, match="bad transition"):
        read_controller(path)
    base["controller"]["transitions"] = [[0, "b", 0]]
    path.write_text(json.dumps(base))
    with pytest.raises(ControllerFileError):
        read_controller(path)
    base["controller"]["transitions"] = [[0, "a", 0]]
    path.write_text(json.dumps(base))
    lts, ctrl, _ = read_controller(path)
    assert lts.trans == [{"a": [0]}] and ctrl == {"a"}
