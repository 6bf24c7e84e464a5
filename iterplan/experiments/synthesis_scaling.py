"""Synthesis time against the number of locations (section V-C): the iterator-based spec
(constant) against the explicit-location encoding of the same task (every location named,
the approach of the paper's related work), for fire patrol and cover on growing grids,
until the explicit encoding exceeds a time or memory bound; and ordered patrol of 1 to 8
locations (the 2^n growth the paper reports).

Every synthesis runs in a child process (``synth_probe``) with a wall-clock timeout and an
address-space limit (``resource.setrlimit(RLIMIT_AS)``): a blow-up is recorded as
``exceeded`` (time or memory), never a crash. Locations of interest: every cell of the grid.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from . import plot, tables
from .runner import Settings, load_task, write_csv

NAME = "synthesis-scaling"
PAPER = "Paper (section V-C): synthesis under 5 s for every task (Intel i7 3.5 GHz, 12 GB); " \
        "ordered patrol of n locations grows like 2^n."
COLUMNS = ["experiment", "task", "encoding", "rows", "cols", "locations", "targets", "repeat", "status",
           "seconds", "plant_states", "game_states", "peak_rss_mb", "timeout_s", "memory_mb", "error"]
GRIDS = [(1, 2), (2, 2), (2, 3), (3, 3), (3, 4), (4, 4), (4, 5), (5, 5), (5, 6), (6, 6), (6, 7), (7, 7), (7, 8),
         (8, 8)]
ITER_GRIDS = [(2, 2), (3, 3), (4, 4), (10, 10), (30, 30), (100, 100), (300, 300), (1000, 1000)]


def _limits(memory_mb: int):
    def apply():
        b = memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (b, b))
    return apply


def synthesise(spec_text: str, composite: str, timeout: float, memory_mb: int) -> dict:
    """One synthesis in a child process: {status: ok|exceeded-time|exceeded-memory|error, ...}."""
    with tempfile.TemporaryDirectory(prefix="iterplan-synth-") as tmp:
        path = Path(tmp) / "spec.lts"
        path.write_text(spec_text)
        try:
            out = subprocess.run([sys.executable, "-m", "iterplan.experiments.synth_probe", str(path),
                                  composite], capture_output=True, text=True, timeout=timeout,
                                 preexec_fn=_limits(memory_mb))
        except subprocess.TimeoutExpired:
            return {"status": "exceeded-time", "seconds": timeout}
    if out.returncode != 0:
        err = out.stderr.strip().splitlines()[-1:] or [""]
        status = "exceeded-memory" if ("MemoryError" in out.stderr or out.returncode in (-9, 137)) else "error"
        return {"status": status, "error": err[0]}
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    doc["status"] = "ok" if doc["verdict"] == "realizable" else doc["verdict"]
    return doc


def grid_task(pattern: str, rows: int, cols: int) -> dict:
    doc = load_task(pattern)
    g = doc["workspace"]["grid"]
    g["rows"], g["cols"] = rows, cols
    region = "patrol_area" if pattern == "fire_patrol" else "field"
    doc["regions"][region] = {"rect": {"rows": [0, rows - 1], "cols": [0, cols - 1]}}
    if pattern == "fire_patrol":
        doc["sensors"]["fire"]["scenario"] = {"cells": [[0, 0]]}
    doc["name"] = f"{pattern}_{rows}x{cols}"
    return doc


def patrol_task(n: int) -> dict:
    doc = load_task("ordered_patrol")
    doc["parameters"]["locations"] = [[2 + 2 * k, 3 + 4 * k] for k in range(n)]
    doc["name"] = f"ordered_patrol_{n}"
    return doc


def compiled(doc: dict):
    from iterplan_compiler.compile import compile_task_file

    from .runner import write_task
    with tempfile.TemporaryDirectory() as tmp:
        return compile_task_file(write_task(doc, Path(tmp) / f"{doc['name']}.yaml"))


def run(settings: Settings) -> dict:
    from iterplan_compiler.explicit import explicit_spec

    timeout = settings.pick(60.0, 15.0, 5.0)
    memory_mb = settings.pick(4096, 2048, 2048)
    repeats = settings.pick(3, 1, 1)
    grids = settings.pick(GRIDS, GRIDS[:5], GRIDS[:2])
    iter_grids = settings.pick(ITER_GRIDS, ITER_GRIDS[:4], ITER_GRIDS[:1])
    patrol_ns = settings.pick(list(range(1, 9)), [1, 2, 3, 4], [1, 2])
    jobs = []  # (task, encoding, rows, cols, targets, spec text, composite) in order; explicit stops when exceeded
    for pattern in ("fire_patrol", "cover"):
        for r, c in sorted(set(grids[:3]) | set(iter_grids), key=lambda s: s[0] * s[1]):
            comp = compiled(grid_task(pattern, r, c))
            jobs.append((pattern, "iterator", r, c, r * c, comp.spec_text, comp.controller_name))
        for r, c in grids:
            jobs.append((pattern, "explicit", r, c, r * c, None, "C"))
    for n in patrol_ns:
        comp = compiled(patrol_task(n))
        jobs.append(("ordered_patrol", "iterator", 25, 40, n, comp.spec_text, comp.controller_name))
    from .runner import Bar
    bar = Bar(len(jobs), f"{NAME} {len(jobs)} syntheses x {repeats}", settings.progress)
    rows, stopped = [], set()
    for task, enc, r, c, targets, text, composite in jobs:
        if (task, enc) in stopped:
            bar.step()
            continue
        if text is None:
            text = explicit_spec(compiled(grid_task(task, r, c)).plan)
        for k in range(repeats):
            res = synthesise(text, composite, timeout, memory_mb)
            rows.append({"experiment": NAME, "task": task, "encoding": enc, "rows": r, "cols": c, "locations": r * c,
                         "targets": targets, "repeat": k, "timeout_s": timeout, "memory_mb": memory_mb,
                         **{key: res.get(key, "") for key in ("status", "seconds", "plant_states", "game_states",
                                                              "peak_rss_mb", "error")}})
            if res["status"].startswith("exceeded"):
                stopped.add((task, enc))
            if res["status"] != "ok":
                break
        bar.step()
    csv_path = write_csv(settings.outdir / f"{NAME}.csv", rows, COLUMNS)
    return dict(csv=csv_path, **report(settings, rows, timeout, memory_mb, repeats))


def report(settings: Settings, rows: list[dict], timeout: float, memory_mb: int, repeats: int) -> dict:
    """PNG and Markdown from the rows (also from a CSV read back: numbers may be strings)."""
    for r in rows:
        for k in ("locations", "targets", "rows", "cols"):
            r[k] = int(r[k])
    ok = [dict(r, series=f"{r['task']} {r['encoding']}") for r in rows if r["status"] == "ok"]
    fig, (a1, a2) = plot.figure(2)
    plot.COLORS.update({"fire_patrol": "tab:orange", "cover": "tab:blue"})
    grids_ok = [r for r in ok if r["task"] != "ordered_patrol"]
    plot.series_plot(a1, grids_ok, "locations", "seconds", series=("encoding", "task"),
                     label=lambda k: f"{k[1]}, {k[0]}", logx=True, logy=True)
    for r in rows:
        if r["status"].startswith("exceeded") and r["task"] != "ordered_patrol":
            a1.plot([r["locations"]], [timeout], "x", color=plot.COLORS[r["task"]], ms=10, mew=2)
            a1.annotate(f"{r['task']} explicit: {r['status']} at {r['locations']}", (r["locations"], timeout),
                        fontsize=6.5, textcoords="offset points", ha="left",
                        xytext=(8, 2 if r["task"] == "cover" else -10))
    a1.axhline(5, color="k", ls=":", label="paper: < 5 s (every task)")
    a1.set_xlabel("locations (all of interest)"), a1.set_ylabel("synthesis time (s)")
    a1.set_title("Iterator-based vs explicit locations")
    a1.legend(fontsize=6.5, loc="center right")
    op = [dict(r, mode="iterplan", series="ordered patrol") for r in ok if r["task"] == "ordered_patrol"]
    plot.series_plot(a2, op, "targets", "game_states", series=("series",), label=lambda k: "game states", logy=True)
    a2b = a2.twinx()
    plot.series_plot(a2b, op, "targets", "seconds", series=("series",), label=lambda k: "seconds", logy=True)
    for art in a2b.lines + a2b.collections:
        art.set_color("tab:red")
    a2.set_xlabel("locations patrolled in order (n)"), a2.set_ylabel("game states")
    a2b.set_ylabel("synthesis time (s)", color="tab:red")
    a2.set_title("Ordered patrol (iterator-based): growth in n")
    png = plot.save(fig, settings.outdir / f"{NAME}.png",
                    f"Error bars: 3 x SEM over {repeats} repeat(s). Each synthesis in a child process limited to "
                    f"{timeout:g} s and {memory_mb} MB; x = exceeded. " + PAPER)
    table = ["| task | encoding | grid | locations | targets | status | seconds (mean ± 3 SEM) | plant states | "
             "game states | peak RSS MB |", "|---|---|---|---:|---:|---|---:|---:|---:|---:|"]
    from .runner import group, mean_sem3
    for key, rs in group(rows, ("task", "encoding", "rows", "cols", "targets")).items():
        m, e, n = mean_sem3([r["seconds"] for r in rs if r["status"] == "ok"])
        last = rs[-1]
        table.append(f"| {key[0]} | {key[1]} | {key[2]} x {key[3]} | {key[2] * key[3]} | {key[4]} | {last['status']} "
                     f"| {tables.fmt(m, 3)} ± {tables.fmt(e, 3)} | {last['plant_states']} | {last['game_states']} | "
                     f"{tables.fmt(float(last['peak_rss_mb']) if last['peak_rss_mb'] != '' else None, 0)} |")
    md = tables.write_md(settings.outdir / f"{NAME}.md", "Synthesis scaling (section V-C)", [
        f"Builtin GR(1) engine, `load_spec` + `solve` timed in a child process (limits: {timeout:g} s, "
        f"{memory_mb} MB address space). Explicit encoding: `iterplan compile --explicit` "
        "(location process `AT[l]`, moves to neighbouring cells, a visited fluent and a liveness goal per "
        "location). Every cell is a location of interest. Ordered patrol: iterator-based on 25 x 40 cells.",
        "\n".join(table), PAPER])
    return {"png": png, "md": md}
