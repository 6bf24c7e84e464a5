"""Entry points of the builtin GR(1) engine.

``solve`` answers a ``controller`` (or ``heuristic``) composite exactly as MTSA's
GR(1) path does (docs/mtsa-semantics.md §1 steps 5-8); ``check_compatibility``
answers a ``checkCompatibility`` composite (§6.5); ``solve_composite`` dispatches
on a front-end spec's composite kind, including plain ``minimal ||X = C.``.
"""

from __future__ import annotations

import gc
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

from ..fsp.lts_ops import determinise, hide, is_deterministic, renamed
from ..lts import LTS, SynthesisProblem
from .counterplay import CounterPlay, explain
from .director import solve_director
from .errors import SynthesisError
from .game import ArrayGame, Game, build_array_game, build_game
from .gr1 import INF, solve_ranks
from .knowledge import solve_knowledge
from .minimise import minimise
from .nonblocking import solve_nonblocking
from .strategy import build_controller, build_controller_arrays


@dataclass
class SynthesisResult:
    """Outcome of one composite.

    ``verdict`` is "realizable"/"unrealizable" for controllers, "compatible"/
    "incompatible" for checkCompatibility and "process" for plain composites.
    """

    name: str
    verdict: str
    controller: LTS | None
    controllable: frozenset[str]
    stats: dict = field(default_factory=dict)
    failing_goal: str | None = None
    counterplay: CounterPlay | None = None
    warnings: list[str] = field(default_factory=list)
    backend: str = "builtin"
    mts_answer: str | None = None   # "all" / "some" / "no" for an MTS plant

    @property
    def realizable(self) -> bool:
        return self.verdict == "realizable"


def _stats(problem: SynthesisProblem, game: Game | ArrayGame, started: float,
           embedded: int | None = None) -> dict:
    """Sizes and time; on the knowledge path ``game_states`` is the embedded plant's size
    (MTSA's "Game states") and ``knowledge_states`` the number of subsets."""
    stats = {
        "plant_states": problem.plant.n_states,
        "game_states": game.n if embedded is None else embedded,
        "seconds": round(time.perf_counter() - started, 6),
    }
    if embedded is not None:
        stats["knowledge_states"] = game.n
    return stats


@contextmanager
def paused_gc():
    """Pause the cyclic garbage collector: building millions of small tuples and lists
    (no cycles) otherwise triggers it over and over, which triples the run time."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def solve(problem: SynthesisProblem, explain_failure: bool = True,
          knowledge: bool = False) -> SynthesisResult:
    """Solve the GR(1) problem as MTSA does; build its controller when realizable.

    ``knowledge``: the plant is nondeterministic and MTSA's nonblocking path applies
    (NondetControlProblem, synthesis/knowledge.py); otherwise a nondeterministic plant
    is refused."""
    with paused_gc():
        return _solve(problem, explain_failure, knowledge)


def _solve(problem: SynthesisProblem, explain_failure: bool, knowledge: bool) -> SynthesisResult:
    started = time.perf_counter()
    embedded = None
    if knowledge:
        game, ranks, embedded = solve_knowledge(problem)
        explain_failure = False     # the counterplay is defined on the GR(1) game
    else:
        game = build_array_game(problem)
        ranks = solve_ranks(game.rank_game())
    warnings = list(problem.warnings) + _game_warnings(problem, game)
    if ranks.winning(game.init):
        if isinstance(game, ArrayGame) and not problem.permissive and not problem.lazyness:
            controller = build_controller_arrays(game, ranks, problem.name)
        else:
            listed = game.to_game() if isinstance(game, ArrayGame) else game
            controller, _ = build_controller(listed, ranks, problem.name, problem.permissive,
                                             problem.lazyness)
        return SynthesisResult(
            problem.name, "realizable", controller, frozenset(problem.controllable),
            _stats(problem, game, started, embedded), warnings=warnings,
        )
    stats = _stats(problem, game, started, embedded)
    play = None
    if explain_failure:
        listed = game.to_game() if isinstance(game, ArrayGame) else game
        play = explain(listed.rank_game(), ranks, list(problem.safety_names))
    return SynthesisResult(
        problem.name, "unrealizable", None, frozenset(problem.controllable), stats,
        failing_goal=play.failing if play else None, counterplay=play, warnings=warnings,
    )


def _game_warnings(problem: SynthesisProblem, game: Game | ArrayGame) -> list[str]:
    out = []
    if game.free_actions:
        out.append(
            "goal-fluent actions not in the plant alphabet are free moves everywhere (MTSA t8 "
            "behaviour): " + ", ".join(sorted(game.free_actions))
        )
    missing = sorted(problem.controllable - game.alphabet)
    if missing:
        out.append("controllable actions not in the plant: " + ", ".join(missing))
    return out


def solve_mts(problem: SynthesisProblem) -> SynthesisResult:
    """MTS control (fsp/mts.py): All implementations when the star steps are the
    environment's, else Some when they are the controller's, else No. "All" and "Some"
    both give a controller (realizable); the answer is the first warning line."""
    result = solve(problem)
    if result.realizable:
        answer = f"All implementations of {problem.name} can be controlled"
    else:
        result = solve(replace(problem, controllable=problem.controllable | problem.star_actions))
        answer = (f"Some implementations of {problem.name} can be controlled and some cannot."
                  if result.realizable else f"No implementation of {problem.name} can be controlled")
    result.warnings = [f"MTS plant: {answer} (MTSA's MTS control problem)"] + result.warnings
    result.mts_answer = answer.split()[0].lower()
    return result


def check_compatibility(problem: SynthesisProblem) -> SynthesisResult:
    """§6.5: the assumptions are compatible iff with guarantee FALSE every reachable
    game state is losing, i.e. the controller can force an assumption violation nowhere."""
    started = time.perf_counter()
    game = build_game(replace(problem, guarantees=[]), nondeterministic=True)
    game = replace(game, guarantees=[[False] * game.n], guarantee_names=["FALSE"])
    ranks = solve_ranks(game)
    seen = {game.init}
    stack = [game.init]
    while stack:
        s = stack.pop()
        for _, t in game.out[s]:
            if t not in seen:
                seen.add(t)
                stack.append(t)
    bad = sorted(s for s in seen if ranks.r[0][s] != INF)
    result = SynthesisResult(
        problem.name, "compatible" if not bad else "incompatible", None,
        frozenset(problem.controllable), _stats(problem, game, started),
    )
    if bad:
        result.failing_goal = (
            f"assumptions can be violated by the controller from {len(bad)} reachable game "
            f"state(s), e.g. plant state {game.plant_state[bad[0]]}"
        )
    return result


def _violated_safety(spec, names: list[str], trace: list[str]) -> str | None:
    """The first safety item whose own LTS reaches ERROR on ``trace`` (projected on its alphabet)."""
    from ..lts import ERROR

    for sname in names:
        try:
            _, machine = spec.safety_machine(sname)
        except Exception:  # the front end already accepted it once; be defensive only
            continue
        states = {machine.initial}
        for label in trace:
            if label not in machine.alphabet:
                continue
            states = {t for s in states if s != ERROR for t in machine.trans[s].get(label, [])}
            if ERROR in states:
                return sname
            if not states:
                break
    return None


def solve_composite(spec, name: str, cache: dict | None = None) -> SynthesisResult:
    """Answer composite ``name`` of a front-end spec (``iterplan_compiler.fsp``)."""
    cache = {} if cache is None else cache
    if name in cache:
        return cache[name]
    composite = spec.composites[name]
    kind = composite.kind
    prefixes = set(getattr(composite, "prefixes", ()) or ())
    if kind == "updatingController":
        from .update import solve_update

        result = solve_update(spec, name, lambda sub: _resolved(spec, name, sub, cache))
        cache[name] = result
        return result
    if kind in ("controller", "heuristic", "monolithicDirector"):
        problem = spec.synthesis_problem(name)
        disturbances = spec.disturbances(name)
        if problem.marking is not None and disturbances:
            result = solve_director(problem, disturbances)
        elif problem.marking is not None:
            result = solve_nonblocking(problem)
        elif problem.star_actions is not None:
            result = solve_mts(problem)
        else:
            # The front end lets a nondeterministic plant through only for MTSA's
            # nonblocking path (NondetControlProblem): the knowledge game.
            result = solve(problem, knowledge=not is_deterministic(problem.plant))
        if problem.closure_actions and result.controller is not None:
            hidden = hide(result.controller, sorted(problem.closure_actions))
            result.controller = renamed(determinise(hidden), name)
        if result.counterplay is not None and result.counterplay.kind == "safety":
            culprit = _violated_safety(spec, problem.safety_names, result.counterplay.labels())
            if culprit:
                result.failing_goal = result.counterplay.failing = f"safety property {culprit}"
    elif kind == "checkCompatibility":
        result = check_compatibility(spec.synthesis_problem(name))
    elif kind in ("plain", "starenv", "plant", "controlled_det"):

        def resolve(controller_name: str) -> LTS:
            return _resolved(spec, name, controller_name, cache)

        started = time.perf_counter()
        lts = spec.compose(name, resolve)
        if "minimal" in prefixes:
            lts = minimise(lts, name)
        result = SynthesisResult(
            name, "process", lts, frozenset(),
            {"plant_states": lts.n_states, "game_states": 0, "seconds": time.perf_counter() - started},
        )
    else:
        raise SynthesisError(f"composite {name}: unknown kind {kind!r}")
    cache[name] = result
    return result


def _resolved(spec, name: str, controller_name: str, cache: dict) -> LTS:
    """The controller of ``controller_name``, used by composite ``name``."""
    sub = solve_composite(spec, controller_name, cache)
    if sub.controller is None:
        raise SynthesisError(f"{name} uses {controller_name}, which is {sub.verdict}")
    return sub.controller
