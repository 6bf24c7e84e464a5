"""A lossy radio for tests: relays MAVLink between the runtime and a vehicle, dropping and
duplicating chosen messages in a fixed pattern, both ways.

``Mangler`` decides per message (so a test is repeatable); ``LossyUdpRelay`` carries it
over UDP (the built-in simulator); ``tests/sitl.py``'s ``TcpRelay`` takes one too (SITL).
"""

from __future__ import annotations

import select
import socket
import threading
from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MISSION_PROTOCOL = frozenset({"MISSION_COUNT", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ITEM",
                              "MISSION_ITEM_INT", "MISSION_ACK", "MISSION_REQUEST_LIST"})


class Mangler:
    """Of the messages named in ``kinds``, drops every ``drop_every``-th and sends every
    ``dup_every``-th twice, counting each way ("up": runtime -> vehicle, "down": back)."""

    def __init__(self, kinds=MISSION_PROTOCOL, drop_every: int = 4, dup_every: int = 3):
        self.kinds = kinds
        self.drop_every, self.dup_every = drop_every, dup_every
        self.seen: Counter = Counter()
        self.dropped: Counter = Counter()   # by (direction, message type)
        self.duplicated: Counter = Counter()
        self._lock = threading.Lock()

    def copies(self, msg, direction: str) -> int:
        """How many copies of ``msg`` to forward: 0, 1 or 2."""
        kind = msg.get_type()
        if kind not in self.kinds:
            return 1
        with self._lock:
            self.seen[direction] += 1
            n = self.seen[direction]
            if n % self.drop_every == 0:
                self.dropped[direction, kind] += 1
                return 0
            if n % self.dup_every == 0:
                self.duplicated[direction, kind] += 1
                return 2
        return 1

    def forward(self, parser, data: bytes, direction: str) -> bytes:
        """The bytes to pass on for ``data`` (whole frames, parsed by ``parser``; partial ones wait)."""
        out = bytearray()
        for msg in parser.parse_buffer(data) or []:
            out += msg.get_msgbuf() * self.copies(msg, direction)
        return bytes(out)

    def total(self, counter: Counter, direction: str) -> int:
        """Sum of a counter over one direction."""
        return sum(n for (d, _), n in counter.items() if d == direction)


def new_parser():
    """A robust MAVLink 2 stream parser that keeps no file."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return parser


class LossyUdpRelay:
    """UDP relay runtime <-> a vehicle at ``vehicle_port``, through a ``Mangler``."""

    def __init__(self, vehicle_port: int, mangler: Mangler):
        self.mangler = mangler
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.port = self.front.getsockname()[1]
        self.client = None
        self._parsers = {"up": new_parser(), "down": new_parser()}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self.front:
                    self.client = addr
                    out = self.mangler.forward(self._parsers["up"], data, "up")
                    if out:
                        self.back.sendto(out, self.vehicle)
                elif self.client is not None:
                    out = self.mangler.forward(self._parsers["down"], data, "down")
                    if out:
                        self.front.sendto(out, self.client)

    def close(self) -> None:
        """Stop relaying and close both sockets."""
        self._stop.set()
        self._thread.join(2.0)
        self.front.close()
        self.back.close()
