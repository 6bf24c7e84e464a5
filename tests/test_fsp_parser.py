"""Syntax of the MTSA FSP/FLTL dialect: what parses, and the errors for what does not."""

import pytest

from iterplan_compiler.fsp import FspError, load_spec
from iterplan_compiler.fsp.parser import parse

ALL_CONSTRUCTS = r"""
// line comment
/* block
   comment */
const N = 2
const M = N * 2 - 1
range R = 0..N
range S = 1..M
set Base = {a, b.c, go[R]}
set Nested = {Base, d}
set Diff = Nested\{d}
def Inc(x) = x + 1
P = (a -> Q | b.c -> P | when (N > 5) d -> P), Q = ({go[R]} -> P).
IDX = (go[i:R] -> back[i] -> IDX).
LOC = L[0], L[i:R] = (when (i < N) up -> L[i+1] | when (i > 0) down -> L[i-1]).
PAR(K=1) = (tick[K] -> PAR).
property SAFE = (a -> b.c -> SAFE) + {d}.
E = (x -> STOP | y -> END | z -> ERROR).
H = (a -> b.c -> H) \ {b}.
||C1 = (P || IDX || forall [i:S] PAR(i) || p:LOC) / {new/a}.
||C2 = (P || IDX) @ {a, go}.
minimal ||C3 = C1.
deterministic minimal ||C4 = (P).
fluent F = <a, b.c> initially 1
fluent G[i:R] = <go[i], back[i]>
fluent Off = <{a, d}, Diff\{a}> initially (N == 3)
assert A = (F && !G[1])
assert B(K=1) = (exists [i:R] G[i] || F)
ltl_property PHI = [](a -> (!b.c W A)) + {d}
constraint K = [](go[0] -> X back[0])
ltl_property PHI2 = [](forall [i:R] (go[i] -> X (back[i])))
controllerSpec Goal = {
    safety = {PHI, SAFE}
    assumption = {A}
    liveness = {B, F}
    controllable = {Base}
    nonblocking
}
minimal controller ||CTRL = (P || IDX)~{Goal}.
heuristic ||H2 = (P)~{Goal}.
checkCompatibility ||CC = (P)~{Goal}.
"""


def test_every_construct_parses_and_loads():
    spec = load_spec(ALL_CONSTRUCTS)
    kinds = {n: c.kind for n, c in spec.composites.items()}
    assert kinds == {"C1": "plain", "C2": "plain", "C3": "plain", "C4": "plain",
                     "CTRL": "controller", "H2": "heuristic", "CC": "checkCompatibility"}
    assert spec.composites["CTRL"].prefixes == {"minimal"}
    assert spec.composites["C4"].prefixes == {"deterministic", "minimal"}
    assert spec.composites["CTRL"].line == ALL_CONSTRUCTS.count("\n", 0, ALL_CONSTRUCTS.index("minimal controller")) + 1
    assert spec.scope.sets["Diff"] == ["a", "b.c", "go.0", "go.1", "go.2"]
    assert spec.scope.consts["M"] == 3
    assert set(spec.fluents) == {"F", "G.0", "G.1", "G.2", "Off"}
    assert spec.fluents["F"].initially is True
    assert spec.fluents["Off"].initially is False
    assert spec.fluents["Off"].terminating == {"b.c", "go.0", "go.1", "go.2"}


def test_controller_keyword_order_is_fixed():
    with pytest.raises(FspError, match="prefix keywords must come in"):
        load_spec("E = (a -> E).\ncontrollerSpec S = { controllable = {a} }\n"
                  "controller minimal ||C = (E)~{S}.")


def test_unsupported_prefix_is_named():
    with pytest.raises(FspError, match="'rtc' prefix is not supported"):
        load_spec("E = (a -> E).\nrtc ||C = (E).")


def test_controller_on_a_process_needs_a_composite():
    with pytest.raises(FspError, match="requires a composite"):
        load_spec("controller E = (a -> E).")


def test_ltl_binary_operators_are_non_associative():
    with pytest.raises(FspError, match=r"\) expected to end LTL expression") as info:
        load_spec("fluent F = <a, c>\nltl_property P = [](F -> !c W a)")
    assert (info.value.line, info.value.column) == (2, 29)
    with pytest.raises(FspError, match=r"\) expected to end LTL expression"):
        load_spec("fluent F = <a, c>\nassert A = (F -> F -> F)")


def test_ltl_or_is_looser_than_implication():
    tree = parse("assert A = (F || G -> H)")
    body = tree.children[0].children[1]
    assert body.data == "l_or" and body.children[1].data == "l_bin"


def test_top_of_formula_is_unary():
    with pytest.raises(FspError, match="unary term") as info:
        load_spec("fluent F = <a, b>\nfluent G = <b, a>\nassert A = F && G")
    assert info.value.line == 3


def test_no_true_false_literals():
    with pytest.raises(FspError, match="LTL fluent or assertion not defined: True"):
        spec = load_spec("E = (a -> E).\nltl_property P = [](True)\n"
                         "controllerSpec S = { safety = {P} controllable = {a} }\n"
                         "controller ||C = (E)~{S}.")
        spec.synthesis_problem("C")


def test_initially_true_is_refused_like_mtsa():
    with pytest.raises(FspError, match="constant or parameter not defined- True"):
        load_spec("fluent F = <a, b> initially True")


def test_commas_between_controller_spec_entries():
    with pytest.raises(FspError, match="separated by whitespace"):
        load_spec("controllerSpec S = { liveness = {G}, controllable = {C} }")


def test_question_mark_labels_are_refused_outside_mts_control_with_the_reason():
    # `?` marks an MTS maybe transition; only controller composites solve MTS plants
    # (test_fsp_dialect.py), an LTS composition would misread it.
    spec = load_spec("ENV = (has.next? -> ENV).\nE2 = (has.next -> E2).\n||S = (ENV || E2).")
    with pytest.raises(FspError, match="MTS maybe transition") as info:
        spec.compose("S")
    assert "has.next?" in str(info.value)
    assert str(info.value).startswith("<spec>:1:")


def test_question_mark_in_comment_is_fine():
    load_spec("// is this ok? yes\nENV = (a -> ENV). /* what? */")


def test_error_str_has_file_line_column():
    with pytest.raises(FspError) as info:
        load_spec("P = (a -> P).\nQ = (b -> -> Q).", filename="x.lts")
    err = info.value
    assert (err.filename, err.line, err.column) == ("x.lts", 2, 11)
    assert str(err).startswith("x.lts:2:11: unexpected '->', expected")


def test_unexpected_end_of_file():
    with pytest.raises(FspError, match="unexpected end of file"):
        load_spec("P = (a -> P")


def test_label_segments_after_dot_must_be_lowercase():
    with pytest.raises(FspError, match="set not defined: Next"):
        load_spec("P = (y.Next -> P).").process("P")


def test_stop_prefix_names_are_processes():
    spec = load_spec("P = (a -> STOPPED), STOPPED = (b -> P).")
    assert spec.process("P").n_states == 2


def test_u_w_x_are_operators_in_formulas():
    with pytest.raises(FspError):
        load_spec("fluent W = <a, b>\nassert A = (W)")


def test_sequential_composition_is_supported():
    # Now elaborated as LTSA does (test_fsp_dialect.py has MTSA's v16 vector).
    p = load_spec("Q = (a -> END).\nP = Q;P.").process("P")
    assert p.trans == [{"a": [0]}]


def test_process_call_with_arguments_in_a_body_is_refused_clearly():
    with pytest.raises(FspError, match="with arguments inside a process body"):
        load_spec("P = (a -> Q(1)).").process("P")


def test_unexpected_character():
    with pytest.raises(FspError, match="unexpected character '#'"):
        load_spec("P = (a -> P) # x")


def test_duplicate_definitions():
    # MTSA's message; a name in two different tables is allowed (test_fsp_dialect.py).
    with pytest.raises(FspError, match="duplicate process definition: P"):
        load_spec("P = (a -> P).\nP = (b -> P).")


def test_old_goal_syntax_is_a_clear_parse_error():
    with pytest.raises(FspError, match="unexpected 'goal', expected") as info:
        load_spec("goal G = { }")
    assert "controllerSpec" in str(info.value)
