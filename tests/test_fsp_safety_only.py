"""ltl_property with an until: MTSA's CompactState.isSafetyOnly (iterplan_compiler/fsp/safety_check.py).

MTSA takes a formula whose negation normal form has an until as safety when every violation
has a finite witness (the automaton of !phi has no accepting state but its terminal sink);
the ControllerUpdate specs of MTSA's corpus (Transition3, I2) are of this kind.
"""

import pytest
from test_fsp_monitor import monitor, run

from iterplan_compiler.fsp import FspError, load_spec
from iterplan_compiler.fsp.monitor import has_until, nnf
from iterplan_compiler.fsp.safety_check import is_safety_only
from iterplan_compiler.lts import ERROR
from iterplan_compiler.synthesis.api import solve_composite

# When p happened with no b before the next s, then after every s no b before r.
SWITCH = "[]((p && (!b W s)) -> [](s -> (!b W r)))"


def act(a):
    return ("action", frozenset([a]))


def test_safety_only_decides_on_the_negation_of_formulas_with_an_until():
    p, b, s, r = act("p"), act("b"), act("s"), act("r")
    switch = ("G", ("implies", ("and", p, ("W", ("not", b), s)),
                    ("G", ("implies", s, ("W", ("not", b), r)))))
    assert has_until(nnf(switch))          # the old front end refused it for that
    assert is_safety_only(switch, {})
    assert not is_safety_only(("G", ("implies", p, ("F", r))), {})
    assert not is_safety_only(("U", p, r), {})
    assert is_safety_only(("not", ("U", p, r)), {})            # a release: safety
    assert is_safety_only(("F", ("true",)), {})                # !phi has no run


def test_switch_property_is_safety_and_flags_its_finite_violations():
    m = monitor(f"ltl_property P = {SWITCH}")
    assert m.alphabet == {"p", "b", "s", "r"}
    assert run(m, ["p", "s", "b"]) == ERROR
    assert run(m, ["p", "s", "s", "b"]) == ERROR
    assert run(m, ["p", "s", "r", "b"]) not in (None, ERROR)
    assert run(m, ["p", "b", "s", "b"]) not in (None, ERROR)   # b before s: no obligation
    assert run(m, ["s", "b", "p", "r", "s", "r", "b"]) not in (None, ERROR)
    # The monitor never blocks: every event moves or errs (a []-rooted formula).
    assert all(set(m.trans[s]) == m.alphabet for s in range(len(m.trans)))


def test_until_that_can_be_postponed_forever_is_refused():
    for formula in ("[](p -> <>q)", "(p U q)", "[]((p && (!b W s)) -> <>r)",
                    "[](p -> X(q U r))"):
        with pytest.raises(FspError, match="LTL constraint must be safety: P"):
            monitor(f"ltl_property P = {formula}")
    with pytest.raises(FspError, match="LTL constraint must be safety: K"):
        monitor("constraint K = []((p && (!b W s)) -> <>r)", "K")


def test_until_whose_negation_is_empty_never_errs():
    # !<>(a || !a) has no run at all: MTSA's automaton has no accepting state (safety,
    # no ERROR).
    m = monitor("ltl_property P = <>(a || !a)")
    assert all(t != ERROR for _, _, t in m.edges())


def test_until_the_fluents_never_reach_does_not_count():
    # !phi = <>(p && q && []!r): action propositions p and q are never true together (one
    # event at a time), so MTSA's composition never reaches the accepting state: safety.
    m = monitor("ltl_property P = [](!(p && q) || <>r)")
    assert all(t != ERROR for _, _, t in m.edges())
    with pytest.raises(FspError, match="LTL constraint must be safety"):
        monitor("fluent Q = <q, z>\nltl_property P = [](!(p && Q) || <>r)")


def test_an_until_pending_on_a_weaker_guard_is_not_safety():
    # At a's position the action propositions b and c are false, so every violation of
    # [](a -> (b U c)) is immediate; but MTSA's tableau labels its edges with literals, and
    # the edge that keeps !b R !c pending needs only a && !c: it is taken on a, and from
    # there !b R !c is an accepting cycle outside the sink. MTSA refuses the formula.
    with pytest.raises(FspError, match="LTL constraint must be safety: P"):
        monitor("ltl_property P = [](a -> (b U c))")
    # In SWITCH the edges that keep (!b W s) pending after s need s, as the releasing
    # ones do, and are dropped: safety.
    assert run(monitor(f"ltl_property P = {SWITCH}"), ["p", "s", "b"]) == ERROR


SPEC = """
ENV = (p -> s -> WORK),
WORK = (b -> ENV %s)+{r}.
fluent Done = <b, p>
ltl_property T = %s
controllerSpec G = { safety = {T} liveness = {Done} controllable = {b, r} }
controller ||C = ENV~{G}.
"""


def test_switch_property_in_a_game_forces_r_before_b():
    result = solve_composite(load_spec(SPEC % ("| r -> b -> ENV", SWITCH)), "C")
    assert result.verdict == "realizable"
    c = result.controller
    after = run(c, ["p", "s"])
    assert set(c.trans[after]) == {"r"}
    assert run(c, ["p", "s", "r", "b", "p", "s", "r", "b"]) not in (None, ERROR)


def test_switch_property_in_a_game_without_r_is_unrealizable():
    result = solve_composite(load_spec(SPEC % ("", SWITCH)), "C")
    assert result.verdict == "unrealizable"
