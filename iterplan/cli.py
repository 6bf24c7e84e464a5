"""The ``iterplan`` command line: one click group, its commands loaded lazily.

Each command lives in a module of ``iterplan.commands``, a thin layer over
the library. The group imports a command's module only when that command runs
or its help is shown, so ``iterplan validate`` never pays for the simulators,
pymavlink or matplotlib; ``iterplan --help`` lists every command from the
table below without importing any of them (``tests/test_cli.py`` checks the
table against the commands' own help).

Errors a user can act on (``runtime.errors.IterplanError``) end in
``error: MESSAGE`` and the error's exit code, never a traceback: see
``iterplan.commands.exit_codes``, the one place that maps them.
"""

from __future__ import annotations

import gc
import importlib
import sys
from typing import Any

import click

from iterplan_compiler import __version__

from .commands import exit_codes

# name -> (module, attribute, short help). The short help is what `iterplan
# --help` shows; it is the first line of the command's docstring.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "adapt": ("iterplan.commands.adapt", "adapt",
              "Switch the mission running in RUNDIR to NEW_TASK.yaml without landing."),
    "check": ("iterplan.commands.synth", "check",
              "Verify CONTROLLER.json against SPEC (exit 0 passes, 1 fails, 2 bad input)."),
    "compile": ("iterplan.commands.compile", "compile_cmd",
                "Compile TASK.yaml into an MTSA spec (NAME.lts) and a plan (NAME.plan.json)."),
    "experiment": ("iterplan.commands.experiment", "experiment",
                   "Run experiment NAME (or all) and write NAME.csv, NAME.png and NAME.md into -o DIR."),
    "fly": ("iterplan.commands.fly", "fly",
            "Fly TASK.yaml (or a compiled DIR) on an ArduPlane over MAVLink."),
    "patterns": ("iterplan.commands.compile", "patterns_cmd",
                 "List the task patterns, or show pattern NAME with its parameters."),
    "setup": ("iterplan.commands.setup", "setup",
              "List (and with --write set) the ArduPlane parameters TASK needs."),
    "sim": ("iterplan.commands.sim", "sim",
            "Simulate a mission of TASK.yaml (or a compiled DIR) in accelerated time."),
    "sim-vehicle": ("iterplan.commands.sim_vehicle", "sim_vehicle",
                    "Simulate an ArduPlane fixed-wing over MAVLink (no ArduPilot needed)."),
    "synth": ("iterplan.commands.synth", "synth",
              "Synthesise a controller for SPEC (exit 0 realizable, 1 unrealizable, 2 bad input)."),
    "validate": ("iterplan.commands.compile", "validate_cmd",
                 "Check TASK.yaml without writing anything."),
}


# Commands that run for a moment and exit: they run with the cyclic garbage
# collector paused. Their imports and the FSP front end build a few hundred
# thousand small objects that live until the process ends, and the collector
# walks all of them again and again (about 15 % of `iterplan synth`'s time);
# synthesis itself pauses it for the same reason. The long-running commands
# (sim, fly, sim-vehicle, experiment) keep it.
QUICK = frozenset({"check", "compile", "patterns", "synth", "validate"})


class LazyGroup(click.Group):
    """A click group that imports a command's module only when the command is needed."""

    def __init__(self, *args: Any, lazy: dict[str, tuple[str, str, str]], **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.lazy = lazy
        self._gc_was_enabled = False  # set by invoke

    def list_commands(self, ctx: click.Context) -> list[str]:
        """Every command, the lazy ones included, in alphabetical order."""
        return sorted({*super().list_commands(ctx), *self.lazy})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """The command named ``cmd_name``, importing its module on first use."""
        if cmd_name not in self.commands and cmd_name in self.lazy:
            module, attr, _ = self.lazy[cmd_name]
            self.add_command(getattr(importlib.import_module(module), attr), cmd_name)
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list of ``--help``, from the table: no command module is imported."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            if name in self.commands:
                cmd = self.commands[name]
                if not cmd.hidden:
                    rows.append((name, cmd.get_short_help_str(limit)))
            else:
                rows.append((name, click.Command(name, help=self.lazy[name][2]).get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def resolve_command(self, ctx: click.Context, args: list[str]) -> tuple[str | None, click.Command | None,
                                                                             list[str]]:
        """The command ``args`` name; the collector, paused by ``invoke``, resumes unless it is quick."""
        name, cmd, rest = super().resolve_command(ctx, args)
        if name not in QUICK and self._gc_was_enabled:
            gc.enable()
        return name, cmd, rest

    def invoke(self, ctx: click.Context) -> Any:
        """Run the chosen command; an ``IterplanError`` ends in its message and exit code."""
        self._gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            with exit_codes():
                return super().invoke(ctx)
        finally:
            if self._gc_was_enabled:
                gc.enable()


@click.group(cls=LazyGroup, lazy=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="iterplan")
def main() -> None:
    """Iterator-based temporal logic task planning for UAVs.

    task.yaml -> spec (.lts) -> controller -> simulated or real flight.
    """


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
