"""``iterplan adapt``: time from the command to the switch, and what the UAV flies meanwhile.

    .venv/bin/python bench/bench_adapt.py                  # in-process table + 3 live sims
    .venv/bin/python bench/bench_adapt.py --repeat 5 --live 0
    .venv/bin/python bench/bench_adapt.py --fly 5          # the live table on fly --sim too

Table 1 (in-process, best of ``--repeat``): ``iterplan.adaptation.request`` on a run folder of
fire_patrol (this process stands for the runtime) to each shipped switch target: compile,
synthesis of the new task, the transition check (the updatingController game), and the
whole request (folder checks, staging, the request file).

Table 2 (live): ``iterplan sim tasks/fire_patrol.yaml --pace P`` in a child process, and
``iterplan adapt RUN tasks/adapt/missing_person.yaml`` as a second child once the patrol has arrived
at two locations: the command's own wall time (a fresh process: start-up and imports
included), the wall time from launching the command to the runtime's switch
(``switched_wall`` of ``switched-1.json``), and the mission time and distance the UAV flew
from the command (its request's wall time, mapped to mission time between the runtime's
clock readings around it) to the switch: the rest of the current leg, mostly. With ``--pace`` the simulated
UAV flies P times real time, so P x (command -> switch) is the mission time the command took.
``--fly S`` adds the same table on ``iterplan fly --sim --speedup S`` (the built-in MAVLink
simulator): there the runtime waits for each arrival in (scaled) real time, so the
distance from the command to the switch is the rest of the leg flown meanwhile.
Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from iterplan.adaptation import request  # noqa: E402
from iterplan.loader import prepare  # noqa: E402
from runtime.adapt import Adapter  # noqa: E402
from runtime.plan import Plan  # noqa: E402

TASKS = REPO / "tasks"
MISSING = TASKS / "adapt" / "missing_person.yaml"
ITERPLAN = [sys.executable, "-c", "from iterplan.cli import main; main()"]


def _target(tmp: Path, when: str) -> Path:
    text = MISSING.read_text().replace("when: after_location", f"when: {when}")
    path = tmp / f"missing_person_{when}.yaml"
    path.write_text(text)
    return path


def in_process(repeat: int) -> None:
    print("| switch | compile ms | synthesis ms | transition ms | E_u states | request total ms |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for when in ("asap", "after_location", "after_round"):
            best = None
            for _ in range(repeat):
                run = tmp / "run"
                shutil.rmtree(run, ignore_errors=True)
                prepared = prepare(TASKS / "fire_patrol.yaml", run)
                Adapter(run).start(Plan.load(prepared.plan_path))
                t0 = time.perf_counter()
                doc = request(run, _target(tmp, when))
                total = time.perf_counter() - t0
                if best is None or total < best[0]:
                    best = (total, doc)
            total, doc = best
            t = doc["timings"]
            print(f"| fire_patrol -> missing_person ({when}) | {t['compile'] * 1e3:.0f} | "
                  f"{t['synthesis'] * 1e3:.0f} | {t['transition'] * 1e3:.0f} | "
                  f"{doc['transition']['environment_states']} | {total * 1e3:.0f} |")


def live(runs: int, pace: float, fly: bool = False) -> None:
    print()
    print(f"{'fly --sim --speedup' if fly else 'sim --pace'} {pace:g}:")
    print()
    print("| run | adapt command s | command -> switch s | mission s command -> switch | m flown command -> switch "
          "| switched at |")
    print("|---|---|---|---|---|---|")
    for i in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            run = Path(tmp) / "run"
            runner = ["fly", "--sim", "--speedup", str(pace)] if fly else ["sim", "--until", "1h", "--pace", str(pace)]
            sim = subprocess.Popen(ITERPLAN + runner[:1] + [str(TASKS / "fire_patrol.yaml"), "-o", str(run), "--quiet"]
                                   + runner[1:],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                deadline = time.monotonic() + 120
                while time.monotonic() < deadline:
                    ev = run / "events.jsonl"
                    if ev.exists() and ev.read_text().count('"label":"arrived"') >= 2 + i:
                        break
                    time.sleep(0.02)
                t0 = time.time()
                c0 = time.perf_counter()
                subprocess.run(ITERPLAN + ["adapt", str(run), str(MISSING)], check=True, stdout=subprocess.DEVNULL)
                command = time.perf_counter() - c0
                switched = run / "adapt" / "switched-1.json"
                while not switched.exists() and time.monotonic() < deadline:
                    time.sleep(0.005)
                rec = json.loads(switched.read_text())["switched"]
            finally:
                sim.kill()
                sim.wait()
            where = rec["location"]
            print(f"| {i + 1} | {command:.2f} | {rec['switched_wall'] - t0:.2f} | "
                  f"{rec['t'] - rec['command_t']:.1f} | {rec['distance_since_command']:.0f} | "
                  f"{rec['t']:.0f} s, after location {where and (where['row'], where['col'])} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--live", type=int, default=3, help="live sim runs (0: none)")
    ap.add_argument("--pace", type=float, default=10.0, help="sim speed-up for the live runs")
    ap.add_argument("--fly", type=float, default=0.0, metavar="SPEEDUP",
                    help="also run the live table on `fly --sim --speedup SPEEDUP` (0: no)")
    args = ap.parse_args()
    in_process(args.repeat)
    if args.live:
        live(args.live, args.pace)
    if args.live and args.fly:
        live(args.live, args.fly, fly=True)


if __name__ == "__main__":
    main()
