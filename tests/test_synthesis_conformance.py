"""Every MTSA conformance vector through the FSP front end and the builtin engine.

Verdicts must equal MTSA's; where MTSA built an LTS (controllers and plain
composites such as ``minimal ||MinC = C.``) ours must be trace-equivalent to it
(synchronised walk, equal enabled-label sets; state numbers are never compared).
Every controller produced also goes through the independent checker.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from iterplan_compiler.fsp import FspError, load_spec_file
from iterplan_compiler.lts import LTS
from iterplan_compiler.synthesis import (
    SynthesisError,
    check_controller,
    minimise,
    solve_composite,
    trace_equivalent,
)

VECTORS = Path(__file__).resolve().parent / "vectors" / "conformance"


def _expected(path: Path) -> dict:
    return json.loads(path.with_suffix("").with_suffix(".expected.json").read_text())


def _cases():
    for lts_file in sorted(VECTORS.glob("*.lts")):
        exp = _expected(lts_file)
        if exp["outcome"] == "error":
            yield pytest.param(lts_file, None, exp, id=f"{lts_file.stem}-error")
        else:
            for name in exp["composites"]:
                yield pytest.param(lts_file, name, exp, id=f"{lts_file.stem}-{name}")


def _mtsa_lts(entry: dict) -> LTS:
    n = entry["states"]
    trans = [{} for _ in range(n)]
    for s, a, t in entry["transitions"]:
        trans[s].setdefault(a, []).append(t)
    return LTS("MTSA", frozenset(a for _, a, _ in entry["transitions"]), trans)


@pytest.fixture(scope="module")
def specs():
    cache: dict = {}

    def get(path: Path):
        if path not in cache:
            spec = load_spec_file(path)
            cache[path] = (spec, {})
        return cache[path]

    return get


def test_vectors_exist():
    assert len(list(VECTORS.glob("*.lts"))) >= 16


@pytest.mark.parametrize("lts_file,name,exp", list(_cases()))
def test_conformance(lts_file, name, exp, specs):
    if name is None:
        # MTSA rejected the file: so must we, with an error rather than a verdict.
        with pytest.raises((FspError, SynthesisError)):
            spec, results = specs(lts_file)
            for composite in spec.composites:
                solve_composite(spec, composite, results)
        return
    spec, results = specs(lts_file)
    want = exp["composites"][name]
    result = solve_composite(spec, name, results)
    assert result.verdict == want["verdict"], f"{lts_file.name} {name}"
    if "transitions" in want:
        assert result.controller is not None
        ok, where = trace_equivalent(result.controller, _mtsa_lts(want))
        assert ok, f"{lts_file.name} {name}: traces differ after {where}"
        if want["declared_as"].startswith("minimal ||"):
            assert result.controller.n_states == want["states"]
    if spec.composites[name].kind == "controller":
        problem = spec.synthesis_problem(name)
        if result.controller is not None:
            report = check_controller(problem, result.controller)
            assert report.ok, report.format()
            assert check_controller(problem, minimise(result.controller)).ok
        else:
            assert result.failing_goal and result.counterplay is not None


def test_firepatrol_minimal_is_papers_loop(specs):
    spec, results = specs(VECTORS / "firepatrol.lts")
    c = solve_composite(spec, "C", results)
    assert c.stats["game_states"] == 601
    assert c.controller.n_states == 16
    small = minimise(c.controller)
    assert small.n_states == 11
    fig1 = _mtsa_lts(_expected(VECTORS / "firepatrol.lts")["composites"]["MinC"])
    assert trace_equivalent(small, fig1)[0]


def test_counterplay_names_the_safety_property(specs):
    spec, results = specs(VECTORS / "t11.lts")
    c2 = solve_composite(spec, "C2", results)
    assert c2.counterplay.kind == "safety"
    assert "PNOU" in c2.failing_goal
    assert c2.counterplay.labels() == ["u"]
    spec, results = specs(VECTORS / "t1.lts")
    c = solve_composite(spec, "C", results)
    assert c.counterplay.kind == "liveness" and "G" in c.failing_goal
    assert [s.label for s in c.counterplay.cycle] == ["tick"]


def test_counterplay_blames_the_violated_one_of_several_properties():
    from iterplan_compiler.fsp import load_spec

    spec = load_spec("""
set Ctrl = {a, c}
ENV = (a -> ENV | u -> ENV | c -> ENV).
ltl_property P1 = [](!a)
ltl_property P2 = [](!u)
controllerSpec S = { safety = {P1, P2} controllable = {Ctrl} }
controller ||C = (ENV)~{S}.
""")
    result = solve_composite(spec, "C")
    assert result.verdict == "unrealizable"
    assert result.failing_goal == "safety property P2"
    assert result.counterplay.labels() == ["u"]
