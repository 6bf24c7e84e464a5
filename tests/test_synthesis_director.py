"""monolithicDirector with disturbances: MTSA's director algorithm (synthesis/director.py)."""

from __future__ import annotations

import pytest

from iterplan_compiler.fsp import FspError, load_spec
from iterplan_compiler.synthesis.api import solve_composite
from iterplan_compiler.synthesis.director import solve_director
from iterplan_compiler.synthesis.nonblocking import is_nonblocking, solve_nonblocking

# In the initial state the environment may do d; the controller may do c.
SPEC = """
ENV = (d -> GOOD | c -> %s),
GOOD = (m -> GOOD),
DEAD = STOP.
controllerSpec S = {
  controllable = {c, m}
  marking = {m}
  %s
  nonblocking
}
monolithicDirector ||D = ENV~{S}.
"""


def test_a_disturbance_does_not_excuse_the_director_from_acting():
    # d is a disturbance: it may never happen, so in the initial state the director must
    # take a controllable event, and c leads to a dead end: no director (Huang and Kumar's
    # X_e). Without the disturbance d is a plain uncontrollable event, c can stay disabled.
    with_d = solve_composite(load_spec(SPEC % ("DEAD", "disturbances = {d}")), "D")
    assert with_d.verdict == "unrealizable"
    plain = solve_composite(load_spec(SPEC % ("DEAD", "")), "D")
    assert plain.verdict == "realizable"


def test_director_acts_in_a_state_whose_only_uncontrollable_event_is_a_disturbance():
    spec = load_spec(SPEC % ("GOOD", "disturbances = {d}"))
    result = solve_composite(spec, "D")
    assert result.verdict == "realizable"
    c = result.controller
    assert set(c.trans[c.initial]) == {"c", "d"}       # c chosen, d never disabled
    assert is_nonblocking(spec.synthesis_problem("D"), c)


def test_disturbances_elsewhere_are_refused():
    text = SPEC.replace("monolithicDirector ||D", "heuristic ||D") % ("GOOD", "disturbances = {d}")
    with pytest.raises(FspError, match="only supported on monolithicDirector"):
        solve_composite(load_spec(text), "D")


@pytest.mark.parametrize("target,marked", [("GOOD", "m"), ("DEAD", "m"), ("GOOD", "c"),
                                           ("DEAD", "d")])
def test_without_disturbances_the_director_and_the_supervisor_agree(target, marked):
    # MTSA's director exists iff the supremal nonblocking supervisor does (the builtin's
    # path without disturbances); the director passes the independent nonblocking check.
    spec = load_spec((SPEC % (target, "")).replace("marking = {m}", f"marking = {{{marked}}}"))
    problem = spec.synthesis_problem("D")
    director = solve_director(problem, frozenset())
    assert director.verdict == solve_nonblocking(problem).verdict
    if director.controller is not None:
        assert is_nonblocking(problem, director.controller)
