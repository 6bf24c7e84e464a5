"""Nondeterministic plant + nonblocking: MTSA's NondetControlProblem, the knowledge game
(iterplan_compiler/synthesis/knowledge.py)."""

from __future__ import annotations

from hypothesis import given
from test_synthesis_properties import SETTINGS, problems

from iterplan_compiler.fsp import load_spec
from iterplan_compiler.lts import ERROR
from iterplan_compiler.synthesis import solve, trace_equivalent
from iterplan_compiler.synthesis.api import solve_composite
from iterplan_compiler.synthesis.game import build_game
from iterplan_compiler.synthesis.gr1 import solve_ranks
from iterplan_compiler.synthesis.knowledge import build_knowledge_game, solve_knowledge_ranks
from iterplan_compiler.synthesis.strategy import build_controller

# After `a` the plant is in P or in Q and the controller cannot tell which.
SPEC = """
set C = {c1, c2}
ENV = (a -> P | a -> Q),
P = (c1 -> DONE %s),
Q = (c2 -> DONE %s),
DONE = (g -> ENV).
fluent G = <g, a>
assert AG = G
controllerSpec S = { liveness = {AG} %s controllable = {C} }
controller ||K = ENV~{S}.
"""


def run(lts, word):
    s = lts.initial
    for a in word:
        nxt = lts.trans[s].get(a)
        if not nxt:
            return None
        s = nxt[0]
    return s


def test_controller_keeps_a_move_enabled_in_every_state_it_may_be_in():
    result = solve_composite(load_spec(SPEC % ("", "", "nonblocking")), "K")
    assert result.verdict == "realizable"
    assert any("NondetControlProblem" in w for w in result.warnings)
    c = result.controller
    # In {P, Q} only c1 moves P and only c2 moves Q: the controller enables both.
    assert set(c.trans[run(c, ["a"])]) == {"c1", "c2"}
    assert run(c, ["a", "c1", "g", "a", "c2", "g"]) is not None
    # The game size MTSA reports on this path is the embedded plant's (4 states x G).
    assert result.stats["game_states"] == 5
    assert result.stats["knowledge_states"] == 4


def test_a_move_that_deadlocks_one_possible_state_loses():
    # c1 leads P to DONE but Q to STOP, and c2 the other way round: from {P, Q} every
    # move reaches a set with a deadlocked member, so no nonblocking controller exists.
    spec = load_spec(SPEC % ("| c2 -> STOP", "| c1 -> STOP", "nonblocking"))
    assert solve_composite(spec, "K").verdict == "unrealizable"


def test_an_uncontrollable_move_of_one_state_does_not_excuse_the_other():
    # In {P, Q}, P has the uncontrollable u; Q still needs its c2, which leads to a
    # deadlock: losing although the environment could always move in P.
    text = """
    ENV = (a -> P | a -> Q),
    P = (u -> ENV),
    Q = (c2 -> STOP).
    fluent F = <u, a>
    assert AF = F
    controllerSpec S = { liveness = {AF} nonblocking controllable = {c2} }
    controller ||K = ENV~{S}.
    """
    assert solve_composite(load_spec(text), "K").verdict == "unrealizable"
    # Without Q's deadlock, and with c2 also reaching the goal, it is realizable.
    text = text.replace("c2 -> STOP", "c2 -> ENV").replace("<u, a>", "<{u, c2}, a>")
    assert solve_composite(load_spec(text), "K").verdict == "realizable"


def test_without_nonblocking_the_legal_path_is_kept():
    result = solve_composite(load_spec(SPEC % ("", "", "")), "K")
    assert not any("NondetControlProblem" in w for w in result.warnings)


@SETTINGS
@given(problems())
def test_on_a_deterministic_plant_the_knowledge_game_is_the_gr1_game(problem):
    # Every knowledge set is then a singleton and KnowledgeGRGameSolver.best is
    # GRGameSolver.best: the same game, the same ranks, the same controller.
    game = build_game(problem)
    ranks = solve_ranks(game.rank_game())
    kg = build_knowledge_game(problem)
    k_ranks = solve_knowledge_ranks(kg)
    assert kg.game.n == game.n
    assert [g != ERROR for g in kg.game.plant_state] == [g != ERROR for g in game.plant_state]
    assert k_ranks.r == ranks.r
    if ranks.winning(game.init):
        mine, _ = build_controller(kg.game, k_ranks, "C")
        assert trace_equivalent(mine, solve(problem).controller)
