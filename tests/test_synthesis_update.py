"""updatingController (MTSA's dynamic controller update) on the builtin engine, checked
against the controller-update conformance vectors in tests/vectors/update/ (MTSA's own
results, copied from the shared conformance folder)."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from iterplan.commands.synth import synth
from iterplan_compiler.fsp import FspError, load_spec_file
from iterplan_compiler.synthesis.api import solve_composite
from iterplan_compiler.synthesis.update import environment, update_parts

VECTORS = Path(__file__).parent / "vectors" / "update"


def _expected(stem):
    return json.loads((VECTORS / f"{stem}.expected.json").read_text())


def _canonical(edges, initial):
    """Edge set renumbered by a breadth-first walk in label order (deterministic LTSs)."""
    out = {}
    for s, a, t in edges:
        out.setdefault(s, {}).setdefault(a, []).append(t)
    order, queue, seen = {initial: 0}, [initial], set()
    while queue:
        s = queue.pop(0)
        for a in sorted(out.get(s, {})):
            for t in out[s][a]:
                if t not in order:
                    order[t] = len(order)
                    queue.append(t)
                seen.add((order[s], a, order[t]))
    return seen


def _edges(lts):
    return [(s, a, t) for s, row in enumerate(lts.trans) for a, ts in row.items() for t in ts]


CASES = [(stem, name, e) for stem in sorted(p.name[:-len(".expected.json")]
                                             for p in VECTORS.glob("*.expected.json"))
         for name, e in _expected(stem)["composites"].items()]


@pytest.mark.parametrize("stem,name,expected", CASES, ids=[c[0] for c in CASES])
def test_verdict_and_controller_match_mtsa(stem, name, expected):
    result = solve_composite(load_spec_file(VECTORS / f"{stem}.lts"), name)
    assert result.verdict == expected["verdict"]
    if expected["verdict"] == "realizable":
        assert result.controller.n_states == expected["states"]
        mtsa = [tuple(t) for t in expected["transitions"]]
        assert _canonical(_edges(result.controller), result.controller.initial) == \
            _canonical(mtsa, 0)
    else:
        assert result.controller is None
        assert "stopOldSpec" in result.failing_goal


def test_partial_mapping_keeps_the_old_action_mtsa_crashes_on():
    """MTSA solves this game (53 states) and then throws 'Action: goB is not in the
    alphabet'; the builtin engine gives the controller with goB kept in its alphabet."""
    assert _expected("uav_partial_mapping")["outcome"] == "error"
    result = solve_composite(load_spec_file(VECTORS / "uav_partial_mapping.lts"), "UpdPartial")
    assert result.realizable and result.controller.n_states == 53
    assert "goB" in result.controller.alphabet
    assert not any(a.endswith(".old") for a in result.controller.alphabet)


def test_old_2014_keys_are_rejected():
    with pytest.raises(FspError) as err:
        load_spec_file(VECTORS / "old_2014_syntax_error.lts")
    assert err.value.line == 21


def test_begin_update_only_where_a_common_trace_reaches():
    """uav_closed_b_until_reconfigure: B closed in the mapping, so 3 of 4 old states link."""
    spec = load_spec_file(VECTORS / "uav_closed_b_until_reconfigure.lts")
    parts = update_parts(spec, "UpdClosedB",
                         lambda n: solve_composite(spec, n).controller)
    eu, n_old = environment(parts)
    linked = [s for s in range(n_old) if "beginUpdate" in eu.trans[s]]
    assert (n_old, len(linked)) == (4, 3)


def test_stop_old_spec_only_when_not_flying():
    """The transition requirement T = (stopOldSpec -> !Flying) holds on the controller."""
    result = solve_composite(load_spec_file(VECTORS / "uav_patrol_to_search.lts"), "UpdUAV")
    c = result.controller
    flying = {c.initial: False}
    stack = [c.initial]
    while stack:
        s = stack.pop()
        for a, ts in c.trans[s].items():
            f = flying[s]
            if a.startswith("go"):
                f = True
            elif a.startswith("arrive"):
                f = False
            if a == "stopOldSpec":
                assert not flying[s]
            for t in ts:
                if t not in flying:
                    flying[t] = f
                    stack.append(t)


def test_cli_synth_picks_the_update_and_exits_1_naming_the_goal(tmp_path):
    runner = CliRunner()
    ok = runner.invoke(synth, [str(VECTORS / "uav_patrol_to_search.lts"), "-o", str(tmp_path)])
    assert ok.exit_code == 0, ok.output
    assert "UpdUAV: realizable" in ok.output
    saved = json.loads((tmp_path / "UpdUAV.controller.json").read_text())
    assert saved["controller"]["states"] == 65
    bad = runner.invoke(synth, [str(VECTORS / "uav_handover_at_c_unrealizable.lts"),
                                "-o", str(tmp_path)])
    assert bad.exit_code == 1
    assert "cannot guarantee: guarantee stopOldSpec" in bad.output
