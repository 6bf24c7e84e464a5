"""One error hierarchy for every stage, with its exit code and optional location.

Every error a user can act on derives from ``IterplanError``. It carries the
exit code the command line ends with (``iterplan.cli`` maps it in one place)
and, where there is one, the file, line, column and document path it is about:

    IterplanError                      exit code, file:line:column: message (at path)
    +-- InputError            2        bad input: task, spec, plan, controller, journal, option
    |   +-- (TaskError, FspError, PlanError, JournalError, SetupError, ...)
    +-- UnrealizableError     1        a verdict, not a crash: the goal that fails
    +-- MissionError          1        the mission stopped in flight, the aircraft in its safe state

This module sits at the bottom of the stack (``runtime``), so the compiler and
the application derive their errors from it without importing upwards.
"""

from __future__ import annotations


class IterplanError(Exception):
    """An error a user can act on: a message, an exit code, and where, if known."""

    exit_code = 2

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 column: int | None = None, path: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.path = path

    @property
    def located(self) -> bool:
        """True when the error names a file (and maybe a line)."""
        return self.file is not None

    def __str__(self) -> str:
        if self.file is None and self.line is None:
            where = ""
        else:
            where = self.file or "<input>"
            if self.line is not None:
                where += f":{self.line}"
                if self.column is not None:
                    where += f":{self.column}"
            where += ": "
        at = f" (at {self.path})" if self.path else ""
        return f"{where}{self.message}{at}"


class InputError(IterplanError):
    """Bad input of any kind: nothing ran (exit code 2)."""

    exit_code = 2


class UnrealizableError(IterplanError):
    """The spec has no controller (exit code 1): a verdict, not a crash."""

    exit_code = 1


class MissionError(IterplanError):
    """The mission started and stopped before its end (exit code 1)."""

    exit_code = 1
