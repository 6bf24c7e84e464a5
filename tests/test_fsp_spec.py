"""Spec API: synthesis problems, MTSA conformance vectors, refusals and warnings."""

import json
from pathlib import Path

import pytest

from iterplan_compiler.fsp import FspError, load_spec, load_spec_file, lts_ops
from iterplan_compiler.lts import ERROR, LTS, SynthesisProblem

CONFORMANCE = Path(__file__).resolve().parent / "vectors" / "conformance"
VECTORS = sorted(CONFORMANCE.glob("*.lts")) if CONFORMANCE.is_dir() else []
needs_vectors = pytest.mark.skipif(not VECTORS, reason="tests/vectors/conformance not present")


def expected(path):
    return json.loads(path.with_suffix("").with_suffix(".expected.json").read_text())


def controller_lts(comp):
    n = comp["states"]
    trans = [{} for _ in range(n)]
    for s, a, t in comp["transitions"]:
        trans[s][a] = [t]
    return LTS("expected", frozenset(a for _, a, _ in comp["transitions"]), trans, 0)


def trace_included(small: LTS, big: LTS) -> bool:
    """Every trace of deterministic ``small`` is a trace of deterministic ``big``, with
    ERROR exactly where ``small`` has ERROR."""
    seen = {(small.initial, big.initial)}
    stack = list(seen)
    while stack:
        s, b = stack.pop()
        for a, (t,) in small.trans[s].items():
            nxt = big.trans[b].get(a)
            if t == ERROR and nxt == [ERROR]:
                continue
            if not nxt or nxt[0] == ERROR or t == ERROR:
                return False
            if (t, nxt[0]) not in seen:
                seen.add((t, nxt[0]))
                stack.append((t, nxt[0]))
    return True


def fluent_lts(fl):
    alpha = fl.initiating | fl.terminating
    row = {a: [1 if a in fl.initiating else 0] for a in alpha}
    return LTS(fl.name, alpha, [dict(row), dict(row)], 1 if fl.initially else 0)


# ------------------------------------------------------------ conformance files
@needs_vectors
@pytest.mark.parametrize("path", VECTORS, ids=[p.stem for p in VECTORS])
def test_conformance_vector_loads_or_fails_as_mtsa(path):
    exp = expected(path)

    def problems():
        spec = load_spec_file(path)
        return spec, {n: spec.synthesis_problem(n) for n, c in spec.composites.items()
                      if c.kind != "plain"}

    if exp["outcome"] == "error":
        with pytest.raises(FspError):
            problems()
        return
    spec, probs = problems()
    declared = {n for n, c in exp["composites"].items() if c["verdict"] != "process"}
    assert set(probs) == declared
    for name, prob in probs.items():
        assert isinstance(prob, SynthesisProblem)
        assert prob.plant.is_deterministic()
        comp = exp["composites"][name]
        if comp["verdict"] == "realizable":
            # MTSA's controller only does what the plant allows.
            assert trace_included(controller_lts(comp), prob.plant), name
    # Plain composites compose once controllers are supplied.
    for name, comp in exp["composites"].items():
        if comp["verdict"] == "process":
            lts = spec.compose(name, resolve=lambda n: controller_lts(exp["composites"][n]))
            assert lts.n_states == comp["states"]


@needs_vectors
def test_firepatrol_plant_and_game_size():
    spec = load_spec_file(CONFORMANCE / "firepatrol.lts")
    prob = spec.synthesis_problem("C")
    plant = prob.plant
    assert plant.is_deterministic()
    assert set(prob.fluents) == {"HasNextF"}
    assert [g.name for g in prob.guarantees] == ["PHI0"] and prob.assumptions == []
    assert prob.safety_names == ["PHI1", "PHI2"]
    assert "hasNext" in prob.controllable and "yNext" not in prob.controllable
    reaches_error = any(t == ERROR for _, _, t in plant.edges())
    # MTSA reports 601 game states: plant x HasNextF, ERROR state included.
    game = lts_ops.compose([plant, fluent_lts(prob.fluents["HasNextF"])], "game")
    assert reaches_error
    assert game.n_states + 1 == 601
    assert plant.n_states + 1 == 601
    assert prob.warnings == []


@needs_vectors
def test_t8_foreign_fluent_action_is_a_free_move_and_warned():
    prob = load_spec_file(CONFORMANCE / "t8.lts").synthesis_problem("C")
    assert "z" not in prob.plant.alphabet
    assert prob.fluents["F"].terminating == {"a", "z"}
    assert any("z" in w and "free" in w for w in prob.warnings)
    # Composing the goal fluent in (as the game does) makes z a self-loop everywhere.
    game = lts_ops.compose([prob.plant, fluent_lts(prob.fluents["F"])], "g")
    assert all("z" in row for row in game.trans)


@needs_vectors
def test_t6_action_in_liveness_is_refused():
    with pytest.raises(FspError, match="Liveness goals and assumptions may not use events"):
        load_spec_file(CONFORMANCE / "t6.lts").synthesis_problem("C")


@needs_vectors
def test_t14_temporal_operator_in_liveness_is_refused():
    with pytest.raises(FspError, match="UnsupportedOperationException") as info:
        load_spec_file(CONFORMANCE / "t14.lts").synthesis_problem("C")
    assert info.value.line == 4


@needs_vectors
def test_t15_parse_error_message():
    with pytest.raises(FspError, match=r"\) expected to end LTL expression") as info:
        load_spec_file(CONFORMANCE / "t15.lts")
    assert info.value.line == 4 and info.value.filename.endswith("t15.lts")


@needs_vectors
def test_t3_property_versus_constraint():
    spec = load_spec_file(CONFORMANCE / "t3.lts")
    cp, ck = spec.synthesis_problem("CP"), spec.synthesis_problem("CK")
    assert (0, "u", ERROR) in cp.plant.edges()
    assert "u" not in ck.plant.trans[0] and "u" in ck.plant.alphabet
    assert any("constraint K" in w for w in ck.warnings)


@needs_vectors
def test_t11_plain_process_is_constraint_property_is_requirement():
    spec = load_spec_file(CONFORMANCE / "t11.lts")
    assert list(spec.synthesis_problem("C1").plant.edges()) == [(0, "c", 0)]
    assert (0, "u", ERROR) in spec.synthesis_problem("C2").plant.edges()


@needs_vectors
def test_t9_minimal_controller_minimises_the_plant():
    spec = load_spec_file(CONFORMANCE / "t9.lts")
    c, mc = spec.synthesis_problem("C"), spec.synthesis_problem("MC")
    assert c.plant.n_states == 3 and mc.plant.n_states == 2
    assert [g.name for g in mc.guarantees] == ["GL", "GR"]
    assert spec.composites["MC"].prefixes == {"minimal"}


@needs_vectors
def test_t12_assumptions_and_guarantees_in_order():
    prob = load_spec_file(CONFORMANCE / "t12.lts").synthesis_problem("C")
    assert [(g.name, g.formula) for g in prob.assumptions] == [("NOTM", ("not", ("fluent", "InM")))]
    assert [(g.name, g.formula) for g in prob.guarantees] == [("AtG", ("fluent", "AtG"))]
    assert set(prob.fluents) == {"InM", "AtG"}


# --------------------------------------------------------------- API behaviour
BASE = """
set Ctrl = {go, back}
ENV = (tick -> ENV | go -> B), B = (back -> ENV).
fluent AtB = <go, back>
assert G = AtB
"""


def problem(spec_body, composite="controller ||C = (ENV)~{S}.", base=BASE):
    return load_spec(base + spec_body + "\n" + composite).synthesis_problem("C")


def test_goal_formulas_are_over_fluents_only_and_inline_asserts():
    text = ("range R = 1..2\nfluent F[i:R] = <a[i], b[i]>\nassert H = (F[1] || F[2])\n"
            "assert K = (H && !AtB)\n"
            "controllerSpec S = { liveness = {K, F[2]} controllable = {Ctrl} }")
    prob = problem(text)
    assert prob.guarantees[0].formula == (
        "and", ("or", ("fluent", "F.1"), ("fluent", "F.2")), ("not", ("fluent", "AtB")))
    assert prob.guarantees[1].name == "F.2"
    assert set(prob.fluents) == {"F.1", "F.2", "AtB"}


def test_assumption_must_be_an_assert():
    with pytest.raises(FspError, match="Assertion not defined"):
        problem("controllerSpec S = { assumption = {AtB} liveness = {G} controllable = {Ctrl} }")


def test_ltl_property_is_not_a_goal():
    with pytest.raises(FspError, match="Fluent/assertion not defined"):
        problem("ltl_property P = [](go -> AtB)\n"
                "controllerSpec S = { liveness = {P} controllable = {Ctrl} }")


def test_action_label_listed_in_liveness():
    with pytest.raises(FspError, match="may not use events"):
        problem("controllerSpec S = { liveness = {go} controllable = {Ctrl} }")


def test_unsupported_controller_spec_keys_are_listed():
    for key in ("reachability", "concurrencyFluents = {G}", "non_transient"):
        with pytest.raises(FspError, match="not supported") as info:
            problem("controllerSpec S = { liveness = {G} controllable = {Ctrl} " + key + " }")
        assert "reachability" in str(info.value) and "lazyness" in str(info.value)


def test_nonblocking_is_accepted():
    assert problem("controllerSpec S = { liveness = {G} controllable = {Ctrl} nonblocking }")


def test_missing_controllable():
    with pytest.raises(FspError, match="no controllable"):
        problem("controllerSpec S = { liveness = {G} }")


def test_controllable_names_not_in_plant_are_warned():
    prob = problem("set C2 = {go, back, gooo}\n"
                   "controllerSpec S = { liveness = {G} controllable = {C2} }")
    assert "gooo" in prob.controllable
    assert any("gooo" in w for w in prob.warnings)


def test_inline_controllable_labels():
    prob = problem("controllerSpec S = { liveness = {G} controllable = {go, back} }")
    assert prob.controllable == {"go", "back"}


def test_nondeterministic_plant_with_nonblocking_goes_to_the_knowledge_game():
    # Without nonblocking MTSA's controlled determinisation applies (test_fsp_dialect.py);
    # with it, NondetControlProblem: the plant stays nondeterministic for the knowledge
    # game (tests/test_synthesis_knowledge.py).
    p = problem("controllerSpec S = { liveness = {G} controllable = {Ctrl} nonblocking }",
                base="set Ctrl = {c, r}\nENV = (y -> c -> r -> ENV | y -> r -> ENV).\n"
                     "fluent AtB = <c, r>\nassert G = AtB\n")
    assert len(p.plant.trans[p.plant.initial]["y"]) == 2
    assert any("NondetControlProblem" in w for w in p.warnings)


def test_tau_plant_with_nonblocking_is_refused():
    # Without nonblocking MTSA's tau removal + legal controllers apply (test_fsp_dialect.py).
    with pytest.raises(FspError, match="tau"):
        problem("controllerSpec S = { liveness = {G} controllable = {Ctrl} nonblocking }\n"
                "||H = (ENV) \\ {tick}.", composite="controller ||C = (H)~{S}.")


def test_deterministic_prefix_is_applied_to_the_plant():
    text = ("set Ctrl = {c, r}\nENV = (y -> c -> r -> ENV | y -> r -> ENV).\n"
            "fluent AtB = <c, r>\nassert G = AtB\n"
            "controllerSpec S = { liveness = {G} controllable = {Ctrl} }\n"
            "deterministic controller ||C = (ENV)~{S}.")
    prob = load_spec(text).synthesis_problem("C")
    assert prob.plant.is_deterministic()


def test_safety_resolution_order_and_kinds():
    text = ("property NOB = (go -> back -> NOB).\n||SAFE = (NOB).\n"
            "ltl_property P = [](tick -> AtB)\n"
            "controllerSpec S = { safety = {SAFE, P} liveness = {G} controllable = {Ctrl} }")
    prob = problem(text)
    assert prob.safety_names == ["SAFE", "P"]
    assert any(t == ERROR for _, _, t in prob.plant.edges())


def test_assert_in_safety_is_an_error():
    with pytest.raises(FspError, match="Safety property G is not defined"):
        problem("controllerSpec S = { safety = {G} liveness = {G} controllable = {Ctrl} }")


def test_foreign_property_action_is_warned():
    prob = problem("ltl_property P = [](zz -> AtB)\n"
                   "controllerSpec S = { safety = {P} liveness = {G} controllable = {Ctrl} }")
    assert "zz" in prob.plant.alphabet
    assert any("zz" in w and "free moves" in w for w in prob.warnings)


def test_environment_alphabet_and_body_order():
    spec = load_spec(BASE + "OTHER = (x -> OTHER).\n"
                     "ltl_property P = [](q -> AtB)\n"
                     "controllerSpec S = { safety = {P} liveness = {G} controllable = {Ctrl} }\n"
                     "controller ||C = (ENV || OTHER)~{S}.")
    assert spec.environment_alphabet("C") == {"tick", "go", "back", "x"}
    assert [m.name for m in spec.body_machines("C")] == ["ENV", "OTHER"]
    assert "q" in spec.synthesis_problem("C").plant.alphabet


def test_goal_without_controller_keyword_is_plain_and_warned():
    spec = load_spec(BASE + "controllerSpec S = { liveness = {G} controllable = {Ctrl} }\n"
                     "||C = (ENV)~{S}.")
    assert spec.composites["C"].kind == "plain"
    assert any("ignores the goal" in w for w in spec.warnings)


def test_undefined_controller_spec():
    with pytest.raises(FspError, match="controllerSpec Nope is not defined"):
        load_spec(BASE + "controller ||C = (ENV)~{Nope}.")


def test_finish_controller_applies_hiding():
    spec = load_spec(BASE + "controllerSpec S = { liveness = {G} controllable = {Ctrl} }\n"
                     "controller ||C = (ENV)\\{tick}~{S}.")
    prob = spec.synthesis_problem("C")
    assert "tick" in prob.plant.alphabet          # hiding comes after synthesis
    shown = spec.finish_controller("C", prob.plant)
    assert "tick" not in shown.alphabet


def test_fluent_sets_must_be_disjoint():
    with pytest.raises(FspError, match="True & False sets must be disjoint"):
        load_spec("fluent F = <{a, b}, {b, c}>")


@needs_vectors
def test_on_the_fly_monitors_give_the_same_plant_language(monkeypatch):
    import iterplan_compiler.fsp.elaborate as spec_module

    explicit = load_spec_file(CONFORMANCE / "firepatrol.lts").synthesis_problem("C").plant
    monkeypatch.setattr(spec_module, "MONITOR_EXPLICIT_CAP", 2)
    prob = load_spec_file(CONFORMANCE / "firepatrol.lts").synthesis_problem("C")
    assert any("on the fly" in w for w in prob.warnings)
    lazy = prob.plant
    assert lazy.is_deterministic()
    assert lazy.n_states >= explicit.n_states
    a, b = lts_ops.minimise(explicit), lts_ops.minimise(lazy)
    assert a.n_states == b.n_states
    assert trace_included(a, b) and trace_included(b, a)


def test_plant_of_indexed_sensors_has_tens_of_thousands_of_states():
    text = """
const N = 5
range R = 1..N
set Controllable = {hasNext, removeNext, reset, ask[R], goto[R]}
IT = I[1], I[i:R] = (hasNext -> (yNext[i] -> goto[i] -> removeNext -> I[(i % N) + 1]
                                 | nNext -> reset -> I[1])).
SENSOR(K=1) = (ask[K] -> (fire[K] -> SENSOR | noFire[K] -> SENSOR)).
||ENV = (IT || forall [i:R] SENSOR(i)).
fluent Asked[i:R] = <{fire[i], noFire[i]}, hasNext>
fluent HasNextF = <hasNext, {removeNext, reset, nNext, yNext[R]}>
assert PHI0 = HasNextF
ltl_property PHI1 = [](forall [i:R] (goto[i] -> Asked[i]))
controllerSpec G = { safety = {PHI1} liveness = {PHI0} controllable = {Controllable} }
controller ||C = (ENV)~{G}.
"""
    prob = load_spec(text).synthesis_problem("C")
    assert prob.plant.is_deterministic()
    assert "goto.5" in prob.controllable and "fire.5" not in prob.controllable
    assert prob.plant.n_states > 10 ** 4
    # goto[i] before sensor i answered violates PHI1.
    assert any(t == ERROR and a.startswith("goto") for _, a, t in prob.plant.edges())


def test_empty_concurrency_fluents_is_a_no_op_and_a_non_empty_list_is_refused():
    # MTSA's applyLatencyHeuristic prunes only for a non-empty list (srobot_concurrency_empty).
    assert problem("controllerSpec S = { liveness = {G} concurrencyFluents = {} controllable = {Ctrl} }")
    with pytest.raises(FspError, match="concurrencyFluents' is not supported"):
        problem("controllerSpec S = { liveness = {G} concurrencyFluents = {G} controllable = {Ctrl} }")
