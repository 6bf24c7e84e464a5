"""Locations sorted per second against the number of locations (the runtime's resort:
Dubins lengths from the arrival pose + full sort), with the paper's 4x10^4 in 2.9 s.

Timed in this process, one size after another (not in the pool, so that parallel jobs
do not perturb the timings); the rate is machine dependent. The paper-mode rate is the
measured rate divided by --cpu-scale.
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import plot, tables
from .runner import PAPER_SORT_RATE, Settings, seed_for, write_csv

NAME = "sorter-throughput"
PAPER = "Paper (section V-A): at least 40 000 locations sorted in 2.9 s on the onboard Raspberry Pi 3B+."
COLUMNS = ["experiment", "sorter", "locations", "repeat", "seconds", "rate"]


def grid(n):
    cols = int(math.ceil(math.sqrt(n)))
    r, c = np.divmod(np.arange(n), cols)
    return (c * 50.0 + 25).astype(np.float32), (r * 50.0 + 25).astype(np.float32)


def run(settings: Settings) -> dict:
    from runtime.iterator import Iterator
    from runtime.sorters import DistanceSorter, LastSorter, RandomSorter

    sizes = settings.pick([1000, 4000, 10000, 40000, 100000, 400000, 1000000, 4000000],
                          [1000, 10000, 40000, 100000], [1000, 4000])
    repeats = settings.pick(5, 3, 2)
    rows = []
    for n in sizes:
        x, y = grid(n)
        yes = np.zeros(n, dtype=bool)
        yes[:: max(1, n // 3)] = True
        sorters = {"distance": DistanceSorter(x, y, 50.0, None),
                   "random": RandomSorter(seed_for(NAME, n, 0)),
                   "last": LastSorter(yes)}
        for name, s in sorters.items():
            it = Iterator(n, s, (100.0, 100.0, 0.3), lazy=False)
            for k in range(repeats):
                t0 = time.perf_counter()
                it.resort((100.0 + k, 100.0, 0.3))
                dt = time.perf_counter() - t0
                rows.append({"experiment": NAME, "sorter": name, "locations": n, "repeat": k, "seconds": dt,
                             "rate": n / dt})
    csv_path = write_csv(settings.outdir / f"{NAME}.csv", rows, COLUMNS)
    d40 = [r for r in rows if r["sorter"] == "distance"]
    best = {}
    for r in d40:
        best[r["locations"]] = max(best.get(r["locations"], 0), r["rate"])
    fig, (a1,) = plot.figure(1)
    plot.series_plot(a1, rows, "locations", "rate", series=("sorter",), label=lambda k: f"{k[0]} (this machine)",
                     logx=True, logy=True)
    emul = [dict(r, rate=r["rate"] / settings.cpu_scale, mode="paper") for r in d40] if settings.cpu_scale else []
    if emul:
        plot.series_plot(a1, emul, "locations", "rate", series=("mode", "sorter"),
                         label=lambda k: f"distance, paper mode (rate / {settings.cpu_scale:g})", logx=True, logy=True)
    a1.axhline(PAPER_SORT_RATE, color="k", ls=":", label="paper: 4x10^4 in 2.9 s (Pi 3B+)")
    a1.plot([40000], [PAPER_SORT_RATE], "k*", ms=12)
    a1.set_xlabel("locations"), a1.set_ylabel("locations sorted per second")
    a1.set_title("Sorter throughput (resort: lengths + full sort)")
    a1.legend(fontsize=6.5)
    png = plot.save(fig, settings.outdir / f"{NAME}.png", "Error bars: 3 x SEM over repeats. " + PAPER)
    ratio = ""
    near = min(best, key=lambda n: abs(n - 40000))
    ratio = (f"Distance sorter at {near} locations: best {best[near]:,.0f} locations/s on this machine, "
             f"{best[near] / PAPER_SORT_RATE:,.0f} x the paper's lower bound of {PAPER_SORT_RATE:,.0f}/s "
             f"({near / best[near] * 1000:.1f} ms for {near} locations against 2.9 s).")
    md = tables.write_md(settings.outdir / f"{NAME}.md", "Sorter throughput", [
        "Time of `Iterator.resort` (every key computed and fully sorted, `lazy=False`) from a pose near a corner; "
        "distance = Dubins CSC lengths with free arrival heading, rho = 50 m. Machine dependent.",
        tables.summary_table(rows, ("sorter", "locations"), ["seconds", "rate"], digits={"seconds": 5, "rate": 0}),
        ratio, PAPER])
    return {"csv": csv_path, "png": png, "md": md, "ratio": ratio}
