"""Fly every shipped task on real ArduPlane SITL and on ``fly --sim``; print a comparison table.

    ITERPLAN_SITL=../shared/sitl .venv/bin/python bench/sitl_compare.py [--speedup 20] [--tasks a,b] [-o DIR]

Per task, on a fresh SITL at the task's home: (1) ``iterplan fly`` from stock parameters
(armed?), (2) ``iterplan setup --write --reboot``, then ``iterplan fly`` at once (it waits
until the autopilot can arm) to the end; (3) ``iterplan fly --sim`` of the same task. Columns: armed from stock,
visited locations (arrivals), missed approaches ("missed the target" re-plans), distance and
vehicle time on SITL and on --sim, exit codes. Writes DIR/sitl_compare.json and the run dirs.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import yaml  # noqa: E402

import sitl  # noqa: E402

EXE = str(Path(sys.executable).parent / "iterplan")


def task_home(task: Path):
    doc = yaml.safe_load(task.read_text())
    home = (doc.get("vehicle") or {}).get("home") or {}
    origin = doc["workspace"]["grid"]["origin"]
    return (float(home.get("lat", origin["lat"])), float(home.get("lon", origin["lon"])), 584.0,
            float(home.get("heading", 90.0)) % 360)


def summary(rundir: Path) -> dict:
    try:
        return json.loads((rundir / "summary.json").read_text())
    except (OSError, ValueError):
        return {}


def fly_sitl(task: Path, out: Path, speedup: float, timeout: float) -> dict:
    row: dict = {"task": task.stem}
    s = sitl.Sitl(out / "sitl_stock", speedup=speedup, home=task_home(task)).start()
    try:
        r = s.run([EXE, "fly", task, "--connect", s.url, "--speedup", speedup, "-o", out / "stock", "--quiet"],
                  timeout=300)
        row["stock_exit"] = r.returncode
        row["stock_error"] = (r.stderr.strip().splitlines() or [""])[-1][:200]
        row["stock_armed"] = "refused to arm" not in r.stderr and "pre-flight checks failed" not in r.stderr
    finally:
        s.stop()
    s = sitl.Sitl(out / "sitl", speedup=speedup, home=task_home(task)).start()
    try:
        r = s.run([EXE, "setup", task, "--connect", s.url, "--write", "--reboot", "--save", out / "setup.param"],
                  timeout=120)
        row["setup_exit"] = r.returncode
        t0 = time.monotonic()
        try:
            r = s.run([EXE, "fly", task, "--connect", s.url, "--speedup", speedup, "-o", out / "run", "--quiet"],
                      timeout=timeout)
            row["exit"], err = r.returncode, r.stderr
        except subprocess.TimeoutExpired as exc:
            row["exit"], err = "timeout", (exc.stderr or b"").decode(errors="replace")
        row["wall"] = round(time.monotonic() - t0, 1)
        (out / "fly.stderr").write_text(err)
        row["armed"] = "autopilot ready" in err and "never became armable" not in err
        row["missed"] = len(re.findall(r"missed the target", err))
        row["last_error"] = next((ln for ln in reversed(err.splitlines()) if "error" in ln.lower()), "")[:200]
        sm = summary(out / "run")
        row.update({k: sm.get(k) for k in ("outcome", "mission_time", "distance", "arrivals", "photos",
                                            "locations_processed", "locations")})
    finally:
        s.stop()
    return row


def fly_sim(task: Path, out: Path, speedup: float, timeout: float) -> dict:
    try:
        r = subprocess.run([EXE, "fly", task, "--sim", "--speedup", str(speedup), "-o", str(out / "sim"),
                            "--quiet"], capture_output=True, text=True, timeout=timeout)
        code, err = r.returncode, r.stderr
    except subprocess.TimeoutExpired as exc:
        code, err = "timeout", (exc.stderr or b"").decode(errors="replace")
    (out / "sim.stderr").write_text(err)
    sm = summary(out / "sim")
    return {"sim_exit": code, "sim_missed": len(re.findall(r"missed the target", err)),
            "sim_time": sm.get("mission_time"), "sim_distance": sm.get("distance"), "sim_arrivals": sm.get("arrivals"),
            "sim_outcome": sm.get("outcome")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speedup", type=float, default=20.0)
    ap.add_argument("--tasks", default="")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall seconds per flight")
    ap.add_argument("-o", "--output", type=Path, default=Path("runs/sitl_compare"))
    args = ap.parse_args()
    if sitl.skip_reason():
        sys.exit(sitl.skip_reason())
    names = [n for n in args.tasks.split(",") if n] or [p.stem for p in sorted((REPO / "tasks").glob("*.yaml"))]
    rows = []
    for name in names:
        task = REPO / "tasks" / f"{name}.yaml"
        out = args.output / name
        out.mkdir(parents=True, exist_ok=True)
        row = fly_sitl(task, out, args.speedup, args.timeout)
        row.update(fly_sim(task, out, 25.0, args.timeout))
        rows.append(row)
        print(json.dumps(row), flush=True)
        (args.output / "sitl_compare.json").write_text(json.dumps(rows, indent=1))
    print("| task | armed from stock | exit | visited | missed | SITL distance, time | --sim distance, time |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        def km(v):
            return f"{v / 1000:.1f} km" if v else "-"

        def mins(v):
            return f"{v:.0f} s" if v else "-"
        print(f"| {r['task']} | {'yes' if r['stock_armed'] else 'no'} | {r['exit']} | {r.get('arrivals')} | "
              f"{r['missed']} | {km(r.get('distance'))}, {mins(r.get('mission_time'))} | "
              f"{km(r.get('sim_distance'))}, {mins(r.get('sim_time'))} (exit {r['sim_exit']}) |")


if __name__ == "__main__":
    main()
