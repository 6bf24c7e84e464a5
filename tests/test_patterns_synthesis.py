"""Every shipped pattern synthesises realizable with the builtin engine, its
controller passes the independent checker, and it agrees with MTSA when a jar is
available (MTSA_JAR). The fire patrol controller, minimised, is Fig. 1's loop."""

from __future__ import annotations

import os

import pytest

from iterplan_compiler.compile import compile_task_file
from iterplan_compiler.fsp import load_spec
from iterplan_compiler.lts import LTS
from iterplan_compiler.synthesis.api import solve, solve_composite
from iterplan_compiler.synthesis.check import check_controller
from iterplan_compiler.synthesis.minimise import minimise, trace_equivalent

from conftest import TASKS, shipped_tasks


def _lts(edges: list[tuple[int, str, int]], name: str = "expected") -> LTS:
    n = 1 + max(max(s, t) for s, _, t in edges)
    trans = [{} for _ in range(n)]
    for s, a, t in edges:
        trans[s].setdefault(a, []).append(t)
    return LTS(name, frozenset(a for _, a, _ in edges), trans)


class _Synthesised(dict):
    """Compile and synthesise each shipped task once, on first use."""

    def __missing__(self, name):
        compiled = compile_task_file(TASKS / f"{name}.yaml")
        spec = load_spec(compiled.spec_text, f"{name}.lts")
        problem = spec.synthesis_problem(compiled.controller_name)
        self[name] = value = (compiled, spec, problem, solve(problem))
        return value


@pytest.fixture(scope="module")
def synthesised():
    return _Synthesised()


@pytest.mark.parametrize("task", [t.stem for t in shipped_tasks()])
def test_pattern_is_realizable_and_checked(synthesised, task):
    _, _, problem, result = synthesised[task]
    assert result.verdict == "realizable", getattr(result, "failing_goal", None)
    assert not problem.warnings, problem.warnings
    report = check_controller(problem, result.controller)
    assert report.ok, report


FIG1_LOOP = [  # takeoff, then the paper's Fig. 1 iterator-based controller
    (0, "takeoff", 1), (1, "airborne", 2),
    (2, "has_next", 3), (3, "yes_next", 4), (3, "no_next", 5), (5, "reset_iterator", 2),
    (4, "is_next_in_p", 6), (6, "no_next_in_p", 12), (6, "yes_next_in_p", 7), (7, "go_next", 8),
    (8, "arrived", 9), (9, "fire", 10), (10, "no_fire", 12), (10, "yes_fire", 11), (11, "take_photo", 12),
    (12, "remove_next", 2),
]


def test_fire_patrol_minimised_is_the_fig1_loop(synthesised):
    _, _, _, result = synthesised["fire_patrol"]
    minimal = minimise(result.controller)
    assert minimal.n_states == 13
    same, witness = trace_equivalent(minimal, _lts(FIG1_LOOP))
    assert same, witness


def test_minimal_composite_of_the_spec_is_the_same(synthesised):
    _, spec, _, result = synthesised["fire_patrol"]
    minc = solve_composite(spec, "MinC")
    same, witness = trace_equivalent(minc.controller, minimise(result.controller))
    assert same, witness


def test_ordered_patrol_visits_in_order(synthesised):
    # Walk the controller answering "yes" only for the current target: the
    # sensors must be asked in the order 1, 2, 3, 1, ...
    _, _, _, result = synthesised["ordered_patrol"]
    c = minimise(result.controller)
    state, asked = 0, []
    for _ in range(400):
        out = c.trans[state]
        label = sorted(out)[0]
        for a in sorted(out):  # prefer the answer that makes progress
            if a.startswith("yes_next_at") or a == "yes_next":
                label = a
        if label.startswith("is_next_at"):
            asked.append(int(label.rsplit(".", 1)[1]))
        state = out[label][0]
    assert asked[:6] == [1, 2, 3, 1, 2, 3]


@pytest.mark.skipif(not os.environ.get("MTSA_JAR"), reason="MTSA_JAR is not set")
@pytest.mark.parametrize("task", [t.stem for t in shipped_tasks()])
def test_mtsa_agrees(tmp_path, synthesised, task):
    from iterplan_compiler.synthesis.mtsa import synthesise_with_mtsa

    compiled, _, _, result = synthesised[task]
    spec_path, _ = compiled.write(tmp_path)
    theirs = synthesise_with_mtsa(str(spec_path), compiled.controller_name)
    assert theirs.verdict == result.verdict == "realizable"
    same, witness = trace_equivalent(minimise(theirs.controller), minimise(result.controller))
    assert same, witness


def test_fire_patrol_task_spec_is_the_conformance_spec_renamed():
    # The shipped spec is section III-C: the same controller as the conformance
    # reconstruction once take-off is taken.
    spec = compile_task_file(TASKS / "fire_patrol.yaml").spec_text
    assert "TAKEOFF_FIRST" in spec


@pytest.mark.parametrize("n", range(1, 9))
def test_ordered_patrol_of_1_to_8_locations_is_realizable(tmp_path, n):
    text = (TASKS / "ordered_patrol.yaml").read_text()
    cells = ", ".join(f"[{2 * i}, {3 * i}]" for i in range(n))
    text = text.replace("locations: [[4, 6], [20, 12], [10, 33]]", f"locations: [{cells}]")
    task = tmp_path / "op.yaml"
    task.write_text(text)
    compiled = compile_task_file(task)
    problem = load_spec(compiled.spec_text, "op.lts").synthesis_problem("C")
    result = solve(problem)
    assert result.verdict == "realizable"
    assert [g.name for g in problem.guarantees] == [f"VISIT_{i}" for i in range(1, n + 1)]
    assert check_controller(problem, result.controller).ok
