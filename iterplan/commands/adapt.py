"""``iterplan adapt``: switch the mission running in RUNDIR to NEW_TASK.yaml, in flight."""

from __future__ import annotations

from pathlib import Path

import click

from . import Command


@click.command("adapt", cls=Command)
@click.argument("rundir", metavar="RUNDIR", type=click.Path(file_okay=False, path_type=Path))
@click.argument("task", metavar="NEW_TASK.yaml", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--allow-hooks", is_flag=True,
              help="Let the new task's sensors and actions import and run their hook code (arbitrary "
                   "Python, as `fly --allow-hooks`); it is loaded into the running mission at the switch.")
def adapt(rundir: Path, task: Path, allow_hooks: bool) -> None:
    """Switch the mission running in RUNDIR to NEW_TASK.yaml without landing.

    Compiles and synthesises the new task, checks the transition with MTSA's dynamic
    controller update (docs/adapt.md) and asks the running `sim` or `fly` to switch at
    the point the task's `adapt.when` gives. Exit 0 requested, 1 unrealizable (the new
    task or the transition), 2 bad input or no mission in RUNDIR; on 1 and 2 the running
    mission goes on untouched.
    """
    from iterplan.adaptation import request

    doc = request(rundir, task, allow_hooks=allow_hooks)
    t = doc["timings"]
    tr = doc["transition"]
    click.echo(f"{doc['from_plan']} -> {doc['plan']}: requested ({doc['when']}, carry over: "
               f"{', '.join(doc['carry_over']) or 'nothing'}); the runtime switches at the next "
               f"such point")
    click.echo(f"  transition: {tr['verdict']} update controller of {tr['controller_states']} states "
               f"(E_u {tr['environment_states']} states); compile {t['compile'] * 1000:.0f} ms, "
               f"synthesis {t['synthesis'] * 1000:.0f} ms, transition {t['transition'] * 1000:.0f} ms, "
               f"total {t['adapt_total'] * 1000:.0f} ms")
    if doc["state"] == "resumable":
        click.echo(f"  no runtime is running in {rundir}: the switch happens when `iterplan fly "
                   f"--resume {rundir}` resumes the flight")
    click.echo(f"  wrote {doc['path']}")
