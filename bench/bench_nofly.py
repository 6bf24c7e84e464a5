"""What flying round no-fly regions costs: each no-fly test task against its twin without the region.

For the four tasks of ``tests/nofly_tasks.py`` (a pond inside a cover, a wall between patrol cells, a
block across the way home, an irregular GeoJSON field with a hole) it runs ``iterplan sim`` on the task
and on the same task without ``no_fly``, and prints mission time, distance, photos, the runtime's CPU
time (the planner round the regions and the best-first ranking by flown length, ``runtime.avoid`` and
``Iterator.best_first``), paths planned round a region, and cells dropped or unreachable. Then it
times ``Locations.from_plan`` (the no-fly cells and the unreachable ones leaving the universe) on a
10^6-cell grid with and without a no-fly region.

    .venv/bin/python bench/bench_nofly.py [--fly]   # --fly: also on the built-in MAVLink simulator
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from nofly_tasks import COVER, FIELD, FIELD_GEOJSON, HOME, PATROL, without_no_fly  # noqa: E402

EXE = str(Path(sys.executable).parent / "iterplan")
TASKS = {"cover_pond": (COVER, ()), "patrol_wall": (PATROL, ("--until", "900")), "cover_home": (HOME, ()),
         "field_hole": (FIELD, ())}
KEYS = ("outcome", "mission_time", "distance", "photos", "arrivals", "runtime_cpu_seconds", "detours",
        "detour_paths_planned", "no_fly_cells_dropped", "unreachable")


def run(cmd: str, text: str, work: Path, name: str, extra) -> dict:
    """One run of ``iterplan CMD`` on the task text; its summary."""
    task = work / f"{name}.yaml"
    task.write_text(text)
    rundir = work / f"run_{cmd}_{name}"
    args = [EXE, cmd, str(task), "-o", str(rundir)]
    args += ["--sim", "--quiet"] if cmd == "fly" else list(extra)
    subprocess.run(args, capture_output=True, text=True, check=False)
    return json.loads((rundir / "summary.json").read_text())


def missions(cmd: str) -> None:
    """The table of the four tasks and their twins."""
    print(f"iterplan {cmd}: task with no-fly / twin without")
    print(f"{'task':12s} {'':5s} " + " ".join(f"{k[:12]:>12s}" for k in KEYS))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "field.geojson").write_text(json.dumps(FIELD_GEOJSON))
        for name, (text, extra) in TASKS.items():
            for label, t in (("nofly", text), ("twin", without_no_fly(text))):
                s = run(cmd, t, work, f"{name}_{label}", extra)
                print(f"{name:12s} {label:5s} " + " ".join(f"{str(s.get(k, '-'))[:12]:>12s}" for k in KEYS))


def load_cost() -> None:
    """Locations.from_plan on 10^6 cells, with and without a no-fly region (best of 3)."""
    from iterplan_compiler.compile import compile_task
    from iterplan_compiler.task import load_task_text
    from runtime.workspace import Locations

    big = COVER.replace("rows: 12, cols: 16", "rows: 1000, cols: 1000").replace(
        "field: {rect: {rows: [2, 9], cols: [2, 13]}}", "field: {rect: {rows: [100, 899], cols: [100, 899]}}").replace(
        "pond: {rect: {rows: [5, 6], cols: [6, 8]}}", "pond: {rect: {rows: [400, 600], cols: [300, 500]}}")
    for label, text in (("no-fly", big), ("twin", without_no_fly(big))):
        plan = compile_task(load_task_text(text)).plan
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            loc = Locations.from_plan(plan)
            best = min(best, time.perf_counter() - t0)
        print(f"Locations.from_plan, 10^6 cells, {label:6s}: {best * 1000:7.1f} ms, {loc.n} locations, "
              f"{loc.no_fly_cells} no-fly cells, {len(loc.unreachable)} unreachable")


if __name__ == "__main__":
    missions("sim")
    if "--fly" in sys.argv:
        missions("fly")
    load_cost()
