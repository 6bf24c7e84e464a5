"""The MAVLink link to one autopilot: connection, receive loop, our heartbeats, the tlog, the vehicle clock.

Time: the vehicle clock is ``time_boot_ms`` of the vehicle's messages
(unwrapped across reboots), since a SITL runs up to 100x faster than the wall
clock; only the first heartbeat and a silent link are timed by the wall clock
(nothing else ticks then).

Threads: the receive loop runs on the runtime's thread; a small heartbeat
thread only keeps our GCS heartbeats going (in vehicle time) while the plan
computes or writes its outputs, and stops if the receive loop has not run for
``stall_limit`` wall seconds, so that a hung runtime does trigger the
autopilot's failsafe.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from pathlib import Path

from pymavlink import mavutil

from .config import MavlinkConfig, parse_connection
from .errors import ConnectError
from .modes import mavlink


def use_mavlink2(conn) -> None:
    """Speak MAVLink 2 on ``conn`` (mission_type and other MAVLink 2 fields), whatever pymavlink's default."""
    if conn.WIRE_PROTOCOL_VERSION == "2.0":
        return
    old = conn.mav
    conn.mav = mavlink.MAVLink(conn, srcSystem=conn.source_system, srcComponent=conn.source_component)
    conn.mav.robust_parsing = old.robust_parsing
    conn.WIRE_PROTOCOL_VERSION = "2.0"


def heartbeat_advice(rate_hz: float, speedup: float) -> str | None:
    """A warning when a ground station's heartbeat is too rare in the autopilot's time.

    ArduPlane's GCS failsafe counts heartbeats in its own clock: at a SITL speed-up of 10, a 1 Hz
    ground station is heard every 10 s of vehicle time, beyond FS_LONG_TIMEOUT (5 s stock), and the
    failsafe flaps. MAVLink expects a heartbeat at least every second; ask for two.
    """
    if rate_hz <= 0 or speedup <= 0 or speedup / rate_hz <= 1.0:
        return None
    want = math.ceil(2.0 * speedup)
    return (f"the ground station's heartbeat ({rate_hz:g} Hz) comes every {speedup / rate_hz:g} s of the "
            f"autopilot's time at its speed-up of {speedup:g}: its GCS failsafe will trip; "
            f"set heartbeat {want}")


class Link:
    """One connection (``open`` does the I/O, never the constructor)."""

    def __init__(self, connect: str, config: MavlinkConfig, rundir=None):
        self.device, self.baud = parse_connection(connect, config.baud)
        self.connect_string = connect
        self.config = config
        self.rundir = rundir
        self.conn = None
        self.sysid, self.compid = 0, 1
        self.tboot = 0.0             # vehicle time, s
        self._tboot_offset = 0.0
        self.last_rx_wall = time.monotonic()
        self.last_hb_vt = 0.0        # vehicle time of the vehicle's last heartbeat
        self._hb_sent_vt, self._hb_sent_wall = -1e9, 0.0
        self.last_pump_wall = time.monotonic()
        self.rate = 1.0              # vehicle seconds per wall second, measured
        self._rate_mark = (time.monotonic(), 0.0)
        self._flush_wall = 0.0
        self._tlog = None
        self._hb_stop = threading.Event()
        self._hb_thread: threading.Thread | None = None
        self.peer_closed = False      # a TCP peer closed the connection
        self.bad_bytes = 0            # bytes received that were not MAVLink (before the first heartbeat)

    # ---- opening and closing ---------------------------------------------------------------------

    def open(self) -> None:
        """Open the tlog (appended to: a resumed flight keeps one log) and the connection."""
        if self.rundir is not None:
            Path(self.rundir).mkdir(parents=True, exist_ok=True)
            self._tlog = open(Path(self.rundir) / "flight.tlog", "ab")  # noqa: SIM115 -- closed by close()
        cfg = self.config
        try:
            conn = mavutil.mavlink_connection(self.device, baud=self.baud, source_system=cfg.source_system,
                                              source_component=cfg.source_component, autoreconnect=False)
        except Exception as err:  # noqa: BLE001 -- socket and serial errors of every kind
            self.close()
            raise ConnectError(f"cannot open {self.connect_string!r}: {err}") from None
        use_mavlink2(conn)
        self.conn = conn
        if hasattr(conn, "handle_eof"):
            # pymavlink prints "EOF on TCP socket" on every read of a closed TCP link (hundreds of
            # thousands of lines a minute): note it instead; waiting reports it once, flying sees a lost link
            def closed():
                self.peer_closed = True
            conn.handle_eof = conn.handle_disconnect = closed
        conn.mav.set_send_callback(self._log_sent)
        sock = getattr(conn, "port", None)
        if hasattr(sock, "setsockopt"):
            # a 100x SITL sends ~1000 messages a wall second: room for a few seconds of them
            # while the plan computes or writes its outputs, rather than dropped ACKs
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
            except OSError:
                pass
        # Sends come from this thread and the heartbeat thread: serialise them (sequence numbers, socket).
        lock = threading.Lock()
        raw_send = conn.mav.send

        def locked_send(msg, *args, **kwargs):
            with lock:
                raw_send(msg, *args, **kwargs)
        conn.mav.send = locked_send

    def wait_heartbeat(self):
        """The first heartbeat of an autopilot (``heartbeat_timeout`` wall seconds); it becomes the target."""
        timeout = self.config.heartbeat_timeout
        wall0 = time.monotonic()
        while True:
            if self.peer_closed:
                raise self._closed_before_heartbeat()
            if time.monotonic() - wall0 > timeout:
                raise ConnectError(f"no heartbeat from a vehicle in {timeout:g} s{self._junk()}: check the "
                                   "connection string, the cable or the vehicle's MAVLink port")
            try:
                self.send_heartbeat(time.monotonic())
            except (ConnectionResetError, BrokenPipeError, ConnectionAbortedError):
                raise self._closed_before_heartbeat() from None
            self.conn.select(0.2)
            for _ in range(200):
                try:
                    msg = self.conn.recv_msg()
                except (ConnectionResetError, BrokenPipeError, ConnectionAbortedError):
                    # a peer that hangs up with data unread resets rather than closes: the same answer
                    raise self._closed_before_heartbeat() from None
                except (OSError, ConnectionError) as err:
                    raise ConnectError(f"link error: {err}") from None
                if msg is None:
                    break
                if msg.get_type() == "BAD_DATA":
                    self.bad_bytes += len(msg.get_msgbuf() or b"")
                self._log_received(msg)
                if msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS \
                        and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                    self.sysid, self.compid = msg.get_srcSystem(), msg.get_srcComponent()
                    self.conn.target_system, self.conn.target_component = self.sysid, self.compid
                    self.last_rx_wall = time.monotonic()
                    return msg

    def _closed_before_heartbeat(self) -> ConnectError:
        return ConnectError(f"{self.connect_string}: the peer closed the connection before any MAVLink "
                            f"heartbeat{self._junk()}: is it a MAVLink port (SITL: tcp:127.0.0.1:5760)?")

    def _junk(self) -> str:
        return f" (it sent {self.bad_bytes} bytes that are not MAVLink)" if self.bad_bytes else ""

    def request_streams(self) -> None:
        """The telemetry the vehicle needs, at its rates."""
        mav = self.conn.mav
        mav.request_data_stream_send(self.sysid, self.compid, mavlink.MAV_DATA_STREAM_ALL, 4, 1)
        interval = int(1e6 / self.config.position_rate)
        for msg_id, us in ((mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, interval),
                           (mavlink.MAVLINK_MSG_ID_HEARTBEAT, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 1_000_000),
                           (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 1_000_000)):
            mav.command_long_send(self.sysid, self.compid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us,
                                  0, 0, 0, 0, 0)

    def start_heartbeats(self) -> None:
        """The heartbeat thread (see the module docstring)."""
        self._hb_thread = threading.Thread(target=self._heartbeat_loop, name="mavlink-heartbeat", daemon=True)
        self._hb_thread.start()

    def _heartbeat_loop(self) -> None:
        # The autopilot counts heartbeats in its own time, so at a 100x SITL they
        # must go out every few wall milliseconds.
        while not self._hb_stop.wait(max(0.005, min(0.5, 0.3 / max(self.rate, 1e-3)))):
            if self.conn is None:
                return
            if time.monotonic() - self.last_pump_wall > self.config.stall_limit:
                continue
            self.send_heartbeat(time.monotonic())

    def close(self) -> None:
        """Close the connection and the tlog (idempotent)."""
        self._hb_stop.set()
        if self._hb_thread is not None:
            self._hb_thread.join(2.0)
        conn, self.conn = self.conn, None
        if conn is not None:
            try:
                conn.close()
            except Exception:  # noqa: BLE001, S110 -- closing a dead socket must not mask the real error
                pass
        if self._tlog is not None:
            self._tlog.flush()
            self._tlog.close()
            self._tlog = None

    # ---- sending -------------------------------------------------------------------------------------

    @property
    def mav(self):
        """pymavlink's MAVLink object (the senders)."""
        return self.conn.mav

    def send_heartbeat(self, wall: float) -> None:
        """One GCS heartbeat (a link that is down is detected on the receive side)."""
        self._hb_sent_vt, self._hb_sent_wall = self.tboot, wall
        conn = self.conn
        if conn is None:
            return
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                    mavlink.MAV_STATE_ACTIVE)
        except (OSError, AttributeError):
            pass

    # ---- receiving (hot path: keep it cheap) -----------------------------------------------------------

    def receive(self, handlers: dict, timeout: float = 0.0) -> int:
        """Read what has arrived (waiting up to ``timeout`` wall s for the first) into ``handlers``
        (by message type; only the target system's messages); the number of messages read."""
        conn = self.conn
        if timeout > 0:
            conn.select(timeout)
        n = 0
        sysid = self.sysid
        tlog = self._tlog
        while n < 5000:
            try:
                msg = conn.recv_msg()
            except (OSError, ConnectionError):
                msg = None
            if msg is None:
                break
            n += 1
            if tlog is not None:
                self._log_received(msg)
            if msg.get_srcSystem() != sysid:
                continue
            h = handlers.get(msg.get_type())
            if h is not None:
                h(msg)
        if n:
            self.last_rx_wall = time.monotonic()
        return n

    def tick(self, wall: float) -> None:
        """After each receive pass: the measured clock rate, our heartbeat, the tlog flush."""
        self.last_pump_wall = wall
        w0, v0 = self._rate_mark
        if wall - w0 >= 0.5:
            self.rate = max(1e-3, (self.tboot - v0) / (wall - w0)) if self.tboot > v0 else self.rate
            self._rate_mark = (wall, self.tboot)
        if self.tboot - self._hb_sent_vt >= 1.0 or wall - self._hb_sent_wall >= 1.0:
            self.send_heartbeat(wall)
        if self._tlog is not None and wall - self._flush_wall > 0.5:
            self._flush_wall = wall
            self._tlog.flush()

    def silent(self, wall: float) -> float | None:
        """Wall seconds of silence if the link counts as lost now (nothing heard, or no heartbeat), else None."""
        quiet = wall - self.last_rx_wall
        if quiet > self.config.link_timeout or self.tboot - self.last_hb_vt > self.config.heartbeat_loss:
            return quiet
        return None

    def clock(self, ms: int) -> None:
        """A message's ``time_boot_ms``: the vehicle clock, kept monotonic across a reboot."""
        t = ms / 1000.0 + self._tboot_offset
        if self.tboot == 0.0:  # the first timed message: the clocks start here
            self.tboot = self.last_hb_vt = self._hb_sent_vt = t
        if t < self.tboot - 10.0:  # the autopilot rebooted
            self._tboot_offset += self.tboot - t
            t = self.tboot
        self.tboot = max(self.tboot, t)

    # ---- tlog ------------------------------------------------------------------------------------

    def _log_received(self, msg) -> None:
        if self._tlog is not None and msg.get_type() != "BAD_DATA":
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())

    def _log_sent(self, msg, *args, **kwargs) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())
