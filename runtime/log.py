"""The mission log: one JSON object per line, written as it happens, flushed at least twice a second.

``events.jsonl`` holds every plan event (time, label, controller states,
location, pose), bulk skips as one line each (count, first and last location),
and errors.

Flushing: a simulated cover of 10^6 cells writes eight lines per visit, millions
a minute, and a flush per line (a system call each) was a good part of its time.
Lines go into the file's buffer and reach the disk when it fills, every
``FLUSH_EVERY`` seconds (a daemon thread flushes what was written since: a
burst of events followed by a long wait is on disk within that time too), on
``flush()`` (the journal flushes before it records the log's size), on
``close()`` and at interpreter exit. A kill loses at most the last
``FLUSH_EVERY`` seconds of lines; ``flush_every=0`` flushes every line.
"""

from __future__ import annotations

import atexit
import json
import math
import threading
from pathlib import Path

#: Most seconds a written line waits in the buffer before it is flushed to the file.
FLUSH_EVERY = 0.5

# One encoder for every line: json.dumps with separators builds a new JSONEncoder per call.
_ENCODE = json.JSONEncoder(separators=(",", ":")).encode
_LOC_KEYS = ("index", "row", "col")


class EventLog:
    """Append-only JSON-lines log of a mission."""

    def __init__(self, path: str | Path, pose_fn=None, *, flush_every: float = FLUSH_EVERY):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.flush_every = float(flush_every)
        self._fh = open(self.path, "a", encoding="utf-8", buffering=1 << 16)
        self.pose_fn = pose_fn
        self._labels: dict[str, str] = {}   # label -> its JSON text
        self._lock = threading.Lock()
        self._dirty = False
        self._error: OSError | None = None   # a failed background flush, raised at the next write
        self._stop = threading.Event()
        self._flusher = None
        if self.flush_every > 0:
            self._flusher = threading.Thread(target=self._flush_loop, name="events.jsonl flusher", daemon=True)
            self._flusher.start()
        atexit.register(self.close)

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_every):
            try:
                self.flush()
            except OSError as err:  # a full disk: the mission learns it at its next line
                self._error = err

    def _write(self, record: dict) -> None:
        if self.pose_fn is not None:
            record["pose"] = self.pose_fn()
        self._put(_ENCODE(record) + "\n")

    def _put(self, line: str) -> None:
        with self._lock:
            if self._error is not None:
                err, self._error = self._error, None
                raise err
            self._fh.write(line)
            if self._flusher is None:
                self._fh.flush()
            else:
                self._dirty = True

    def flush(self) -> None:
        """Write what is buffered to the file now."""
        with self._lock:
            if self._dirty and not self._fh.closed:
                self._dirty = False
                self._fh.flush()

    def event(self, t: float, label: str, src: int, dst: int, where: dict | None) -> None:
        """One plan event."""
        t = round(t, 3)
        line = self._event_line(t, label, src, dst, where)
        if line is None:
            self._write({"t": t, "label": label, "from": src, "to": dst, "loc": where})
        else:
            self._put(line)

    def _event_line(self, t, label, src, dst, where) -> str | None:
        """The line ``_write`` would make of an event, formatted directly (a few times faster), or
        None for anything but the usual types (finite float time, int states, the layer's
        ``location_info`` dict or None): those take the encoder."""
        if type(t) is not float or not math.isfinite(t) or type(src) is not int or type(dst) is not int:
            return None
        if where is None:
            loc = "null"
        elif type(where) is dict and tuple(where) == _LOC_KEYS:
            i, r, c = where["index"], where["row"], where["col"]
            if type(i) is not int or type(r) is not int or type(c) is not int:
                return None
            loc = f'{{"index":{i},"row":{r},"col":{c}}}'
        else:
            return None
        lab = self._labels.get(label)
        if lab is None:
            if type(label) is not str:
                return None
            lab = self._labels[label] = _ENCODE(label)
        head = f'{{"t":{t!r},"label":{lab},"from":{src},"to":{dst},"loc":{loc}'
        if self.pose_fn is None:
            return head + "}\n"
        pose_text = getattr(self.pose_fn, "text", None)
        pose = pose_text() if pose_text is not None else _ENCODE(self.pose_fn())
        return f'{head},"pose":{pose}}}\n'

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
        """Flush and close the file (again: nothing)."""
        self._stop.set()
        if self._flusher is not None and self._flusher is not threading.current_thread():
            self._flusher.join()
        with self._lock:
            if not self._fh.closed:
                self._fh.close()
        atexit.unregister(self.close)


class PoseRecorder:
    """The ``pose`` of each log line, [lat, lon, alt, bearing], computed once per pose.

    Most lines of a step follow one another at the same pose (the plan's
    instantaneous labels between two vehicle steps), and the lat/lon conversion
    is most of a line's cost: the last pose's record is kept and reused.
    """

    def __init__(self, latlon, vehicle):
        self.latlon = latlon
        self.vehicle = vehicle
        self._key = None
        self._record = None
        self._text: str | None = None

    def _current(self) -> None:
        v = self.vehicle
        p = v.pose()
        key = (p.x, p.y, v.altitude, p.heading)
        if key != self._key:
            self._key, self._record = key, pose_record(self.latlon, *key)
            self._text = None

    def __call__(self) -> list:
        """The record of the vehicle's pose now."""
        self._current()
        return list(self._record)  # a fresh list: a line's record is never shared

    def text(self) -> str:
        """The record's JSON text, as the log's encoder writes it."""
        self._current()
        if self._text is None:
            self._text = _ENCODE(self._record)
        return self._text


def pose_record(latlon, x: float, y: float, alt: float, heading: float) -> list:
    """[lat, lon, alt, bearing] for the log."""
    lat, lon = latlon(x, y)
    return [round(float(lat), 7), round(float(lon), 7), round(float(alt), 1),
            round((90.0 - math.degrees(heading)) % 360.0, 1)]
