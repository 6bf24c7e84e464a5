"""``iterplan fly``: fly a mission on an ArduPlane over MAVLink (SITL, hardware, or the built-in simulator).

Order of a flight, each step ending the command with one clear message on failure:

1. compile and synthesise the task if needed (``prepare``), as ``iterplan sim``;
2. connect (``--connect URL`` or ``--sim``: the built-in ArduPlane simulator on a
   free loopback port), wait for the heartbeat, check it is a fixed-wing ArduPilot;
3. fetch the parameters and run the pre-flight checks (refused unless ``--force``);
4. write ``fence.plan`` (QGroundControl) and upload the geofence, then the
   take-off/landing mission;
5. fly the plan (``runtime.journal.run_flight``), with live progress on stderr and
   the run outputs, ``flight.tlog`` and the journal written as it goes;
6. bring the aircraft home as the plan says and wait for an automatic landing.

Exit codes: 0 the mission ended as planned; 1 it stopped in flight (monitor
violation, a command never acknowledged, battery low, link lost for good: the
aircraft was put in its safe state); 2 it never started (bad input, bad
connection string, no heartbeat, not a plane, failed checks, refused arm).
"""

from __future__ import annotations

from pathlib import Path

import click

from iterplan.options import POSITIVE_SPEEDUP
from iterplan.progress import Progress
from iterplan.simulators.arduplane.params import CONFIGURED
from runtime.errors import InputError, MissionError

from . import Command, load_for_run

# Parameters of the built-in simulator for --sim: a plane set up as `iterplan setup`
# leaves it (failsafes on, RTL_AUTOLAND, polygon fence), so that the pre-flight checks
# pass as they should on a real one.
SIM_PARAMS = CONFIGURED


@click.command("fly", cls=Command)
@click.argument("target", metavar="TASK.yaml|DIR", type=click.Path(path_type=Path))
@click.option("--connect", "connect", metavar="URL", default=None,
              help="MAVLink connection: udp:HOST:PORT (listen), udpout:HOST:PORT, tcp:HOST:PORT, "
                   "or a serial device /dev/ttyUSB0,57600.")
@click.option("--sim", is_flag=True, help="Fly against the built-in ArduPlane simulator (loopback).")
@click.option("--speedup", type=POSITIVE_SPEEDUP, default=10.0, show_default=True,
              help="With --sim: how much faster than real time the simulator runs.")
@click.option("--baud", type=int, default=None, help="Serial baud rate (default 57600).")
@click.option("-o", "--output", "rundir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run directory (default: runs/NAME).")
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Resume the mission journalled in RUNDIR (after the runtime was killed).")
@click.option("--force", is_flag=True, help="Fly even if pre-flight checks fail.")
@click.option("--seed", type=int, default=None, help="Seed for simulated sensors (default: the task's).")
@click.option("--source-system", type=int, default=255, show_default=True,
              help="MAVLink system id of this runtime (the autopilot's MAV_GCS_SYSID, SYSID_MYGCS before 4.7).")
@click.option("--heartbeat-timeout", type=float, default=15.0, show_default=True,
              help="Wall seconds to wait for the vehicle's first heartbeat.")
@click.option("--link-timeout", type=float, default=2.0, show_default=True,
              help="Wall seconds of silence after which the link counts as lost.")
@click.option("--fence-margin", type=float, default=None,
              help="Metres of geofence beyond the workspace (default: 3 x the plan's min turn radius).")
@click.option("--use-vehicle-home", is_flag=True,
              help="Take off and land from the autopilot's home when it lies more than 2 cells (100 m) from the "
                   "plan's (it must be inside the fence); without it such a flight is refused.")
@click.option("--quiet", is_flag=True, help="No progress display (messages are still shown).")
@click.option("--controller", "controller_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Fly this controller file; it is checked against the spec first.")
@click.option("--allow-hooks", is_flag=True, help="Import the task's hooks (they run arbitrary Python).")
def fly(target: Path, connect, sim, speedup, baud, rundir, resume_dir, force, seed, source_system,
        heartbeat_timeout, link_timeout, fence_margin, use_vehicle_home, quiet, controller_file=None,
        allow_hooks=False) -> None:
    """Fly TASK.yaml (or a compiled DIR) on an ArduPlane over MAVLink."""

    if bool(connect) == bool(sim):
        raise InputError("give exactly one of --connect URL or --sim")
    if resume_dir is not None:
        if rundir is not None and rundir != resume_dir:
            raise InputError("--resume RUNDIR writes into RUNDIR: do not also give -o")
        rundir = resume_dir
    name = target.stem if target.is_file() else target.name
    rundir = rundir or Path("runs") / name
    if resume_dir is not None:
        target = _adapted_target(resume_dir, target)
    plan, controller = load_for_run(target, rundir, controller_file, allow_hooks)

    from runtime import journal as journal_mod
    from runtime.flight import SetupFailed, fly_plan
    from runtime.mavlink import MavlinkConfig, MavlinkVehicle, VehicleSetupError, parse_connection
    from runtime.workspace import Locations

    snapshot = None
    if resume_dir is not None:
        try:
            snapshot = journal_mod.load(resume_dir, plan)
        except journal_mod.JournalError as err:
            raise InputError(str(err)) from None
        if snapshot.doc.get("final") in ("done", "time", "violation"):
            raise InputError(f"{resume_dir}: the mission already ended ({snapshot.doc['final']}); nothing to resume")
    if connect:
        try:
            parse_connection(connect, baud)
        except VehicleSetupError as err:
            raise InputError(str(err)) from None

    locations = Locations.from_plan(plan)
    messages = []
    progress = Progress.for_flight(locations.n, quiet)

    def status(text: str) -> None:
        messages.append(text)
        progress.message(text)

    simulator = None
    vehicle = None
    try:
        if sim:
            simulator = _start_sim(plan, speedup)
            connect = f"udpout:127.0.0.1:{simulator.port}"
            status(f"built-in ArduPlane simulator on udp:127.0.0.1:{simulator.port}, speed-up {speedup:g}")
        try:
            config = MavlinkConfig(baud=baud, source_system=source_system, heartbeat_timeout=heartbeat_timeout,
                                   link_timeout=link_timeout)
            vehicle = MavlinkVehicle(connect, plan, config=config, rundir=rundir, status=status)
            vehicle.connect()
        except VehicleSetupError as err:
            raise InputError(str(err)) from None
        progress.vehicle = vehicle
        vehicle.on_tick = progress.tick
        status(f"connected: ArduPlane system {vehicle.sysid}, mode {vehicle.mode_name}, "
               f"{'armed' if vehicle.armed else 'disarmed'}")
        try:
            flight = fly_plan(plan, controller, vehicle, rundir, force=force, fence_margin=fence_margin,
                              gcs_sysid=source_system, snapshot=snapshot, seed=seed, progress=progress,
                              locations=locations, status=status, use_vehicle_home=use_vehicle_home)
        except SetupFailed as err:
            raise InputError(str(err)) from None
        except KeyboardInterrupt:
            raise MissionError(f"interrupted: the aircraft returns home (RTL); resume with --resume {rundir}") \
                from None
        progress.close()
        _report(flight, rundir)
    finally:
        if vehicle is not None:
            vehicle.close()
        if simulator is not None:
            simulator.stop()


def _adapted_target(rundir: Path, target: Path) -> Path:
    """The mission the journal of RUNDIR is for: TARGET, or the folder of the mission
    ``iterplan adapt`` switched to (runtime.adapt), whose plan the journal names."""
    import json

    from runtime.adapt import resumed_mission_dir

    try:
        sha = json.loads((rundir / "journal.json").read_text()).get("spec_sha256")
    except (OSError, ValueError, AttributeError):
        return target   # journal_mod.load says what is wrong with it
    folder = resumed_mission_dir(rundir, sha) if isinstance(sha, str) else None
    if folder is None:
        return target
    from iterplan.adaptation import hook_path_of
    from iterplan.loader import add_hook_path

    hooks = hook_path_of(rundir, folder)
    if hooks is not None:
        add_hook_path(Path(hooks))   # the adapted task's hooks import from its own folder
    click.echo(f"resuming the adapted mission in {folder} (switched from {target})", err=True)
    return folder


def _report(flight, rundir: Path) -> None:
    """The flight's one-paragraph summary; exit 1 if it stopped in flight."""
    result, s = flight.result, flight.result.summary
    click.echo(f"{s['task']}: {result.outcome.reason} ({result.outcome.message}) after "
               f"{s['mission_time'] / 60:.1f} min of vehicle time, {s['distance'] / 1000:.2f} km, "
               f"{s['go_next']} go_next, {s['arrivals']} arrivals, {s['photos']} photos, "
               f"{s['locations_processed']} locations processed; aircraft: {flight.landing}")
    click.echo(f"  wrote {rundir}/events.jsonl, track.geojson, track.png, summary.json, flight.tlog, "
               "fence.plan, journal.json")
    if result.outcome.reason in ("violation", "error"):
        raise MissionError(result.outcome.message)


def _start_sim(plan, speedup: float):
    """The built-in simulator at the plan's home (the grid origin without one)."""
    from iterplan.simulators.arduplane import ArduPlaneSimulator

    grid, home = plan.workspace.grid, plan.vehicle.home
    lat = float(grid.lat0 if home is None else home.lat)
    lon = float(grid.lon0 if home is None else home.lon)
    heading = float(grid.heading if home is None or home.heading is None else home.heading)
    return ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=speedup, home=(lat, lon, 584.0, heading % 360.0),
                      params=dict(SIM_PARAMS)).start()


if __name__ == "__main__":  # python -m iterplan.commands.fly ...
    fly()
