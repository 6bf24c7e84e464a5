"""The ``iterplan`` command line.

Each command is a small function; bad input of any kind ends in one message
(file:line:column where there is one) and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from iterplan_compiler import __version__
from iterplan_compiler.errors import TaskError


class InputError(click.ClickException):
    """Bad input: printed as ``error: ...`` with exit code 2."""

    exit_code = 2

    def show(self, file=None) -> None:
        """Print the message alone: the location is already in it."""
        click.echo(f"error: {self.format_message()}", err=True)


def fail(err: Exception) -> InputError:
    """Turn a located input error into the CLI's exit-2 error."""
    return InputError(str(err))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="iterplan")
def main() -> None:
    """Iterator-based temporal logic task planning for UAVs.

    task.yaml -> spec (.lts) -> controller -> simulated or real flight.
    """


@main.command("compile")
@click.argument("task", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "outdir", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Directory for NAME.lts and NAME.plan.json.")
@click.option("--explicit", is_flag=True, help="Write NAME.explicit.lts instead: the explicit-location encoding "
              "(every location named; fire_patrol and cover on small grids only).")
def compile_cmd(task: Path, outdir: Path, explicit: bool = False) -> None:
    """Compile TASK.yaml into an MTSA spec (NAME.lts) and a plan (NAME.plan.json)."""
    from iterplan_compiler.compile import compile_task_file

    try:
        compiled = compile_task_file(task)
    except TaskError as err:
        raise fail(err) from None
    _warn(compiled.warnings)
    if explicit:
        from iterplan_compiler.explicit import explicit_spec

        try:
            text = explicit_spec(compiled.plan)
        except TaskError as err:
            err.file = str(task)
            raise fail(err) from None
        outdir.mkdir(parents=True, exist_ok=True)
        path = outdir / f"{compiled.name}.explicit.lts"
        path.write_text(text, encoding="utf-8")
        click.echo(f"compiled {compiled.name} ({compiled.plan.pattern}, explicit-location encoding, "
                   f"{compiled.plan.workspace.locations} locations, controller C): {path}")
        return
    try:
        spec, plan = compiled.write(outdir)
    except TaskError as err:
        raise fail(err) from None
    click.echo(f"compiled {compiled.name} ({compiled.plan.pattern}, "
               f"{compiled.plan.workspace.locations} locations): {spec} {plan}")


@main.command("validate")
@click.argument("task", type=click.Path(dir_okay=False, path_type=Path))
def validate_cmd(task: Path) -> None:
    """Check TASK.yaml without writing anything."""
    from iterplan_compiler.compile import compile_task_file

    try:
        compiled = compile_task_file(task)
    except TaskError as err:
        raise fail(err) from None
    _warn(compiled.warnings)
    click.echo(f"{task}: valid {compiled.plan.pattern} task '{compiled.name}' "
               f"({compiled.plan.workspace.locations} locations)")


@main.command("patterns")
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


def _register_commands() -> None:
    # Each stage keeps its commands in a module of its own; they join the one
    # group here, after the compiler's own commands are defined.
    from .commands.synth import check, synth

    main.add_command(synth)
    main.add_command(check)
    from .commands.sim import sim

    main.add_command(sim)
    from iterplan.commands.sim_vehicle import sim_vehicle

    main.add_command(sim_vehicle)
    from .commands.fly import fly

    main.add_command(fly)
    from .commands.experiment import experiment

    main.add_command(experiment)


_register_commands()

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
