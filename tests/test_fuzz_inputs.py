"""Property-based fuzzing (hypothesis): task documents (valid and mutated), plan, controller and
journal JSON. `validate`, `compile` and `sim` never give a traceback and end with 0, 1 or 2; the
journal reader ends in a snapshot or a JournalError. (The coverage-guided atheris targets are in
fuzz/.)"""

from __future__ import annotations

import copy
import json
import shutil
import traceback

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iterplan.cli import main

from conftest import TASKS

SHIPPED = {p.stem: yaml.safe_load(p.read_text()) for p in TASKS.glob("*.yaml")}
SMALL = {"fire_patrol", "cover", "ordered_patrol"}

# Values a mutation puts in place of a leaf: the kinds a hand-edited file holds, and the extremes.
LEAVES = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-10**25, max_value=10**25),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["arrived", "next", "takeoff", "land", "has_next", "rows", "free", "given", "random",
                     "1e9", ".nan", "all", "region", "patrol_area", "x:y", "../x", "/dev/zero"]),
    st.lists(st.integers(min_value=-3, max_value=50), max_size=3),
    st.dictionaries(st.sampled_from(["heading", "rows", "cols", "lat", "lon", "cells", "x"]),
                    st.integers(-5, 500), max_size=2),
)


def paths(doc, prefix=()):
    """Every (path) to a node of a JSON-like document."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:4]):
            out += paths(v, prefix + (i,))
    return out


@st.composite
def mutated(draw, base: dict, max_mutations: int = 3):
    """``base`` with up to ``max_mutations`` leaves replaced, keys deleted or keys added."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(0, max_mutations))):
        where = draw(st.sampled_from(paths(doc)))
        kind = draw(st.sampled_from(["replace", "delete", "add"]))
        if not where:
            continue
        parent = doc
        for part in where[:-1]:
            parent = parent[part]
        key = where[-1]
        if kind == "replace":
            parent[key] = draw(LEAVES)
        elif kind == "delete":
            del parent[key]
        elif isinstance(parent[key], dict):
            parent[key][draw(st.sampled_from(["label", "hook", "extra", "heading", "seed", "order"]))] = draw(LEAVES)
    return doc


def task_documents(names=None, max_mutations: int = 3):
    """Shipped tasks (by name), each valid or mutated."""
    names = sorted(names or SHIPPED)
    return st.sampled_from(names).flatmap(lambda n: mutated(SHIPPED[n], max_mutations))


def cli(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        pytest.fail("".join(traceback.format_exception(result.exception)))
    return result.exit_code, result.output


def dump(doc) -> str:
    try:
        return yaml.safe_dump(doc, sort_keys=False)
    except yaml.YAMLError:
        return json.dumps(doc, default=str)


FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])


@FUZZ
@given(doc=task_documents())
def test_validate_never_crashes(doc, tmp_path):
    (tmp_path / "t.yaml").write_text(dump(doc))
    code, out = cli("validate", tmp_path / "t.yaml")
    assert code in (0, 2), out


@FUZZ
@given(doc=task_documents(SMALL))
def test_compile_never_crashes(doc, tmp_path):
    (tmp_path / "t.yaml").write_text(dump(doc))
    out_dir = tmp_path / "out"
    shutil.rmtree(out_dir, ignore_errors=True)
    code, out = cli("compile", tmp_path / "t.yaml", "-o", out_dir)
    assert code in (0, 2), out
    if code == 2:
        assert not out_dir.exists(), "nothing is written on bad input"


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(doc=task_documents({"fire_patrol"}, max_mutations=2))
def test_sim_of_a_task_never_crashes(doc, tmp_path):
    (tmp_path / "t.yaml").write_text(dump(doc))
    code, out = cli("sim", tmp_path / "t.yaml", "--until", "120", "-o", tmp_path / "r", "--quiet")
    assert code in (0, 1, 2), out


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The fire patrol task compiled and synthesised into a folder, and its plan and controller JSON."""
    d = tmp_path_factory.mktemp("fuzzdir")
    assert cli("compile", TASKS / "fire_patrol.yaml", "-o", d)[0] == 0
    assert cli("synth", TASKS / "fire_patrol.yaml", "-o", d)[0] == 0
    plan = json.loads((d / "fire_patrol.plan.json").read_text())
    ctrl = json.loads((d / "fire_patrol.controller.json").read_text())
    return d, plan, ctrl


def _folder_with(tmp_path, compiled, plan=None, ctrl=None):
    src, base_plan, base_ctrl = compiled
    d = tmp_path / "dir"
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(src, d)
    (d / "fire_patrol.plan.json").write_text(json.dumps(plan if plan is not None else base_plan, default=str))
    (d / "fire_patrol.controller.json").write_text(json.dumps(ctrl if ctrl is not None else base_ctrl, default=str))
    return d


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_sim_of_a_mutated_plan_never_crashes(data, compiled, tmp_path):
    plan = data.draw(mutated(compiled[1], 2))
    d = _folder_with(tmp_path, compiled, plan=plan)
    code, out = cli("sim", d, "--until", "60", "-o", tmp_path / "r", "--quiet")
    assert code in (0, 1, 2), out


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_sim_of_a_mutated_controller_never_crashes(data, compiled, tmp_path):
    ctrl = data.draw(mutated(compiled[2], 2))
    d = _folder_with(tmp_path, compiled, ctrl=ctrl)
    code, out = cli("sim", d, "--until", "60", "-o", tmp_path / "r", "--quiet")
    assert code in (0, 1, 2), out
    if ctrl != compiled[2] and code == 0:
        assert "checked against" in out


@pytest.fixture(scope="module")
def journal_run(tmp_path_factory):
    """A fire patrol run with its journal (kinematic vehicle)."""
    from runtime import journal

    from runtime_helpers import prepared, sim_vehicle

    tmp = tmp_path_factory.mktemp("fuzzjournal")
    plan, controller = prepared(TASKS / "fire_patrol.yaml", tmp / "w")
    journal.run_flight(plan, controller, sim_vehicle(plan), tmp / "run")
    return plan, tmp / "run", json.loads((tmp / "run" / "journal.json").read_text())


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_the_journal_reader_never_crashes(data, journal_run, tmp_path):
    from runtime import journal

    plan, rundir, doc = journal_run
    d = tmp_path / "run"
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(rundir, d)
    (d / "journal.json").write_text(json.dumps(data.draw(mutated(doc, 3)), default=str))
    try:
        journal.load(d, plan)
    except journal.JournalError:
        pass


GOLDEN_SPEC = (TASKS.parent / "tests" / "golden" / "fire_patrol.lts").read_text()
TOKENS = st.sampled_from(["->", "||", "~", "{", "}", "(", ")", "[", "]", "=", ",", ".", ";", "|", "\\", "@",
                          "ERROR", "STOP", "END", "property", "fluent", "assert", "controllerSpec", "has_next",
                          "arrived", "1", "-1", "[]", "<>", "!", "&&", "when", "forall", "range", "const"])


@st.composite
def mutated_spec(draw):
    """The fire patrol spec with a few lines deleted, duplicated or given a stray token."""
    lines = GOLDEN_SPEC.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["delete", "duplicate", "token"]))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        else:
            words = lines[i].split(" ")
            words.insert(draw(st.integers(0, len(words))), draw(TOKENS))
            lines[i] = " ".join(words)
    return "\n".join(lines) + "\n"


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(spec=mutated_spec())
def test_synth_and_check_of_a_mutated_spec_never_crash(spec, compiled, tmp_path):
    (tmp_path / "s.lts").write_text(spec)
    code, out = cli("synth", tmp_path / "s.lts", "-o", tmp_path / "o")
    assert code in (0, 1, 2), out
    code, out = cli("check", tmp_path / "s.lts", "--with", compiled[0] / "fire_patrol.controller.json")
    assert code in (0, 1, 2), out
