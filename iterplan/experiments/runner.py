"""Shared machinery of the experiments: settings, seeds, the process pool, progress,
task variants, one simulated mission per job, CSV output and statistics.

Determinism: every run's seed is ``seed_for(experiment, point, run)`` (a hash of
the experiment name, the point's key and the run index), never the worker or the
time; the pool returns results in job order, so the CSV rows are the same
whatever ``--workers``. Columns that depend on the machine's speed (measured CPU
and wall seconds, and every mission time when the runtime's CPU time is charged
to the mission clock, i.e. ``cpu_scale > 0``) are listed in ``MACHINE_DEPENDENT``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

#: Default --cpu-scale of the paper mode (see docs/results.md, "Paper mode").
PAPER_CPU_SCALE = 10.0
#: The paper's onboard sort rate: 40 000 locations in 2.9 s on a Raspberry Pi 3B+.
PAPER_SORT_RATE = 40000 / 2.9

#: Columns whose values depend on the machine (its speed and load).
MACHINE_DEPENDENT = {"runtime_cpu_seconds", "wall_seconds", "seconds", "rate", "peak_rss_mb"}
#: ... and, when cpu_scale > 0, the mission clock too.
CLOCK_COLUMNS = {"mission_time", "measured_time", "overhead_percent", "distance", "locations_processed",
                 "plan_events", "go_next"}


@dataclass
class Settings:
    """What the command line asked for."""

    name: str
    outdir: Path
    quick: bool = False
    tiny: bool = False
    workers: int = 1
    cpu_scale: float = PAPER_CPU_SCALE      # the paper mode's factor
    as_is_cpu_scale: float = 1.0            # iterplan as is: its real CPU time is charged
    progress: bool = True
    dask: str | None = None                 # a Dask scheduler's address: run the missions there
    notes: list = field(default_factory=list)

    @property
    def size(self) -> str:
        return "tiny" if self.tiny else ("quick" if self.quick else "full")

    def pick(self, full, quick, tiny):
        return {"full": full, "quick": quick, "tiny": tiny}[self.size]


def seed_for(experiment: str, point, run: int) -> int:
    """Deterministic 31-bit seed from the experiment, the point's key and the run index."""
    text = f"{experiment}|{point}|{run}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF


# ------------------------------------------------------------------ progress / pool


class Bar:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, label: str, enabled: bool = True):
        self.total, self.label, self.enabled = total, label, enabled
        self.done, self.t0, self.last = 0, time.perf_counter(), 0.0
        # On a terminal the line is redrawn in place; into a log, one line every ten seconds.
        self.tty = sys.stderr.isatty()
        self.draw(force=True)

    def step(self) -> None:
        self.done += 1
        self.draw(force=self.done == self.total)

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < (0.5 if self.tty else 10.0):
            return
        self.last = now
        k = int(30 * self.done / max(1, self.total))
        sys.stderr.write(f"{chr(13) if self.tty else ''}{self.label}: [{'#' * k}{'.' * (30 - k)}] "
                         f"{self.done}/{self.total} {now - self.t0:6.0f} s")
        if self.done >= self.total or not self.tty:
            sys.stderr.write("\n")
        sys.stderr.flush()


def run_jobs(fn, jobs: list, settings: Settings, label: str) -> list:
    """fn(job) for every job, in a pool of ``settings.workers`` processes (or on the Dask
    cluster at ``settings.dask``, see ``dask_jobs``); results in job order."""
    bar = Bar(len(jobs), f"{settings.name} {label}", settings.progress)
    if settings.dask:
        from .dask_jobs import run_on_dask

        return run_on_dask(fn, jobs, settings.dask, bar.step)
    out = []
    if settings.workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            out.append(fn(job))
            bar.step()
        return out
    import multiprocessing as mp

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    with ctx.Pool(settings.workers, maxtasksperchild=20) as pool:
        for res in pool.imap(fn, jobs, chunksize=1):
            out.append(res)
            bar.step()
    return out


# ------------------------------------------------------------------ tasks


def load_task(name: str) -> dict:
    """A shipped task (package data, so installed copies have them too)."""
    from importlib import resources

    return yaml.safe_load((resources.files("iterplan_compiler.task_data") / f"{name}.yaml").read_text())


def write_task(doc: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return path


def patrol_shape(n: int) -> tuple[int, int]:
    """rows x cols close to n, 4:3 aspect, at least 25 x 40 (the ordered patrol's cells fit)."""
    rows = max(25, int(round((n * 3 / 4) ** 0.5)))
    cols = max(40, int(round(n / rows)))
    return rows, cols


def universe_shape(n: int, min_rows: int = 1, min_cols: int = 1) -> tuple[int, int]:
    """rows x cols with rows*cols close to n (aspect about 23:31 as the paper's 713-cell field)."""
    rows = max(min_rows, int(round((n * 23 / 31) ** 0.5)))
    cols = max(min_cols, int(round(n / rows)))
    return rows, cols


_PREPARED: dict = {}


def prepare_task(doc: dict, workdir: Path) -> tuple[str, str]:
    """Compile and synthesise a task document once (cached by its text); (plan path, controller path)."""
    from iterplan.loader import prepare

    text = yaml.safe_dump(doc, sort_keys=True)
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    if key not in _PREPARED or not Path(_PREPARED[key][0]).exists():
        d = workdir / f"prep_{key}"
        task = write_task(doc, d / f"{doc['name']}.yaml")
        plan_path, ctrl_path, _ = prepare(task, d)
        _PREPARED[key] = (str(plan_path), str(ctrl_path))
    return _PREPARED[key]


# ------------------------------------------------------------------ one mission


SUMMARY_FIELDS = ["outcome", "mission_time", "measured_time", "ideal_time", "overhead_percent", "distance",
                  "locations_processed", "go_next", "plan_events", "runtime_cpu_seconds", "wall_seconds"]


def sim_job(job: dict) -> dict:
    """Run one mission: job = {plan, controller, sorter, seed, cpu_scale, skip_fast, row: {...}}.

    ``plan`` and ``controller`` are file paths, or ``plan_text`` and ``controller_text`` the
    files' contents (a job sent to another machine, see ``dask_jobs.portable``).
    """
    from dataclasses import replace

    from iterplan.simulators.kinematic import KinematicVehicle
    from runtime.controller import Controller
    from runtime.mission import run_mission
    from runtime.plan import Plan, Sorter
    from runtime.vehicle import Pose
    from runtime.workspace import home_pose

    if "plan_text" in job:
        plan = Plan.from_json(json.loads(job["plan_text"]), "<experiment job>")
    else:
        plan = Plan.load(job["plan"])
    plan = replace(plan, iterator=replace(plan.iterator, sorter=Sorter(job["sorter"]), seed=job["seed"]))
    v = plan.vehicle
    vehicle = KinematicVehicle(Pose(*home_pose(plan)), float(v.speed), float(v.min_turn_radius), float(v.altitude))
    with tempfile.TemporaryDirectory(prefix="iterplan-exp-") as tmp:
        ctrl_path = Path(job.get("controller", ""))
        if "controller_text" in job:
            ctrl_path = Path(tmp) / "controller.json"
            ctrl_path.write_text(job["controller_text"], encoding="utf-8")
        res = run_mission(plan, Controller.load(ctrl_path), vehicle, Path(tmp) / "run", seed=job["seed"],
                          cpu_scale=job["cpu_scale"], skip_fast=job["skip_fast"])
    s = res.summary
    row = dict(job["row"])
    for k in SUMMARY_FIELDS:
        row[k] = s.get(k, "")
    row["ideal_method"] = s.get("ideal_method", "")
    return row


MODES = ("iterplan", "paper")


def mode_params(mode: str, settings: Settings) -> tuple[float, bool]:
    """(cpu_scale, skip_fast) of a mode: iterplan as is, or emulating the paper's runtime."""
    if mode == "iterplan":
        return settings.as_is_cpu_scale, True
    return settings.cpu_scale, False


def mode_label(mode: str, settings: Settings) -> str:
    if mode == "iterplan":
        return "iterplan (skip-fast)"
    return f"paper mode (cpu x{settings.cpu_scale:g}, one by one)"


# ------------------------------------------------------------------ output


def write_csv(path: Path, rows: list[dict], columns: list[str] | None = None) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = columns or list(rows[0].keys())
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k, "")) for k in columns})
    return path


def _fmt(v):
    if isinstance(v, float):
        return repr(round(v, 6))
    return v


def mean_sem3(values) -> tuple[float, float, int]:
    """Mean and three standard errors of the mean (the paper's error bars)."""
    vals = np.array([float(v) for v in values if v not in ("", None) and not _nan(v)], dtype=float)
    if len(vals) == 0:
        return math.nan, math.nan, 0
    sem = float(vals.std(ddof=1) / math.sqrt(len(vals))) if len(vals) > 1 else 0.0
    return float(vals.mean()), 3.0 * sem, len(vals)


def _nan(v) -> bool:
    try:
        return math.isnan(float(v))
    except (TypeError, ValueError):
        return True


def group(rows: list[dict], keys: tuple) -> dict:
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def default_workers() -> int:
    return os.cpu_count() or 1
