"""``iterplan compile``, ``iterplan validate`` and ``iterplan patterns``: the compiler's commands.

Thin commands over ``iterplan_compiler``: a bad task raises a ``TaskError``
(an ``InputError``), which the command class turns into one located message
and exit code 2. Nothing here imports the runtime beyond its plain data, the
simulators, pymavlink or matplotlib (``tests/test_cli.py`` checks it).
"""

from __future__ import annotations

from pathlib import Path

import click

from runtime.errors import InputError

from . import Command


@click.command("compile", cls=Command)
@click.argument("task", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "outdir", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Directory for NAME.lts and NAME.plan.json.")
@click.option("--explicit", is_flag=True, help="Write NAME.explicit.lts instead: the explicit-location encoding "
              "(every location named; fire_patrol and cover on small grids only).")
def compile_cmd(task: Path, outdir: Path, explicit: bool = False) -> None:
    """Compile TASK.yaml into an MTSA spec (NAME.lts) and a plan (NAME.plan.json)."""
    from iterplan_compiler.compile import compile_task_file

    compiled = compile_task_file(task)
    _warn(compiled.warnings)
    if explicit:
        _write_explicit(compiled, task, outdir)
        return
    spec, plan = compiled.write(outdir)
    click.echo(f"compiled {compiled.name} ({compiled.plan.pattern}, "
               f"{compiled.plan.workspace.locations} locations): {spec} {plan}")


def _write_explicit(compiled, task: Path, outdir: Path) -> None:
    """Write NAME.explicit.lts, the encoding that names every location (the paper's baseline)."""
    from iterplan_compiler.errors import TaskError
    from iterplan_compiler.explicit import explicit_spec

    try:
        text = explicit_spec(compiled.plan)
    except TaskError as err:
        err.file = str(task)  # the encoder knows the plan, not the file it came from
        raise
    from runtime.atomic import ensure_dir, write_text_atomic

    path = write_text_atomic(ensure_dir(outdir) / f"{compiled.name}.explicit.lts", text)
    click.echo(f"compiled {compiled.name} ({compiled.plan.pattern}, explicit-location encoding, "
               f"{compiled.plan.workspace.locations} locations, controller C): {path}")


@click.command("validate", cls=Command)
@click.argument("task", type=click.Path(dir_okay=False, path_type=Path))
def validate_cmd(task: Path) -> None:
    """Check TASK.yaml without writing anything."""
    from iterplan_compiler.compile import compile_task_file

    compiled = compile_task_file(task)
    _warn(compiled.warnings)
    click.echo(f"{task}: valid {compiled.plan.pattern} task '{compiled.name}' "
               f"({compiled.plan.workspace.locations} locations)")


@click.command("patterns", cls=Command)
@click.argument("name", required=False)
def patterns_cmd(name: str | None) -> None:
    """List the task patterns, or show pattern NAME with its parameters."""
    from iterplan_compiler.patterns import describe, load_pattern, pattern_names

    if name is None:
        for n in pattern_names():
            click.echo(f"{n:<16} {load_pattern(n).summary}")
        return
    try:
        pattern = load_pattern(name)
    except KeyError:
        raise InputError(f"unknown pattern '{name}' (expected one of: {', '.join(pattern_names())})") from None
    click.echo(describe(pattern))


def _warn(warnings: list[str]) -> None:
    for w in warnings:
        click.echo(w, err=True)
