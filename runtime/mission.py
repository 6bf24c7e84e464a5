"""One mission end to end: plan + controller + vehicle -> run directory.

This is what ``iterplan sim`` (and, with a MAVLink vehicle, ``iterplan fly``)
runs. The run directory receives ``events.jsonl`` as the mission goes, then
``track.geojson``, ``track.png`` and ``summary.json``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from .atomic import ensure_dir, output_error
from .controller import Controller
from .ideal import ideal_distance
from .interpreter import Interpreter, Outcome
from .layer import HybridLayer, LayerError
from .log import EventLog, PoseRecorder
from .outputs import track_geojson, track_png, write_json
from .plan import Ideal, Plan, PlanError
from .sensors import SensorError
from .workspace import Locations


@dataclass
class RunResult:
    """What a run produced."""

    outcome: Outcome
    summary: dict
    rundir: Path


def check_match(plan: Plan, controller: Controller) -> None:
    """The controller must come from the plan's spec (same hash), or the labels may mean nothing."""
    if controller.spec_sha256 and plan.spec_sha256 and controller.spec_sha256 != plan.spec_sha256:
        raise PlanError("the controller was synthesised from another spec than the plan's "
                        f"(controller spec {controller.spec_sha256[:12]}, plan spec {plan.spec_sha256[:12]}): "
                        "synthesise it again")


def done_condition(plan: Plan):
    """The predicate that ends `--until done` for this pattern."""
    label, count = plan.done.label, int(plan.done.count)
    return lambda taken, counts: taken == label and counts.get(label, 0) >= count


class Hooks:
    """Where a caller (the flight journal, for one) joins a run; every method is optional."""

    def start(self, interp, log) -> bool:
        """Called once the interpreter exists; return True if it restored a run (no start note)."""
        return False

    def step(self, interp) -> None:
        """Called after every step of the interpreter."""

    def done(self, outcome) -> None:
        """Called as soon as the plan ends, before the outputs are written."""

    def end(self, interp, outcome, summary: dict) -> None:
        """Called with the summary before it is written."""


def run_mission(plan: Plan, controller: Controller, vehicle, rundir: str | Path, *, seed: int | None = None,
                until: float | None = None, cpu_scale: float = 1.0, progress=None, skip_fast: bool = True,
                locations: Locations | None = None, geofence=None, on_photo=None, state: int | None = None,
                hooks: Hooks | None = None, adapter=None) -> RunResult:
    """Run the plan on ``vehicle`` and write the run's outputs into ``rundir``.

    ``adapter`` (runtime.adapt.Adapter) may switch the mission to another plan between
    two steps; the outputs then describe the plan running at the end."""
    rundir = Path(rundir)
    check_match(plan, controller)
    if state is not None and not 0 <= state < len(controller.out):
        raise PlanError(f"the journal's controller state {state} is not a state of the controller "
                        f"(0..{len(controller.out) - 1}): it is from another controller")
    ensure_dir(rundir)
    hooks = hooks or Hooks()
    locations = locations or Locations.from_plan(plan)
    layer = HybridLayer(plan, vehicle, seed=seed, locations=locations, geofence=geofence, on_photo=on_photo)
    try:
        log = EventLog(rundir / "events.jsonl", PoseRecorder(locations.latlon, vehicle))
    except OSError as err:
        raise output_error(err, rundir / "events.jsonl") from None
    start_pose = vehicle.pose()
    start = type(start_pose)(start_pose.x, start_pose.y, start_pose.heading)
    interp = Interpreter(controller, layer, log, cpu_scale=cpu_scale, skip_fast=skip_fast,
                         done=done_condition(plan) if until is None else None, state=state)
    layer.on_note = lambda **fields: log.note(vehicle.now(), **fields)
    if not hooks.start(interp, log):
        log.note(vehicle.now(), start=plan.name, pattern=plan.pattern, locations=locations.n, seed=seed,
                 cpu_scale=cpu_scale, vehicle=type(vehicle).__name__)
        if locations.nofly is not None:  # what the no-fly regions took away (runtime.nofly)
            log.note(vehicle.now(), **nofly_report(locations), reason="in a no-fly region or within the "
                     f"clearance ({locations.nofly.clearance:.0f} m) of one, or cut off by them: never offered")

    if adapter is not None:
        adapter.start(plan)

    def step(it):
        if adapter is not None:
            adapter.poll(it)
        hooks.step(it)
        if progress is not None:
            progress(it)

    wall0 = time.perf_counter()
    try:
        outcome = interp.run(until=until, progress=step)
    except OSError as err:  # the log cannot be written (a full disk): stop safely, say where
        vehicle.safe_state(f"cannot write the mission log: {err}")
        raise output_error(err, rundir / "events.jsonl") from None
    except (LayerError, PlanError, SensorError) as err:  # a hook that raises: safe state, logged, named
        vehicle.safe_state(str(err))
        log.error(vehicle.now(), str(err), interp.monitor.state)
        outcome = Outcome("error", str(err), interp.monitor.state)
    finally:
        if adapter is not None:
            adapter.stop()
    wall = time.perf_counter() - wall0
    layer, plan = interp.layer, interp.layer.plan   # an adapted run ends in the new plan
    hooks.done(outcome)
    log.note(vehicle.now(), end=outcome.reason, message=outcome.message, state=outcome.state)
    log.close()
    vehicle.finish()
    summary = summarise(plan, layer, interp, vehicle, layer.locations, start, outcome, wall)
    if adapter is not None and adapter.switches:
        summary["adaptations"] = adapter.switches
    hooks.end(interp, outcome, summary)
    write_outputs(rundir, plan, layer, vehicle, layer.locations, start, summary)
    if adapter is not None and adapter.switches:
        from .adapt_picture import adapt_png

        adapt_png(rundir / "adapt.png", adapter.plans, vehicle.track, adapter.switches, start,
                  " -> ".join(p[0] for p in adapter.plans) + f": {summary['mission_time'] / 60:.1f} min")
    return RunResult(outcome, summary, rundir)


def summarise(plan, layer, interp, vehicle, locations, start, outcome, wall) -> dict:
    """The numbers a user looks at first (summary.json)."""
    speed = float(plan.vehicle.speed)
    arrivals = layer.stats.arrivals
    summary = {
        "task": plan.name, "pattern": plan.pattern, "outcome": outcome.reason, "message": outcome.message,
        "mission_time": round(vehicle.now(), 2),
        "distance": round(vehicle.distance, 1),
        "locations": locations.n,
        "locations_processed": int(layer.iterator.done_count),
        "locations_skipped_in_bulk": layer.stats.skipped,
        "bulk_skips": layer.stats.skip_runs,
        "go_next": layer.stats.go_next,
        "arrivals": len(arrivals),
        "photos": len(layer.stats.photos),
        "plan_events": interp.events,
        "controller_state": interp.monitor.state,
        "runtime_cpu_seconds": round(interp.cpu_seconds, 4),
        "cpu_scale": interp.cpu_scale,
        "longest_sort_seconds": round(layer.stats.longest_sort, 5),
        "sorts": layer.stats.sorts,
        "wall_seconds": round(wall, 3),
        **nofly_report(locations, layer.planner, layer),
    }
    ideal = ideal_distance(plan, locations, (start.x, start.y), layer.next_sensor_masks())
    if ideal is not None:
        distance, method = ideal
        window = _measured_window(plan, interp, arrivals)
        summary["ideal_distance"] = round(distance, 1)
        summary["ideal_method"] = method + f"; at {speed} m/s"
        if window is not None and distance > 0:
            t0, t1, what = window
            ideal_time = distance / speed
            summary["measured"] = what
            summary["measured_time"] = round(t1 - t0, 2)
            summary["ideal_time"] = round(ideal_time, 2)
            summary["overhead_percent"] = round(100.0 * ((t1 - t0) - ideal_time) / ideal_time, 2)
    return summary


def _measured_window(plan, interp, arrivals):
    if plan.ideal is Ideal.LOOP:
        n = len(plan.patrol_cells())
        if len(arrivals) >= n + 1:
            return arrivals[0]["t"], arrivals[n]["t"], f"arrival at location 1 to the next arrival there ({n} legs)"
        return None
    if plan.ideal is Ideal.COVER:
        if arrivals and interp.layer.takeoff_time is not None:
            return interp.layer.takeoff_time, arrivals[-1]["t"], "airborne to the last covered cell"
    return None


def write_outputs(rundir: Path, plan, layer, vehicle, locations, start, summary) -> None:
    """track.geojson, track.png and summary.json."""
    track = vehicle.track
    write_json(rundir / "track.geojson",
               track_geojson(track, locations.latlon, layer.stats.photos, layer.stats.arrivals, start))
    masks = {name: layer.regions_mask(name) for name in plan.regions} or layer.next_sensor_masks()
    no_fly = layer.planner.nofly if layer.planner is not None else locations.nofly
    track_png(rundir / "track.png", locations, masks, track, layer.stats.photos, start,
              f"{plan.name} ({plan.pattern}): {summary['mission_time'] / 60:.1f} min, "
              f"{summary['photos']} photo{'s' if summary['photos'] != 1 else ''}", no_fly=no_fly)
    write_json(rundir / "summary.json", summary)


def nofly_report(locations, planner=None, layer=None) -> dict:
    """The no-fly counts for the log and the summary (``runtime.nofly.report``); empty without no-fly regions."""
    if locations.nofly is None:
        return {}
    from .nofly import report  # shapely only for plans with no-fly regions

    return report(locations, planner, layer)


def minutes(seconds: float) -> str:
    """12.5 -> '0:12'."""
    m, s = divmod(int(math.floor(seconds)), 60)
    return f"{m}:{s:02d}"
