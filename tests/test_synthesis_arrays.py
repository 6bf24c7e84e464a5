"""The array paths of the GR(1) engine agree with the one-state-at-a-time ones (issue 14).

* the vectorised product (dense key table and sorted keys) numbers the game exactly
  as the sequential BFS does;
* the level-by-level ranks equal MTSA's plain iteration (also in test_synthesis_properties);
* the array controller extraction builds the same controller as ``build_controller``,
  on random games and on the conformance and dialect vectors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from test_synthesis_properties import SETTINGS, problems

from iterplan_compiler import budget
from iterplan_compiler.fsp import load_spec_file
from iterplan_compiler.fsp.lts_ops import is_deterministic
from iterplan_compiler.synthesis.game import ArrayGame, build_array_game
from iterplan_compiler.synthesis.gr1 import solve_ranks
from iterplan_compiler.synthesis.strategy import build_controller, build_controller_arrays

VECTORS = [Path(__file__).resolve().parent / "vectors" / folder for folder in ("conformance", "dialect")]
FIELDS = ("plant_state", "valuation", "out_ptr", "out_label", "out_dst", "succ_ptr", "succ_dst",
          "is_env", "assumptions", "guarantees")


def same_game(a: ArrayGame, b: ArrayGame) -> None:
    for name in FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.error == b.error and a.labels == b.labels


def same_controller(game: ArrayGame) -> None:
    ranks = solve_ranks(game.rank_game())
    if not ranks.winning(game.init):
        return
    listed = game.to_game()
    reference, _ = build_controller(listed, solve_ranks(listed.rank_game()), "C")
    fast = build_controller_arrays(game, ranks, "C")
    assert fast.trans == reference.trans
    assert fast.alphabet == reference.alphabet


def vector_problems():
    for path in sorted(p for folder in VECTORS for p in folder.glob("*.lts")):
        try:
            spec = load_spec_file(path)
        except Exception:  # the error vectors
            continue
        for name, comp in spec.composites.items():
            if comp.kind != "controller":
                continue
            try:
                problem = spec.synthesis_problem(name)
            except Exception:  # refused by the front end: nothing to compare
                continue
            if problem.marking is None and problem.star_actions is None and \
                    is_deterministic(problem.plant):
                yield f"{path.stem}:{name}", problem


VECTOR_PROBLEMS = list(vector_problems())


@SETTINGS
@given(problems())
def test_vectorised_product_numbers_as_the_sequential_bfs(problem):
    reference = build_array_game(problem, sequential=True)
    same_game(build_array_game(problem), reference)
    same_game(build_array_game(problem, dense_limit=0), reference)  # the sorted-key lookup


@SETTINGS
@given(problems())
def test_array_controller_is_build_controller(problem):
    same_controller(build_array_game(problem))


@pytest.mark.parametrize("label,problem", VECTOR_PROBLEMS, ids=[v[0] for v in VECTOR_PROBLEMS])
def test_vectors_same_game_and_controller(label, problem):
    game = build_array_game(problem)
    same_game(game, build_array_game(problem, sequential=True))
    same_game(game, build_array_game(problem, dense_limit=0))
    same_controller(game)


def test_vectors_found():
    assert len(VECTOR_PROBLEMS) >= 10


def test_the_budget_stops_both_explorations_at_the_same_count():
    label, problem = next(v for v in VECTOR_PROBLEMS if v[0].startswith("firepatrol"))
    full = build_array_game(problem).n
    for limit in (1, 7, full // 2, full - 1):
        messages = []
        for sequential in (False, True):
            with budget.max_states(limit), pytest.raises(budget.StateBudgetExceeded) as err:
                build_array_game(problem, sequential=sequential)
            messages.append(str(err.value))
        assert messages[0] == messages[1]


def test_controller_files_renumber_only_what_is_not_canonical(tmp_path):
    from iterplan_compiler.lts import LTS
    from iterplan_compiler.synthesis.api import SynthesisResult
    from iterplan_compiler.synthesis.minimise import reachable
    from iterplan_compiler.synthesis.output import write_controller_files

    # state 2 is initial, state 1 is unreachable: the files show the canonical numbering
    odd = LTS("C", frozenset({"a", "b"}), [{"b": [2]}, {"a": [0]}, {"a": [0], "b": [2]}], initial=2)
    texts = []
    for lts, folder in ((odd, tmp_path / "odd"), (reachable(odd), tmp_path / "canonical")):
        result = SynthesisResult("C", "realizable", lts, frozenset({"a"}), {"plant_states": 3, "game_states": 3})
        texts.append([p.read_text() for p in write_controller_files(result, folder, "C", "0" * 64)])
    assert texts[0] == texts[1]
    assert '"states": 2' in texts[0][0]
