"""Real ArduPlane SITL for the tests: start one instance, talk to it on loopback, kill it.

``$ITERPLAN_SITL`` names the directory holding ArduPilot's ``start`` script (``.ci/run`` sets it
when the shared SITL folder exists beside the repository); without it the SITL tests skip and say why.

Each :class:`Sitl` runs on its own ``--instance`` number and a fresh ``--workdir``. Where the
kernel lets us (``unshare -n`` and ``nsenter``, as root), it runs in a network namespace of its
own with only ``lo`` up, so its ports (which ArduPilot binds on 0.0.0.0) are reachable by
nothing else on the machine and never collide with another test's or another user's SITL; the
commands a test runs against it (:meth:`Sitl.run`, :meth:`Sitl.popen`) and the sockets it opens
(:meth:`Sitl.in_netns`) join that namespace. Otherwise it runs on the host's loopback and
the instance number is one whose ports are free. ``stop()`` deletes ArduPilot's dataflash logs
unless ``$ITERPLAN_SITL_KEEP_LOGS`` is set.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

from lossy_link import new_parser

ENV = "ITERPLAN_SITL"
CLONE_NEWNET = 0x40000000


def sitl_dir() -> Path | None:
    """The directory holding ``start``, or None."""
    value = os.environ.get(ENV)
    return Path(value) if value else None


def skip_reason() -> str | None:
    """Why the SITL tests cannot run here, or None when they can."""
    d = sitl_dir()
    if d is None:
        return f"real SITL tests need ${ENV} (the directory of ArduPilot's SITL `start` script; .ci/run sets it)"
    if not (d / "start").is_file() or not os.access(d / "start", os.X_OK):
        return f"${ENV}={d} holds no executable `start` script"
    return None


def can_isolate() -> bool:
    """True if a network namespace with lo up can be made and entered here."""
    if not shutil.which("unshare") or not shutil.which("nsenter") or not shutil.which("ip"):
        return False
    try:
        r = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up"], capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def _ports_free(instance: int) -> bool:
    for port in (5760 + 10 * instance, 5762 + 10 * instance, 5763 + 10 * instance):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("0.0.0.0", port))
            except OSError:
                return False
    return True


_instance_lock = threading.Lock()
_next_instance = [10 + (os.getpid() % 40)]


def next_instance(isolated: bool) -> int:
    """A fresh instance number (one whose ports are free when on the host's loopback)."""
    with _instance_lock:
        for _ in range(200):
            n = _next_instance[0]
            _next_instance[0] = 10 + (n - 9) % 90
            if isolated or _ports_free(n):
                return n
    raise RuntimeError("no SITL instance with free ports")


class Sitl:
    """One ArduPlane SITL: ``start()``, ``url``, ``run``/``popen`` in its network, ``stop()``."""

    def __init__(self, workdir: Path, *, home=(-35.3650, 149.1630, 584.0, 90.0), speedup: float = 20.0,
                 params=(), instance: int | None = None, isolate: bool | None = None):
        self.dir = sitl_dir()
        self.workdir = Path(workdir)
        self.home, self.speedup, self.params = home, speedup, list(params)
        self.isolated = can_isolate() if isolate is None else isolate
        self.instance = next_instance(self.isolated) if instance is None else instance
        self.port = 5760 + 10 * self.instance
        self.holder = None   # the process whose network namespace SITL and its clients share
        self.pid = None

    @property
    def url(self) -> str:
        """The SERIAL0 connection string (loopback)."""
        return f"tcp:127.0.0.1:{self.port}"

    def extra_url(self, serial: int = 1) -> str:
        """SERIAL1 (5762 + 10 N) or SERIAL2 (5763 + 10 N): a second ground station."""
        return f"tcp:127.0.0.1:{self.port + 1 + serial}"

    def _prefix(self) -> list[str]:
        return ["nsenter", "-t", str(self.holder.pid), "-n"] if self.holder is not None else []

    def start(self, timeout: float = 30.0) -> Sitl:
        """Start SITL (it boots when the first client connects to SERIAL0); wait until it listens."""
        self.workdir.mkdir(parents=True, exist_ok=True)
        if self.isolated:
            self.holder = subprocess.Popen(["unshare", "-n", "sh", "-c", "ip link set lo up && exec sleep 100000"],
                                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self._wait(lambda: self._lo_up(), 10.0, "the network namespace")
        home = ",".join(f"{v:g}" if i > 1 else f"{v:.7f}" for i, v in enumerate(self.home))
        cmd = [str(self.dir / "start"), "--instance", str(self.instance), "--home", home,
               "--speedup", f"{self.speedup:g}", "--workdir", str(self.workdir)]
        for p in self.params:
            cmd += ["--param", str(p)]
        out = subprocess.run(self._prefix() + cmd, capture_output=True, text=True, timeout=30)
        if out.returncode != 0 or not out.stdout.strip().isdigit():
            self.stop()
            raise RuntimeError(f"SITL start failed: {out.stderr.strip()}")
        self.pid = int(out.stdout.strip())
        log = self.workdir / "sitl.log"
        try:
            self._wait(lambda: "Waiting for connection" in self._log(log) or not self.alive(), timeout,
                       "SITL's SERIAL0 port")
        except TimeoutError:
            self.stop()
            raise
        if not self.alive():
            text = self._log(log)
            self.stop()
            raise RuntimeError(f"SITL exited at start: {text[-500:]}")
        return self

    def _lo_up(self) -> bool:
        # the holder must have entered its own namespace first (right after Popen it is still ours)
        try:
            if os.readlink(f"/proc/{self.holder.pid}/ns/net") == os.readlink("/proc/self/ns/net"):
                return False
        except OSError:
            return False
        r = subprocess.run(self._prefix() + ["ip", "-o", "link", "show", "lo"], capture_output=True, text=True)
        return r.returncode == 0 and "UP" in r.stdout

    @staticmethod
    def _log(path: Path) -> str:
        try:
            return path.read_text(errors="replace")
        except OSError:
            return ""

    @staticmethod
    def _wait(cond, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} within {timeout:g} s")
            time.sleep(0.05)

    def alive(self) -> bool:
        """True while the SITL process runs (a zombie counts as gone)."""
        if self.pid is None:
            return False
        try:
            with open(f"/proc/{self.pid}/stat") as fh:
                return fh.read().split(")")[-1].split()[0] != "Z"
        except OSError:
            return False

    def run(self, args, timeout: float = 600.0, **kw) -> subprocess.CompletedProcess:
        """Run a command in SITL's network; return the finished process (text output captured)."""
        return subprocess.run(self._prefix() + [str(a) for a in args], capture_output=True, text=True,
                              timeout=timeout, **kw)

    def popen(self, args, **kw) -> subprocess.Popen:
        """Start a command in SITL's network."""
        return subprocess.Popen(self._prefix() + [str(a) for a in args], **kw)

    def in_netns(self, fn):
        """``fn()`` called on a thread inside SITL's network namespace (its sockets stay there)."""
        if self.holder is None:
            return fn()
        box = {}

        def target():
            try:
                libc = ctypes.CDLL(None, use_errno=True)
                fd = os.open(f"/proc/{self.holder.pid}/ns/net", os.O_RDONLY)
                try:
                    if libc.setns(fd, CLONE_NEWNET) != 0:
                        raise OSError(ctypes.get_errno(), "setns failed")
                finally:
                    os.close(fd)
                box["value"] = fn()
            except BaseException as err:  # handed to the caller's thread
                box["error"] = err
        t = threading.Thread(target=target, daemon=True)
        t.start()
        t.join()
        if "error" in box:
            raise box["error"]
        return box["value"]

    def stop(self) -> None:
        """Kill SITL (by its own PID) and the namespace holder; wait until both are gone."""
        if self.pid is not None and self.alive():
            try:
                os.kill(self.pid, signal.SIGTERM)
                self._wait(lambda: not self.alive(), 10.0, "SITL exit")
            except (ProcessLookupError, TimeoutError):
                try:
                    os.kill(self.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        if self.holder is not None:
            self.holder.kill()
            self.holder.wait(10)
            self.holder = None
        # ArduPilot's dataflash logs (LOG_BITMASK 65535 in plane.parm) run to tens of MB a flight;
        # sitl.log, eeprom.bin and the run's own outputs stay
        if not os.environ.get("ITERPLAN_SITL_KEEP_LOGS"):
            shutil.rmtree(self.workdir / "logs", ignore_errors=True)



class Companion:
    """A second ground station on SITL's SERIAL1: boots the autopilot, waits until it could arm, and
    stands by as the safety pilot (mode switches, parameters such as SIM_BATT_VOLTAGE).

    ``ready()`` connects to SERIAL0 (SITL boots when a client connects there), then to SERIAL1,
    waits for a 3D fix, the EKF origin (GPS_GLOBAL_ORIGIN), HOME_POSITION and SYS_STATUS's
    pre-arm bit healthy, leaves RTL (where a GCS failsafe on the ground leaves the plane: not
    armable) for MANUAL, and frees SERIAL0 for ``iterplan fly``. Its heartbeats (system 255, the
    autopilot's GCS id) keep the GCS failsafe quiet until the vehicle is armed, then it goes silent,
    so link-loss tests see the autopilot's own failsafe. ``times`` holds the vehicle time (s since
    boot) at which each was first seen. ``iterplan fly`` now does this waiting itself
    (runtime/mavlink/readiness.py); the flight tests only ``attach`` a silent safety pilot.
    """

    def __init__(self, sitl: Sitl, component: int = 191):
        from pymavlink import mavutil


        self.sitl, self.component, self.mavutil = sitl, component, mavutil
        self.mav = mavutil.mavlink
        self.times: dict = {}
        self.texts: list = []
        self.mode = None
        self.armed = False
        self.tboot = 0.0
        self.silent_when_armed = True
        self.silent = False
        self.keep_armable = True
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self.conn = None
        # the autopilot counts heartbeats in its own time: at speed-up K, every 0.3/K wall seconds
        # stays well inside FS_SHORT_TIMEOUT (1.5 s) and FS_LONG_TIMEOUT (5 s)
        self.period = 0.3 / max(1.0, sitl.speedup)

    def _open(self, url: str, timeout: float = 30.0):
        from runtime.mavlink.link import use_mavlink2

        deadline = time.monotonic() + timeout
        while True:
            try:
                conn = self.sitl.in_netns(lambda: self.mavutil.mavlink_connection(
                    url, source_system=255, source_component=self.component, autoreconnect=False))
                use_mavlink2(conn)
                return conn
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            self.tboot = msg.time_boot_ms / 1000.0
        t = self.tboot
        if kind == "HEARTBEAT" and msg.get_srcSystem() == 1 and msg.type != self.mav.MAV_TYPE_GCS:
            self.times.setdefault("heartbeat", t)
            self.mode = msg.custom_mode
            self.armed = bool(msg.base_mode & self.mav.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "STATUSTEXT":
            self.texts.append((t, msg.text))
        elif kind == "GPS_RAW_INT" and msg.fix_type >= 3:
            self.times.setdefault("fix", t)
        elif kind == "GPS_GLOBAL_ORIGIN":
            self.times.setdefault("origin", t)
        elif kind == "HOME_POSITION":
            self.times.setdefault("home", t)
            self.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3)
        elif kind == "SYS_STATUS" and msg.onboard_control_sensors_health & self.mav.MAV_SYS_STATUS_PREARM_CHECK:
            self.times.setdefault("prearm", t)

    def _pump(self, conn, timeout: float) -> None:
        msg = conn.recv_match(blocking=True, timeout=timeout)
        while msg is not None:
            self._handle(msg)
            msg = conn.recv_match(blocking=False)

    def _beat(self, conn) -> None:
        with self._lock:
            conn.mav.heartbeat_send(self.mav.MAV_TYPE_GCS, self.mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def ready(self, timeout: float = 120.0) -> Companion:
        """Boot SITL through SERIAL0, move to SERIAL1, wait until it could arm (see the class)."""
        boot = self._open(self.sitl.url)
        deadline = time.monotonic() + timeout
        try:
            self._beat(boot)
            while "heartbeat" not in self.times:
                if time.monotonic() > deadline:
                    raise TimeoutError("no heartbeat from SITL")
                self._pump(boot, 0.2)
                self._beat(boot)
            self.conn = self._open(self.sitl.extra_url(1))
            self._beat(self.conn)
            self.conn.mav.request_data_stream_send(1, 1, self.mav.MAV_DATA_STREAM_ALL, 4, 1)
            last, last_cmd = 0.0, 0.0
            while not (all(k in self.times for k in ("fix", "origin", "home", "prearm"))
                       and self.mode not in (None, 11)):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"SITL not ready to arm within {timeout:g} s: saw {sorted(self.times)}, "
                                       f"mode {self.mode}, last texts {self.texts[-5:]}")
                if time.monotonic() - last > self.period:
                    last = time.monotonic()
                    self._beat(boot)
                    self._beat(self.conn)
                if time.monotonic() - last_cmd > 0.5:
                    last_cmd = time.monotonic()
                    if "home" not in self.times:
                        self.command(self.mav.MAV_CMD_REQUEST_MESSAGE, self.mav.MAVLINK_MSG_ID_HOME_POSITION)
                    if self.mode == 11:   # RTL fails the pre-arm checks: leave it first
                        self.set_mode(0)
                self._pump(boot, 0.0)
                self._pump(self.conn, self.period / 2)
        finally:
            boot.close()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()
        return self

    def attach(self, timeout: float = 300.0) -> Companion:
        """A silent safety pilot only: on SERIAL1 once ``iterplan fly`` has booted SITL through SERIAL0.

        No readiness wait and no heartbeats (``iterplan fly`` waits until the autopilot is ready and
        is its only GCS): it watches the mode and switches modes or sets parameters when told.
        """
        self.silent, self.keep_armable = True, False

        def connect_then_loop():
            try:
                self.conn = self._open(self.sitl.extra_url(1), timeout)
            except OSError:
                return
            self._loop()
        self._thread = threading.Thread(target=connect_then_loop, daemon=True)
        self._thread.start()
        return self

    def _loop(self) -> None:
        last, last_cmd, was_armed = 0.0, 0.0, False
        while not self._stop.is_set():
            was_armed = was_armed or self.armed
            if time.monotonic() - last > self.period and not self.silent and not (
                    self.armed and self.silent_when_armed):
                last = time.monotonic()
                self._beat(self.conn)
            # until the flight starts, a ground GCS failsafe (heartbeats starved on a loaded machine
            # count in vehicle time) leaves the plane in RTL, which cannot arm: put it back
            if not was_armed and self.keep_armable and self.mode == 11 and time.monotonic() - last_cmd > 0.5:
                last_cmd = time.monotonic()
                self.set_mode(0)
            try:
                self._pump(self.conn, self.period / 2)
            except OSError:
                return

    def command(self, command: int, *params) -> None:
        """COMMAND_LONG to the autopilot (no wait for the ACK)."""
        if self.conn is None:
            raise RuntimeError("the companion is not connected (yet)")
        p = list(params) + [0.0] * (7 - len(params))
        with self._lock:
            self.conn.mav.command_long_send(1, 1, command, 0, *p)

    def set_mode(self, mode: int) -> None:
        """Switch the flight mode, as a safety pilot's ground station does."""
        self.command(self.mav.MAV_CMD_DO_SET_MODE, self.mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET (no read-back): e.g. SIM_BATT_VOLTAGE for a low battery."""
        with self._lock:
            self.conn.mav.param_set_send(1, 1, name.encode(), float(value), self.mav.MAV_PARAM_TYPE_REAL32)

    def wait(self, cond, timeout: float = 120.0, what: str = "the condition") -> None:
        """Wait (wall seconds) until ``cond()``, from the tests' thread."""
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} within {timeout:g} s")
            time.sleep(0.05)

    def close(self) -> None:
        """Stop and close."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
        if self.conn is not None:
            self.conn.close()


class TcpRelay:
    """A TCP relay client <-> SITL's SERIAL0 that can drop everything for a while (a radio link loss).

    ``port`` is where ``iterplan fly --connect tcp:127.0.0.1:PORT`` goes; while ``cut`` is set,
    bytes both ways are read and thrown away, as a radio out of range loses them. With a
    ``mangler`` (tests/lossy_link.py) the stream is cut into MAVLink frames and the mangler drops
    or repeats chosen ones, both ways.
    """

    def __init__(self, sitl: Sitl, mangler=None):
        self.sitl = sitl
        self.cut = False
        self.mangler = mangler
        self._stop = threading.Event()

        def listen():
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(("127.0.0.1", 0))
            s.listen(1)
            return s
        self.server = sitl.in_netns(listen)
        self.port = self.server.getsockname()[1]
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import select

        self.server.settimeout(0.2)
        client = None
        while client is None and not self._stop.is_set():
            try:
                client, _ = self.server.accept()
            except TimeoutError:
                continue
        if client is None:
            return
        up = self.sitl.in_netns(lambda: socket.create_connection(("127.0.0.1", self.sitl.port), timeout=10))
        pairs = {client: up, up: client}
        direction = {client: "up", up: "down"}
        parsers = {client: new_parser(), up: new_parser()}
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select(list(pairs), [], [], 0.05)
                for s in ready:
                    data = s.recv(65536)
                    if not data:
                        return
                    if self.mangler is not None:
                        data = self.mangler.forward(parsers[s], data, direction[s])
                    if not self.cut and data:
                        pairs[s].sendall(data)
        except OSError:
            return
        finally:
            client.close()
            up.close()

    def close(self) -> None:
        """Stop relaying."""
        self._stop.set()
        self._thread.join(5)
        self.server.close()
