"""Covers at scale: the exact next location per visit, and whole covers simulated end to end.

Two tables (see bench/README.md):

* per visit: a boustrophedon-like walk over an n-cell grid (each visit resorts on
  the arrival pose at the offered cell, then removes it, as ``go_next`` /
  ``arrived`` / ``remove_next`` do), milliseconds per visit with the spatial order
  (``runtime.spatial``) and with the full sort of every remaining key;
* end to end: ``iterplan sim`` of a cover of every cell of an N x N grid, in a
  subprocess: wall time, peak resident memory, and the outputs' sizes.

    .venv/bin/python bench/bench_cover.py                      # per visit at 1e4..1e6, covers 60x60 and 200x200
    .venv/bin/python bench/bench_cover.py --covers 1000 --no-visits            # the 10^6-cell cover (50 m cells)

Where a cover's CPU time goes, part by part: bench/cover_breakdown.py (see bench/README.md).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from runtime.iterator import Iterator  # noqa: E402
from runtime.sorters import DistanceSorter, EuclideanSorter  # noqa: E402

CELL = 50.0
RHO = 50.0


def grid(n: int, cell: float = CELL):
    side = int(round(math.sqrt(n)))
    r, c = np.divmod(np.arange(side * side), side)
    return (c * cell + cell / 2).astype(np.float32), (r * cell + cell / 2).astype(np.float32)


def sorter_for(mode: str, x, y):
    if mode == "euclidean":
        return EuclideanSorter(x, y)
    if mode == "free":
        return DistanceSorter(x, y, RHO, None)
    if mode == "six":
        return DistanceSorter(x, y, RHO, math.pi / 2, bidirectional=True, words="all")
    return DistanceSorter(x, y, RHO, math.pi / 2, bidirectional=True)  # "rows": the cover's arrival


def per_visit(n: int, mode: str, spatial: bool, visits: int) -> tuple[float, int]:
    """Seconds per visit over ``visits`` visits, and the lengths evaluated (spatial only)."""
    x, y = grid(n)
    s = sorter_for(mode, x, y)
    it = Iterator(len(x), s, (-100.0, 0.0, math.pi / 2), spatial=spatial)
    heading = math.pi / 2
    t0 = time.process_time()  # CPU time: the machine is shared, waiting for a core is not the sorter's
    for _ in range(visits):
        n_ = it.next
        it.resort((float(x[n_]), float(y[n_]), heading))
        it.remove_next()
        if it.next is None:
            break
        if mode in ("rows", "six"):  # arrive along the column, the way the UAV is going
            heading = math.pi / 2 if y[it.next] >= y[n_] else -math.pi / 2
        else:
            heading = math.atan2(float(y[it.next] - y[n_]), float(x[it.next] - x[n_]))
    dt = (time.process_time() - t0) / visits
    return dt, (it.lengths_evaluated if it._spatial is not None else len(x))


def visits_table(sizes, repeat: int) -> None:
    print("| locations | arrival | spatial ms/visit | lengths/visit | full sort ms/visit | speed-up |")
    print("|---|---|---|---|---|---|")
    visits = 2000
    for n in sizes:
        for mode in ("rows", "six", "free", "euclidean"):
            sp, evaluated = min(per_visit(n, mode, True, visits) for _ in range(repeat))
            full_visits = max(3, min(300, int(3e7 / n ** 1.3)))
            fu = min(per_visit(n, mode, False, full_visits)[0] for _ in range(repeat))
            print(f"| {n:,} | {mode} | {sp * 1e3:.3f} | {evaluated / visits:.1f} | {fu * 1e3:.2f} | {fu / sp:.0f}x |",
                  flush=True)


def cover_task(side: int, cell: float) -> dict:
    doc = yaml.safe_load((ROOT / "tasks" / "cover.yaml").read_text())
    doc["workspace"]["grid"].update(rows=side, cols=side, cell_size=cell)
    doc["regions"] = {"field": {"all": True}}
    doc["name"] = f"cover_{side}x{side}"
    doc["description"] = f"Cover every cell of a {side} x {side} grid of {cell:g} m cells."
    return doc


def run_cover(side: int, cell: float, keep: Path | None) -> dict:
    """``iterplan sim`` of the cover in a subprocess: wall seconds, peak RSS and output sizes."""
    with tempfile.TemporaryDirectory(prefix="bench-cover-") as tmp:
        work = keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        task = work / f"cover_{side}.yaml"
        task.write_text(yaml.safe_dump(cover_task(side, cell)))
        rundir = work / f"run_{side}"
        iterplan = Path(sys.executable).with_name("iterplan")
        # compile and synthesise first, so that the timed run is the mission alone
        subprocess.run([str(iterplan), "sim", str(task), "-o", str(rundir), "--quiet", "--until", "1"],
                       check=True, capture_output=True)
        t0 = time.perf_counter()
        proc = subprocess.Popen([str(iterplan), "sim", str(task), "-o", str(rundir), "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        out = proc.stdout.read().decode()
        if status != 0:
            raise SystemExit(f"iterplan sim failed: {out}{proc.stderr.read().decode()}")
        summary = yaml.safe_load((rundir / "summary.json").read_text())
        sizes = {name: (rundir / name).stat().st_size for name in ("events.jsonl", "track.geojson", "track.png")}
        return {"side": side, "cell": cell, "wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
                "rss_mb": usage.ru_maxrss / 1024, "summary": summary,
                "sizes": sizes}


def covers_table(sides, cell: float, keep: Path | None) -> None:
    print("| cover | cells | wall s | process CPU s | peak RSS MB | runtime CPU s | longest sort ms | mission h | events.jsonl MB "
          "| track.geojson MB | track.png kB |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for side in sides:
        r = run_cover(side, cell, keep)
        s, z = r["summary"], r["sizes"]
        print(f"| {side}x{side}, {cell:g} m | {side * side:,} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['rss_mb']:.0f} | "
              f"{s['runtime_cpu_seconds']:.1f} | {s['longest_sort_seconds'] * 1e3:.1f} | {s['mission_time'] / 3600:.1f} | "
              f"{z['events.jsonl'] / 1e6:.0f} | {z['track.geojson'] / 1e6:.1f} | {z['track.png'] / 1e3:.0f} |",
              flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--covers", type=int, nargs="*", default=[60, 200], help="sides of the covers run end to end")
    ap.add_argument("--cell", type=float, default=CELL, help="cell size of the covers, metres")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-visits", action="store_true", help="only the end-to-end covers")
    ap.add_argument("--keep", type=Path, default=None, help="keep the tasks and run directories here")
    args = ap.parse_args()
    if not args.no_visits:
        visits_table(args.sizes, args.repeat)
        print()
    if args.covers:
        covers_table(args.covers, args.cell, args.keep)


if __name__ == "__main__":
    main()
