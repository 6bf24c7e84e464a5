#!/usr/bin/env python3
"""Benchmark of the builtin GR(1) engine (a script, not a test).

Prints Markdown tables of synthesis time for
  * every MTSA conformance vector with a controller composite;
  * Fire Patrol with k extra location sensors (each must be read once per
    iteration: one more guarantee and a doubling of the plant per sensor);
  * an ordered patrol of 1..8 locations written programmatically as FSP.

Times are wall-clock seconds of ``solve`` (game construction, ranks, controller)
on a SynthesisProblem already built by the FSP front end; front-end time is shown
separately.  Usage: ``python bench/bench_synthesis.py [--max-sensors K] [--repeat R]``.

``--curve K`` prints instead the Fire Patrol curve up to K sensors, one fresh
process per k (so each peak RSS is its own): CPU seconds of the front end
(parse + composition into a SynthesisProblem), the game construction, the ranks,
the controller extraction and the output files (JSON, .lts, .dot), and the peak
RSS after synthesis and after output, next to MTSA's figure from issue 14.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from iterplan_compiler.fsp import load_spec, load_spec_file
from iterplan_compiler.synthesis import minimise, solve


def _shared_vectors() -> Path:
    """../shared/mtsa-conformance next to the checkout (a worktree may sit one level deeper)."""
    here = Path(__file__).resolve()
    for up in here.parents[1:]:
        candidate = up / "shared" / "mtsa-conformance"
        if candidate.is_dir():
            return candidate
    return here.parents[2] / "shared" / "mtsa-conformance"


VECTORS = _shared_vectors()
FIREPATROL = VECTORS / "firepatrol.lts"


def firepatrol_with_sensors(k: int) -> str:
    """firepatrol.lts plus k location sensors read (controllably) once per iteration."""
    text = FIREPATROL.read_text()
    head, tail = text.split("fluent MustPatrol", 1)
    extra_sets = "".join(f"set S{i}C = {{ask{i}}}\nset S{i}U = {{yes{i}, no{i}}}\n" for i in range(k))
    ctrl = ", ".join(["Controllable"] + [f"S{i}C" for i in range(k)])
    unc = ", ".join(["Uncontrollable"] + [f"S{i}U" for i in range(k)])
    head = head.replace("set Act = {Controllable, Uncontrollable}",
                        f"{extra_sets}set AllC = {{{ctrl}}}\nset Act = {{{ctrl}, {unc}}}")
    procs = "".join(
        f"SENSOR{i} = (ask{i} -> (yes{i} -> SENSOR{i} | no{i} -> SENSOR{i})).\n"
        f"ONCE{i} = (ask{i} -> DONE | removeNext -> ONCE{i} | reset -> ONCE{i}),\n"
        f"    DONE = (removeNext -> ONCE{i} | reset -> ONCE{i}).\n"
        for i in range(k))
    env_parts = "".join(f" || SENSOR{i} || ONCE{i}" for i in range(k))
    head = head.replace("|| GO_ONLY_WHEN_YNEXT).", f"|| GO_ONLY_WHEN_YNEXT{env_parts}).")
    head = head.replace("||ENV =", procs + "||ENV =")
    fluents = "".join(f"fluent Read{i} = <{{yes{i}, no{i}}}, hasNext>\n" for i in range(k))
    tail = "fluent MustPatrol" + tail
    tail = tail.replace("controllable = {Controllable}", "controllable = {AllC}")
    if k:
        tail = tail.replace("liveness = {PHI0}", "liveness = {PHI0, " + ", ".join(f"Read{i}" for i in range(k)) + "}")
    return head + fluents + tail


def ordered_patrol(n: int) -> str:
    """Visit locations 1..n in order, forever; arrival and a low-battery alarm are uncontrollable.

    The assumption []<>Arrived stops the environment from raising the alarm forever.
    """
    return f"""
const N = {n}
range L = 1..N
set Controllable = {{go[L], land, takeoff}}
UAV = (go[i:L] -> FLYING[i]),
    FLYING[i:L] = (arrive[i] -> UAV | lowBattery -> land -> takeoff -> FLYING[i]).
||ENV = (UAV).
fluent Arrived = <arrive[L], {{go[L], lowBattery}}>
property ORDER = O[1], O[i:L] = (arrive[i] -> O[i % N + 1]).
fluent AtLast = <arrive[N], go[L]>
assert DONE = AtLast
assert ARRIVES = Arrived
controllerSpec S = {{
    safety = {{ORDER}}
    assumption = {{ARRIVES}}
    liveness = {{DONE}}
    controllable = {{Controllable}}
}}
controller ||C = (ENV)~{{S}}.
"""


def timed(fn, repeat: int):
    best = None
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t
        best = dt if best is None else min(best, dt)
    return out, best


def row(label, spec_loader, name, repeat):
    spec, t_front = timed(spec_loader, 1)
    problem, t_prob = timed(lambda: spec.synthesis_problem(name), 1)
    result, t_solve = timed(lambda: solve(problem), repeat)
    ctrl = result.controller
    small = minimise(ctrl).n_states if ctrl is not None else "-"
    return (f"| {label} | {result.verdict} | {result.stats['plant_states']} | {result.stats['game_states']} "
            f"| {ctrl.n_states if ctrl else '-'} | {small} | {t_front + t_prob:.3f} | {t_solve * 1000:.1f} |")


HEADER = ("| spec | verdict | plant states | game states | controller | minimal | front end (s) | solve (ms) |\n"
          "|---|---|---:|---:|---:|---:|---:|---:|")


# MTSA (the 2014 jar of SoftwareEngineeringToolDemos/ICSE-2013-ControllerSynthesis) on the same
# family through ``iterplan synth --backend mtsa``: the synthesis time MTSA prints (wall clock),
# measured once on the loaded 2-core machine (bench/README.md); issue 14 gives > 300 s at k = 2.
MTSA_SECONDS = {0: "2.3", 1: "150", 2: "> 480 (stopped; issue 14: > 300)"}


def curve_point(k: int) -> dict:
    """One point of the curve, measured in this process (CPU seconds, peak RSS in MB)."""
    from iterplan_compiler.synthesis.api import SynthesisResult, paused_gc
    from iterplan_compiler.synthesis.game import build_array_game
    from iterplan_compiler.synthesis.gr1 import solve_ranks
    from iterplan_compiler.synthesis.output import write_controller_files
    from iterplan_compiler.synthesis.strategy import build_controller_arrays

    def peak_mb() -> int:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024

    clock = time.process_time
    marks = [clock()]
    text = firepatrol_with_sensors(k)
    with paused_gc():  # as solve() does
        problem = load_spec(text).synthesis_problem("C")
        marks.append(clock())
        game = build_array_game(problem)
        marks.append(clock())
        ranks = solve_ranks(game.rank_game())
        marks.append(clock())
        controller = build_controller_arrays(game, ranks, "C")
        marks.append(clock())
        synth_peak = peak_mb()
        result = SynthesisResult("C", "realizable", controller, frozenset(problem.controllable),
                                 {"plant_states": problem.plant.n_states, "game_states": game.n})
        with tempfile.TemporaryDirectory() as out:
            write_controller_files(result, out, "C", "0" * 64)
        marks.append(clock())
    phases = [b - a for a, b in zip(marks, marks[1:])]
    return {"k": k, "plant": problem.plant.n_states, "game": game.n, "controller": controller.n_states,
            "front": phases[0], "build": phases[1], "ranks": phases[2], "extract": phases[3],
            "output": phases[4], "synth_peak": synth_peak, "peak": peak_mb()}


def curve(max_k: int) -> None:
    """The Fire Patrol curve, one subprocess per k."""
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores)\n")
    print("| k | plant states | game states | controller | front end | game | ranks | controller "
          "extraction | synthesis total (s) | peak RSS (MB) | output files (s) | peak with output (MB) "
          "| MTSA, wall (s) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for k in range(max_k + 1):
        run = subprocess.run([sys.executable, __file__, "--curve-point", str(k)], capture_output=True,
                             text=True, check=True)
        p = json.loads(run.stdout)
        total = p["front"] + p["build"] + p["ranks"] + p["extract"]
        print(f"| {k} | {p['plant']:,} | {p['game']:,} | {p['controller']:,} | {p['front']:.2f} "
              f"| {p['build']:.2f} | {p['ranks']:.2f} | {p['extract']:.2f} | {total:.2f} | {p['synth_peak']} "
              f"| {p['output']:.2f} | {p['peak']} | {MTSA_SECONDS.get(k, '')} |", flush=True)
    print(f"\nload average at end: {os.getloadavg()[0]:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-sensors", type=int, default=6)
    ap.add_argument("--max-locations", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--curve", type=int, metavar="K", help="print the Fire Patrol curve up to K sensors")
    ap.add_argument("--curve-point", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.curve_point is not None:
        print(json.dumps(curve_point(args.curve_point)))
        return
    if args.curve is not None:
        curve(args.curve)
        return

    print("## Conformance vectors\n")
    print(HEADER)
    for path in sorted(VECTORS.glob("*.lts")):
        try:
            spec = load_spec_file(path)
        except Exception:  # the error vectors
            continue
        for name, comp in spec.composites.items():
            if comp.kind == "controller":
                try:
                    print(row(f"{path.stem} {name}", lambda: load_spec_file(path), name, args.repeat))
                except Exception as exc:  # the error vectors fail in synthesis_problem
                    print(f"| {path.stem} {name} | error: {type(exc).__name__} | | | | | | |")

    print("\n## Fire Patrol with k extra location sensors\n")
    print(HEADER)
    for k in range(args.max_sensors + 1):
        text = firepatrol_with_sensors(k)
        print(row(f"firepatrol+{k}", lambda: load_spec(text), "C", 1 if k > 3 else args.repeat), flush=True)

    print("\n## Ordered patrol of n locations\n")
    print(HEADER)
    for n in range(1, args.max_locations + 1):
        text = ordered_patrol(n)
        print(row(f"ordered-{n}", lambda: load_spec(text), "C", args.repeat), flush=True)


if __name__ == "__main__":
    main()
