"""A small content-addressed cache on disk (``${XDG_CACHE_HOME:-~/.cache}/iterplan/NAME``).

What a short command repeats every time it runs on an unchanged input (lexing and parsing
the rendered spec, validating the task against its JSON Schema) is kept under the
SHA-256 of everything its result depends on, so a hit is exactly what the work would
give. Files are written whole (a temporary file renamed); an unreadable one counts as a
miss. At most ``limit`` entries are kept, the oldest going first. ``ITERPLAN_NO_CACHE=1``
turns every cache off; a read-only or missing home only makes every lookup a miss.
"""

from __future__ import annotations

import hashlib
import os
import tempfile


def digest(*parts: str) -> str:
    """The key of a result that depends on ``parts``."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode("utf-8", "surrogatepass"))
        h.update(b"\0")
    return h.hexdigest()


def user_cache_folder(*parts: str) -> str | None:
    """``${XDG_CACHE_HOME:-~/.cache}/iterplan/PARTS``, made if need be; None where it cannot be."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "iterplan", *parts)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    return folder


class DiskCache:
    """Entries of bytes under one folder of the user's cache."""

    def __init__(self, name: str, limit: int = 256, max_bytes: int = 8 << 20):
        self.name, self.limit, self.max_bytes = name, limit, max_bytes

    def _folder(self) -> str | None:
        if os.environ.get("ITERPLAN_NO_CACHE"):
            return None
        return user_cache_folder(self.name)

    def get(self, key: str) -> bytes | None:
        """The bytes kept under ``key``, or None."""
        folder = self._folder()
        if folder is None:
            return None
        try:
            with open(os.path.join(folder, key), "rb") as fh:
                return fh.read()
        except OSError:
            return None

    def put(self, key: str, data: bytes) -> None:
        """Keep ``data`` under ``key`` (best effort: a full disk is no error)."""
        folder = self._folder()
        if folder is None or len(data) > self.max_bytes:
            return
        try:
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, os.path.join(folder, key))
            self._prune(folder)
        except OSError:
            pass

    def _prune(self, folder: str) -> None:
        entries = [e for e in os.scandir(folder) if not e.name.endswith(".tmp")]
        if len(entries) <= self.limit:
            return
        entries.sort(key=lambda e: e.stat().st_mtime)
        for e in entries[:len(entries) - self.limit]:
            try:
                os.unlink(e.path)
            except OSError:
                pass
