"""Processes, label expansion and LTS operations (composition, hiding, minimisation)."""

import pytest

from iterplan_compiler.fsp import FspError, load_spec, lts_ops
from iterplan_compiler.lts import ERROR, LTS


def edges(lts):
    return sorted(lts.edges())


def test_indexed_labels_print_with_dots():
    spec = load_spec("range R = 1..2\nP = (go[i:R] -> at[i].x -> P).")
    p = spec.process("P")
    assert p.alphabet == {"go.1", "go.2", "at.1.x", "at.2.x"}
    assert p.n_states == 3
    assert edges(p) == [(0, "go.1", 1), (0, "go.2", 2), (1, "at.1.x", 0), (2, "at.2.x", 0)]


def test_set_prefix_and_dot_compounds():
    spec = load_spec("set S = {a, b}\nP = (S.{x, y} -> P | is.next.inP -> P).")
    assert spec.process("P").alphabet == {"a.x", "a.y", "b.x", "b.y", "is.next.inP"}


def test_set_difference_and_nested_sets():
    spec = load_spec("set A = {a, b}\nset B = {A, c}\nset C = B\\{b}\nP = (C -> P).")
    assert spec.scope.sets["B"] == ["a", "b", "c"]
    assert spec.process("P").alphabet == {"a", "c"}


def test_local_processes_with_index_arithmetic():
    spec = load_spec("const N = 2\nCOUNT = C[0], C[i:0..N] = (when (i < N) inc -> C[i+1] "
                     "| when (i > 0) dec -> C[i-1]).")
    p = spec.process("COUNT")
    assert p.n_states == 3 and p.alphabet == {"inc", "dec"}


def test_guarded_out_branch_labels_are_not_in_the_alphabet():
    spec = load_spec("P = (when (0) a -> P | b -> P).")
    assert spec.process("P").alphabet == {"b"}


def test_unreachable_local_process_contributes_to_the_alphabet():
    spec = load_spec("P = (a -> P), Q = (b -> Q).")
    p = spec.process("P")
    assert p.alphabet == {"a", "b"} and p.n_states == 1


def test_alphabet_extension():
    spec = load_spec("P = (a -> P) + {x, y}.")
    assert spec.process("P").alphabet == {"a", "x", "y"}


def test_process_parameters():
    spec = load_spec("P(N=1) = (t[N] -> P).\n||C = (P(2) || P).")
    assert spec.process("P").alphabet == {"t.1"}
    assert spec.process("P", (3,)).alphabet == {"t.3"}
    assert spec.compose("C").alphabet == {"t.1", "t.2"}


def test_functions_in_expressions():
    spec = load_spec("def Twice(x) = x * 2\nP = (a[Twice(2)] -> P).")
    assert spec.process("P").alphabet == {"a.4"}


def test_stop_end_error():
    spec = load_spec("P = (a -> STOP | b -> END | c -> ERROR).")
    p = spec.process("P")
    targets = {label: t for _, label, t in p.edges()}
    assert targets["c"] == ERROR
    assert p.trans[targets["a"]] == {} and p.trans[targets["b"]] == {}


def test_property_completes_to_error():
    spec = load_spec("property P = (a -> b -> P) + {c}.")
    p = spec.process("P")
    assert (0, "b", ERROR) in p.edges() and (0, "c", ERROR) in p.edges()
    assert (1, "a", ERROR) in p.edges() and (1, "b", 0) in p.edges()


def test_composition_synchronises_shared_labels_and_interleaves_others():
    spec = load_spec("A = (a -> s -> A).\nB = (b -> s -> B).\n||AB = (A || B).")
    ab = spec.compose("AB")
    assert ab.n_states == 4
    assert ab.alphabet == {"a", "b", "s"}
    s_moves = [e for e in ab.edges() if e[1] == "s"]
    assert len(s_moves) == 1 and s_moves[0][2] == 0


def test_declared_but_unused_label_blocks():
    spec = load_spec("A = (a -> A | x -> A).\nB = (b -> B) + {x}.\n||AB = (A || B).")
    assert "x" not in {label for _, label, _ in spec.compose("AB").edges()}


def test_any_error_component_gives_the_single_error_state():
    spec = load_spec("A = (a -> A).\nproperty P = (a -> b -> P).\nB = (b -> B).\n"
                     "||S = (A || B || P).")
    s = spec.compose("S")
    assert (1, "a", ERROR) in s.edges() or any(t == ERROR for _, _, t in s.edges())
    assert s.n_states == 2


def test_tau_never_synchronises():
    a = LTS("A", frozenset({"x"}), [{"tau": [1]}, {"x": [0]}])
    b = LTS("B", frozenset({"x"}), [{"tau": [1]}, {"x": [0]}])
    ab = lts_ops.compose([a, b], "AB")
    assert ab.n_states == 4
    assert len(ab.trans[0]["tau"]) == 2


def test_relabel_uses_prefix_matching():
    spec = load_spec("P = (a.x -> a.y -> b -> P).\n||R = P / {c/a}.")
    assert spec.compose("R").alphabet == {"c.x", "c.y", "b"}


def test_process_labelling_and_forall():
    spec = load_spec("range R = 1..2\nP = (go -> P).\n||C = (forall [i:R] r[i]:P).")
    c = spec.compose("C")
    assert c.alphabet == {"r.1.go", "r.2.go"} and c.n_states == 1


def test_hiding_and_interface():
    spec = load_spec("P = (a -> b.x -> c -> P).\n||H = (P) \\ {b}.\n||I = (P) @ {a}.")
    h = spec.compose("H")
    assert h.alphabet == {"a", "c"} and any(label == "tau" for _, label, _ in h.edges())
    assert spec.compose("I").alphabet == {"a"}


def test_minimal_is_the_minimal_deterministic_automaton():
    spec = load_spec("P = (a -> Q | b -> Q), Q = (c -> R), R = (a -> Q | b -> Q).\n"
                     "minimal ||M = (P).")
    m = spec.compose("M")
    assert m.n_states == 2


def test_minimal_keeps_error_apart():
    lts = LTS("X", frozenset({"a", "b"}), [{"a": [1], "b": [ERROR]}, {"a": [0], "b": [ERROR]}])
    m = lts_ops.minimise(lts)
    assert m.n_states == 1 and m.trans[0] == {"a": [0], "b": [ERROR]}


def test_deterministic_prefix_determinises():
    spec = load_spec("P = (a -> b -> P | a -> c -> P).\ndeterministic ||D = (P).")
    assert not spec.process("P").is_deterministic()
    d = spec.compose("D")
    assert d.is_deterministic() and d.n_states == 2


def test_undefined_local_process_is_error_with_mtsa_warning():
    # LTSA maps a name that is not a local definition to ERROR ("Q defined to be ERROR"),
    # even when a top-level process of that name exists (mtsa-dialect-extensions §10).
    spec = load_spec("Q = (b -> Q).\nP = (a -> Q | c -> P).")
    p = spec.process("P")
    assert (0, "a", ERROR) in p.edges() and "b" not in p.alphabet
    assert any("Q defined to be ERROR" in w for w in spec.warnings)


def test_error_initial_process_is_a_tau_step_to_error():
    # StateMachine.check_for_ERROR: 0 -tau-> ERROR, keeping the compiled alphabet.
    spec = load_spec("Bad = E[2], E[i:0..1] = (go[i] -> E[i]).")
    bad = spec.process("Bad")
    assert bad.trans == [{"tau": [ERROR]}] and bad.alphabet == {"go.0", "go.1"}


def test_composite_referring_to_a_controller_calls_resolve():
    spec = load_spec("E = (a -> E).\ncontrollerSpec S = { controllable = {a} }\n"
                     "controller ||C = (E)~{S}.\n||Sys = (C || E).\nminimal ||MinC = C.")
    fake = LTS("C", frozenset({"a"}), [{"a": [1]}, {"a": [0]}])
    called = []

    def resolve(name):
        called.append(name)
        return fake

    assert spec.compose("MinC", resolve).n_states == 1
    assert spec.compose("Sys", resolve).n_states == 2
    assert called and set(called) == {"C"}
    with pytest.raises(FspError, match="synthesis"):
        spec.compose("MinC")


def test_composition_of_a_large_product_is_quick_enough():
    # 8 independent 4-state sensors: 4**8 = 65536 reachable states.
    text = "range R = 1..8\nS(I=1) = (ask[I] -> (yes[I] -> done[I] -> S | no[I] -> S)).\n" \
           "||ALL = (forall [i:R] S(i))."
    assert load_spec(text).compose("ALL").n_states == 3 ** 8


def test_out_of_range_index_is_error_and_warned():
    spec = load_spec("COUNT = C[0], C[i:0..1] = (inc -> C[i+1] | dec -> C[i-1]).")
    c = spec.process("COUNT")
    assert (0, "dec", ERROR) in c.edges() and (1, "inc", ERROR) in c.edges()
    assert any("C[2]" in w for w in spec.warnings)


def test_ltl_property_composed_by_name():
    spec = load_spec("E = (a -> E | b -> E).\nltl_property P = [](!b)\n||S = (E || P).")
    assert (0, "b", ERROR) in spec.compose("S").edges()
