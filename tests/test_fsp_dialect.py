"""MTSA dialect: elaboration rules and extensions, against tests/vectors/dialect/."""

import json
from pathlib import Path

import pytest

from iterplan_compiler.fsp import FspError, load_spec, load_spec_file
from iterplan_compiler.lts import ERROR
from iterplan_compiler.synthesis.api import solve_composite

VECTORS = Path(__file__).resolve().parent / "vectors" / "dialect"


def vector(name):
    path = next(VECTORS.glob(name + "*.lts"))
    exp_path = path.with_suffix("").with_suffix(".expected.json")
    exp = json.loads(exp_path.read_text()) if exp_path.exists() else None
    return path, exp


def traces_equal(lts, transitions) -> bool:
    """Deterministic ``lts`` and MTSA's transition list have the same traces."""
    exp = {}
    for s, a, t in transitions:
        exp.setdefault(s, {})[a] = t
    seen = {(lts.initial, 0)}
    stack = list(seen)
    while stack:
        s, e = stack.pop()
        mine = {a: ts[0] for a, ts in lts.trans[s].items()} if s != ERROR else {}
        theirs = exp.get(e, {})
        if set(mine) != set(theirs):
            return False
        for a, t in mine.items():
            pair = (t, theirs[a])
            if pair not in seen:
                seen.add(pair)
                stack.append(pair)
    return True


# ---------------------------------------------------------------- MEDICAL5 class
def test_medical5_set_of_bracketed_labels_indexes_a_local_process():
    # Issue 13: R[s:StainPlus] with StainPlus = {[1],[0]} was not expanded, so R[0] became
    # ERROR and the verdict was a silent "unrealizable". LTSA's Value(String) makes the
    # labels "0" and "1" the numbers 0 and 1.
    path, _ = vector("medical5_set_index")
    spec = load_spec_file(path)
    p = spec.process("P")
    assert ERROR not in {t for _, _, t in p.edges()}
    assert p.alphabet == {"enter", "go", "done"}
    result = solve_composite(spec, "C")
    assert result.verdict == "realizable"
    assert result.controller.n_states == 4
    assert not any("not in the plant" in w for w in result.warnings)


def test_set_values_compare_as_numbers_and_labels():
    spec = load_spec("set S = {[0], [1], x}\n"
                     "P = Q[0], Q[s:S] = (when (s == 1) one -> Q['x] | when (s == 'x) ex -> STOP"
                     " | when (s == 0) zero -> Q[1]).")
    p = spec.process("P")
    assert sorted(a for _, a, _ in p.edges()) == ["ex", "one", "zero"]


def test_decimal_looking_set_label_is_refused():
    with pytest.raises(FspError, match="decimal"):
        load_spec("set S = {[1].[5]}\nP = Q[1], Q[s:S] = (a -> STOP).").process("P")


# ------------------------------------------------------- references and ERROR
def test_v13_reference_to_top_level_process_is_error():
    path, exp = vector("v13")
    result = solve_composite(load_spec_file(path), "C")
    assert result.verdict == exp["composites"]["C"]["verdict"] == "unrealizable"
    assert any("Other defined to be ERROR" in w for w in result.warnings)
