"""The common shape of the three mission experiments (Fig. 4b-d): points x sorters x
runs x modes, one simulated mission per job, CSV + PNG + Markdown."""

from __future__ import annotations

import tempfile
from pathlib import Path

from .runner import (
    MODES,
    Settings,
    mode_label,
    mode_params,
    prepare_task,
    run_jobs,
    seed_for,
    sim_job,
    write_csv,
)

SORTERS = ("distance", "last", "random")
COLUMNS = ["experiment", "mode", "cpu_scale", "skip_fast", "point", "locations", "targets", "sorter", "run",
           "seed", "outcome", "ideal_time", "mission_time", "measured_time", "overhead_percent", "distance",
           "locations_processed", "go_next", "plan_events", "runtime_cpu_seconds", "wall_seconds"]


def run_points(settings: Settings, experiment: str, points: list[dict], make_task, runs: dict,
               workdir: Path | None = None) -> list[dict]:
    """points: [{point, locations, targets, modes}]; make_task(point) -> task doc; runs[mode] -> count."""
    jobs = []
    with tempfile.TemporaryDirectory(prefix="iterplan-prep-") as tmp:
        work = Path(workdir or tmp)
        for p in points:
            plan, ctrl = prepare_task(make_task(p), work)
            for mode in MODES:
                if mode not in p.get("modes", MODES):
                    continue
                cpu, skip = mode_params(mode, settings)
                for sorter in SORTERS:
                    for k in range(runs[mode]):
                        seed = seed_for(experiment, f"{p['point']}|{sorter}", k)
                        row = {"experiment": experiment, "mode": mode, "cpu_scale": cpu, "skip_fast": skip,
                               "point": p["point"], "locations": p["locations"], "targets": p["targets"],
                               "sorter": sorter, "run": k, "seed": seed}
                        jobs.append({"plan": plan, "controller": ctrl, "sorter": sorter, "seed": seed,
                                     "cpu_scale": cpu, "skip_fast": skip, "row": row})
        # longest jobs first would balance better, but the order of the rows must not change:
        rows = run_jobs(sim_job, jobs, settings, f"{len(jobs)} missions")
    return rows


def legend(settings: Settings):
    def label(key):
        mode, sorter = key
        return f"{sorter}, {mode_label(mode, settings)}"
    return label


def write(settings: Settings, stem: str, rows: list[dict]) -> Path:
    return write_csv(settings.outdir / f"{stem}.csv", rows, COLUMNS)
