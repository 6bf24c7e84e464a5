"""A minimal pymavlink ground station for tests and demos of the simulator.

Every wait is bounded (wall-clock timeout) and raises ``TimeoutError``.
"""

from __future__ import annotations

import threading
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from runtime.mavlink.link import use_mavlink2


class GroundStation:
    """A GCS connection (sysid 255, as SYSID_MYGCS expects) to ``address``."""

    def __init__(self, address: str, source_system: int = 255, source_component: int = 190):
        self.conn = mavutil.mavlink_connection(address, source_system=source_system,
                                               source_component=source_component, autoreconnect=False)
        use_mavlink2(self.conn)  # mission_type and other MAVLink 2 fields are needed
        self._send_lock = threading.Lock()
        self._hb_stop = threading.Event()
        self._hb_thread = None
        self.target_system = 1
        self.target_component = 1
        self.texts: list[str] = []  # every STATUSTEXT seen, whatever was being waited for
        # every MISSION_ITEM_REACHED seen: (seq, the GLOBAL_POSITION_INT received just before it)
        self.reached: list[tuple[int, object]] = []
        self._last_position = None
        self.conn.message_hooks.append(self._hook)

    def _hook(self, conn, msg) -> None:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append((msg.seq, self._last_position))
        elif kind == "GLOBAL_POSITION_INT":
            self._last_position = msg

    def send(self, method: str, *args) -> None:
        """Call ``conn.mav.<method>(*args)`` (e.g. ``"command_long_send"``), thread-safely."""
        with self._send_lock:
            getattr(self.conn.mav, method)(*args)

    def heartbeat(self) -> None:
        """Send one GCS HEARTBEAT."""
        self.send("heartbeat_send", mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def start_heartbeats(self, period: float = 0.02) -> None:
        """Send HEARTBEATs every ``period`` wall seconds from a thread (for failsafe tests)."""
        self._hb_stop.clear()

        def loop():
            while not self._hb_stop.wait(period):
                self.heartbeat()
        self._hb_thread = threading.Thread(target=loop, daemon=True)
        self._hb_thread.start()

    def stop_heartbeats(self) -> None:
        """Stop the heartbeat thread."""
        self._hb_stop.set()
        if self._hb_thread is not None:
            self._hb_thread.join(2.0)
            self._hb_thread = None

    def connect(self, timeout: float = 10.0):
        """Announce ourselves and wait for the vehicle's HEARTBEAT; return it."""
        deadline = time.monotonic() + timeout
        while True:
            self.heartbeat()
            hb = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            if hb is not None and hb.get_srcSystem() != 255:
                self.target_system = hb.get_srcSystem()
                self.target_component = hb.get_srcComponent()
                return hb
            if time.monotonic() > deadline:
                raise TimeoutError("no HEARTBEAT from the vehicle")

    def wait(self, type, condition=None, timeout: float = 10.0):
        """The next message of ``type`` (a name or list) satisfying ``condition(msg)``."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {type} within {timeout} s")
            msg = self.conn.recv_match(type=type, blocking=True, timeout=min(left, 0.5))
            if msg is not None and (condition is None or condition(msg)):
                return msg

    def wait_text(self, fragment: str, timeout: float = 10.0) -> str:
        """A STATUSTEXT containing ``fragment``, already seen or arriving within ``timeout``."""
        for text in self.texts:
            if fragment in text:
                return text
        return self.wait("STATUSTEXT", lambda m: fragment in m.text, timeout).text

    def wait_reached(self, count: int, timeout: float = 10.0) -> list:
        """Wait until :attr:`reached` holds ``count`` entries (however they were received); return it."""
        deadline = time.monotonic() + timeout
        while len(self.reached) < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"only {len(self.reached)} MISSION_ITEM_REACHED of {count}")
            self.conn.recv_match(blocking=True, timeout=0.2)
        return self.reached

    def collect(self, type, duration: float) -> list:
        """All messages of ``type`` for ``duration`` wall seconds."""
        out = []
        deadline = time.monotonic() + duration
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=type, blocking=True, timeout=min(left, 0.2))
            if msg is not None:
                out.append(msg)
        return out

    def command_long(self, command: int, *params, timeout: float = 5.0):
        """COMMAND_LONG; return the COMMAND_ACK for it."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send("command_long_send", self.target_system, self.target_component, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout)

    def command_int(self, command: int, frame: int, params=(), x: int = 0, y: int = 0, z: float = 0.0,
                    timeout: float = 5.0):
        """COMMAND_INT (params 1-4, x/y degrees*1e7, z); return the COMMAND_ACK for it."""
        p = list(params) + [0.0] * (4 - len(params))
        self.send("command_int_send", self.target_system, self.target_component, frame, command, 0, 0,
                  *p, int(x), int(y), float(z))
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout)

    def set_mode(self, mode: int, timeout: float = 5.0):
        """DO_SET_MODE with a custom mode number; return the ACK."""
        return self.command_long(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
                                 timeout=timeout)

    def wait_mode(self, mode: int, timeout: float = 10.0):
        """Wait for a HEARTBEAT reporting ``mode``."""
        return self.wait("HEARTBEAT", lambda m: m.get_srcSystem() == self.target_system
                         and m.custom_mode == mode, timeout)

    def arm(self, timeout: float = 5.0):
        """ARM command; return the ACK."""
        return self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=timeout)

    def wait_gps_fix(self, timeout: float = 10.0):
        """Wait for GPS_RAW_INT with a 3D fix."""
        return self.wait("GPS_RAW_INT", lambda m: m.fix_type >= 3, timeout)

    def param_set(self, name: str, value: float, timeout: float = 5.0):
        """PARAM_SET; return the PARAM_VALUE echo."""
        self.send("param_set_send", self.target_system, self.target_component, name.encode(), float(value),
                  mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout)

    def upload(self, items: list[tuple], mission_type: int = 0, timeout: float = 10.0):
        """Upload items (frame, command, p1, p2, p3, p4, lat, lon, z); return the final MISSION_ACK.

        For the MISSION list, item 0 should be home (a placeholder is fine).
        """
        self.send("mission_count_send", self.target_system, self.target_component, len(items), mission_type)
        deadline = time.monotonic() + timeout
        while True:
            msg = self.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], None,
                            max(0.1, deadline - time.monotonic()))
            if msg.get_type() == "MISSION_ACK":
                return msg
            frame, cmd, p1, p2, p3, p4, lat, lon, z = items[msg.seq]
            self.send("mission_item_int_send", self.target_system, self.target_component, msg.seq, frame, cmd,
                      0, 1, p1, p2, p3, p4, int(round(lat * 1e7)), int(round(lon * 1e7)), z, mission_type)

    def download(self, mission_type: int = 0, timeout: float = 10.0) -> list:
        """Download a list; return its MISSION_ITEM_INT messages."""
        self.send("mission_request_list_send", self.target_system, self.target_component, mission_type)
        count = self.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type, timeout).count
        items = []
        for seq in range(count):
            self.send("mission_request_int_send", self.target_system, self.target_component, seq,
                      mission_type)
            items.append(self.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, timeout))
        self.send("mission_ack_send", self.target_system, self.target_component, 0, mission_type)
        return items

    def close(self) -> None:
        """Stop heartbeats and close the connection."""
        self.stop_heartbeats()
        self.conn.close()
