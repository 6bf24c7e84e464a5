"""Task loading time and memory against file size: validate tasks of growing size.

    .venv/bin/python bench/bench_load.py                 # 0.1, 0.4, 1.6 MB
    .venv/bin/python bench/bench_load.py --sizes 1e5 4e6

Each task is the fire patrol task with a region of N listed cells (about 8 bytes
a cell). Prints a Markdown table: bytes, seconds, seconds per MB, peak traced
memory (MB, from a second, traced run). Linear loading shows as a constant seconds-per-MB column.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
from pathlib import Path

from iterplan_compiler.task import load_task_text

FIRE = (Path(__file__).resolve().parents[1] / "tasks" / "fire_patrol.yaml").read_text()


def task_of_bytes(n: int) -> str:
    """The fire patrol task with a cells region of about ``n`` bytes."""
    cells = ", ".join(f"[{i % 7}, {(i // 7) % 7}]" for i in range(max(1, n // 8)))
    return FIRE.replace("cells: [[2, 2], [5, 0], [5, 1], [4, 4], [4, 5], [3, 5]]", f"cells: [{cells}]")


def main() -> None:
    """Measure and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", nargs="*", type=float, default=[1e5, 4e5, 1.6e6])
    args = ap.parse_args()
    print("| bytes | seconds | s/MB | peak MB |\n|---:|---:|---:|---:|")
    for size in args.sizes:
        text = task_of_bytes(int(size))
        t0 = time.perf_counter()
        load_task_text(text)
        dt = time.perf_counter() - t0
        tracemalloc.start()  # a second run: tracing slows loading several times
        load_task_text(text)
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        print(f"| {len(text)} | {dt:.2f} | {dt / (len(text) / 1e6):.2f} | {peak:.0f} |")


if __name__ == "__main__":
    main()
