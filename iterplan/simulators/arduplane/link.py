"""MAVLink endpoint I/O for the simulator: UDP (listen or out) and TCP listen.

Connection strings follow pymavlink's spelling, seen from the vehicle:

* ``udp:HOST:PORT`` / ``udpin:HOST:PORT`` -- bind and wait; replies go to whoever
  sent the last datagram (the ground station connects to us, as with
  ``mavutil.mavlink_connection("udpout:HOST:PORT")``).  Nothing is sent before the
  first datagram arrives, since there is nobody to send to.
* ``udpout:HOST:PORT`` -- send to a ground station listening there (SITL's ``--out``).
* ``tcp:HOST:PORT`` / ``tcpin:HOST:PORT`` -- listen for ground stations on TCP, like
  SITL's port 5760; every connected client gets every message.

Port 0 asks the OS for a free port; :attr:`Link.port` reports the bound one.
The vehicle always speaks MAVLink 2 (ArduPilot's default); pymavlink ground
stations switch to it on the first packet.
"""

from __future__ import annotations

import select
import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def parse_endpoint(spec: str) -> tuple[str, str, int]:
    """Split ``kind:host:port`` into (kind, host, port), kind in udpin/udpout/tcpin."""
    parts = spec.split(":")
    if len(parts) != 3:
        raise ValueError(f"connection string {spec!r}: expected KIND:HOST:PORT")
    kind, host, port = parts
    kind = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "tcp": "tcpin", "tcpin": "tcpin"}.get(kind)
    if kind is None:
        raise ValueError(f"connection string {spec!r}: kind must be udp, udpin, udpout, tcp or tcpin")
    try:
        port_n = int(port)
    except ValueError:
        raise ValueError(f"connection string {spec!r}: bad port") from None
    return kind, host, port_n


def _parser(sysid: int) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.robust_parsing = True  # skip garbage rather than raise
    return mav


class Link:
    """One vehicle-side MAVLink endpoint: encodes, sends, receives and parses."""

    def __init__(self, spec: str, sysid: int = 1, compid: int = 1):
        self.spec = spec
        self.kind, self.host, requested = parse_endpoint(spec)
        self.packer = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._peer: tuple[str, int] | None = None
        self._udp_parser = _parser(sysid)
        self._clients: dict[socket.socket, mavlink.MAVLink] = {}
        self.rx_count = 0
        if self.kind in ("udpin", "udpout"):
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if self.kind == "udpin":
                # no SO_REUSEADDR: on Linux it would let two UDP listeners share a port silently
                self.sock.bind((self.host, requested))
            else:
                self._peer = (self.host, requested)
                self.sock.bind((self.host if self.host in ("127.0.0.1", "localhost") else "", 0))
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((self.host, requested))
            self.sock.listen(4)
        self.sock.setblocking(False)
        self.port = requested if self.kind == "udpout" else self.sock.getsockname()[1]

    @property
    def address(self) -> str:
        """The endpoint as a connection string with the real port."""
        return f"{ {'udpin': 'udp', 'udpout': 'udpout', 'tcpin': 'tcp'}[self.kind] }:{self.host}:{self.port}"

    @property
    def connected(self) -> bool:
        """True once there is someone to send to."""
        return self._peer is not None or bool(self._clients)

    def set_sysid(self, sysid: int) -> None:
        """Change the source system id of outgoing packets (SYSID_THISMAV)."""
        self.packer.srcSystem = sysid

    def send(self, msg) -> None:
        """Encode and send one message object (from ``mavlink.MAVLink_*_message``)."""
        if not self.connected:
            return
        buf = msg.pack(self.packer)
        if self.kind == "tcpin":
            for client in list(self._clients):
                try:
                    client.sendall(buf)
                except OSError:
                    self._drop(client)
        else:
            try:
                self.sock.sendto(buf, self._peer)
            except OSError:
                pass  # a GCS that went away (ICMP unreachable) is not our problem

    def poll(self, timeout: float) -> list:
        """Wait up to ``timeout`` s for input; return the parsed messages (maybe none)."""
        socks = [self.sock, *self._clients]
        try:
            ready, _, _ = select.select(socks, [], [], max(0.0, timeout))
        except (OSError, ValueError):
            return []
        out = []
        for s in ready:
            if s is self.sock and self.kind == "tcpin":
                try:
                    client, _ = s.accept()
                    client.setblocking(False)
                    client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self._clients[client] = _parser(self.packer.srcSystem)
                except OSError:
                    pass
            elif s is self.sock:
                out += self._read_udp()
            else:
                out += self._read_tcp(s)
        self.rx_count += len(out)
        return out

    def _read_udp(self) -> list:
        out = []
        for _ in range(256):  # drain what is queued, bounded
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break  # e.g. ECONNREFUSED from an earlier send to a closed port
            if self.kind == "udpin":
                self._peer = addr
            out += self._parse(self._udp_parser, data)
        return out

    def _read_tcp(self, client: socket.socket) -> list:
        try:
            data = client.recv(65535)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self._drop(client)
            return []
        return self._parse(self._clients[client], data)

    @staticmethod
    def _parse(parser, data: bytes) -> list:
        try:
            return parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return []

    def _drop(self, client: socket.socket) -> None:
        self._clients.pop(client, None)
        try:
            client.close()
        except OSError:
            pass

    def close(self) -> None:
        """Close every socket."""
        for client in list(self._clients):
            self._drop(client)
        try:
            self.sock.close()
        except OSError:
            pass
