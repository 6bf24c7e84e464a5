"""Reading input files safely: regular files only, with a size limit, never a hang.

Every file a user names (a task, a GeoJSON polygon, a spec, a plan, a controller,
a journal) is read through ``read_text``: a FIFO, a device (``/dev/zero``), a
directory or a socket is refused before any byte is read (the file is opened
non-blocking, so opening a FIFO with no writer cannot hang), and at most
``limit`` bytes are read, so a huge file costs neither the time nor the memory
of reading it. The limits are documented in the README and can be raised with
environment variables (``limit_from_env``).
"""

from __future__ import annotations

import os
import stat

from .errors import InputError

MIB = 1024 * 1024


def limit_from_env(name: str, default: int) -> int:
    """The integer in environment variable ``name`` (a user's override of a cap), else ``default``."""
    raw = os.environ.get(name)
    if raw is None or raw.strip() == "":
        return default
    try:
        value = int(float(raw))
    except ValueError:
        raise InputError(f"environment variable {name}={raw!r}: expected a positive integer") from None
    if value <= 0:
        raise InputError(f"environment variable {name}={raw!r}: expected a positive integer")
    return value


def read_bytes(path, limit: int, what: str = "file", env: str | None = None,
               error: type[InputError] = InputError) -> bytes:
    """The bytes of the regular file ``path``, refused (``error``, naming the file) when it is not a
    regular file or is larger than ``limit`` bytes (``env`` names the variable that raises it)."""
    name = str(path)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise error(f"cannot read the {what}: {err.strerror}", file=name) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"cannot read the {what}: {_kind(st.st_mode)}, expected a regular file", file=name)
        if st.st_size > limit:
            raise error(f"the {what} is {_size(st.st_size)}, larger than the limit of {_size(limit)}"
                        + (f" (set {env} to raise it)" if env else ""), file=name)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > limit:  # the file grew while we read it
                raise error(f"the {what} is larger than the limit of {_size(limit)}"
                            + (f" (set {env} to raise it)" if env else ""), file=name)
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as err:
        raise error(f"cannot read the {what}: {err.strerror}", file=name) from None
    finally:
        os.close(fd)


def read_text(path, limit: int, what: str = "file", env: str | None = None,
              error: type[InputError] = InputError) -> str:
    """``read_bytes`` decoded as UTF-8; text that is not UTF-8 is refused, naming the file."""
    data = read_bytes(path, limit, what, env, error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"the {what} is not UTF-8 text", file=str(path)) from None


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "it is a directory"
    if stat.S_ISFIFO(mode):
        return "it is a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "it is a device"
    if stat.S_ISSOCK(mode):
        return "it is a socket"
    return "it is not a regular file"


def _size(n: int) -> str:
    return f"{n / MIB:.1f} MiB" if n >= MIB else f"{n} bytes"
