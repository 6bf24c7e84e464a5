"""Errors a user can act on: where in which file, what was expected.

Every bad input ends in a ``TaskError`` (or the FSP front end's ``FspError``);
the CLI prints ``str(err)`` and exits with code 2, never a traceback.
"""

from __future__ import annotations


class TaskError(Exception):
    """A problem in a task file, located by file, line, column and document path."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 column: int | None = None, path: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.path = path

    def __str__(self) -> str:
        where = self.file or "<task>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        at = f" (at {self.path})" if self.path else ""
        return f"{where}: {self.message}{at}"
