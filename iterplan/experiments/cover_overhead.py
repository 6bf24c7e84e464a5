"""Fig. 4c: cover, universe of 713 locations (23 x 31), a growing number of contiguous
locations to cover: proportional overhead per sorter.

Mission time is measured from airborne to the arrival at the last covered cell; the ideal
is the straight distance from the start to the nearest cell to cover plus one cell size
per further cell, at the UAV's constant speed (the paper's definition).
"""

from __future__ import annotations

from . import plot, tables
from .cover_common import cover_task
from .runner import Settings
from .simexp import legend, run_points, write

NAME = "cover-overhead"
PAPER = "Paper (Fig. 4c): near constant proportional overhead of about 60% with the distance sorter."
ROWS, COLS = 23, 31


def run(settings: Settings) -> dict:
    ks = settings.pick([10, 20, 30, 40, 61, 80, 100, 150, 200], [10, 30, 61], [4, 10])
    points = [{"point": k, "locations": ROWS * COLS, "targets": k} for k in ks]
    runs = {"iterplan": settings.pick(10, 3, 2), "paper": settings.pick(6, 2, 1)}
    rows = run_points(settings, NAME, points, lambda p: cover_task(p["targets"], ROWS, COLS), runs)
    csv_path = write(settings, NAME, rows)
    fig, (a1,) = plot.figure(1)
    plot.series_plot(a1, rows, "targets", "overhead_percent", label=legend(settings))
    a1.axhline(60, color="k", ls=":", label="paper: ~60% (distance sorter)")
    a1.set_xlabel("locations to cover (universe 713)"), a1.set_ylabel("proportional overhead over ideal (%)")
    a1.set_title("Cover: proportional overhead (Fig. 4c)")
    a1.legend(fontsize=6.5)
    png = plot.save(fig, settings.outdir / f"{NAME}.png",
                    "Error bars: 3 x SEM. Ideal: start to the nearest cell to cover + one cell (50 m) per further "
                    "cell at 17 m/s, ignoring turning limits.")
    md = tables.write_md(settings.outdir / f"{NAME}.md", "Cover overhead (Fig. 4c)", [
        "Universe of 713 locations (23 x 31); k contiguous cells to cover; measured from airborne to the last "
        "covered cell. Ideal: " + (rows[0].get("ideal_method") or "") + ".",
        tables.summary_table(rows, ("mode", "sorter", "targets"), ["mission_time", "measured_time", "ideal_time",
                                                                   "overhead_percent"]),
        PAPER])
    return {"csv": csv_path, "png": png, "md": md}
