"""``iterplan setup``: set an ArduPlane's parameters for a plan, from stock (see runtime.vehicle_setup).

Exit codes: 0 the vehicle has every parameter the plan needs (already, or after
``--write``); 1 changes are needed and were not written (rerun with ``--write``);
2 it cannot be set up (no link, bad input, a parameter the vehicle does not have,
one only a person can fix, or a write the vehicle did not keep).
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import click

from runtime.errors import InputError

from . import Command


def _plan(target: Path):
    """The plan (a runtime.plan.Plan) of a task file (compiled, not synthesised) or of a compiled directory."""
    from iterplan_compiler.errors import TaskError
    from runtime.plan import Plan

    if target.is_dir():
        plans = sorted(target.glob("*.plan.json"))
        if len(plans) != 1:
            raise InputError(f"{target}: expected exactly one NAME.plan.json, found {len(plans)}")
        return Plan.load(plans[0])
    if not target.exists():
        raise InputError(f"{target}: no such task file or directory")
    from iterplan_compiler.compile import compile_task_file

    try:
        return compile_task_file(target).plan
    except TaskError as err:
        raise InputError(str(err)) from None


@click.command("setup", cls=Command)
@click.argument("target", metavar="TASK.yaml|DIR", type=click.Path(path_type=Path))
@click.option("--connect", "connect", metavar="URL", required=True,
              help="MAVLink connection, as for `iterplan fly` (tcp:127.0.0.1:5760 for SITL).")
@click.option("--baud", type=int, default=None, help="Serial baud rate (default 57600).")
@click.option("--write", is_flag=True, help="Write the changes to the vehicle (each read back).")
@click.option("--save", "save", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Save the plan's parameters as a .param file (NAME,VALUE lines: MAVProxy `param load`, "
                   "Mission Planner, SITL --defaults).")
@click.option("--camera", type=click.Choice(["servo", "relay", "none", "keep"]), default="servo",
              show_default=True, help="How the camera is triggered: CAM1_TYPE 1 on a free AUX servo output, "
                                      "2 on a relay, none, or keep the vehicle's own camera set-up.")
@click.option("--reboot", is_flag=True, help="Reboot the autopilot after writing a parameter that needs it "
                                             "(CAM1_TYPE).")
@click.option("--source-system", type=int, default=255, show_default=True,
              help="The MAVLink system id `iterplan fly` will speak as (the vehicle's GCS id).")
@click.option("--heartbeat-timeout", type=float, default=15.0, show_default=True,
              help="Wall seconds to wait for the vehicle's first heartbeat.")
def setup(target: Path, connect, baud, write, save, camera, reboot, source_system, heartbeat_timeout) -> None:
    """List (and with --write set) the ArduPlane parameters TASK needs."""
    from runtime import vehicle_setup as vs
    from runtime.mavlink import VehicleSetupError, parse_connection

    plan = _plan(target)
    try:
        device, rate = parse_connection(connect, baud)
    except VehicleSetupError as err:
        raise InputError(str(err)) from None
    try:
        link = vs.ParamLink(device, baud=rate, source_system=source_system, heartbeat_timeout=heartbeat_timeout)
    except vs.SetupError as err:
        raise InputError(str(err)) from None
    try:
        code = _run(link, plan, vs, write=write, save=save, camera=camera, reboot=reboot,
                    source_system=source_system, connect=connect)
    except vs.SetupError as err:
        raise InputError(str(err)) from None
    finally:
        link.close()
    raise SystemExit(code)


def _run(link, plan, vs, *, write, save, camera, reboot, source_system, connect) -> int:
    params = link.fetch_all()
    link.wait_voltage()  # the battery threshold is derived from it
    needs = vs.plan_needs(params, plan, gcs_sysid=source_system, camera=camera, voltage=link.voltage)
    click.echo(f"{plan.name}: {len(params)} parameters on system {link.sysid}; what the plan needs:")
    for n in needs:
        click.echo("  " + n.row())
    todo, bad = vs.changes(needs), vs.problems(needs)
    if write and todo:
        vs.apply(link, needs, say=lambda text: click.echo("  " + text))
    if save is not None:
        header = (f"iterplan setup for {plan.name} on system {link.sysid} ({connect}), "
                  f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}\n"
                  "NAME,VALUE lines: MAVProxy `param load FILE`, Mission Planner, ArduPilot --defaults")
        vs.write_param_file(save, vs.param_file_values(needs), header)
        click.echo(f"  saved {len(vs.param_file_values(needs))} parameters to {save}")
    need_reboot = [n.name for n in needs if n.reboot and n.status == "set"]
    if write and need_reboot:
        if reboot:
            ok = link.reboot()
            click.echo(f"  reboot {'accepted' if ok else 'refused'} (for {', '.join(need_reboot)})")
            if not ok:
                bad = bad + [n for n in needs if n.reboot and n.status == "set"]
        else:
            click.echo(f"  reboot the autopilot (or rerun with --reboot) for {', '.join(need_reboot)} "
                       "to take effect")
    if bad:
        click.echo(f"{len(bad)} parameter(s) cannot be set by iterplan: "
                   + "; ".join(f"{n.name or '/'.join(n.candidates)}: {n.why}" for n in bad), err=True)
        return 2
    if todo and not write:
        click.echo(f"{len(todo)} change(s) needed: rerun with --write to write them", err=True)
        return 1
    click.echo("the vehicle has every parameter the plan needs" + (" (written and read back)" if todo else ""))
    return 0
