"""ltl_property / constraint monitors (docs/mtsa-semantics.md §3.3-3.4)."""

import pytest

from iterplan_compiler.fsp import FspError, load_spec
from iterplan_compiler.lts import ERROR


def run(lts, word):
    """Follow a word in a deterministic LTS; return the state reached or None if blocked."""
    s = lts.initial
    for a in word:
        if s == ERROR:
            return ERROR
        nxt = lts.trans[s].get(a)
        if not nxt:
            return None
        s = nxt[0]
    return s


def monitor(text, name="P"):
    return load_spec(text).monitor(name)


def test_projection_alphabet_excludes_other_events_t4():
    m = monitor("ltl_property P = [](a -> (a W c))")
    assert m.alphabet == {"a", "c"}
    assert run(m, ["a", "c", "a", "c"]) not in (None, ERROR)


def test_alphabet_extension_makes_events_visible_t4b():
    m = monitor("ltl_property P = [](a -> (a W c)) + {x}")
    assert m.alphabet == {"a", "c", "x"}
    assert run(m, ["a", "x"]) == ERROR
    assert run(m, ["a", "a", "c", "x"]) != ERROR


def test_initial_position_is_not_checked_t5():
    m = monitor("fluent F = <a, c>\nltl_property P = [](F)")
    assert run(m, ["a", "a"]) not in (None, ERROR)
    assert run(m, ["c"]) == ERROR
    assert run(m, ["a", "c"]) == ERROR


def test_fluent_initially_and_action_propositions():
    m = monitor("fluent F = <a, c> initially 1\nltl_property P = [](b -> F) + {b}")
    assert m.alphabet == {"a", "b", "c"}
    assert run(m, ["b"]) != ERROR
    assert run(m, ["c", "b"]) == ERROR
    assert run(m, ["c", "a", "b"]) != ERROR


def test_action_proposition_true_until_next_alpha_event():
    # b holds from b up to the next alpha event: [](b -> X b) fails on the next one.
    m = monitor("ltl_property P = [](b -> X !b) + {z}")
    assert run(m, ["b", "z"]) != ERROR
    assert run(m, ["b", "b"]) == ERROR


def test_assert_macro_inside_property_t13():
    text = ("fluent Done = <c, y>\nassert VC = (Done)\n"
            "ltl_property P = [](y -> (!r W VC))")
    m = monitor(text)
    assert m.alphabet == {"c", "y", "r"}
    assert run(m, ["y", "c", "r", "y", "c", "r"]) != ERROR
    assert run(m, ["y", "r"]) == ERROR
    assert run(m, ["r"]) != ERROR


def test_nested_box_and_next():
    m = monitor("ltl_property P = [](a -> X [](!b))")
    assert run(m, ["a"]) != ERROR
    assert run(m, ["b", "b"]) != ERROR
    assert m.alphabet == {"a", "b"}
    assert run(m, ["a", "b"]) == ERROR
    assert run(m, ["a", "a", "a"]) != ERROR


def test_monitor_is_deterministic_and_minimal():
    # Over {a, c} alone the t4 property can never fail: one state, no ERROR.
    assert monitor("ltl_property P = [](a -> (a W c))").n_states == 1
    m = monitor("ltl_property P = [](a -> (a W c)) + {x}")
    assert m.is_deterministic()
    assert m.n_states == 2


def test_constraint_blocks_instead_of_error_t3():
    spec = load_spec("ltl_property P = [](!u) + {c}\nconstraint K = [](!u) + {c}")
    p, k = spec.monitor("P"), spec.monitor("K")
    assert run(p, ["u"]) == ERROR
    assert run(k, ["u"]) is None
    assert run(k, ["c", "c"]) not in (None, ERROR)
    assert all(t != ERROR for _, _, t in k.edges())


def test_non_safety_formula_is_refused():
    with pytest.raises(FspError, match="LTL constraint must be safety: P"):
        monitor("ltl_property P = [](a -> <>b)")
    with pytest.raises(FspError, match="LTL constraint must be safety: K"):
        monitor("constraint K = [](a -> (b U c))", "K")


def test_negated_until_is_safety():
    m = monitor("ltl_property P = [](!(a U b))")
    assert run(m, ["b"]) == ERROR


def test_non_box_rooted_property_allows_everything_once_it_holds_for_good():
    # MTSA's Converter sends the valuations the Buchi automaton of !phi has no edge for
    # to a non-accepting node that loops on everything: no blocking, no ERROR after that.
    m = monitor("ltl_property P = (a -> [](b)) + {c}")
    assert run(m, ["c", "c", "a"]) not in (None, ERROR)      # first position: a false
    assert run(m, ["a", "c"]) == ERROR                       # a at the first position
    assert run(m, ["a", "b", "b", "c"]) == ERROR
    w = monitor("ltl_property P = (!s W pm)")
    assert run(w, ["s"]) == ERROR
    after = run(w, ["pm"])
    assert set(w.trans[after]) == {"s", "pm"}
    assert run(w, ["pm", "s", "pm", "s"]) not in (None, ERROR)


def test_forall_in_formula():
    m = monitor("range R = 1..2\nltl_property P = [](forall [i:R] (go[i] -> X back[i]))")
    assert m.alphabet == {"go.1", "go.2", "back.1", "back.2"}
    assert run(m, ["go.1", "back.1", "go.2", "back.2"]) != ERROR
    assert run(m, ["go.1", "back.2"]) == ERROR


def test_indexed_fluents_in_formula():
    m = monitor("range R = 1..2\nfluent At[i:R] = <arrive[i], leave[i]>\n"
                "ltl_property P = [](photo -> At[2])")
    assert run(m, ["arrive.2", "photo"]) != ERROR
    assert m.alphabet == {"arrive.2", "leave.2", "photo"}
    assert run(m, ["photo"]) == ERROR
    assert run(m, ["arrive.2", "leave.2", "photo"]) == ERROR


def test_firepatrol_sized_monitor_is_finite():
    text = ("set A = {y, r, p1, p2, p3, h}\n"
            "fluent P1 = <p1, h>\nfluent P2 = <p2, h>\nfluent P3 = <p3, h>\n"
            "assert V = (P1 && (P2 <-> P3))\n"
            "ltl_property P = [](y -> (!r W V))")
    m = monitor(text)
    assert 2 <= m.n_states <= 64
