"""Every shipped task validates and compiles; specs are deterministic and golden."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from iterplan_compiler.compile import compile_task_file
from iterplan_compiler.patterns import load_pattern, pattern_names
from runtime.plan import Binding, BindingKind

from conftest import REPO, TASKS, shipped_tasks

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.parametrize("task", shipped_tasks(), ids=lambda p: p.stem)
def test_shipped_task_compiles_deterministically(task):
    a, b = compile_task_file(task), compile_task_file(task)
    assert a.spec_text == b.spec_text
    assert a.plan == b.plan
    assert a.plan.spec_sha256 == a.spec_sha256
    assert "?" not in re.sub(r"//.*", "", a.spec_text), "MTSA reads '?' as an MTS maybe transition"


def test_every_pattern_has_a_shipped_task():
    patterns_used = {compile_task_file(t).plan.pattern for t in shipped_tasks()}
    assert patterns_used == set(pattern_names())


@pytest.mark.parametrize("task", shipped_tasks(), ids=lambda p: p.stem)
def test_spec_matches_golden_file(task):
    # Regenerate with ITERPLAN_UPDATE_GOLDEN=1 after a deliberate template change,
    # then read the diff: it is the change users will see in their specs.
    spec = compile_task_file(task).spec_text
    golden = GOLDEN / f"{task.stem}.lts"
    if os.environ.get("ITERPLAN_UPDATE_GOLDEN"):
        golden.write_text(spec, encoding="utf-8")
    assert spec == golden.read_text(encoding="utf-8")


def test_paper_scenarios_have_the_paper_sizes():
    plans = {t.stem: compile_task_file(t).plan for t in shipped_tasks()}
    assert plans["find_nemo"].workspace.locations == 102_307
    assert plans["find_nemo"].regions["islands"].count == 437
    assert plans["search_and_map"].workspace.locations == 29_502
    assert plans["cover"].workspace.locations == 713
    assert plans["cover"].regions["field"].count == 61
    assert len(plans["ordered_patrol"].patrol_cells()) == 3


def test_plan_binds_every_label_of_the_spec():
    for task in shipped_tasks():
        compiled = compile_task_file(task)
        labels = compiled.plan.labels
        for kind in ("iterator", "sensor", "capability"):
            assert any(b.kind == kind for b in labels.values()), (task.stem, kind)
        assert labels["has_next"] == Binding(BindingKind.ITERATOR, op="has_next")
        assert labels["has_next"].to_json() == {"kind": "iterator", "op": "has_next"}
        assert labels["go_next"].op == "go_next"


def test_fire_patrol_spec_is_section_3c():
    spec = compile_task_file(TASKS / "fire_patrol.yaml").spec_text
    for component in ("ITERATOR", "FIRE_SENSOR", "PATROL_SENSOR", "PATROL_SENSOR_ONLY_WHEN_NEXT",
                      "SENSE_ONLY_WHEN_ARRIVED", "UAV", "GO_ONLY_WHEN_NEXT"):
        assert re.search(rf"^{component} = ", spec, re.M), component
        assert re.search(rf"\|\|ENV = \((.|\n)*\b{component}\b", spec), component
    fluents = dict(re.findall(r"^fluent (\w+)\s*=\s*(.+)$", spec, re.M))
    assert fluents["MustPatrol"] == "<yes_next_in_p, has_next>"
    assert fluents["PatrolAnswered"] == "<{no_next_in_p, yes_next_in_p}, has_next>"
    assert fluents["Arrived"] == "<arrived, has_next>"
    assert fluents["FireDetected"] == "<yes_fire, has_next>"
    assert fluents["PhotoTaken"] == "<take_photo, has_next>"
    assert fluents["FireAnswered"] == "<{yes_fire, no_fire}, has_next>"
    assert fluents["HasNext"] == r"<has_next, Act\{has_next}>"
    assert "assert PHI0 = HasNext" in spec
    assert "ltl_property PHI1 = [](yes_next -> (!remove_next W VisitCondition))" in spec
    assert "ltl_property PHI2 = [](arrived -> (!remove_next W ArrivedCondition))" in spec
    assert "assert VisitCondition = (PatrolAnswered && (MustPatrol <-> Arrived))" in spec
    assert "assert ArrivedCondition = (FireAnswered && (FireDetected <-> PhotoTaken))" in spec
    spec_block = re.search(r"controllerSpec FirePatrol = \{\n(.*?)\n\}", spec, re.S).group(1)
    keys = re.findall(r"^\s+(\w+) =", spec_block, re.M)
    assert keys == ["safety", "liveness", "controllable"]
    assert "controller ||C = (ENV)~{FirePatrol}." in spec
    assert "minimal ||MinC = C." in spec


def test_compile_writes_spec_and_plan(tmp_path, run_cli):
    code, out, err = run_cli("compile", TASKS / "cover.yaml", "-o", tmp_path)
    assert code == 0, err
    spec, plan = tmp_path / "cover.lts", tmp_path / "cover.plan.json"
    data = json.loads(plan.read_text())
    assert data["format"] == "iterplan-plan/1"
    assert data["spec"] == "cover.lts"
    assert data["end"] == "land"
    assert data["workspace"]["rows"] == 23 and data["workspace"]["cols"] == 31
    assert data["sensors"]["cover"]["source"] == "region"
    assert spec.read_text().startswith("// cover:")


def test_installed_package_compiles_from_another_directory(tmp_path, run_cli):
    # Patterns and templates are package data: no path into the repository is needed.
    task = tmp_path / "t.yaml"
    task.write_text((TASKS / "fire_patrol.yaml").read_text())
    code, _, err = run_cli("compile", "t.yaml", "-o", "out", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "out" / "fire_patrol.lts").exists()


def test_validate_writes_nothing(tmp_path, run_cli):
    task = tmp_path / "t.yaml"
    task.write_text((TASKS / "fire_patrol.yaml").read_text())
    code, out, _ = run_cli("validate", "t.yaml", cwd=tmp_path)
    assert code == 0
    assert "valid fire_patrol task" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.yaml"]


def test_patterns_lists_one_line_each(run_cli):
    code, out, _ = run_cli("patterns")
    assert code == 0
    lines = out.strip().splitlines()
    assert [line.split()[0] for line in lines] == pattern_names()


def test_patterns_shows_one_with_parameters(run_cli):
    code, out, _ = run_cli("patterns", "ordered_patrol")
    assert code == 0
    assert "locations" in out and "required" in out
    assert "about next" in out
    code, _, err = run_cli("patterns", "no_such")
    assert code == 2 and "unknown pattern 'no_such'" in err


def test_huge_workspace_is_never_listed(tmp_path):
    text = (TASKS / "cover.yaml").read_text()
    text = text.replace("rows: 23", "rows: 4000").replace("cols: 31", "cols: 2500")
    task = tmp_path / "huge.yaml"
    task.write_text(text)
    compiled = compile_task_file(task)
    assert compiled.plan.workspace.locations == 10_000_000
    assert len(compiled.plan.dumps()) < 20_000
    # The spec does not depend on the number of locations.
    small = compile_task_file(TASKS / "cover.yaml").spec_text
    assert compiled.spec_text == small


def test_ordered_patrol_warns_above_four_locations(tmp_path, run_cli):
    text = (TASKS / "ordered_patrol.yaml").read_text().replace(
        "locations: [[4, 6], [20, 12], [10, 33]]",
        "locations: [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]")
    (tmp_path / "op.yaml").write_text(text)
    code, _, err = run_cli("validate", "op.yaml", cwd=tmp_path)
    assert code == 0
    assert "warning" in err and "2^n" in err and "op.yaml:" in err


@pytest.mark.parametrize("name", pattern_names())
def test_pattern_files_are_complete(name):
    p = load_pattern(name)
    assert p.summary and p.reference and p.template
    assert p.goals.get("liveness"), "every pattern has a liveness goal"
    spec_templates = (REPO / "templates" / p.template)
    assert spec_templates.exists()
