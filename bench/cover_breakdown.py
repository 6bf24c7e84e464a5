"""Where a simulated cover's CPU time goes, without a profiler's distortion.

Wraps a few coarse functions with CPU-time accumulators (``time.process_time``
would be too coarse per call, so ``time.thread_time`` is used) and runs
``iterplan sim`` in this process:

    .venv/bin/python bench/cover_breakdown.py TASK.yaml RUNDIR [--cpu-scale 0]

The parts (nested calls are not double counted: a wrapped call inside another
wrapped one is charged to the inner one only):
``Iterator.resort`` (the exact next location), ``plan_path`` (the Dubins path of
each go_next), the vehicle's stepping (``KinematicVehicle._advance``), the
events.jsonl lines (``EventLog._write``), the outputs (``write_outputs``); the
rest of the run is the interpreter and the layer.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TOTALS: dict[str, float] = {}
_stack: list[float] = []


def wrap(owner, name: str, part: str) -> None:
    """Replace ``owner.name`` by a version that charges its exclusive CPU time to ``part``."""
    fn = getattr(owner, name)
    clock = time.thread_time

    def timed(*a, **k):
        _stack.append(0.0)
        t0 = clock()
        try:
            return fn(*a, **k)
        finally:
            spent = clock() - t0
            inner = _stack.pop()
            TOTALS[part] = TOTALS.get(part, 0.0) + spent - inner
            if _stack:
                _stack[-1] += spent
    setattr(owner, name, timed)


def main() -> None:
    import runtime.layer as layer
    import runtime.mission as mission
    from iterplan.cli import main as cli
    from iterplan.simulators.kinematic import KinematicVehicle
    from runtime.iterator import Iterator
    from runtime.log import EventLog

    wrap(Iterator, "resort", "resort (spatial order)")
    wrap(layer, "plan_path", "plan_path (go_next)")
    wrap(KinematicVehicle, "_advance", "vehicle steps")
    wrap(EventLog, "event", "events.jsonl lines")
    wrap(EventLog, "_write", "events.jsonl lines")
    wrap(mission, "write_outputs", "outputs (geojson, png, summary)")
    t0 = time.process_time()
    try:
        cli(["sim", *sys.argv[1:2], "-o", *sys.argv[2:3], "--quiet", *sys.argv[3:]], standalone_mode=False)
    finally:
        total = time.process_time() - t0
        print("| part | CPU s | share |\n|---|---|---|")
        for part, s in sorted(TOTALS.items(), key=lambda kv: -kv[1]):
            print(f"| {part} | {s:.2f} | {100 * s / total:.0f} % |")
        rest = total - sum(TOTALS.values())
        print(f"| the rest (interpreter, layer, start-up) | {rest:.2f} | {100 * rest / total:.0f} % |")
        print(f"| total | {total:.2f} | |")


if __name__ == "__main__":
    main()
