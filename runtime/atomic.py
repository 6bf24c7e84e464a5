"""Writing outputs so that nothing is ever half-written, and every failure names its path.

A file is written to a temporary file in its own folder and renamed over the
target (``os.replace`` is atomic on POSIX), so a reader, a crash or a full
disk never leaves half a plan, half a controller or half a summary behind.
Every ``OSError`` becomes an ``OutputError`` (exit code 2) naming the path and
what is wrong in words: a read-only folder, a full disk, a file where a folder
should be.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from .errors import InputError


class OutputError(InputError):
    """An output cannot be written (exit code 2): the message names the path."""


def _why(err: OSError) -> str:
    words = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is exceeded",
             errno.EROFS: "the file system is read-only", errno.EACCES: "permission denied",
             errno.EPERM: "permission denied", errno.ENOTDIR: "a file is where a folder should be",
             errno.EEXIST: "a file is where a folder should be", errno.EISDIR: "a folder is where a file should be"}
    return words.get(err.errno, err.strerror or str(err))


def output_error(err: OSError, path, what: str = "write") -> OutputError:
    """The OutputError for ``err`` raised while trying to ``what`` ``path``."""
    return OutputError(f"cannot {what} {path}: {_why(err)}", file=None)


def ensure_dir(path) -> Path:
    """Create folder ``path`` (and its parents) if needed; a failure is an OutputError naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as err:  # a file is there
        raise output_error(err, path, "create the folder") from None
    except OSError as err:
        raise output_error(err, path, "create the folder") from None
    return path


def _write_atomic(path, fill) -> Path:
    """Let ``fill(file)`` write a temporary binary file beside ``path``, then rename it over ``path``:
    a reader sees the old file or the whole new one, never a part (and a failure leaves no temporary)."""
    path = Path(path)
    ensure_dir(path.parent)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb", buffering=1 << 20) as fh:
            fill(fh)
        os.replace(tmp, path)
        tmp = None
    except OSError as err:
        raise output_error(err, path) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return path


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file renamed over it."""
    return _write_atomic(path, lambda fh: fh.write(data))


def write_chunks_atomic(path, chunks) -> Path:
    """Write the strings ``chunks`` (UTF-8, in order) to ``path`` through a temporary file
    renamed over it, so a big output is never held whole in memory."""
    def fill(fh):
        for chunk in chunks:
            fh.write(chunk.encode("utf-8"))

    return _write_atomic(path, fill)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file renamed over it."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def save_figure_atomic(fig, path, **kw) -> Path:
    """``fig.savefig`` into a temporary file renamed over ``path``."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **kw)
    return write_bytes_atomic(path, buf.getvalue())
