"""The array controller (``ArrayLTS``) is an LTS like any other, and its files are the
same bytes as those of the same controller held as dicts (issue 14: the outputs are
streamed from the arrays)."""

from __future__ import annotations

import pytest
from hypothesis import given
from test_synthesis_arrays import VECTOR_PROBLEMS
from test_synthesis_properties import SETTINGS, problems

from iterplan_compiler.lts import LTS
from iterplan_compiler.synthesis.api import SynthesisResult
from iterplan_compiler.synthesis.arraylts import ArrayLTS
from iterplan_compiler.synthesis.game import build_array_game
from iterplan_compiler.synthesis.gr1 import solve_ranks
from iterplan_compiler.synthesis.output import (
    controller_dict,
    dump_document,
    result_document,
    to_dot,
    to_fsp,
    write_controller_files,
)
from iterplan_compiler.synthesis.strategy import build_controller_arrays


def files(controller, controllable, folder):
    result = SynthesisResult("C", "realizable", controller, frozenset(controllable),
                             {"plant_states": 3, "game_states": 4, "seconds": 0.5})
    return [p.read_bytes() for p in write_controller_files(result, folder, "C", "0" * 64, "builtin")]


def plain(lts: LTS) -> LTS:
    return LTS(lts.name, lts.alphabet, [{a: list(ts) for a, ts in out.items()} for out in lts.trans], lts.initial)


def same_files(controller: ArrayLTS, controllable, tmp_path, tag: str) -> None:
    reference = plain(ArrayLTS(controller.name, controller.alphabet, count=controller.count,
                               labels=controller.labels, src=controller.src, lab=controller.lab,
                               dst=controller.dst))
    streamed = files(controller, controllable, tmp_path / f"{tag}-arrays")
    assert controller.has_arrays()      # written without building the dicts
    assert streamed == files(reference, controllable, tmp_path / f"{tag}-dicts")
    assert controller.trans == reference.trans and controller.n_states == reference.n_states


def test_the_arrays_are_sorted_by_label_name_and_a_later_entry_wins(tmp_path):
    # label 0 is "b", label 1 is "a": the files list "a" first, as the dicts' sorted order does
    lts = ArrayLTS("C", frozenset({"a", "b", "c"}), count=3, labels=["b", "a", "c"],
                   src=[0, 0, 1, 1, 2], lab=[0, 1, 0, 0, 1], dst=[1, 2, 0, 2, 0])
    assert lts.trans == [{"a": [2], "b": [1]}, {"b": [2]}, {"a": [0]}]
    assert not lts.is_canonical()   # "a" first: state 2 is discovered before state 1
    same_files(lts, {"a"}, tmp_path, "odd")
    texts = files(lts, {"a"}, tmp_path / "again")
    assert b'"states": 3' in texts[0] and b"+{a, b, c}" in texts[1]   # c is never used


def test_unreachable_states_are_dropped_and_a_state_without_moves_is_stop(tmp_path):
    lts = ArrayLTS("C", frozenset({"a"}), count=3, labels=["a"], src=[0, 2], lab=[0, 0], dst=[1, 0])
    assert not lts.is_canonical()
    texts = files(lts, set(), tmp_path / "x")
    assert b'"states": 2' in texts[0] and b"Q1\t= STOP" in texts[1]
    same_files(lts, set(), tmp_path, "stop")


def test_the_public_text_functions_agree_with_the_files(tmp_path):
    lts = ArrayLTS("C", frozenset({"a", "go.1"}), count=2, labels=["a", "go.1"],
                   src=[0, 0, 1], lab=[0, 1, 0], dst=[1, 0, 0])
    assert lts.is_canonical()
    json_text, fsp_text, dot_text = (t.decode() for t in files(lts, {"a"}, tmp_path / "f"))
    result = SynthesisResult("C", "realizable", plain(lts), frozenset({"a"}),
                             {"plant_states": 3, "game_states": 4, "seconds": 0.5})
    assert json_text == dump_document(result_document(result, "0" * 64, "builtin"))
    assert fsp_text.split("\n", 1)[1] == to_fsp(lts, "C") == to_fsp(plain(lts), "C")
    assert dot_text == to_dot(lts, "C", {"a"}) == to_dot(plain(lts), "C", {"a"})
    assert controller_dict(lts, {"a"})["transitions"] == [[0, "a", 1], [0, "go.1", 0], [1, "a", 0]]


def engine_controller(problem):
    game = build_array_game(problem)
    ranks = solve_ranks(game.rank_game())
    if not ranks.winning(game.init):
        return None, None
    return build_controller_arrays(game, ranks, "C"), problem.controllable


@SETTINGS
@given(problems())
def test_engine_controllers_stream_the_same_files(problem):
    import tempfile
    from pathlib import Path

    controller, controllable = engine_controller(problem)
    if controller is not None:
        assert controller.is_canonical()
        with tempfile.TemporaryDirectory() as tmp:
            same_files(controller, controllable, Path(tmp), "h")


@pytest.mark.parametrize("label,problem", VECTOR_PROBLEMS, ids=[v[0] for v in VECTOR_PROBLEMS])
def test_vector_controllers_stream_the_same_files(label, problem, tmp_path):
    controller, controllable = engine_controller(problem)
    if controller is not None:
        assert controller.is_canonical()
        same_files(controller, controllable, tmp_path, "v")


def test_an_array_controller_equals_the_same_lts_held_as_dicts():
    lts = ArrayLTS("C", frozenset({"a"}), count=2, labels=["a"], src=[0, 1], lab=[0, 0], dst=[1, 0])
    same = LTS("C", frozenset({"a"}), [{"a": [1]}, {"a": [0]}])
    assert lts == same and same == lts
    assert lts != LTS("C", frozenset({"a"}), [{"a": [1]}, {"a": [1]}])


def test_a_big_controller_file_is_recognised_from_its_first_lines(tmp_path):
    from iterplan_compiler.synthesis.output import replaced_from_another_spec

    count = 300_000     # a file over 1 MB, as at 10^5 controller states
    lts = ArrayLTS("C", frozenset({"a"}), count=count, labels=["a"], src=range(count), lab=[0] * count,
                   dst=[*range(1, count), 0])
    result = SynthesisResult("C", "realizable", lts, frozenset({"a"}), {})
    path = write_controller_files(result, tmp_path, "C", "1" * 64)[0]
    assert path.stat().st_size > 1 << 20
    assert replaced_from_another_spec(tmp_path, "C", "1" * 64) is None
    assert replaced_from_another_spec(tmp_path, "C", "2" * 64) == path


def test_a_stream_that_fails_half_way_leaves_the_old_file_and_no_temporary(tmp_path):
    from runtime.atomic import write_chunks_atomic

    target = tmp_path / "C.controller.json"
    target.write_text("old\n")

    def chunks():
        yield "new, half"
        raise ValueError("stop")

    with pytest.raises(ValueError):
        write_chunks_atomic(target, chunks())
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == [target.name]
