"""Sorter and Iterator benchmark: Dubins sort time, skipping rate, bytes per location.

Run:  /work/venv/bin/python bench/bench_sort.py [--sizes 40000 700000 10000000] [--repeat 3]
      add --coretype-check to time the length kernel with and without OPENBLAS_CORETYPE.

Prints Markdown tables. Locations are the cells of a square grid of 50 m cells
(id = row * cols + col, float32 positions), the UAV is at a cell near a corner
heading north-east, rho = 60 m, fixed arrival heading 0 (east). See bench/README.md.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from runtime.iterator import Iterator  # noqa: E402
from runtime.sorters import DistanceSorter  # noqa: E402

RHO = 60.0
CELL = 50.0


def grid(n):
    cols = int(math.ceil(math.sqrt(n)))
    r, c = np.divmod(np.arange(n), cols)
    return (c * CELL + CELL / 2).astype(np.float32), (r * CELL + CELL / 2).astype(np.float32)


def best_time(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def pose_for(x, y):
    i = len(x) // 7  # a cell in the first seventh of the grid
    return (float(x[i]), float(y[i]), 0.8)


def sort_rows(n, repeat):
    """Seconds for: lengths only; resort + first next (full sort); the same, lazy."""
    x, y = grid(n)
    pose = pose_for(x, y)
    rows = []
    for label, kw in [("csc, fixed heading", {}), ("all six words", {"words": "all"}),
                      ("csc, free heading", {"arrival_heading": None})]:
        sorter = DistanceSorter(x, y, RHO, **{"arrival_heading": 0.0, **kw})
        lengths = best_time(lambda: sorter.lengths(np.arange(n), pose), repeat)
        row = [f"{n:,}", label, f"{lengths:.3f}"]
        for lazy in (False, True):
            it = Iterator(n, sorter, pose, lazy=lazy, spatial=False)  # the key orders (bench_cover: spatial)
            t = best_time(lambda: it.resort(pose), repeat)  # keys + sort (first chunk)
            row += [f"{t:.3f}", f"{n / t / 1e6:.1f}"]
        rows.append(row)
    return rows


def skip_rows(n, repeat):
    """Locations per second skipped by skip_run (mask true except the farthest cell)."""
    x, y = grid(n)
    pose = pose_for(x, y)
    sorter = DistanceSorter(x, y, RHO, 0.0)
    far = int(np.argmax(sorter.lengths(np.arange(n), pose)))
    mask = np.ones(n, dtype=bool)
    mask[far] = False
    rows = []
    for lazy, spatial in ((False, False), (True, False), (True, True)):
        it = Iterator(n, sorter, pose, lazy=lazy, spatial=spatial)
        best = math.inf
        for _ in range(repeat):
            it.reset()  # sorts (the first chunk): not part of the skipping time
            t0 = time.perf_counter()
            count, _, _ = it.skip_run(mask)
            best = min(best, time.perf_counter() - t0)
            assert it.next == far and count == n - 1
        name = "spatial" if spatial else ("lazy" if lazy else "full")
        rows.append([f"{n:,}", name, f"{best:.3f}", f"{(n - 1) / best / 1e6:.1f}"])
    # for scale: the plain loop the runtime would otherwise run
    it = Iterator(n, sorter, pose, spatial=False)
    k = min(n - 1, 100_000)
    t0 = time.perf_counter()
    for _ in range(k):
        it.remove_next()
    t = time.perf_counter() - t0
    rows.append([f"{n:,}", "remove_next loop", f"{t * (n - 1) / k:.3f} (est.)", f"{k / t / 1e6:.2f}"])
    return rows


def memory_row(n):
    x, y = grid(n)
    pose = pose_for(x, y)
    sorter = DistanceSorter(x, y, RHO, 0.0)
    tracemalloc.start()  # numpy reports its buffers to tracemalloc
    it = Iterator(n, sorter, pose, spatial=False)
    tracemalloc.reset_peak()
    it.remove_next()
    it.resort(pose)
    it.remove_next()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return [f"{n:,}", f"{it.done.nbytes / n:.1f}", f"{it._order.keys.nbytes / n:.1f}",
            f"{(x.nbytes + y.nbytes) / n:.1f}", f"{(it.nbytes + x.nbytes + y.nbytes) / n:.1f}",
            f"{peak / n:.1f}"]


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def coretype_check():
    """Time the length kernel in fresh processes with/without OPENBLAS_CORETYPE."""
    code = ("import time,numpy as np;from runtime.dubins import dubins_lengths as f;"
            "x=np.random.default_rng(0).uniform(0,5e4,2_000_000).astype(np.float32);"
            "f((1.,2.,.3),x,x[::-1].copy(),60.,0.);t=time.perf_counter();"
            "[f((1.,2.,.3),x,x[::-1].copy(),60.,0.) for _ in range(3)];"
            "print((time.perf_counter()-t)/3)")
    root = os.path.join(os.path.dirname(__file__), "..")
    rows = []
    for value in (None, "Haswell", "SkylakeX", "Prescott"):
        env = dict(os.environ)
        env.pop("OPENBLAS_CORETYPE", None)
        if value:
            env["OPENBLAS_CORETYPE"] = value
        out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        rows.append([value or "(unset)", f"{float(out):.3f}"])
    return table(["OPENBLAS_CORETYPE", "2e6 lengths, s"], rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[40_000, 700_000, 10_000_000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--coretype-check", action="store_true")
    args = ap.parse_args()
    print(f"numpy {np.__version__}, {os.cpu_count()} cpus, rho={RHO} m, cell={CELL} m\n")
    rows = []
    for n in args.sizes:
        rows += sort_rows(n, args.repeat if n <= 1_000_000 else max(1, args.repeat - 1))
    print("### Dubins sort (seconds; M/s = million locations per second)\n")
    print(table(["locations", "words / arrival", "lengths only", "full sort", "full M/s",
                 "lazy (first chunk)", "lazy M/s"], rows))
    rows = []
    for n in args.sizes:
        rows += skip_rows(n, args.repeat if n <= 1_000_000 else 1)
    print("\n### skip_run: skipping all but the last location\n")
    print(table(["locations", "order", "seconds", "M locations/s"], rows))
    print("\n### Bytes per location\n")
    print(table(["locations", "done mask", "order keys", "positions x,y", "held in total",
                 "peak transient during resort"], [memory_row(n) for n in args.sizes]))
    if args.coretype_check:
        print("\n### OPENBLAS_CORETYPE\n")
        print(coretype_check())


if __name__ == "__main__":
    main()
