"""Property tests of the GR(1) engine on random small deterministic LTS games.

* the rank solver's winning region equals the independent PPS fixpoint;
* every controller it builds passes the independent checker, and so does its
  minimisation (which is trace-equivalent to it);
* deliberately broken controllers fail the checker, so the checker can fail.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iterplan_compiler.lts import ERROR, LTS, Fluent, Goal, SynthesisProblem
from iterplan_compiler.synthesis import check_controller, minimise, solve, trace_equivalent
from iterplan_compiler.synthesis.game import build_game
from iterplan_compiler.synthesis.gr1 import solve_ranks
from iterplan_compiler.synthesis.pps import winning_region

LABELS = ["a", "b", "c", "u", "v"]
FOREIGN = "z"  # a fluent action outside the plant alphabet: MTSA's free move (t8)


def formulas(names: list[str]):
    atoms = st.sampled_from([("fluent", n) for n in names] + [("true",), ("false",)] if names else [("true",)])

    def extend(children):
        return st.one_of(
            st.tuples(st.just("not"), children),
            st.tuples(st.sampled_from(["and", "or", "implies", "iff"]), children, children),
        )

    return st.recursive(atoms, extend, max_leaves=4)


@st.composite
def problems(draw):
    n = draw(st.integers(1, 6))
    trans = []
    for _ in range(n):
        out = {}
        for label in LABELS:
            if draw(st.integers(0, 9)) < 4:
                out[label] = [draw(st.integers(-1, n - 1)) if draw(st.integers(0, 9)) == 0
                              else draw(st.integers(0, n - 1))]
        trans.append(out)
    alphabet = frozenset(LABELS)
    plant = LTS("P", alphabet, trans)
    controllable = frozenset(draw(st.sets(st.sampled_from(LABELS + [FOREIGN]))))
    fluents = {}
    for k in range(draw(st.integers(0, 3))):
        pool = LABELS + ([FOREIGN] if draw(st.integers(0, 9)) == 0 else [])
        init = draw(st.sets(st.sampled_from(pool), min_size=1, max_size=3))
        term = draw(st.sets(st.sampled_from([a for a in pool if a not in init]), max_size=3))
        name = f"F{k}"
        fluents[name] = Fluent(name, frozenset(init), frozenset(term), draw(st.booleans()))
    names = sorted(fluents)
    assumptions = [Goal(f"A{i}", draw(formulas(names))) for i in range(draw(st.integers(0, 2)))]
    guarantees = [Goal(f"G{j}", draw(formulas(names))) for j in range(draw(st.integers(0, 2)))]
    return SynthesisProblem("C", plant, controllable, assumptions, guarantees, fluents,
                            safety_names=["S"])


SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(problems())
def test_rank_solver_agrees_with_pps(problem):
    game = build_game(problem)
    ranks = solve_ranks(game)
    by_ranks = {s for s in range(game.n) if ranks.winning(s)}
    assert by_ranks == winning_region(game)
    # losing is a property of the state: all rank functions agree on infinity
    for r_j in ranks.r:
        assert {s for s in range(game.n) if r_j[s] != 1 << 62} == by_ranks


@SETTINGS
@given(problems())
def test_prepass_gives_mtsa_ranks(problem):
    """The losing-region pre-pass changes speed only: same ranks as MTSA's plain iteration."""
    game = build_game(problem)
    fast = solve_ranks(game)
    plain = solve_ranks(game, prepass=False)
    assert fast.r == plain.r
    assert fast.heights == plain.heights
    # the worklist must also finish correctly from a partial vectorised lifting
    for rounds in (0, 1, 2):
        assert solve_ranks(game, rounds=rounds).r == plain.r


@SETTINGS
@given(problems())
def test_controllers_pass_check(problem):
    result = solve(problem)
    assert result.verdict in ("realizable", "unrealizable")
    if result.controller is None:
        assert result.failing_goal
        return
    report = check_controller(problem, result.controller)
    assert report.ok, report.format()
    small = minimise(result.controller)
    assert trace_equivalent(small, result.controller)[0]
    assert small.n_states <= result.controller.n_states
    assert check_controller(problem, small).ok


def _matched_plant_states(problem: SynthesisProblem, controller: LTS) -> dict[int, int]:
    """Controller state -> plant state, by a synchronised walk (free actions stay put)."""
    matched = {controller.initial: problem.plant.initial}
    stack = [controller.initial]
    while stack:
        c = stack.pop()
        p = matched[c]
        for label, (d,) in controller.trans[c].items():
            q = problem.plant.trans[p][label][0] if label in problem.plant.alphabet else p
            if d not in matched:
                matched[d] = q
                stack.append(d)
    return matched


def _copy(lts: LTS) -> LTS:
    return LTS(lts.name, lts.alphabet, [{a: list(t) for a, t in out.items()} for out in lts.trans])


@SETTINGS
@given(problems(), st.integers(0, 1000))
def test_broken_controllers_fail_check(problem, pick):
    result = solve(problem)
    if result.controller is None:
        return
    ctrl = result.controller
    # (a) drop one uncontrollable edge
    unc_edges = [(s, a) for s, out in enumerate(ctrl.trans) for a in out if a not in problem.controllable]
    if unc_edges:
        s, a = unc_edges[pick % len(unc_edges)]
        broken = _copy(ctrl)
        del broken.trans[s][a]
        report = check_controller(problem, broken)
        assert not report.ok
    # (b) add a controllable edge into ERROR
    matched = _matched_plant_states(problem, ctrl)
    bad = [(c, a) for c, p in matched.items() for a, ts in problem.plant.trans[p].items()
           if a in problem.controllable and ts == [ERROR]]
    if bad:
        c, a = bad[pick % len(bad)]
        broken = _copy(ctrl)
        broken.trans.append({})
        broken.trans[c][a] = [len(broken.trans) - 1]
        report = check_controller(problem, broken)
        assert not report.ok
        assert report.failures[0].prop == "safety"
    # (c) a controller that stops everywhere (if the plant can move at all, it blocks or deadlocks)
    stop = LTS("STOP", ctrl.alphabet, [{}])
    assert not check_controller(problem, stop).ok


@SETTINGS
@given(problems())
def test_order_of_goals_does_not_change_verdict(problem):
    flipped = SynthesisProblem(problem.name, problem.plant, problem.controllable,
                               problem.assumptions[::-1], problem.guarantees[::-1], problem.fluents)
    assert solve(problem).verdict == solve(flipped).verdict


@SETTINGS
@given(problems())
def test_counterplay_is_a_real_play(problem):
    """The explanation of an unrealizable problem is a play of the game that ends as it says."""
    result = solve(problem)
    if result.verdict == "realizable":
        return
    game = build_game(problem)
    play = result.counterplay
    s = game.init
    for step in play.prefix:
        s = dict(game.out[s])[step.label]
        assert (step.label in problem.controllable) == (step.player == "ctrl")
    if play.kind == "safety":
        assert s == game.error
    elif play.kind == "deadlock":
        assert not game.out[s]
    elif play.cycle:
        entry = s
        visited = []
        for step in play.cycle:
            s = dict(game.out[s])[step.label]
            visited.append(s)
        assert s == entry
        for a in game.assumptions:
            assert any(a[v] for v in visited)
