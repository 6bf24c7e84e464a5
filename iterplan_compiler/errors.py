"""Errors a user can act on: where in which file, what was expected.

Every bad input ends in a ``TaskError`` (or the FSP front end's ``FspError``);
the CLI prints ``str(err)`` and exits with code 2, never a traceback.
"""

from __future__ import annotations

from runtime.errors import InputError


class TaskError(InputError):
    """A problem in a task file, located by file, line, column and document path."""

    def __str__(self) -> str:
        where = self.file or "<task>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        at = f" (at {self.path})" if self.path else ""
        return f"{where}: {self.message}{at}"
