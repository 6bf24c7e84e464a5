"""MTSA dialect: elaboration rules and extensions, against tests/vectors/dialect/."""

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from iterplan.commands.synth import synth
from iterplan_compiler.fsp import FspError, load_spec, load_spec_file
from iterplan_compiler.lts import ERROR, LTS
from iterplan_compiler.synthesis.api import solve_composite
from iterplan_compiler.synthesis.check import check_controller

VECTORS = Path(__file__).resolve().parent / "vectors" / "dialect"


def vector(name):
    path = next(VECTORS.glob(name + "*.lts"))
    exp_path = path.with_suffix("").with_suffix(".expected.json")
    exp = json.loads(exp_path.read_text()) if exp_path.exists() else None
    return path, exp


def traces_equal(lts, transitions) -> bool:
    """Deterministic ``lts`` and MTSA's transition list have the same traces."""
    exp = {}
    for s, a, t in transitions:
        exp.setdefault(s, {})[a] = t
    seen = {(lts.initial, 0)}
    stack = list(seen)
    while stack:
        s, e = stack.pop()
        mine = {a: ts[0] for a, ts in lts.trans[s].items()} if s != ERROR else {}
        theirs = exp.get(e, {})
        if set(mine) != set(theirs):
            return False
        for a, t in mine.items():
            pair = (t, theirs[a])
            if pair not in seen:
                seen.add(pair)
                stack.append(pair)
    return True


# ---------------------------------------------------------------- MEDICAL5 class
def test_medical5_set_of_bracketed_labels_indexes_a_local_process():
    # Issue 13: R[s:StainPlus] with StainPlus = {[1],[0]} was not expanded, so R[0] became
    # ERROR and the verdict was a silent "unrealizable". LTSA's Value(String) makes the
    # labels "0" and "1" the numbers 0 and 1.
    path, _ = vector("medical5_set_index")
    spec = load_spec_file(path)
    p = spec.process("P")
    assert ERROR not in {t for _, _, t in p.edges()}
    assert p.alphabet == {"enter", "go", "done"}
    result = solve_composite(spec, "C")
    assert result.verdict == "realizable"
    assert result.controller.n_states == 4
    assert not any("not in the plant" in w for w in result.warnings)


def test_ltl_property_not_rooted_in_box_allows_everything_once_it_holds():
    # The hospital.lts class of MTSA's corpus (realizable for current MTSA): after `pm`
    # the property (!s W pm) holds for good and MTSA's automaton allows pm and s freely.
    path, _ = vector("ltl_weak_until_true_sink")
    result = solve_composite(load_spec_file(path), "C")
    assert result.verdict == "realizable"
    assert traces_equal(result.controller, [(0, "pm", 1), (1, "pm", 1), (1, "s", 1)])


def test_foreach_in_a_choice_and_a_set_named_shared_prefix():
    # The CTP_DET6.lts class of MTSA's corpus (realizable for current MTSA): every choice of
    # `(foreach [w:R] ...)` once per w, and `Name.[i]::Driver` with Name a set.
    path, _ = vector("foreach_choice")
    spec = load_spec_file(path)
    road = spec.process("Driver")
    assert {a for _, a, _ in road.edges()} == {"pick.0", "pick.1", "go.0", "go.1", "arrived", "crash"}
    assert sum(1 for _, _, t in road.edges() if t == ERROR) == 2
    result = solve_composite(spec, "C")
    assert result.verdict == "realizable"
    assert result.controller.alphabet >= {"car.0.go.0", "car.0.arrived"}
    # The controller drives on the road it picked, never on the other one.
    edges = set(result.controller.edges())
    after = {a: t for s, a, t in edges if s == result.controller.initial}
    assert {a for s, a, _ in edges if s == after["car.0.pick.0"]} == {"car.0.go.0"}


def test_set_name_followed_by_the_final_dot_is_still_a_process():
    spec = load_spec("set Name = {a}\nName = (a -> Name).\n||G = Name.\n")
    assert spec.compose("G").alphabet == {"a"}


def test_lazyness_allows_bounded_rank_worse_moves_as_mtsa_lazy_solver():
    # The cars2/cars3 class of MTSA's corpus (realizable for current MTSA): same verdict as
    # GR(1); LazyGRGameSolver's strategy memory (state, guarantee, lazyness), from lazyness 2.
    path, _ = vector("lazyness")
    spec = load_spec_file(path)
    plain = solve_composite(spec, "P")
    assert traces_equal(plain.controller, [(0, "a", 1), (1, "g", 0)])
    lazy = solve_composite(spec, "C")
    assert lazy.verdict == "realizable"
    assert traces_equal(lazy.controller, [
        (0, "a", 1), (1, "g", 0), (0, "b", 2), (2, "c", 1), (2, "d", 3), (3, "c", 1)])
    assert lazy.controller.n_states == 6      # (G, lazyness) kept apart, as MTSA does


def test_lazyness_is_refused_off_the_gr1_path():
    text = ("E = (a -> E).\nfluent F = <a, b>\ncontrollerSpec S = {\n liveness = {F}\n "
            "lazyness = 1\n controllable = {a}\n}\nheuristic ||H = (E)~{S}.\n")
    with pytest.raises(FspError, match="lazyness on a heuristic composite"):
        solve_composite(load_spec(text), "H")


def test_set_values_compare_as_numbers_and_labels():
    spec = load_spec("set S = {[0], [1], x}\n"
                     "P = Q[0], Q[s:S] = (when (s == 1) one -> Q['x] | when (s == 'x) ex -> STOP"
                     " | when (s == 0) zero -> Q[1]).")
    p = spec.process("P")
    assert sorted(a for _, a, _ in p.edges()) == ["ex", "one", "zero"]


def test_decimal_looking_set_label_is_refused():
    with pytest.raises(FspError, match="decimal"):
        load_spec("set S = {[1].[5]}\nP = Q[1], Q[s:S] = (a -> STOP).").process("P")


# ------------------------------------------------------- references and ERROR
def test_v13_reference_to_top_level_process_is_error():
    path, exp = vector("v13")
    result = solve_composite(load_spec_file(path), "C")
    assert result.verdict == exp["composites"]["C"]["verdict"] == "unrealizable"
    assert any("Other defined to be ERROR" in w for w in result.warnings)


# ------------------------------------------------------------- --backend mtsa
MTSA_JAR = os.environ.get("MTSA_JAR")


@pytest.mark.skipif(not MTSA_JAR, reason="set MTSA_JAR=/path/to/mtsa.jar to run against real MTSA")
def test_backend_mtsa_takes_the_file_as_it_is(tmp_path):
    # An MTS plant under a `minimal controller`: the builtin refuses it, MTSA solves it.
    # The file is handed to MTSA without the builtin front end deciding anything.
    path, _ = vector("maybe_minimal_2014_syntax")
    runner = CliRunner()
    builtin = runner.invoke(synth, [str(path), "-o", str(tmp_path)])
    assert builtin.exit_code == 2
    res = runner.invoke(synth, [str(path), "--backend", "mtsa", "--mtsa-jar", MTSA_JAR,
                                "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "C: realizable" in res.output


def test_backend_mtsa_without_a_jar_fails_cleanly_on_a_spec_the_builtin_refuses(tmp_path, monkeypatch):
    monkeypatch.delenv("MTSA_JAR", raising=False)
    path, _ = vector("maybe_minimal_2014_syntax")
    res = CliRunner().invoke(synth, [str(path), "--backend", "mtsa", "--controller", "C",
                                     "-o", str(tmp_path)])
    assert res.exit_code == 2
    assert "MTSA_JAR" in res.output and "'?'" not in res.output


def test_v14_error_initial_component_heuristic_versus_controller():
    # DCS never takes tau, so `Bad = Undefined.` (0 -tau-> ERROR) is neutral for a heuristic
    # composite; a monolithic controller composite loses to the hidden step into ERROR.
    path, exp = vector("v14")
    spec = load_spec_file(path)
    h = solve_composite(spec, "H")
    c = solve_composite(spec, "C")
    assert h.verdict == exp["composites"]["H"]["verdict"] == "realizable"
    assert traces_equal(h.controller, exp["composites"]["H"]["transitions"])
    assert c.verdict == exp["composites"]["C"]["verdict"] == "unrealizable"


def test_heuristic_error_initial_component_keeps_its_alphabet():
    # MTSA's deliveryGrid benchmarks: Matrix = Elem[2][2] is out of range, so Matrix is
    # 0 -tau-> ERROR over all go/arrived labels; under DCS it blocks them (never moves).
    spec = load_spec("Matrix = Elem[2], Elem[i:0..1] = (go[i] -> Elem[i]).\n"
                     "Robot = (go[0..1] -> Robot | grab -> Robot).\n"
                     "fluent G = <grab, go[0..1]>\nassert A = G\n"
                     "set Ctrl = {go[0..1], grab}\n"
                     "controllerSpec S = { liveness = {A} controllable = {Ctrl} }\n"
                     "heuristic ||H = (Robot || Matrix)~{S}.")
    result = solve_composite(spec, "H")
    assert result.verdict == "realizable"
    assert result.controller.alphabet >= {"go.0", "go.1"}
    assert all(a == "grab" for _, a, _ in result.controller.edges())


# ------------------------------------------------------------------ redefinition
def test_v17_process_and_composite_may_share_a_name_and_the_body_uses_the_process():
    path, exp = vector("v17")
    result = solve_composite(load_spec_file(path), "C")
    comp = exp["composites"]["C"]
    assert result.verdict == comp["verdict"] == "realizable"
    assert traces_equal(result.controller, comp["transitions"])


def test_v19_duplicate_process_is_fatal_with_mtsa_message():
    path, exp = vector("v19")
    with pytest.raises(FspError, match=exp["mtsa_message"]) as info:
        load_spec_file(path)
    assert info.value.line == 3 and info.value.exit_code == 2


@pytest.mark.parametrize("text, message", [
    ("const N = 1\nconst N = 2", "duplicate constant definition: N"),
    ("set S = {a}\nset S = {b}", "duplicate set definition: S"),
    ("fluent F = <a, b>\nfluent F = <b, a>", "duplicate LTL predicate definition: F"),
    ("fluent F = <a, b>\nassert A = F\nassert A = !F", "duplicate LTL property definition: A"),
    ("P = (a -> P).\nassert P = F\nfluent F = <a, b>", "name already defined  P"),
    ("P = (a -> P).\n||C = (P).\n||C = (P).", "duplicate composite definition: C"),
])
def test_same_table_duplicates_are_fatal(text, message):
    with pytest.raises(FspError, match=message):
        load_spec(text)


def test_names_in_different_tables_coexist():
    spec = load_spec("set P = {a}\nP = (a -> P).\nfluent F = <a, b>\nassert F = !F\n||P = (P).")
    assert "P" in spec.processes and "P" in spec.composites and "P" in spec.scope.sets


# ------------------------------------------------------------ updatingController
def test_updating_controller_block_parses_and_is_solved():
    path, _ = vector("updating_controller")
    spec = load_spec_file(path)
    assert spec.composites["UpdCont"].kind == "updatingController"
    assert spec.composites["UpdCont"].update == {"oldController": "EC", "mapping": "EC",
                                                  "oldGoal": "S", "newGoal": "S"}
    assert solve_composite(spec, "Old").verdict == "realizable"   # the rest of the file works
    result = solve_composite(spec, "UpdCont")   # synthesis/update.py; vectors in test_synthesis_update
    assert result.realizable and "beginUpdate" in result.controller.alphabet
    assert any("no reconfigure event" in w for w in result.warnings)
    with pytest.raises(FspError, match="updatingController UpdCont") as info:
        spec.synthesis_problem("UpdCont")         # not a controllerSpec game
    assert info.value.line == 6


@pytest.mark.parametrize("body, message", [
    ("mapping = M,\n oldController = E,", "} expected"),        # out of MTSA's key order
    ("oldEnvironment = E,", "} expected"),                       # 2014 syntax
    ("oldController = E", "','"),                                 # the comma is required
])
def test_updating_controller_syntax_as_mtsa(body, message):
    with pytest.raises(FspError, match=message):
        load_spec("updatingController U = {\n " + body + "\n}")


# ------------------------------------------------------------------------ audit
def test_deterministic_controller_hides_before_synthesis_as_mtsa():
    # applyOperations: hiding, then determinise, then synthesis. Hiding `x` first makes
    # the plant (a -> b) after determinisation: `b` is reached and the goal holds.
    spec = load_spec("E = (a -> x -> b -> E | a -> c -> E).\nfluent B = <b, a>\nassert G = B\n"
                     "set Ctrl = {a}\ncontrollerSpec S = { liveness = {G} controllable = {Ctrl} }\n"
                     "deterministic controller ||C = (E)\\{x}~{S}.\n"
                     "minimal controller ||M = (E)\\{x}~{S}.")
    problem = spec.synthesis_problem("C")
    assert "x" not in problem.plant.alphabet and problem.plant.is_deterministic()
    with pytest.raises(FspError, match="tau"):    # minimal with tau: refused, not approximated
        spec.synthesis_problem("M")


# ------------------------------------------------------------------ parameters
def test_v15_parameterised_assert_and_ltl_property():
    path, exp = vector("v15")
    spec = load_spec_file(path)
    result = solve_composite(spec, "C")
    comp = exp["composites"]["C"]
    assert result.verdict == comp["verdict"] == "realizable"
    assert traces_equal(result.controller, comp["transitions"])
    assert spec.monitor("NoSkip", (0,)).name == "NoSkip(0)"


def test_parameterised_assert_macro_with_nested_arguments():
    # The shape of MTSA's Patrol_3_Locations.lts (the authors' iterator example).
    spec = load_spec("range R = 0..1\nfluent Y[s:R] = <y[s], h>\nfluent N[s:R] = <n[s], h>\n"
                     "assert Resp(S=0) = (Y[S] || N[S])\nassert Both(S=0) = (Resp(S) && Y[S])\n"
                     "assert G = Both(1)\n"
                     "ltl_property P(S=0) = [](h -> Both(S))\n"
                     "E = (h -> (y[0] -> E | y[1] -> E)).\n||Env = (E || P(1)).")
    assert spec._expander().inline_assert("G", None) == (
        "and", ("or", ("fluent", "Y.1"), ("fluent", "N.1")), ("fluent", "Y.1"))
    with pytest.raises(FspError, match="Actual parameters do not match formals: Resp"):
        spec._expander().inline_assert("Resp", None, [0, 1])
    assert (0, "h", ERROR) in spec.compose("Env").edges()   # Y.1 is false right after h


# --------------------------------------------------------------------- failure
def test_v05_failure_excuses_the_guarantee():
    path, exp = vector("v05")
    spec = load_spec_file(path)
    c, c0 = solve_composite(spec, "C"), solve_composite(spec, "C0")
    assert c.verdict == exp["composites"]["C"]["verdict"] == "realizable"
    assert traces_equal(c.controller, exp["composites"]["C"]["transitions"])
    assert c0.verdict == exp["composites"]["C0"]["verdict"] == "unrealizable"
    report = check_controller(spec.synthesis_problem("C"), c.controller)
    assert report.ok, report.format()


def test_failure_is_refused_for_heuristic_as_mtsa():
    text = vector("v05")[0].read_text().replace("controller ||C =", "heuristic ||C =")
    with pytest.raises(FspError, match="Failure tag is not supported for heuristic analysis"):
        solve_composite(load_spec(text), "C")


# --------------------------------------------------------------------- marking
@pytest.mark.parametrize("name, composite", [("v01", "C"), ("v02", "C"), ("v03", "C")])
def test_marking_nonblocking_verdicts_as_mtsa(name, composite):
    path, exp = vector(name)
    spec = load_spec_file(path)
    result = solve_composite(spec, composite)
    want = exp["composites"][composite]
    assert result.verdict == want["verdict"]
    if result.verdict == "realizable":
        # DCS controllers are not unique: check the property, and here MTSA's is the supremal one.
        assert check_controller(spec.synthesis_problem(composite), result.controller).ok
        assert result.controller.n_states == want["states"]
        assert traces_equal(result.controller, want["transitions"])


def test_v01_is_not_gr1():
    # []<>done would be unrealizable (the environment can fail forever); nonblocking is not.
    text = vector("v01")[0].read_text().replace("marking = {done}\n  nonblocking", "liveness = {D}")
    text = "fluent Dn = <done, start>\nassert D = Dn\n" + text
    assert solve_composite(load_spec(text), "C").verdict == "unrealizable"


def test_v04_marking_is_ignored_on_a_controller_composite():
    path, exp = vector("v04")
    result = solve_composite(load_spec_file(path), "C")
    assert result.verdict == "realizable"
    assert traces_equal(result.controller, exp["composites"]["C"]["transitions"])
    assert any("marking" in w and "ignored" in w for w in result.warnings)


@pytest.mark.parametrize("spec_body, prefix, message", [
    ("liveness = {A} marking = {done} nonblocking", "heuristic", "only one of them"),
    ("marking = {done}", "heuristic", "add nonblocking"),
    ("liveness = {A} nonblocking", "heuristic", "nonblocking DCS"),
    ("liveness = {A} marking = {done}", "monolithicDirector", "not goals and assumptions"),
])
def test_marking_combinations_mtsa_refuses_or_iterplan_does_not_decide(spec_body, prefix, message):
    text = ("Env = (start -> done -> Env).\nfluent F = <done, start>\nassert A = F\n"
            "set Ctrl = {start, done}\n"
            f"controllerSpec G = {{ controllable = {{Ctrl}} {spec_body} }}\n{prefix} ||C = (Env)~{{G}}.")
    with pytest.raises(FspError, match=message):
        solve_composite(load_spec(text), "C")


def test_nonblocking_check_catches_a_blocking_controller():
    # v03's plant itself as the controller: no deadlock, no ERROR, but after `fail` the
    # `spin` loop never reaches `done` again.
    problem = load_spec_file(vector("v03")[0]).synthesis_problem("C")
    report = check_controller(problem, problem.plant, all_failures=True)
    assert not report.ok and any(f.prop == "nonblocking" for f in report.failures)


# ------------------------------------------------------------------------- MTS
@pytest.mark.parametrize("name, answer", [("v08", "all"), ("v09", "some")])
def test_mts_maybe_labels_all_or_some_implementations(name, answer):
    path, exp = vector(name)
    result = solve_composite(load_spec_file(path), "C")
    want = exp["composites"]["C"]
    assert result.verdict == want["verdict"] == "realizable"
    assert result.mts_answer == answer
    assert answer.capitalize() in result.warnings[0]
    assert result.controller.n_states == want["states"]
    assert traces_equal(result.controller, want["transitions"])


def test_mts_no_implementation_is_unrealizable():
    spec = load_spec("fluent Done = <work, go>\nassert D = Done\n"
                     "Env = (go -> W), W = (fail -> Dead | work? -> Env), Dead = (spin -> Dead).\n"
                     "controllerSpec G = { liveness = {D} controllable = {go} }\n"
                     "controller ||C = (Env)~{G}.")
    result = solve_composite(spec, "C")
    assert result.verdict == "unrealizable" and result.mts_answer == "no"


def test_mts_plant_must_be_deterministic_as_mtsa():
    spec = load_spec("Env = (go? -> A | go -> B), A = (a -> Env), B = (b -> Env).\n"
                     "controllerSpec G = { controllable = {go} }\ncontroller ||C = (Env)~{G}.")
    with pytest.raises(FspError, match=r"The domain model \[C\] must be deterministic \[FM-2012\]"):
        solve_composite(spec, "C")


def test_mts_composition_synchronises_on_the_base_label():
    from iterplan_compiler.fsp import mts
    spec = load_spec("A = (x? -> y -> A).\nB = (x -> z -> B).")
    plant = mts.compose_mts([spec.process("A"), spec.process("B")], "P")
    assert plant.alphabet == {"x", "y", "z"}
    assert set(plant.trans[0]) == {"x?"}          # one synchronised move, maybe


# ------------------------------------------------------- nondeterministic plants
def test_v10_nondeterministic_plant_legal_controller():
    path, exp = vector("v10")
    result = solve_composite(load_spec_file(path), "C")
    want = exp["composites"]["C"]
    assert result.verdict == want["verdict"] == "realizable"
    assert "-1" not in {a for _, a, _ in result.controller.edges()}
    assert traces_equal(result.controller, want["transitions"])   # retry (only in B) is gone


def bisimilar_to(lts, transitions) -> bool:
    """Strong bisimilarity of ``lts`` (from its initial state) and MTSA's transition
    list (from state 0), by naive partition refinement on the disjoint union."""
    succ = {}
    for s, row in enumerate(lts.trans):
        succ[("a", s)] = {(a, ("a", t)) for a, ts in row.items() for t in ts}
    for s, a, t in transitions:
        succ.setdefault(("b", s), set()).add((a, ("b", t)))
        succ.setdefault(("b", t), set())
    for node in [n for moves in list(succ.values()) for _, n in moves]:
        succ.setdefault(node, set())
    block = {n: 0 for n in succ}
    while True:
        sig = {n: frozenset((a, block[t]) for a, t in succ[n]) for n in succ}
        ids: dict = {}
        new = {n: ids.setdefault((block[n], sig[n]), len(ids)) for n in succ}
        if len(set(new.values())) == len(set(block.values())):
            return new[("a", lts.initial)] == new[("b", 0)]
        block = new


@pytest.mark.parametrize("composite", ["S", "P", "CD"])
def test_v18_starenv_plant_controlled_det_as_mtsa(composite):
    path, exp = vector("v18")
    result = solve_composite(load_spec_file(path), composite)
    want = exp["composites"][composite]
    assert result.verdict == "process" and result.controller.n_states == want["states"]
    assert bisimilar_to(result.controller, want["transitions"])


def test_bisimilar_to_can_fail():
    path, exp = vector("v18")
    s = solve_composite(load_spec_file(path), "S").controller
    assert not bisimilar_to(s, exp["composites"]["P"]["transitions"])


def test_v12_tau_plant_partial_observability():
    path, exp = vector("v12")
    result = solve_composite(load_spec_file(path), "C")
    want = exp["composites"]["C"]
    assert result.verdict == want["verdict"] == "realizable"
    assert traces_equal(result.controller, want["transitions"])      # `internal` is gone


def test_tau_removal_is_mtsas():
    from iterplan_compiler.fsp import lts_ops
    # 0 -tau-> 1 -a-> 2 -tau-> 3 -b-> 0 ; 2 also -c-> 0. The start gets -2 to 1.
    lts = LTS("T", frozenset({"a", "b", "c"}),
              [{"tau": [1]}, {"a": [2]}, {"tau": [3], "c": [0]}, {"b": [0]}], 0)
    out = lts_ops.tau_removal(lts)
    assert "tau" not in {a for _, a, _ in out.edges()}
    # the start is conducing once it has -2: it also takes the moves of its tau successors
    assert out.trans[out.initial].keys() == {"-2", "a"}
    # from the conducing state after `a`: its own c and, through tau, b
    one = out.trans[out.initial]["-2"][0]
    after_a = out.trans[one]["a"]
    assert len(after_a) == 2       # a leads to 2 and to 3 (tau-reachable): nondeterministic
    # a tau cycle diverges to ERROR
    loop = LTS("L", frozenset({"a"}), [{"a": [1]}, {"tau": [2]}, {"tau": [1]}], 0)
    assert lts_ops.tau_removal(loop).trans[0]["a"] == [ERROR]


def test_fluent_indexed_by_a_range_in_a_formula_is_a_disjunction():
    # FormulaFactory.make(sym, range): BLUE[ID] is BLUE.1 || BLUE.2 (MTSA's slb-bounded).
    spec = load_spec("range ID = 1..2\nfluent B[i:ID] = <in[i], out[i]>\n"
                     "set S = {x[1]}\nfluent Q[p:S] = <x, y>\nassert A = B[ID]\nassert Z = Q['x[1]]")
    assert spec._expander().inline_assert("A", None) == ("or", ("fluent", "B.1"), ("fluent", "B.2"))
    assert spec._expander().inline_assert("Z", None) == ("fluent", "Q.x.1")


# ------------------------------------------------------- sequential composition
def test_v16_parameters_guards_and_sequential_composition():
    path, exp = vector("v16")
    spec = load_spec_file(path)
    result = solve_composite(spec, "Sys")
    want = exp["composites"]["Sys"]
    assert result.controller.n_states == want["states"]
    assert bisimilar_to(result.controller, want["transitions"])
    assert not any("ERROR" in w for w in spec.warnings)


def test_sequential_element_must_reach_end():
    spec = load_spec("A = (a -> A).\nP = A; P.")
    with pytest.raises(FspError, match="process is not sequential - A"):
        spec.process("P")


# ------------------------------------------------------------------ permissive
@pytest.mark.parametrize("composite", ["C", "C0"])
def test_v07_permissive_adds_relabelled_winning_moves(composite):
    path, exp = vector("v07")
    result = solve_composite(load_spec_file(path), composite)
    want = exp["composites"][composite]
    assert result.verdict == want["verdict"] == "realizable"
    assert result.controller.n_states == want["states"]
    assert traces_equal(result.controller, want["transitions"])


# ---------------------------------------------------------------------- buchi
@pytest.mark.parametrize("composite", ["C", "C2"])
def test_v06_buchi_verdicts(composite):
    path, exp = vector("v06")
    spec = load_spec_file(path)
    result = solve_composite(spec, composite)
    assert result.verdict == exp["composites"][composite]["verdict"]
    if result.controller is not None:   # another winning controller than BGR's: check it
        assert check_controller(spec.synthesis_problem(composite), result.controller).ok


def test_check_compatibility_with_failure_makes_failure_actions_controllable():
    # v05's plant with MTSA's rule: `fail` (initiates Broken) becomes controllable. In
    # Work the uncontrollable `finish` is enabled, so the environment moves (it wins
    # races): the controller cannot force []<>Finished false, the assumption is compatible.
    text = vector("v05")[0].read_text() + (
        "\nassert Fin2 = Finished\ncontrollerSpec K = { failure = {Bro} assumption = {Fin2} "
        "controllable = {start} }\ncheckCompatibility ||K1 = (Env)~{K}.\n")
    spec = load_spec(text)
    problem = spec.synthesis_problem("K1")
    assert "fail" in problem.controllable and not problem.failures
    assert solve_composite(spec, "K1").verdict == "compatible"


def test_labelled_instances_bind_their_index_for_the_arguments():
    # MTSA's pertersonsintesis.lts: ||ENV = (n[i:1..N]:PROCESS(i)).
    spec = load_spec("const N = 2\nP(K=1) = (go[K] -> P).\n||E = (n[i:1..N]:P(i)).")
    assert spec.compose("E").alphabet == {"n.1.go.1", "n.2.go.2"}


def test_marked_dead_end_loses_as_in_dcs():
    # MTSA's test51DefensaTesis shape: the only way to the marked event ends in a state
    # with no move; DCS says unrealizable, so a dead end loses even when marked.
    spec = load_spec("Env = (go -> Done), Done = (done -> STOP).\nset Ctrl = {go, done}\n"
                     "controllerSpec G = { controllable = {Ctrl} marking = {done} nonblocking }\n"
                     "heuristic ||C = (Env)~{G}.")
    assert solve_composite(spec, "C").verdict == "unrealizable"


# ------------------------------------------------------- animation, priorities
def test_animation_blocks_are_read_and_ignored():
    spec = load_spec('E = (a -> E).\nanimation M = "maze.xml" target E actions { forall[i:0..1] {[i]/[i]} }'
                     '\n||S = (E).')
    assert spec.compose("S").n_states == 1


def test_priorities_as_ltsa():
    spec = load_spec("E = (a -> E | b -> E | c -> E).\n||H = E<<{a}.\n||L = E>>{a}.")
    assert set(spec.compose("H").trans[0]) == {"a"}
    assert set(spec.compose("L").trans[0]) == {"b", "c"}


def test_priority_on_a_controller_composite_shapes_the_plant():
    spec = load_spec("E = (a -> E | b -> E).\nset Ctrl = {a}\ncontrollerSpec S = { controllable = {Ctrl} }\n"
                     "controller ||C = E<<{a}~{S}.")
    assert set(spec.synthesis_problem("C").plant.trans[0]) == {"a"}


def test_label_constant_with_indices_inside_a_label():
    # MTSA's ProductionCell-V15-mts.lts: put.['oven[1]][C]
    spec = load_spec("P = (put.['oven[1]][2] -> P).")
    assert spec.process("P").alphabet == {"put.oven.1.2"}


def test_nondeterministic_plant_with_failure_takes_the_legal_path():
    # MTSA's FSE-JOURNAL-Services-v7: controlled determinisation, then GR(1) with failures.
    text = vector("v10")[0].read_text().replace(
        "liveness = {D}", "failure = {R}\n  liveness = {D}") + "\nfluent Rt = <retry, go>\nassert R = Rt\n"
    result = solve_composite(load_spec(text), "C")
    assert result.verdict == "realizable"
    assert any("controlled determinisation" in w for w in result.warnings)


@pytest.mark.skipif(not MTSA_JAR, reason="set MTSA_JAR=/path/to/mtsa.jar to run against real MTSA")
def test_backend_mtsa_some_implementations_is_realizable_like_the_builtin(tmp_path):
    path, _ = vector("maybe_some_2014_syntax")
    builtin = solve_composite(load_spec_file(path), "C")
    assert builtin.verdict == "realizable" and builtin.mts_answer == "some"
    res = CliRunner().invoke(synth, [str(path), "--backend", "mtsa", "--mtsa-jar", MTSA_JAR,
                                     "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "C: realizable" in res.output


def test_mts_plant_with_an_ltl_property_in_safety():
    # MTSA's 2011-MTSControl-Biscotti-V3: safety items join the MTS composition.
    spec = load_spec("fluent Hot = <heat, go>\nltl_property NotHot = [](!Hot)\n"
                     "fluent Done = <work, go>\nassert D = Done\n"
                     "Env = (go -> W), W = (work -> Env | heat? -> W).\n"
                     "controllerSpec G = { safety = {NotHot} liveness = {D} controllable = {go} }\n"
                     "controller ||C = (Env)~{G}.")
    result = solve_composite(spec, "C")
    # heat? leads to ERROR: only the implementations without it can be controlled
    assert result.verdict == "realizable" and result.mts_answer == "some"
