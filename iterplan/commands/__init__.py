"""The command-line commands, one module per stage; ``iterplan.cli`` loads them lazily.

This package also holds the one mapping from errors to exit codes: every error
a user can act on is a ``runtime.errors.IterplanError``, and a command ends
with ``error: MESSAGE`` on stderr and the error's ``exit_code`` (2 bad input,
1 unrealizable or a mission stopped), never a traceback. The ``iterplan``
group applies it, and so does every command built with ``cls=Command``, so
that a command invoked on its own (``python -m iterplan.commands.fly``, click's
test runner) ends the same way.

Only click and ``runtime.errors`` are imported here: ``iterplan --help`` and
``iterplan validate`` pay for nothing else.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any

import click

from runtime.errors import IterplanError


class ReportedError(click.ClickException):
    """An ``IterplanError`` as click shows it: ``error: MESSAGE`` on stderr, the error's exit code."""

    def __init__(self, err: IterplanError):
        super().__init__(str(err))
        self.exit_code = err.exit_code

    def show(self, file=None) -> None:
        """Print the message alone: the location, if any, is already in it."""
        click.echo(f"error: {self.format_message()}", err=True)


@contextmanager
def exit_codes():
    """Turn an ``IterplanError`` raised inside into its message and exit code (the one place)."""
    try:
        yield
    except IterplanError as err:
        raise ReportedError(err) from None


class Command(click.Command):
    """A click command that ends on an ``IterplanError`` with its message and exit code."""

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command, mapping the errors a user can act on to exit codes."""
        with exit_codes():
            return super().invoke(ctx)


def load_for_run(target, rundir, controller_file=None, allow_hooks: bool = False):
    """(plan, controller) for ``sim`` and ``fly``, the loader's notes on stderr.

    A target that cannot be run is the loader's ``PrepareError``, an
    ``InputError``: exit code 2 through the mapping above."""
    from iterplan.loader import load_mission

    plan, controller, notes = load_mission(target, rundir, controller_file, allow_hooks)
    for n in notes:
        click.echo(n, err=True)
    return plan, controller
