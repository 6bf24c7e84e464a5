"""``iterplan sim``: a whole mission in accelerated time, before flying it."""

from __future__ import annotations

import math
from pathlib import Path

import click

from iterplan.options import CPU_SCALE
from runtime.errors import MissionError

from . import Command, load_for_run


def parse_until(value: str) -> float | None:
    """'done' -> None (the pattern's end), '600' or '10m' or '2h' -> seconds."""
    if value == "done":
        return None
    units = {"s": 1, "m": 60, "h": 3600}
    try:
        seconds = float(value[:-1]) * units[value[-1]] if value[-1] in units else float(value)
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(value)
        return seconds
    except (ValueError, IndexError):
        raise click.BadParameter(f"expected 'done' or a mission time such as 600, 10m, 2h; got {value!r}") from None


@click.command("sim", cls=Command)
@click.argument("target", metavar="TASK.yaml|DIR", type=click.Path(path_type=Path))
@click.option("--seed", type=int, default=None, help="Seed for simulated sensors and the random sorter "
              "(default: the task's).")
@click.option("--until", "until", default="done", show_default=True,
              help="'done' (the pattern's end, e.g. one pass or one loop) or a mission time: 600, 10m, 2h.")
@click.option("--cpu-scale", type=CPU_SCALE, default=1.0, show_default=True,
              help="Multiply the runtime's own computing time, to emulate a slower onboard computer.")
@click.option("--no-skip", is_flag=True, help="Process every location one by one (the paper's runtime).")
@click.option("-o", "--output", "rundir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run directory (default: runs/NAME).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--controller", "controller_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Run this controller file (minimised, MTSA-made, ...); it is checked against the spec first.")
@click.option("--allow-hooks", is_flag=True, help="Import the task's hooks (module:function): they run "
              "arbitrary Python, from the task's folder first.")
@click.option("--pace", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Run at most this many times faster than real time (for `iterplan adapt` on a "
                   "running sim); default: as fast as it computes.")
def sim(target: Path, seed, until, cpu_scale, no_skip, rundir, quiet, controller_file=None,
        allow_hooks=False, pace=None) -> None:
    """Simulate a mission of TASK.yaml (or a compiled DIR) in accelerated time."""
    limit = parse_until(until)
    name = target.stem if target.is_file() else target.name
    rundir = rundir or Path("runs") / name
    plan, controller = load_for_run(target, rundir, controller_file, allow_hooks)
    from iterplan.progress import Progress
    from iterplan.simulators.kinematic import KinematicError, KinematicVehicle
    from runtime.mission import run_mission
    from runtime.vehicle import Pose
    from runtime.workspace import Locations, home_pose

    locations = Locations.from_plan(plan)
    v = plan.vehicle
    vehicle = KinematicVehicle(Pose(*home_pose(plan)), float(v.speed), float(v.min_turn_radius), float(v.altitude))
    progress = Progress.for_sim(locations.n, quiet)
    from runtime.adapt import Adapter

    adapter = Adapter(rundir, seed=seed, skip_fast=not no_skip)   # `iterplan adapt RUNDIR ...`
    try:
        result = run_mission(plan, controller, vehicle, rundir, seed=seed, until=limit, cpu_scale=cpu_scale,
                             progress=_paced(progress, pace), skip_fast=not no_skip, locations=locations,
                             adapter=adapter)
    except KinematicError as err:
        progress.close()
        raise MissionError(str(err)) from None
    progress.close()
    s = result.summary
    click.echo(f"{s['task']}: {result.outcome.reason} ({result.outcome.message}) after "
               f"{s['mission_time'] / 60:.1f} min of mission time, {s['distance'] / 1000:.2f} km, "
               f"{s['go_next']} go_next, {s['photos']} photos, {s['locations_processed']} locations processed")
    if "overhead_percent" in s:
        click.echo(f"  {s['measured']}: {s['measured_time']:.0f} s; ideal {s['ideal_time']:.0f} s "
                   f"({s['ideal_method']}): overhead {s['overhead_percent']:.1f}%")
    click.echo(f"  runtime CPU {s['runtime_cpu_seconds']:.3f} s, longest sort {s['longest_sort_seconds'] * 1000:.1f} ms;"
               f" wrote {rundir}/events.jsonl, track.geojson, track.png, summary.json")
    for a in s.get("adaptations", []):
        click.echo(f"  adapted: {a['from_plan']} -> {a['plan']} at {a['t']:.0f} s ({a['when']}, "
                   f"{a['distance_since_request']:.0f} m after the request was seen)")
    if result.outcome.reason in ("violation", "error"):
        raise MissionError(result.outcome.message)


def _paced(progress, pace: float | None):
    """``progress`` that first sleeps so that mission time runs at most ``pace`` x real time."""
    if pace is None:
        return progress
    import time

    wall0 = time.monotonic()

    def paced(interp):
        ahead = interp.vehicle.now() / pace - (time.monotonic() - wall0)
        if ahead > 0:
            time.sleep(min(ahead, 1.0))
        progress(interp)

    return paced
