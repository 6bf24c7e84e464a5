"""Classes of MTSA's own test corpus that the builtin engine now reads with MTSA's meaning: a
nondeterministic plant with nonblocking (the v11 vector), checkCompatibility on a nondeterministic
plant, and events in heuristic goals."""

from __future__ import annotations

import pytest
from test_fsp_dialect import traces_equal, vector

from iterplan_compiler.fsp import FspError, load_spec, load_spec_file
from iterplan_compiler.synthesis import solve_composite

NONDET_COMPAT = """
ENV = (a -> P | a -> Q),
P = (%s -> P),
Q = (u -> Q).
fluent Fu = <u, c>
assert AU = Fu
controllerSpec G = { assumption = {AU} controllable = {c} }
checkCompatibility ||K = ENV~{G}.
"""


def test_check_compatibility_plays_on_a_nondeterministic_plant():
    # The 2013-services-legal / FSE-JOURNAL-Services-v7 class of MTSA's corpus:
    # checkGRAssumptionsCompatibility builds its game on the plain state graph, every
    # target of a nondeterministic label a successor (no controlled determinisation).
    # After `a` the plant may be in P, where the controller can loop on c forever and
    # so violate []<>Fu: incompatible; with u there instead, compatible.
    spec = load_spec(NONDET_COMPAT % "c")
    assert len(spec.process("ENV").trans[0]["a"]) == 2
    assert solve_composite(spec, "K").verdict == "incompatible"
    assert solve_composite(load_spec(NONDET_COMPAT % "u"), "K").verdict == "compatible"


EVENT_GOAL = """
ENV = (c -> g -> ENV %s).
assert G = g
controllerSpec S = { liveness = {G} controllable = {c, d, g} }
heuristic ||H = ENV~{S}.
controller ||C = ENV~{S}.
"""


def test_event_in_a_heuristic_goal_is_mtsas_fluent_over_the_plant_actions():
    # The AsteriskTest class of MTSA's corpus: FormulaTransformerVisitor makes the event g
    # the fluent g_a = <{g}, {*}>, and DCS turns * into every other plant action.
    from iterplan_compiler.lts import Fluent
    spec = load_spec(EVENT_GOAL % "| d -> ENV")
    problem = spec.synthesis_problem("H")
    assert problem.fluents["g_a"] == Fluent("g_a", frozenset({"g"}), frozenset({"c", "d"}), False)
    assert solve_composite(spec, "H").verdict == "realizable"
    # An uncontrollable u the environment can repeat forever: g never happens.
    assert solve_composite(load_spec(EVENT_GOAL % "| u -> ENV"), "H").verdict == "unrealizable"
    # The GR(1) path of a controller composite refuses the event, as MTSA does.
    with pytest.raises(FspError, match="may not use events"):
        solve_composite(spec, "C")


def test_v11_nondeterministic_plant_with_nonblocking_is_mtsas_knowledge_game():
    # NondetControlProblem (synthesis/knowledge.py): MTSA's own controller, go then ok.
    path, exp = vector("v11")
    result = solve_composite(load_spec_file(path), "C")
    want = exp["composites"]["C"]
    assert result.verdict == want["verdict"] == "realizable"
    assert traces_equal(result.controller, want["transitions"])
