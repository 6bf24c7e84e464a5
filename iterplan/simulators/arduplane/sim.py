"""ArduPlaneSimulator: the simulated ArduPlane on a MAVLink endpoint, with its own clock.

One loop advances vehicle time in fixed steps and sleeps (in ``select`` on the
socket, so input is handled at once) so that vehicle time runs ``speedup``
times faster than wall time.  If the host cannot keep up, vehicle time slips
rather than bursting to catch up.  ``speedup=math.inf`` never sleeps.
"""

from __future__ import annotations

import math
import threading
import time

from .autopilot import Autopilot
from .link import Link
from .params import Params

DEFAULT_HOME = (-35.363262, 149.165237, 584.0, 353.0)  # ArduPilot SITL's CMAC field


def parse_home(text: str) -> tuple[float, float, float, float]:
    """``LAT,LON,ALT,HDG`` (ALT metres MSL, HDG degrees; the last two optional) to a tuple."""
    parts = [float(v) for v in text.split(",")]
    if len(parts) < 2 or len(parts) > 4:
        raise ValueError("home must be LAT,LON[,ALT[,HDG]]")
    lat, lon = parts[0], parts[1]
    alt = parts[2] if len(parts) > 2 else 0.0
    hdg = parts[3] if len(parts) > 3 else 0.0
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ValueError("home latitude/longitude out of range")
    return lat, lon, alt, hdg


def normalise_home(home) -> tuple[float, float, float, float]:
    """Home as (lat, lon, alt, hdg) from a ``LAT,LON[,ALT[,HDG]]`` string or a 2- to 4-sequence."""
    if isinstance(home, str):
        return parse_home(home)
    values = [float(v) for v in home]
    return parse_home(",".join(repr(v) for v in values))


class ArduPlaneSimulator:
    """A simulated ArduPlane reachable over MAVLink.

    ``listen`` is a connection string (see :mod:`iterplan.simulators.arduplane.link`); port 0
    picks a free port, reported by :attr:`port`.  ``speedup`` scales vehicle time
    against wall time (``math.inf``: as fast as possible).  ``home`` = (lat, lon,
    alt MSL, runway heading deg), or a ``"LAT,LON,ALT,HDG"`` string.
    ``params`` overrides parameter defaults; ``legacy_firmware`` emulates an
    ArduPlane older than 4.5 (TRIM_ARSPD_CM instead of AIRSPEED_CRUISE).
    """

    def __init__(self, listen: str = "udp:127.0.0.1:14550", speedup: float = 1.0, home=DEFAULT_HOME, *,
                 params: dict | None = None, legacy_firmware: bool = False, refuse_arming: bool = False,
                 low_battery: bool = False, gps_warmup: float = 5.0, dt: float = 0.05, model_factory=None):
        if not speedup > 0:
            raise ValueError("speedup must be positive")
        self.speedup = float(speedup)
        self.dt = float(dt)
        self.home = normalise_home(home)
        table = Params(legacy_firmware=legacy_firmware, overrides=params)
        self.link = Link(listen, sysid=int(table["SYSID_THISMAV"]))
        table.set("SIM_SPEEDUP", self.speedup if math.isfinite(self.speedup) else 0.0)
        self.autopilot = Autopilot(self.home, self.link.send, params=table, gps_warmup=gps_warmup,
                                   refuse_arming=refuse_arming, low_battery=low_battery,
                                   model_factory=model_factory, on_sysid=self.link.set_sysid)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()  # the loop and API calls from other threads
        self.error: BaseException | None = None

    @property
    def port(self) -> int:
        """The bound (udp/tcp listen) or destination (udpout) port."""
        return self.link.port

    @property
    def address(self) -> str:
        """Connection string with the actual port, e.g. ``udp:127.0.0.1:40123``."""
        return self.link.address

    @property
    def time(self) -> float:
        """Vehicle time, seconds since boot."""
        return self.autopilot.t

    def describe(self) -> str:
        """The one-line ready message."""
        lat, lon, alt, hdg = self.home
        return (f"iterplan sim-vehicle: ArduPlane simulator listening on {self.address}, "
                f"home {lat:.6f},{lon:.6f},{alt:g},{hdg:g}, speed-up {self.speedup:g}")

    def start(self) -> ArduPlaneSimulator:
        """Run the simulation loop in a background (daemon) thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run_safely, name="mavsim", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop and close the endpoint."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self.link.close()

    def __enter__(self) -> ArduPlaneSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def call(self, fn, *args, **kwargs):
        """Run ``fn(autopilot, ...)`` between two steps of the loop (thread-safe)."""
        with self._lock:
            return fn(self.autopilot, *args, **kwargs)

    def force_low_battery(self, low: bool = True) -> None:
        """Force the battery voltage low (or release it)."""
        self.call(lambda ap: ap.force_low_battery(low))

    def run(self) -> None:
        """Run the loop in this thread until :meth:`stop` (or KeyboardInterrupt)."""
        ap, link, dt = self.autopilot, self.link, self.dt
        fast = not math.isfinite(self.speedup)
        wall0, veh0 = time.monotonic(), ap.t
        while not self._stop.is_set():
            wanted = ap.params["SIM_SPEEDUP"]  # SITL lets a GCS change the speed-up in flight
            if wanted != (0.0 if fast else self.speedup) and wanted >= 0:
                self.speedup = wanted if wanted > 0 else math.inf
                fast = not math.isfinite(self.speedup)
                wall0, veh0 = time.monotonic(), ap.t
            if fast:
                timeout = 0.0
            else:
                due = wall0 + (ap.t + dt - veh0) / self.speedup
                timeout = due - time.monotonic()
            msgs = link.poll(timeout if timeout > 0 else 0.0)
            with self._lock:
                for msg in msgs:
                    ap.handle(msg)
                if fast:
                    ap.step(dt)
                    continue
                now = time.monotonic()
                if now + 1e-4 >= due:
                    ap.step(dt)
                    if now - due > 0.5:  # fell behind: let vehicle time slip instead of bursting
                        wall0, veh0 = now, ap.t

    def _run_safely(self) -> None:
        try:
            self.run()
        except BaseException as exc:  # keep it for the owner; a dead thread would only go silent
            self.error = exc
            raise
