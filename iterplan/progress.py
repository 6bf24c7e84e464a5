"""The one live progress display of ``iterplan sim`` and ``iterplan fly``, on stderr.

On a terminal one line is redrawn in place a few times a second; into a log
(``fly`` only) a line is written every few seconds. A simulation shows a bar of
the locations done; a flight shows the aircraft (mode, position, altitude) and
the plan, and is also ticked by the vehicle's receive loop, so it moves while
the plan waits. Messages (``message``) are always written, on lines of their own.
"""

from __future__ import annotations

import sys
import time

WIDTH = 150


class Progress:
    """A progress display for ``total`` locations; ``flight``: the fly command's line (see the module)."""

    def __init__(self, total: int, *, quiet: bool = False, flight: bool = False, every: float | None = None,
                 stream=None):
        self.total, self.quiet, self.flight = total, quiet, flight
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        # a simulation draws only on a terminal; a flight also logs a line now and then
        self.enabled = not quiet and (self.tty or flight)
        if every is None:
            every = (0.25 if self.tty else 5.0) if flight else 0.2
        self.every = every
        self.last = 0.0
        self.interp = None
        self.vehicle = None   # a flight's vehicle, once connected

    @classmethod
    def for_sim(cls, total: int, quiet: bool) -> Progress:
        """``iterplan sim``'s bar."""
        return cls(total, quiet=quiet)

    @classmethod
    def for_flight(cls, total: int, quiet: bool) -> Progress:
        """``iterplan fly``'s line."""
        return cls(total, quiet=quiet, flight=True)

    def __call__(self, interp) -> None:
        """After every interpreter step."""
        self.interp = interp
        self.tick()

    def tick(self) -> None:
        """Redraw, at most every ``every`` seconds."""
        if not self.enabled or (self.flight and self.vehicle is None):
            return
        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        if not self.flight:
            self.stream.write("\r" + self.bar_line())
        elif self.tty:
            self.stream.write("\r" + self.flight_line()[:WIDTH].ljust(WIDTH))
        else:
            self.stream.write("fly: " + self.flight_line() + "\n")
        self.stream.flush()

    def bar_line(self) -> str:
        """Locations done as a bar, mission time, events, photos."""
        interp = self.interp
        done = interp.layer.iterator.done_count
        t = interp.vehicle.now()
        bar = int(30 * done / max(1, self.total))
        return (f"[{'#' * bar}{'.' * (30 - bar)}] {done}/{self.total} locations  "
                f"t={t / 60:6.1f} min  events={interp.events}  photos={len(interp.layer.stats.photos)}")

    def flight_line(self) -> str:
        """Mode, position, altitude, vehicle time; controller state, locations done, photos; a pause."""
        v, interp = self.vehicle, self.interp
        p = v.pose()
        lat, lon = v.latlon(p.x, p.y)
        text = f"{v.mode_name:<7} {lat:.6f},{lon:.6f} {v.altitude:5.0f} m  t={v.now() / 60:5.1f} min"
        if interp is not None:
            text += (f"  state {interp.monitor.state}  locations {interp.layer.iterator.done_count}/{self.total}"
                     f"  photos {len(interp.layer.stats.photos)}")
        if v.paused:
            text += f"  PAUSED ({v.paused})"
        return text

    def message(self, text: str) -> None:
        """A message on a line of its own (the fly command's status)."""
        if self.tty and not self.quiet:
            self.stream.write("\r" + " " * WIDTH + "\r")
        self.stream.write(f"fly: {text}\n")
        self.stream.flush()

    def close(self) -> None:
        """End the redrawn line."""
        if self.tty and self.enabled:
            self.stream.write("\n")
