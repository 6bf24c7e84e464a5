"""The one exception the FSP front end raises."""

from __future__ import annotations

from runtime.errors import InputError


class FspError(InputError):
    """A spec that is wrong, or that iterplan does not support (exit code 2).

    ``str()`` is ``file:line:col: message`` so that editors can jump to it.
    """

    def __init__(self, message: str, line: int | None = None, column: int | None = None,
                 filename: str = "<spec>"):
        super().__init__(message, file=filename, line=line, column=column)
        self.filename = filename

    def __str__(self) -> str:
        where = self.filename
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.message}"


def error_at(node, message: str, filename: str = "<spec>") -> FspError:
    """An FspError positioned at a syntax Tree or Token (or nowhere if unknown)."""
    line = getattr(node, "line", None)
    column = getattr(node, "column", None)
    meta = getattr(node, "meta", None)
    if line is None and meta is not None and not getattr(meta, "empty", True):
        line, column = meta.line, meta.column
    return FspError(message, line, column, filename)
