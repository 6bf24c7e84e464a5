"""The mission log: one JSON object per line, written and flushed as it happens.

``events.jsonl`` holds every plan event (time, label, controller states,
location, pose), bulk skips as one line each (count, first and last location),
and errors. It is flushed line by line so that a crash or a kill loses nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path


class EventLog:
    """Append-only JSON-lines log of a mission."""

    def __init__(self, path: str | Path, pose_fn=None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "a", encoding="utf-8", buffering=1)  # line-buffered
        self.pose_fn = pose_fn

    def _write(self, record: dict) -> None:
        if self.pose_fn is not None:
            record["pose"] = self.pose_fn()
        self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._fh.flush()

    def event(self, t: float, label: str, src: int, dst: int, where: dict | None) -> None:
        """One plan event."""
        self._write({"t": round(t, 3), "label": label, "from": src, "to": dst, "loc": where})

    def skip(self, t: float, state: int, count: int, first, last, labels) -> None:
        """A bulk skip of ``count`` locations round the loop at ``state``."""
        self._write({"t": round(t, 3), "skip": count, "state": state, "first": first, "last": last,
                     "round": list(labels)})

    def note(self, t: float, **fields) -> None:
        """Anything else worth keeping (start, end, messages)."""
        self._write({"t": round(t, 3), **fields})

    def error(self, t: float, message: str, state: int) -> None:
        """The mission stopped on an error."""
        self._write({"t": round(t, 3), "error": message, "state": state})

    def close(self) -> None:
        """Close the file (it is already flushed)."""
        self._fh.close()


def pose_record(latlon, x: float, y: float, alt: float, heading: float) -> list:
    """[lat, lon, alt, bearing] for the log."""
    lat, lon = latlon(x, y)
    return [round(float(lat), 7), round(float(lon), 7), round(float(alt), 1),
            round((90.0 - math.degrees(heading)) % 360.0, 1)]
