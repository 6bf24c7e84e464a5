"""solve_composite on heuristic and checkCompatibility composites (§6.5), and result fields."""

from __future__ import annotations

from iterplan_compiler.fsp import load_spec
from iterplan_compiler.synthesis import check_controller, solve_composite, trace_equivalent

T2 = """
set Ctrl = {go, back}
ENV = (tick -> ENV | go -> B), B = (back -> ENV).
fluent AtB = <go, back>
fluent Ticked = <tick, {go, back}>
assert G = AtB
assert A = !Ticked
controllerSpec Spec = { assumption = {A} liveness = {G} controllable = {Ctrl} }
controller ||C = (ENV)~{Spec}.
heuristic ||H = (ENV)~{Spec}.
checkCompatibility ||X = (ENV)~{Spec}.
"""

ALWAYS_A = """
set Ctrl = {c}
ENV = (a -> b -> ENV).
fluent F = <a, b>
assert A = F
assert G = F
controllerSpec Spec = { assumption = {A} liveness = {G} controllable = {Ctrl} }
checkCompatibility ||X = (ENV)~{Spec}.
"""


def test_heuristic_is_the_same_gr1_problem():
    spec = load_spec(T2)
    c = solve_composite(spec, "C")
    h = solve_composite(spec, "H")
    assert c.verdict == h.verdict == "realizable"
    assert trace_equivalent(c.controller, h.controller)[0]
    assert check_controller(spec.synthesis_problem("H"), h.controller).ok


def test_check_compatibility():
    # t2: the controller can refuse `go`, so the environment must tick forever: the
    # controller can force the assumption []<>!Ticked to fail.
    x = solve_composite(load_spec(T2), "X")
    assert x.verdict == "incompatible" and x.controller is None and x.failing_goal
    # Nothing is controllable here and the environment always makes F true again.
    y = solve_composite(load_spec(ALWAYS_A), "X")
    assert y.verdict == "compatible"


def test_result_fields():
    c = solve_composite(load_spec(T2), "C")
    assert set(c.stats) == {"plant_states", "game_states", "seconds"}
    assert c.stats["plant_states"] == 2 and c.stats["game_states"] == 3
    assert c.controllable == {"go", "back"} and c.backend == "builtin" and c.realizable
