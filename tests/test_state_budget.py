"""The state budget: a spec whose product explodes ends with exit 2 and the size reached, never a
machine out of memory (issue 12); one within the budget is solved as before."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from iterplan_compiler import budget

# twelve independent two-state processes: a product of 4096 states, a game of 6144
SPEC = "\n".join(f"P{i} = (a{i} -> b{i} -> P{i})." for i in range(12)) + """
||G = (""" + " || ".join(f"P{i}" for i in range(12)) + """).
fluent F = <b0, a0>
assert A = F
controllerSpec S = { liveness = {A} controllable = {a0, b0} }
controller ||C = G~{S}.
"""


def synth(tmp_path, *args, env=None):
    spec = tmp_path / "big.lts"
    spec.write_text(SPEC)
    return subprocess.run([sys.executable, "-c", "from iterplan.cli import main; main()", "synth", str(spec),
                           "-o", str(tmp_path / "out"), *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=300)


def test_a_composition_past_the_budget_is_exit_2_with_the_size(tmp_path):
    res = synth(tmp_path, "--max-states", "1000")
    assert res.returncode == 2, res.stdout + res.stderr
    assert "the composition G grew past 1," in res.stderr and "state budget of 1,000" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out" / "C.controller.json").exists()


def test_a_game_past_the_budget_is_exit_2(tmp_path):
    # the product (4096) fits, the game (6144) does not
    res = synth(tmp_path, env={"ITERPLAN_MAX_STATES": "5000"})
    assert res.returncode == 2, res.stdout + res.stderr
    assert "the game grew past 5," in res.stderr


def test_within_the_budget_the_spec_is_solved(tmp_path):
    res = synth(tmp_path, "--max-states", "10000")
    # a verdict (the environment may interleave the others forever), not a refusal
    assert res.returncode == 1, res.stdout + res.stderr
    doc = json.loads((tmp_path / "out" / "C.controller.json").read_text())
    assert doc["verdict"] == "unrealizable" and doc["stats"]["game_states"] == 6144


def test_a_bad_budget_in_the_environment_is_refused(monkeypatch):
    monkeypatch.setenv("ITERPLAN_MAX_STATES", "lots")
    with pytest.raises(budget.InputError, match="ITERPLAN_MAX_STATES"):
        budget.limit()


def test_the_innermost_budget_wins():
    with budget.max_states(10):
        with budget.max_states(20):
            assert budget.limit() == 20
        assert budget.limit() == 10
    assert budget.limit() == budget.DEFAULT_MAX_STATES or os.environ.get("ITERPLAN_MAX_STATES")


def test_a_second_spec_replacing_a_controller_is_warned(tmp_path):
    spec_a, spec_b = tmp_path / "a.lts", tmp_path / "b.lts"
    spec_a.write_text("P = (go -> P).\n||G = (P).\nfluent F = <go, stop>\nassert A = F\n"
                      "controllerSpec S = { liveness = {A} controllable = {go} }\ncontroller ||C = G~{S}.\n")
    spec_b.write_text(spec_a.read_text().replace("P = (go -> P).", "P = (go -> again -> P)."))
    run = [sys.executable, "-c", "from iterplan.cli import main; main()", "synth"]
    first = subprocess.run(run + [str(spec_a), "-o", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert first.returncode in (0, 1) and "warning" not in first.stderr, first.stderr
    again = subprocess.run(run + [str(spec_a), "-o", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert "warning" not in again.stderr, again.stderr
    other = subprocess.run(run + [str(spec_b), "-o", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert other.returncode in (0, 1) and "warning: replacing" in other.stderr, other.stderr
