"""Conformance vectors with hand-composed plants (engine only, no FSP front end).

Each plant below is ENV || safety monitors composed by hand from the vector's .lts
file; the expected verdicts and controllers are MTSA's, read from the vector's
.expected.json.  Controllers are compared by trace equivalence, never by numbering.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from iterplan_compiler.lts import ERROR, LTS, Fluent, Goal, SynthesisProblem
from iterplan_compiler.synthesis import check_controller, minimise, solve, trace_equivalent

VECTORS = Path(__file__).resolve().parent / "vectors" / "conformance"
E = ERROR


def lts(edges, alphabet=None, name="P") -> LTS:
    n = 1 + max([s for s, _, _ in edges] + [t for _, _, t in edges] + [0])
    trans = [{} for _ in range(n)]
    for s, a, t in edges:
        trans[s].setdefault(a, []).append(t)
    return LTS(name, frozenset(alphabet or {a for _, a, _ in edges}), trans)


def fl(name, init, term, initially=False):
    return Fluent(name, frozenset(init), frozenset(term), initially)


def F(name):
    return ("fluent", name)


def problem(plant, ctrl, fluents=(), assumptions=(), guarantees=(), safety=()):
    return SynthesisProblem("C", plant, frozenset(ctrl), [Goal(n, f) for n, f in assumptions],
                            [Goal(n, f) for n, f in guarantees], {f.name: f for f in fluents},
                            safety_names=list(safety))


T1_PLANT = lts([(0, "tick", 0), (0, "go", 1), (1, "back", 0)])
T10_PLANT = lts([(0, "a", 2), (0, "b", 1), (1, "c", 2), (2, "back", 0)])
T10_FLUENTS = [fl("AtG", {"a", "c"}, {"back"}), fl("InM", {"b"}, {"c"})]

HANDBUILT = {
    ("t1", "C"): problem(T1_PLANT, {"go", "back"}, [fl("AtB", {"go"}, {"back"})], guarantees=[("G", F("AtB"))]),
    ("t2", "C"): problem(T1_PLANT, {"go", "back"},
                         [fl("AtB", {"go"}, {"back"}), fl("Ticked", {"tick"}, {"go", "back"})],
                         assumptions=[("A", ("not", F("Ticked")))], guarantees=[("G", F("AtB"))]),
    ("t3", "CP"): problem(lts([(0, "c", 0), (0, "u", E)]), {"c"}, safety=["P"]),
    ("t3", "CK"): problem(lts([(0, "c", 0)], {"c", "u"}), {"c"}, safety=["K"]),
    ("t4", "C"): problem(lts([(0, "a", 1), (1, "x", 2), (2, "c", 0)]), {"c"}, safety=["P"]),
    ("t4b", "C"): problem(lts([(0, "a", 1), (1, "x", E), (2, "c", 0)], {"a", "x", "c"}), {"c"}, safety=["P"]),
    ("t5", "C"): problem(lts([(0, "a", 0), (0, "c", E)]), {"c"}, safety=["P"]),
    ("t8", "C"): problem(lts([(0, "a", 1), (1, "c", 0)]), {"c"}, [fl("F", {"c"}, {"a", "z"})],
                         guarantees=[("G", F("F"))]),
    ("t9", "C"): problem(lts([(0, "l", 1), (0, "r", 2), (1, "back", 0), (2, "back", 0)]), {"l", "r", "back"},
                         [fl("AtL", {"l"}, {"back"}), fl("AtR", {"r"}, {"back"})],
                         guarantees=[("GL", F("AtL")), ("GR", F("AtR"))]),
    ("t10", "C"): problem(T10_PLANT, {"a", "b", "c", "back"}, T10_FLUENTS, guarantees=[("GOAL", F("AtG"))]),
    ("t10", "C2"): problem(T10_PLANT, {"a", "b", "c", "back"}, T10_FLUENTS, guarantees=[("AtG", F("AtG"))]),
    ("t11", "C1"): problem(lts([(0, "c", 0)], {"c", "u"}), {"c"}, safety=["NOU"]),
    ("t11", "C2"): problem(lts([(0, "c", 0), (0, "u", E)]), {"c"}, safety=["PNOU"]),
    ("t12", "C"): problem(T10_PLANT, {"a", "b", "c", "back"}, T10_FLUENTS,
                          assumptions=[("NOTM", ("not", F("InM")))], guarantees=[("AtG", F("AtG"))]),
    # ENV || monitor of [](y -> (!r W Done)); the monitor state is folded into the ENV states.
    ("t13", "C"): problem(lts([(0, "y", 1), (1, "c", 2), (1, "r", E), (2, "r", 3), (3, "y", 1)]), {"c", "r"},
                          safety=["P"]),
}


def expected(vector: str, composite: str) -> dict:
    return json.loads((VECTORS / f"{vector}.expected.json").read_text())["composites"][composite]


def expected_lts(entry: dict) -> LTS:
    return lts([tuple(t) for t in entry["transitions"]], name="MTSA")


@pytest.mark.parametrize("key", sorted(HANDBUILT), ids=lambda k: f"{k[0]}-{k[1]}")
def test_handbuilt_vector(key):
    vector, composite = key
    want = expected(vector, composite)
    prob = HANDBUILT[key]
    result = solve(prob)
    assert result.verdict == want["verdict"]
    if want["verdict"] == "realizable":
        ok, where = trace_equivalent(result.controller, expected_lts(want))
        assert ok, f"controllers differ after {where}"
        assert check_controller(prob, result.controller).ok
    else:
        assert result.controller is None
        assert result.failing_goal and result.counterplay is not None


def test_t9_minimal_is_alternation():
    result = solve(HANDBUILT[("t9", "C")])
    small = minimise(result.controller, "MM")
    assert small.n_states == 4
    assert trace_equivalent(small, expected_lts(expected("t9", "MM")))[0]


def test_counterplays_name_the_failure():
    t1 = solve(HANDBUILT[("t1", "C")])
    assert t1.counterplay.kind == "liveness" and "G" in t1.failing_goal
    assert [s.label for s in t1.counterplay.cycle] == ["tick"]
    cp = solve(HANDBUILT[("t3", "CP")])
    assert cp.counterplay.kind == "safety" and "P" in cp.failing_goal
    assert cp.counterplay.labels() == ["u"]
    t4b = solve(HANDBUILT[("t4b", "C")])
    assert t4b.counterplay.labels() == ["a", "x"]
    t8 = solve(HANDBUILT[("t8", "C")])
    assert [s.label for s in t8.counterplay.cycle] == ["z"]


def test_deadlock_is_reported():
    prob = problem(lts([(0, "u", 1)], {"u"}), set())
    result = solve(prob)
    assert result.verdict == "unrealizable"
    assert result.counterplay.kind == "deadlock"
    assert result.counterplay.labels() == ["u"]


def test_nondeterministic_plant_is_rejected():
    from iterplan_compiler.synthesis import SynthesisError

    with pytest.raises(SynthesisError, match="nondeterministic"):
        solve(problem(lts([(0, "a", 0), (0, "a", 1), (1, "b", 0)]), {"a"}))
