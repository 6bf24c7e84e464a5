"""Runtime benchmarks: skipping, interpreter cost, memory per location, and the
paper's Fig. 4b experiment (ordered patrol of 3 locations in growing universes).

    /work/venv/bin/python bench/bench_runtime.py                 # everything
    /work/venv/bin/python bench/bench_runtime.py --quick         # small sizes
    /work/venv/bin/python bench/bench_runtime.py --only overhead --sizes 1000 700000

Prints Markdown tables. Wall-clock figures depend on the machine's load; the
tests never assert on time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from iterplan.loader import prepare  # noqa: E402
from iterplan.simulators.kinematic import KinematicVehicle  # noqa: E402
from runtime.controller import Controller  # noqa: E402
from runtime.interpreter import Interpreter  # noqa: E402
from runtime.layer import HybridLayer  # noqa: E402
from runtime.mission import run_mission  # noqa: E402
from runtime.plan import Plan  # noqa: E402
from runtime.vehicle import Pose  # noqa: E402
from runtime.workspace import home_pose  # noqa: E402


def grid_shape(n: int) -> tuple[int, int]:
    """rows x cols close to n, 4:3 aspect, at least 25 x 40 (the ordered patrol cells fit)."""
    rows = max(25, int(round((n * 3 / 4) ** 0.5)))
    cols = max(40, int(round(n / rows)))
    return rows, cols


def ordered_patrol_task(tmp: Path, rows: int, cols: int, sorter: str, seed: int = 0) -> Path:
    text = (REPO / "tasks" / "ordered_patrol.yaml").read_text()
    text = text.replace("    rows: 25", f"    rows: {rows}").replace("    cols: 40", f"    cols: {cols}")
    text = text.replace("  sorter: distance", f"  sorter: {sorter}\n  seed: {seed}")
    path = tmp / f"op_{sorter}_{rows}x{cols}.yaml"
    path.write_text(text)
    return path


def sim_vehicle(plan: Plan) -> KinematicVehicle:
    v = plan.vehicle
    return KinematicVehicle(Pose(*home_pose(plan)), float(v.speed), float(v.min_turn_radius), float(v.altitude))


def overhead(sizes, sorters, runs, cpu_scale, skip_fast=True):
    """Fig. 4b: loop duration of an ordered patrol of 3 locations against the universe size."""
    rows = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        for n in sizes:
            r, c = grid_shape(n)
            for sorter in sorters:
                loops, overheads = [], []
                for k in range(runs):
                    task = ordered_patrol_task(tmp, r, c, sorter, seed=k)
                    plan_path, ctrl_path, _ = prepare(task, tmp / f"w{n}{sorter}{k}")
                    plan = Plan.load(plan_path)
                    res = run_mission(plan, Controller.load(ctrl_path), sim_vehicle(plan), tmp / f"r{n}{sorter}{k}",
                                      cpu_scale=cpu_scale, skip_fast=skip_fast, seed=k)
                    loops.append(res.summary["measured_time"])
                    overheads.append(res.summary["overhead_percent"])
                rows.append((r * c, sorter, np.mean(loops), np.std(loops) / max(1, len(loops)) ** 0.5,
                             np.mean(overheads), res.summary["runtime_cpu_seconds"]))
    print(f"\n### Ordered patrol of 3 locations: loop time against universe size "
          f"(cpu-scale {cpu_scale}, {'skip fast' if skip_fast else 'one by one'}, {runs} runs)\n")
    print("| locations | sorter | loop s (mean) | s.e.m. | overhead over ideal % | runtime CPU s (last run) |")
    print("|---:|---|---:|---:|---:|---:|")
    for n, sorter, mean, sem, ov, cpu in rows:
        print(f"| {n} | {sorter} | {mean:.1f} | {sem:.2f} | {ov:.1f} | {cpu:.3f} |")
    by = {}
    for n, sorter, mean, *_ in rows:
        by.setdefault(sorter, []).append((n, mean))
    print("\nLargest universe against smallest, per sorter (target: within 5%):\n")
    for sorter, pts in by.items():
        pts.sort()
        print(f"- {sorter}: {100 * (pts[-1][1] - pts[0][1]) / pts[0][1]:+.1f}% ({pts[0][0]} -> {pts[-1][0]} locations)")


def skipping(n: int):
    """Locations skipped per second by the interpreter (a fire patrol with one patrol cell)."""
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        r, c = grid_shape(n)
        text = (REPO / "tasks" / "fire_patrol.yaml").read_text()
        text = text.replace("    rows: 7 ", f"    rows: {r} ").replace("    cols: 7 ", f"    cols: {c} ")
        text = text.replace("cells: [[2, 2], [5, 0], [5, 1], [4, 4], [4, 5], [3, 5]]", f"cells: [[{r - 1}, {c - 1}]]")
        task = tmp / "fp.yaml"
        task.write_text(text)
        plan_path, ctrl_path, _ = prepare(task, tmp / "w")
        plan = Plan.load(plan_path)
        controller = Controller.load(ctrl_path)
        out = []
        for skip_fast in (True, False):
            vehicle = sim_vehicle(plan)
            layer = HybridLayer(plan, vehicle)
            layer.iterator.sorter = type(layer.iterator.sorter)  # keep the configured sorter
            interp = Interpreter(controller, layer, _NullLog(), cpu_scale=0.0, skip_fast=skip_fast)
            # take off, then time the sweep up to the first go_next
            while "go_next" not in interp.counts:
                if interp.counts.get("airborne"):
                    break
                interp.step()
            limit = n if skip_fast else min(n, 200_000)
            t0 = time.perf_counter()
            start = layer.iterator.done_count
            while layer.iterator.done_count - start < limit - 2 and "go_next" not in interp.counts:
                interp.step()
            dt = time.perf_counter() - t0
            swept = layer.iterator.done_count - start
            out.append((skip_fast, swept, dt, interp.events))
    print(f"\n### Sweeping uninteresting locations ({n} in the workspace)\n")
    print("| mode | locations | seconds | locations/s | plan events | interpreter cost per event (µs) |")
    print("|---|---:|---:|---:|---:|---:|")
    for skip_fast, swept, dt, events in out:
        per_event = 1e6 * dt / max(1, events) if not skip_fast else float("nan")
        print(f"| {'skip fast' if skip_fast else 'one by one'} | {swept} | {dt:.4f} | {swept / dt:,.0f} | "
              f"{events} | {per_event:.2f} |")


class _NullLog:
    def event(self, *a): pass
    def skip(self, *a): pass
    def note(self, *a, **k): pass
    def error(self, *a): pass


MEMORY_PROBE = r"""
import resource, sys, tempfile
from pathlib import Path
sys.path.insert(0, sys.argv[3])
from iterplan.loader import prepare
from runtime.controller import Controller
from runtime.layer import HybridLayer
from bench_runtime import sim_vehicle
from runtime.plan import Plan
plan = Plan.load(sys.argv[1])
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if sys.argv[2] == "layer":
    layer = HybridLayer(plan, sim_vehicle(plan))
    layer.iterator.resort((100.0, 100.0, 0.3))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(base, peak)
"""


def memory(n: int):
    """Peak resident memory of the runtime's hybrid layer per location (a subprocess per size)."""
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        r, c = grid_shape(n)
        task = ordered_patrol_task(tmp, r, c, "distance")
        plan_path, _, _ = prepare(task, tmp / "w")
        res = {}
        for mode in ("none", "layer"):
            out = subprocess.run([sys.executable, "-c", MEMORY_PROBE, str(plan_path), mode, str(REPO / "bench")],
                                 capture_output=True, text=True, check=True)
            res[mode] = [int(v) for v in out.stdout.split()]
    extra_kb = res["layer"][1] - res["none"][1]
    print(f"\n### Memory ({r * c} locations)\n")
    print(f"peak RSS added by the hybrid layer (locations, sensors, iterator, one resort): "
          f"{extra_kb / 1024:.0f} MiB = {extra_kb * 1024 / (r * c):.0f} bytes per location")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, one run each")
    ap.add_argument("--only", choices=["overhead", "skip", "memory"], action="append")
    ap.add_argument("--sizes", type=int, nargs="*", help="universe sizes for the overhead table")
    ap.add_argument("--runs", type=int, default=None, help="runs per point (seeds 0..runs-1)")
    ap.add_argument("--cpu-scale", type=float, default=1.0)
    ap.add_argument("--no-skip", action="store_true", help="overhead table with one-by-one processing")
    args = ap.parse_args()
    only = set(args.only or ["overhead", "skip", "memory"])
    sizes = args.sizes or ([1000, 20000] if args.quick else [1000, 10000, 100000, 300000, 700000])
    runs = args.runs or (1 if args.quick else 3)
    if "skip" in only:
        skipping(200_000 if args.quick else 10_000_000)
    if "memory" in only:
        memory(100_000 if args.quick else 10_000_000)
    if "overhead" in only:
        overhead(sizes, ["distance", "last", "random"], runs, args.cpu_scale, skip_fast=not args.no_skip)


if __name__ == "__main__":
    main()
