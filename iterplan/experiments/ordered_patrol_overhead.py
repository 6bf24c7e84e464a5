"""Fig. 4b: ordered patrol of 3 locations, total locations from 10^3 to 7x10^5, sorters
distance, last and random: loop duration and overhead over the ideal loop.

The loop is measured from an arrival at location 1 to the next arrival there (3 legs);
the ideal loop is the closed polygon of straight segments through the 3 locations at
the UAV's constant speed (17 m/s), ignoring its turning limits (the paper's definition).
"""

from __future__ import annotations

from . import plot, tables
from .runner import Settings, load_task, patrol_shape
from .simexp import legend, run_points, write

NAME = "ordered-patrol-overhead"
PAPER = "Paper (Fig. 4b): overhead grows linearly with the universe, at most 88% at 7x10^5 locations."


def sizes(settings: Settings):
    full = [1000, 10000, 100000, 300000, 700000]
    paper = [1000, 10000, 100000, 300000, 700000]
    return settings.pick((full, paper), ([1000, 10000, 100000], [1000, 10000]), ([1000, 3000], [1000]))


def make_task(p):
    doc = load_task("ordered_patrol")
    doc["workspace"]["grid"]["rows"], doc["workspace"]["grid"]["cols"] = p["shape"]
    doc["name"] = f"ordered_patrol_{p['locations']}"
    return doc


def run(settings: Settings) -> dict:
    asis, paper = sizes(settings)
    points = []
    for n in sorted(set(asis) | set(paper)):
        shape = patrol_shape(n)
        modes = tuple(m for m, s in (("iterplan", asis), ("paper", paper)) if n in s)
        points.append({"point": n, "locations": shape[0] * shape[1], "targets": 3, "shape": shape, "modes": modes})
    runs = {"iterplan": settings.pick(30, 5, 2), "paper": settings.pick(2, 1, 1)}
    rows = run_points(settings, NAME, points, make_task, runs)
    csv_path = write(settings, NAME, rows)
    fig, (a1, a2) = plot.figure(2)
    plot.series_plot(a1, rows, "locations", "measured_time", label=legend(settings), logx=True, logy=True)
    ideal = sorted({(r["locations"], r["ideal_time"]) for r in rows})
    a1.plot([i[0] for i in ideal], [i[1] for i in ideal], "k:", label="ideal loop")
    a1.set_xlabel("total locations"), a1.set_ylabel("loop duration (s)")
    a1.set_title("Ordered patrol of 3: loop duration")
    plot.series_plot(a2, rows, "locations", "overhead_percent", label=legend(settings), logx=True, logy=True)
    a2.plot([7e5], [88], "k*", ms=12, label="paper: 88% at 7x10^5 (Pi 3B+)")
    a2.set_xlabel("total locations"), a2.set_ylabel("overhead over the ideal loop (%)")
    a2.set_title("Overhead over the ideal loop")
    a2.legend(fontsize=6.5)
    png = plot.save(fig, settings.outdir / f"{NAME}.png",
                    "Error bars: 3 x SEM. Ideal loop: closed polygon of straight segments through the 3 locations "
                    "at 17 m/s, ignoring turning limits. " + PAPER)
    md = tables.write_md(settings.outdir / f"{NAME}.md", "Ordered patrol overhead (Fig. 4b)", [
        "Ordered patrol of 3 locations; loop = arrival at location 1 to the next arrival there. "
        "Ideal loop: " + (rows[0].get("ideal_method") or "closed polygon, straight segments, 17 m/s") + ".",
        tables.summary_table(rows, ("mode", "sorter", "locations"), ["measured_time", "overhead_percent",
                                                                     "runtime_cpu_seconds"]),
        PAPER])
    return {"csv": csv_path, "png": png, "md": md}
