"""Fig. 4d: cover 61 contiguous locations in a growing universe: mission duration per sorter.

The 61 cells stay where the shipped task has them (rows 8-14 from cols 10, near the home
position) and the universe grows around them (origin fixed), so the ideal is the same for
every universe and the duration shows the cost of the universe alone.

Duration = airborne to the arrival at the last covered cell (the ``measured_time`` of the
summary); the ideal (same definition as Fig. 4c) is drawn for reference.
"""

from __future__ import annotations

from . import plot, tables
from .cover_common import cover_task
from .runner import Settings, universe_shape
from .simexp import legend, run_points, write

NAME = "cover-universe"
ANCHOR = (8, 10)  # the shipped tasks/cover.yaml field: rows 8-14, cols 10-19 (the 61st cell at row 14)
PAPER = "Paper (Fig. 4d): near constant duration for 61 covered locations as the universe grows (distance sorter)."


def run(settings: Settings) -> dict:
    asis = settings.pick([713, 2000, 5000, 10000, 30000, 100000], [713, 5000], [713, 1500])
    paper = settings.pick([713, 2000, 5000, 10000, 30000, 100000], [713, 5000], [713])
    points = []
    for n in sorted(set(asis) | set(paper)):
        r, c = (23, 31) if n == 713 else universe_shape(n, 7, 10)
        modes = tuple(m for m, s in (("iterplan", asis), ("paper", paper)) if n in s)
        points.append({"point": n, "locations": r * c, "targets": 61, "shape": (r, c), "modes": modes})
    runs = {"iterplan": settings.pick(10, 3, 2), "paper": settings.pick(3, 1, 1)}
    rows = run_points(settings, NAME, points, lambda p: cover_task(61, *p["shape"], anchor=ANCHOR), runs)
    csv_path = write(settings, NAME, rows)
    fig, (a1,) = plot.figure(1)
    plot.series_plot(a1, rows, "locations", "measured_time", label=legend(settings), logx=True)
    ideal = sorted({(r["locations"], r["ideal_time"]) for r in rows})
    a1.plot([i[0] for i in ideal], [i[1] for i in ideal], "k:", label="ideal")
    a1.set_xlabel("total locations"), a1.set_ylabel("duration of covering 61 locations (s)")
    a1.set_title("Cover 61 locations: duration (Fig. 4d)")
    a1.legend(fontsize=6.5)
    png = plot.save(fig, settings.outdir / f"{NAME}.png",
                    "Error bars: 3 x SEM. Ideal: start to the nearest cell + one cell per further cell at 17 m/s, "
                    "ignoring turning limits.")
    md = tables.write_md(settings.outdir / f"{NAME}.md", "Cover 61 locations in a growing universe (Fig. 4d)", [
        "61 contiguous cells to cover, fixed at the shipped task's place (rows 8-14, cols 10-19) while the "
        "universe grows around them; duration from airborne to the last covered cell. Ideal: "
        + (rows[0].get("ideal_method") or "") + ".",
        tables.summary_table(rows, ("mode", "sorter", "locations"), ["measured_time", "ideal_time",
                                                                     "overhead_percent"]),
        PAPER])
    return {"csv": csv_path, "png": png, "md": md}
