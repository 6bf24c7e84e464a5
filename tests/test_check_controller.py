"""The independent controller checker on hand-written controllers."""

from __future__ import annotations

from pathlib import Path

import pytest

from iterplan_compiler.fsp import load_spec_file
from iterplan_compiler.lts import LTS
from iterplan_compiler.synthesis import check_controller, solve

VECTORS = Path(__file__).resolve().parent / "vectors" / "conformance"


def problem(vector: str, name: str = "C"):
    return load_spec_file(VECTORS / f"{vector}.lts").synthesis_problem(name)


def controller(edges, alphabet) -> LTS:
    n = 1 + max([s for s, _, _ in edges] + [t for _, _, t in edges] + [0])
    trans = [{} for _ in range(n)]
    for s, a, t in edges:
        trans[s].setdefault(a, []).append(t)
    return LTS("K", frozenset(alphabet), trans)


T9 = {"l", "r", "back"}


def test_alternation_passes_t9():
    k = controller([(0, "l", 1), (1, "back", 2), (2, "r", 3), (3, "back", 0)], T9)
    report = check_controller(problem("t9"), k)
    assert report.ok, report.format()


def test_missing_guarantee_is_a_liveness_failure_with_a_cycle():
    k = controller([(0, "l", 1), (1, "back", 0)], T9)
    report = check_controller(problem("t9"), k)
    assert not report.ok
    failure = report.failures[0]
    assert failure.prop == "liveness" and "GR" in failure.message
    assert sorted(failure.cycle) == ["back", "l"]


def test_deadlock_is_found():
    k = controller([(0, "b", 1)], {"a", "b", "c", "back"})
    report = check_controller(problem("t10"), k)
    assert not report.ok
    assert report.failures[0].prop == "deadlock"
    assert report.failures[0].trace == ["b"]


def test_blocking_an_uncontrollable_action_is_found():
    # t2: tick is uncontrollable and always enabled in the ENV state.
    k = controller([(0, "go", 1), (1, "back", 0)], {"go", "back", "tick"})
    report = check_controller(problem("t2"), k)
    assert not report.ok
    assert report.failures[0].prop == "uncontrollable" and "tick" in report.failures[0].message


def test_reaching_error_is_a_safety_failure():
    # t11 C2: property PNOU forbids the uncontrollable u, so every controller fails.
    k = controller([(0, "c", 0), (0, "u", 0)], {"c", "u"})
    report = check_controller(problem("t11", "C2"), k)
    assert not report.ok
    assert report.failures[0].prop == "safety" and "PNOU" in report.failures[0].message
    assert report.failures[0].trace == ["u"]


def test_assumption_violating_cycles_are_allowed():
    # t2: a controller that never moves lets tick loop forever: A = !Ticked fails, so it wins.
    k = controller([(0, "tick", 0)], {"go", "back", "tick"})
    assert check_controller(problem("t2"), k).ok


def test_labels_outside_the_controller_alphabet_interleave():
    # A controller that does not know `back` does not block it.
    k = controller([(0, "l", 0), (0, "r", 0)], {"l", "r"})
    report = check_controller(problem("t9"), k)
    assert report.ok or report.failures[0].prop == "liveness"


@pytest.mark.parametrize("vector", ["t2", "t4", "t9", "t12", "t13", "firepatrol"])
def test_every_synthesised_controller_passes(vector):
    prob = problem(vector)
    result = solve(prob)
    assert check_controller(prob, result.controller).ok


def test_all_failures_mode_lists_several():
    k = controller([(0, "go", 1)], {"go", "back", "tick"})
    report = check_controller(problem("t2"), k, all_failures=True)
    kinds = {f.prop for f in report.failures}
    assert {"uncontrollable", "deadlock"} <= kinds
